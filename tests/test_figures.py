"""The figures show what their captions claim: their data against independent references, their
pixels where it matters, and the files they write (atomic, usual mode, plain JSON)."""

import json
import os
import signal
import subprocess
import sys
import time

import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import jaxime
from jaxime import figures
from jaxime.figures import _files, _reproduce

SIM = {
    "lengths": np.array([1.0, 1.0]),
    "masses": np.array([1.0, 0.5]),
    "com": np.array([0.5, 0.5]),
    "inertia": np.array([1.0, 0.5]) / 12,
}
CASES = {
    "conventional": (np.eye(2), np.ones(2)),
    "bi-articular": (np.array([[1.0, 0, 1], [0, 1, 1]]), np.full(3, 2 / 3)),
}


def _ref_arm(gravity=(0.0, 0.0)):
    return ref.Arm(**SIM, gravity=np.asarray(gravity, float))


def _ref_indices(arm, A, lim, q, inv_mass):
    dyn = ref.dynamics(arm, q)
    e = ref.ime(dyn, A, -lim, lim, inv_mass)
    return np.array([e.w_v, e.w_m, e.w_r, ref.force_polytope(dyn, A, -lim, lim, inv_mass)[3]])


def _ik(x, elbow, l1=1.0, l2=1.0):
    """Two-link inverse kinematics by the law of cosines (numpy)."""
    c2 = (np.sum(x * x) - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    q2 = elbow * np.arccos(np.clip(c2, -1, 1))
    return np.array([np.arctan2(x[1], x[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2)), q2])


@pytest.fixture
def captured(monkeypatch):
    """The matplotlib figures the writers save, by file name (they are still written)."""
    out = {}
    save = _files.save_figure

    def keep(fig, path, dpi=None):
        out[os.path.basename(path)] = fig
        save(fig, path, dpi)

    monkeypatch.setattr(_files, "save_figure", keep)
    return out


# --------------------------------------------------------------------------- the data behind the maps


def test_joint_space_maps_are_the_reference_indices_and_bands_in_q2(tmp_path, rng):
    figures.joint_space_figure(str(tmp_path / "js.png"), n=8)
    with np.load(tmp_path / "js.npz") as z:
        t = z["q1"]
        for key, (A, lim) in CASES.items():
            maps = np.stack([z[f"{key}_{k}"] for k in ("w_v", "w_m", "w_r", "inradius")], -1)  # [row = q2, col = q1]
            for i, j in rng.integers(0, 8, (4, 2)):
                np.testing.assert_allclose(maps[i, j], _ref_indices(_ref_arm(), A, lim, [t[j], t[i]], 2.0), rtol=1e-9)
            # The caption's claim, read off the data: every row (one q2) is constant, and q2 -> -q2 is a symmetry.
            np.testing.assert_allclose(maps, np.broadcast_to(maps[:, :1], maps.shape), rtol=1e-9)
            np.testing.assert_allclose(maps, maps[::-1], rtol=1e-9)


def test_workspace_maps_reach_exactly_the_disc_and_hold_the_reference_values(tmp_path, rng):
    figures.workspace_figure(str(tmp_path / "ws.png"), n=10)
    A, lim = CASES["bi-articular"]
    with np.load(tmp_path / "ws.npz") as z:
        x, ok, w_m = z["x"], z["reachable"], z["bi-articular_w_m"]
        X, Y = np.meshgrid(x, x, indexing="xy")
        np.testing.assert_array_equal(ok, np.hypot(X, Y) <= 2.0)
        assert np.all(np.isnan(w_m[~ok]))
        rows, cols = np.nonzero(ok)
        for k in rng.choice(len(rows), 4, replace=False):
            p = np.array([x[cols[k]], x[rows[k]]])
            np.testing.assert_allclose(
                w_m[rows[k], cols[k]], _ref_indices(_ref_arm(), A, lim, _ik(p, 1), 2.0)[1], rtol=1e-9
            )


def test_vertical_plane_margin_is_the_static_reference_about_zero_force(tmp_path, rng):
    figures.vertical_plane_figure(str(tmp_path / "vp.png"), n=10)
    arm = _ref_arm((0.0, -9.81))
    with np.load(tmp_path / "vp.npz") as z:
        x, ok = z["x"], z["reachable"]
        rows, cols = np.nonzero(ok)
        for key, name in (("conventional", "conventional"), ("bi-articular", "biarticular")):
            A, lim = CASES[key]
            margin = z[f"{name}_q2_pos"]
            for k in rng.choice(len(rows), 4, replace=False):
                q = _ik(np.array([x[cols[k]], x[rows[k]]]), 1)
                # End point held, at rest: tau = J^T F + G; the distance from F = 0 to the polygon's edges.
                _, _, offsets, _ = ref.force_polytope_slice(ref.dynamics(arm, q), A, -6 * lim, 6 * lim, 0.0)
                np.testing.assert_allclose(
                    margin[rows[k], cols[k]], max(0.0, float(np.min(offsets))), rtol=1e-9, atol=1e-12
                )


def test_gradient_points_uphill_and_matches_central_differences(rng):
    d = figures.gradient_data(n=8)
    w, g = d.w_m, d.grad
    assert np.all(np.isfinite(g))
    moving = np.linalg.norm(g, axis=-1) > 0
    assert np.mean(d.w_m_step[moving] > w[moving]) >= 0.98
    np.testing.assert_allclose(d.w_m_q1, w, rtol=1e-9)
    # Central differences of the reference's w_m at a few grid points (3 joints, 6 actuators).
    l, m = np.array([0.5, 0.4, 0.3]), np.array([0.5, 0.4, 0.3])
    arm = ref.Arm(l, m, l / 2, m * l**2 / 12, np.zeros(2))
    act = jaxime.planar.animal_actuation()
    A, lo, hi = (np.asarray(a, float) for a in (act.alignment, act.lower, act.upper))
    c = ref.c_omp(A, lo, hi)

    def w_m(q23):
        return ref.ime(ref.dynamics(arm, np.concatenate([[0.0], q23])), A, lo, hi, 2.0, c=c).w_m

    for i, j in rng.integers(0, 8, (3, 2)):
        q23 = np.array([d.q2[j], d.q3[i]])
        np.testing.assert_allclose(w[i, j], w_m(q23), rtol=1e-9)
        want = np.array([(w_m(q23 + h) - w_m(q23 - h)) / 2e-6 for h in (np.array([1e-6, 0]), np.array([0, 1e-6]))])
        np.testing.assert_allclose(g[i, j], want, rtol=1e-5, atol=1e-7 * np.max(np.abs(want)))


def test_load_sweep_ends_are_the_reference_mfe_and_dme(tmp_path):
    figures.load_sweep_figure(str(tmp_path / "ls.png"), n=9)
    q = np.array([0.765, 1.567])
    dyn = ref.dynamics(_ref_arm(), q)
    with np.load(tmp_path / "ls.npz") as z:
        for key, (A, lim) in CASES.items():
            mfe = ref.ime(dyn, A, -lim, lim, 0.0)
            dme = ref.ime_acceleration(dyn, A, -lim, lim, 0.0)
            np.testing.assert_allclose(z[f"{key}_mfe_w_m"], mfe.w_m, rtol=1e-9)
            np.testing.assert_allclose(z[f"{key}_dme_w_m"], dme.w_m, rtol=1e-9)
            # Between the ends: w_m in acceleration space times the mass is w_m in force space.
            np.testing.assert_allclose(z[f"{key}_acc_w_m"] * z["masses"], z[f"{key}_force_w_m"], rtol=1e-9)


# --------------------------------------------------------------------------- the redundant arm holding itself

ISSUE_ARM = ref.Arm(np.array([0.4, 0.35, 0.25]), np.array([1.0, 0.8, 0.5]), np.array([0.2, 0.175, 0.125]),
                    np.array([1.0, 0.8, 0.5]) * np.array([0.4, 0.35, 0.25]) ** 2 / 12, np.array([0.0, -9.81]))  # fmt: skip
MOTORS = (np.eye(3), np.array([6.0, 4.0, 2.0]))


def _manifold_reference(target, count=720):
    """Postures reaching ``target`` (numpy): q1 swept, the last two links by the law of cosines, both elbows."""
    out = []
    for q1 in np.linspace(-np.pi, np.pi, count, endpoint=False):
        base = 0.4 * np.array([np.cos(q1), np.sin(q1)])
        d = target - base
        r = np.linalg.norm(d)
        if 0.1 <= r <= 0.6:
            for elbow in (1, -1):
                q23 = _ik(d, elbow, 0.35, 0.25)
                out.append(np.array([q1, q23[0] - q1, q23[1]]))
    return out


def _min_norm(q):
    A, lim = MOTORS
    Qm, b = ref.task_map(ref.dynamics(ISSUE_ARM, q), 0.0)
    return ref.slice_ellipse(Qm, b, A, -lim, lim)


def test_holding_maps_are_the_reference_slice_and_image_at_their_postures():
    targets = np.array([[0.5, 0.2], [-0.3, -0.6], [0.1, 0.75]])
    arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], masses=[1.0, 0.8, 0.5], gravity=(0.0, -9.81))
    act = jaxime.Actuation.conventional((6.0, 4.0, 2.0))
    m = figures.holding_maps(arm, act, targets, samples=16)
    A, lim = MOTORS
    for k, target in enumerate(targets):
        np.testing.assert_allclose(ref.fk(ISSUE_ARM, m.q_best[k]), target, atol=1e-12)
        np.testing.assert_allclose(ref.fk(ISSUE_ARM, m.q_dynamic[k]), target, atol=1e-12)
        e = _min_norm(m.q_best[k])
        np.testing.assert_allclose([m.w_m[k], m.holding_best[k]], [e.w_m, e.holding], rtol=1e-9, atol=1e-12)
        T, t0 = ref.dynamic_map(ref.dynamics(ISSUE_ARM, m.q_dynamic[k]), 0.0)
        np.testing.assert_allclose(m.w_m_dynamic[k], ref.image_ellipse(T, t0, A, -lim, lim).w_m, rtol=1e-9)
        # The best of the two passes against a 720-step sweep of the same manifold: as good, to the sweep's step.
        dense = [_min_norm(q) for q in _manifold_reference(target)]
        best = max(e.w_m for e in dense)
        assert best * (1 - 1e-3) <= m.w_m[k] <= best * (1 + 1e-3)
        assert m.holding_worst[k] <= max(e.holding for e in dense) * (1 + 1e-3) + 1e-9
        assert m.samples[k] == 32 and m.dynamic_empty[k] == 0


def test_holding_figure_marks_where_the_min_norm_ellipse_is_empty(tmp_path):
    out = figures.holding_figure(str(tmp_path / "h.png"), n=8, samples=16)
    with np.load(tmp_path / "h.npz") as z:
        ok, worst, empty = z["reachable"], z["holding_worst"], z["ellipse_empty"]
        X, Y = np.meshgrid(z["x"], z["x"], indexing="xy")
        np.testing.assert_array_equal(ok, np.hypot(X, Y) < 1.0)
        # Some posture's ellipse is empty exactly where the worst posture's r^2 reaches 1.
        np.testing.assert_array_equal(empty[ok] > 0, worst[ok] >= 1)
        assert np.all(z["w_m_dynamic"][ok] >= z["w_m"][ok] * (1 - 1e-9))
    assert out["fraction_dynamic_empty"] == 0 and out["targets"] == int(ok.sum())


# --------------------------------------------------------------------------- the paper's figures


def test_load_fig5_titles_name_each_arm_from_its_actuation(tmp_path, captured):
    arm, q = jaxime.PlanarArm.paper_simulation(), jnp.array([np.pi / 6, 2 * np.pi / 3])
    panels, rows = [], []
    for name, act in jaxime.planar.simulation_actuations().items():
        poly = jaxime.force_polytope(arm, act, q, inv_mass=2.0)
        ime = jaxime.extended_ime(arm, act, q, inv_mass=2.0)
        v = np.asarray(poly.vertices)[: int(poly.count)]  # the forces: the polygon's vertices
        panels.append(jaxime.sim.LoadFigure(v, np.asarray(poly.vertices), int(poly.count), np.asarray(ime.center), np.asarray(ime.shape_matrix),
                                            ("vertex",) * len(v), name))  # fmt: skip
        rows.append(
            jaxime.sim.LoadRow(len(v), 0.0, 0.0, 0.0, 1.0, 0.0, 0, "paper-sim", "horizontal, at rest", name, "square")
        )
    figures.load_forces_figure(
        jaxime.sim.LoadVerification(tuple(rows), 0.0, tuple(panels), ()), str(tmp_path / "load_fig5.png")
    )
    titles = [ax.get_title() for ax in captured["load_fig5.png"].axes if ax.get_title()]
    assert titles == [
        "conventional arm: A = I, limits 1, 1 N m",
        "bi-articular arm: A = [[1, 0, 1], [0, 1, 1]], limits 2/3 N m each",
    ]


def _sensor_case(arm, act, q, theta, ctrl, aname, pname):
    """A :class:`jaxime.sim.SensorCase` as the simulation would give it, the readings at the vertices aimed at."""
    poly, ime = jaxime.force_polytope(arm, act, jnp.asarray(q)), jaxime.extended_ime(arm, act, jnp.asarray(q))
    d, n = ctrl.shape[0], len(q)
    zeros = np.zeros((d, 2))
    return jaxime.sim.SensorCase(np.asarray(q), np.asarray(theta), ctrl, zeros, zeros, np.zeros(d), np.zeros((d, n)), np.zeros((d, n)), np.zeros(d),
                                 np.zeros(d, bool), poly, ime, "paper-exp", aname, pname, "square")  # fmt: skip


def test_figs_10_and_11_plot_the_commands_that_maximise_each_directions_force(tmp_path, captured):
    directions = 12
    arm = jaxime.PlanarArm.paper_experiment()
    theta = 2 * np.pi * np.arange(directions) / directions
    sets, postures = jaxime.planar.experiment_actuations(), jaxime.planar.PAPER_POSTURES
    cases = tuple(_sensor_case(arm, act, np.asarray(q), theta, np.asarray(jaxime.sim.support_commands(arm, act, jnp.asarray(q), jnp.asarray(theta))), a, p)
                  for a, act in sets.items() for p, q in postures.items())  # fmt: skip
    paths = figures.actuator_torques_figures(jaxime.sim.SensorCheck((), cases, 0.0), str(tmp_path))
    assert sorted(os.path.basename(p) for p in paths) == ["sensor_fig10.png", "sensor_fig11.png"]
    e = ref.Arm(np.array([0.165, 0.185]), np.array([0.72, 0.27]), np.zeros(2), np.zeros(2), np.zeros(2))
    u = np.stack([np.cos(theta), np.sin(theta)], 1)
    for name, fig_sets in (
        ("sensor_fig10.png", ["bi-articular 0.2/0.2/0.2", "big bi-articular 0.15/0.15/0.3"]),
        ("sensor_fig11.png", ["conventional 0.3/0.3"]),
    ):
        fig = captured[name]
        grid = np.array(fig.axes).reshape(-1, 3)  # rows: actuators, columns: the three postures
        for col, q in enumerate(postures.values()):
            force_map = np.linalg.inv(
                ref.jacobian(e, np.asarray(q)).T
            )  # held end point, at rest, no gravity: F = J^-T A tau
            for s, aname in enumerate(fig_sets):
                act = sets[aname]
                A, lo, hi = (np.asarray(x, float) for x in (act.alignment, act.lower, act.upper))
                corners = ref.corners(np.eye(len(lo)), lo, hi)  # every command at the bounds
                best = corners[np.argmax(u @ (force_map @ A @ corners.T), axis=1)]  # (directions, M)
                for row in range(len(lo)):
                    line = grid[row, col].lines[2 * s]  # the step line of set s (its dots follow)
                    np.testing.assert_allclose(line.get_ydata()[:directions], best[:, row], atol=1e-12)
    # Figs. 12-14 from the same cases: each panel's polygon is the reference's (held end point, at rest).
    paths = figures.sensor_forces_figures(jaxime.sim.SensorCheck((), cases, 0.0), str(tmp_path))
    assert sorted(os.path.basename(p) for p in paths) == ["sensor_fig12.png", "sensor_fig13.png", "sensor_fig14.png"]
    for (pname, q), name in zip(
        postures.items(), ("sensor_fig12.png", "sensor_fig13.png", "sensor_fig14.png"), strict=False
    ):
        panels = [ax for ax in captured[name].axes if ax.lines]
        for ax, act in zip(panels, sets.values(), strict=False):
            A, lo, hi = (np.asarray(x, float) for x in (act.alignment, act.lower, act.upper))
            want = ref.force_polytope(ref.dynamics(e, np.asarray(q)), A, lo, hi, 0.0)[0]
            drawn = ax.lines[0].get_xydata()[:-1]
            assert len(drawn) == len(want) and all(np.min(np.linalg.norm(want - v, axis=1)) < 1e-9 for v in drawn), (
                pname
            )


def test_heatmap_pixels_show_low_and_high_where_the_values_are(tmp_path, captured):
    import matplotlib

    x = np.linspace(-1.0, 1.0, 4)
    values = np.where(np.arange(4)[None, :] < 2, 0.0, 1.0) * np.ones((4, 1))  # left half 0, right half 1
    grid = {"x": x, "y": x, "names": ("a", "b"), "w_m": values}
    path = tmp_path / "h.png"
    figures.heatmap_figure(str(path), grid, "w_m", title="t")
    fig = captured["h.png"]
    img = matplotlib.image.imread(str(path))
    ax = fig.axes[0]
    box = ax.get_position()  # figure fractions of the map's axes
    h, w = img.shape[:2]
    viridis = matplotlib.colormaps["viridis"]
    for frac, want in ((0.25, viridis(0.0)), (0.75, viridis(1.0))):
        px = img[int(h * (1 - (box.y0 + 0.5 * box.height))), int(w * (box.x0 + frac * box.width))]
        np.testing.assert_allclose(px[:3], want[:3], atol=2 / 255)


def test_torque_sets_figure_draws_each_zonotope_and_its_ellipse(tmp_path, captured):
    figures.torque_sets_figure(str(tmp_path / "fig3.png"))
    axes = [ax for ax in captured["fig3.png"].axes if ax.lines]
    assert len(axes) == 4
    hexagon = axes[1].lines[0].get_xydata()[:-1]  # bi-articular, limits 2/3: the corners of A box
    A, lim = CASES["bi-articular"]
    want = ref.corners(A, -lim, lim)
    assert len(hexagon) == 6
    assert all(np.min(np.linalg.norm(want - v, axis=1)) < 1e-12 for v in hexagon)


# --------------------------------------------------------------------------- files


def test_written_files_take_the_umask_mode_and_failed_writes_leave_nothing(tmp_path):
    old = os.umask(0o022)
    try:
        _files.write_text(str(tmp_path / "a.txt"), "x")
        os.umask(0o077)
        _files.write_json(str(tmp_path / "b.json"), {"x": 1})
    finally:
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.json").stat().st_mode & 0o777 == 0o600

    class Boom(Exception):
        pass

    def bad(f):
        f.write(b"half")
        raise Boom

    with pytest.raises(Boom):
        _files.atomic_write(str(tmp_path / "a.txt"), bad)
    assert (tmp_path / "a.txt").read_text() == "x"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.json"]


def test_json_writes_non_finite_numbers_as_numbers():
    text = _files.to_json(
        {
            "a": np.float64(np.inf),
            "b": [np.float32(1.5), -np.inf],
            "c": (1, np.int64(2)),
            "d": np.bool_(True),
            "e": jnp.asarray(2.0),
        }
    )
    assert '"inf"' not in text and "Infinity" in text
    assert json.loads(text) == {"a": np.inf, "b": [1.5, -np.inf], "c": [1, 2], "d": True, "e": 2.0}


def test_reproduce_removes_stale_temporaries_lists_only_visible_figures_and_writes_plain_json(tmp_path, monkeypatch):
    def step(out, quick):
        _files.write_text(os.path.join(out, "fig.png"), "png")
        return {"demo": {"value": float("inf"), "captions": {"fig.png": "a caption"}}}

    monkeypatch.setattr(_reproduce, "STEPS", (("demo", step, True),))
    stale = tmp_path / ".fig.png.abc123.part"
    stale.write_bytes(b"")  # what a killed run leaves behind
    (tmp_path / ".hidden.png").write_bytes(b"")
    numbers, failures = figures.reproduce(str(tmp_path), quick=True, log=lambda line: None)
    assert failures == [] and numbers["demo"]["value"] == np.inf
    assert not stale.exists()
    summary = (tmp_path / "summary.md").read_text()
    assert "### fig.png" in summary and "a caption" in summary and "hidden" not in summary
    assert json.loads((tmp_path / "numbers.json").read_text())["demo"]["value"] == np.inf
    assert "Infinity" in (tmp_path / "numbers.json").read_text()


def _step_here(out, quick):
    _files.write_text(os.path.join(out, "here.png"), "png")
    memory = os.environ.get("XLA_PYTHON_CLIENT_MEM_FRACTION")
    return {"here": {"pid": os.getpid(), "dtype": str(jnp.ones(()).dtype), "quick": quick, "memory": memory}}


def _step_failing(out, quick):
    raise RuntimeError("no such arm")


def _step_dying(out, quick):
    os._exit(3)


def test_steps_side_by_side_run_in_other_processes_with_this_ones_settings(tmp_path, monkeypatch):
    monkeypatch.setattr(
        _reproduce,
        "STEPS",
        (("here", _step_here, True), ("failing", _step_failing, True), ("optional", _step_here, False)),
    )
    for name in _reproduce._GPU_MEMORY:
        monkeypatch.delenv(name, raising=False)
    lines = []
    numbers, failures = figures.reproduce(str(tmp_path), quick=True, log=lines.append, jobs=2)
    assert numbers["here"]["pid"] != os.getpid() and numbers["here"]["dtype"] == "float64"  # x64, as here
    assert numbers["here"]["quick"] is True
    assert numbers["here"]["memory"] == "0.375"  # two workers on one GPU share JAX's default 0.75
    assert failures == [("failing", "RuntimeError: no such arm")]
    summary = (tmp_path / "summary.md").read_text()
    steps = [line.split(" | ")[0][2:] for line in summary.splitlines() if line.endswith((" done |", " no such arm |"))]
    assert steps == ["here", "failing", "optional"]  # in the steps' order, whichever finished first
    assert "### here.png" in summary
    assert any("2 at a time" in line for line in lines)
    assert not _running(numbers["here"]["pid"])  # the workers are gone when it returns

    # A worker that dies takes the pool with it: what it left undone runs again, one step at a time.
    monkeypatch.setattr(_reproduce, "STEPS", (("here", _step_here, True), ("dying", _step_dying, True)))
    numbers, failures = figures.reproduce(str(tmp_path), quick=True, log=lines.append, jobs=2)
    assert numbers["here"]["dtype"] == "float64" and [name for name, _ in failures] == ["dying"]
    assert (
        "its process stopped" in failures[0][1]
        and "| dying | - | failed: its process stopped" in (tmp_path / "summary.md").read_text()
    )


_INTERRUPTED = """
import os, signal, sys, time
from jaxime.figures import _reproduce

signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal, whoever started the test

def sleeping(out, quick):
    open(os.path.join(out, f"started-{os.getpid()}"), "w").close()
    time.sleep(600)

if __name__ == "__main__":
    _reproduce.STEPS = (("one", sleeping, True), ("two", sleeping, True), ("three", sleeping, True))
    _reproduce.reproduce(sys.argv[1], jobs=2, log=lambda line: None)
"""


def _running(pid):
    """Whether ``pid`` runs (a zombie, stopped but not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:  # no /proc: ask the process
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def test_ctrl_c_stops_the_steps_side_by_side_at_once(tmp_path):
    script = tmp_path / "interrupted.py"
    script.write_text(_INTERRUPTED)
    out = tmp_path / "out"
    run = subprocess.Popen([sys.executable, str(script), str(out)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while len(list(out.glob("started-*"))) < 2 and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.2)
    workers = [int(p.name.split("-")[1]) for p in out.glob("started-*")]
    assert len(workers) == 2, run.stderr.read() if run.poll() is not None else "the workers did not start"
    run.send_signal(signal.SIGINT)
    _, err = run.communicate(timeout=30)  # the steps sleep for 10 minutes
    assert run.returncode != 0 and "KeyboardInterrupt" in err
    for pid in workers:
        for _ in range(50):
            if not _running(pid):
                break
            time.sleep(0.1)
        else:
            raise AssertionError(f"worker {pid} still runs")
    assert len(list(out.glob("started-*"))) == 2  # the third step never started


def test_reproduce_rejects_jobs_that_are_not_a_whole_number_of_at_least_one(tmp_path):
    for jobs in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="jobs: expected a whole number of at least 1"):
            figures.reproduce(str(tmp_path), jobs=jobs)


def test_a_failed_figure_leaves_its_numbers_and_no_partial_file(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def failing(self, f, **kwargs):
        f.write(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        figures.ellipse_field_figure(str(tmp_path / "ellipse_field.png"))
    assert os.listdir(tmp_path) == ["ellipse_field.npz"]
    with np.load(tmp_path / "ellipse_field.npz") as z:
        assert z["points"].shape == (15, 2)


def test_figures_compute_in_float32_when_x64_is_off(tmp_path):
    # reproduce() leaves the precision to its caller: in float32 (x64 off) a figure runs and stays float32.
    png, npz = str(tmp_path / "e.png"), str(tmp_path / "e.npz")
    code = (
        f"import numpy as np, jaxime.figures as f; f.ellipse_field_figure({png!r});"
        f"z = np.load({npz!r}); assert z['bi-articular_shape'].dtype == np.float32, z['bi-articular_shape'].dtype"
    )
    env = dict(os.environ, JAX_ENABLE_X64="0", JAX_PLATFORMS="cpu")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "e.png").stat().st_size > 0


# --------------------------------------------------------------------------- a spatial arm (issue 13, item 5)


def _reproduce_step(name):
    return next(s for s in _reproduce.STEPS if s[1].__name__ == name)


def test_spatial_step_skips_with_a_one_line_note_without_example_robot_data(tmp_path, monkeypatch):
    import jaxime.models

    def missing(name):
        raise ImportError("example_robot: 'example-robot-data' is not installed; pip install 'jaxime[robots]'")

    monkeypatch.setattr(jaxime.models, "example_robot", missing)
    monkeypatch.setattr(_reproduce, "STEPS", (_reproduce_step("_step_spatial"),))
    numbers, failures = figures.reproduce(str(tmp_path), quick=True, log=lambda line: None)
    assert failures == [] and "spatial" not in numbers
    lines = [line for line in (tmp_path / "summary.md").read_text().splitlines() if "Panda" in line]
    assert len(lines) == 1 and "skipped (optional packages not installed" in lines[0] and "jaxime[robots]" in lines[0]
    assert not list(tmp_path.glob("spatial_*"))


@pytest.fixture(scope="module")
def panda():
    try:
        return figures.panda_arm()
    except ImportError as e:
        pytest.skip(str(e))


def test_panda_polytope_figure_numbers_agree_with_the_slabs_of_j_and_gravity(tmp_path, panda):
    r = figures.panda_polytopes_figure(str(tmp_path / "spatial_panda_polytopes.png"), panda)
    data = json.loads((tmp_path / "spatial_panda_polytopes.json").read_text())
    assert (tmp_path / "spatial_panda_polytopes.png").stat().st_size > 0 and set(data) == set(figures._spatial.POSTURES)
    e = np.asarray(panda.effort)
    for k, row in enumerate(data.values()):
        # Recomputed from J and the gravity torque alone: the slabs |J[:, i] . F + g_i| <= e_i.
        dyn = panda.dynamics(jnp.asarray([row["q_rad"]]))
        J, g = np.asarray(dyn.jacobian[0]), np.asarray(dyn.bias[0])
        norm = np.linalg.norm(J, axis=0)  # 0 for joint 7: the tool point lies on its axis
        with np.errstate(divide="ignore"):
            margins = np.minimum(e - g, e + g) / norm
        assert row["zero_margin_N"] == pytest.approx(margins.min(), rel=1e-12)
        assert row["limiting_joint"] == int(np.argmin(margins)) + 1
        c, S = np.asarray(row["center_N"]), np.asarray(row["shape_matrix_N2"])
        torque_c = J.T @ c + g
        with np.errstate(divide="ignore"):
            inradius = np.min(np.minimum(e - torque_c, e + torque_c) / norm)
        assert row["inradius_N"] == pytest.approx(inradius, rel=1e-10)
        # The ellipsoid is inside every slab (exactly, through its support along each slab's normal)...
        assert np.all(np.abs(torque_c) + np.sqrt(np.einsum("ki,ij,kj->k", J.T, S, J.T)) <= e * (1 + 1e-12))
        # ...and so below the polytope's support along random directions (the figure's slack).
        d = np.random.default_rng(k).normal(size=(500, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        gap = figures._spatial.support_gap(r.vertices[k], r.vertex_mask[k], c, S, d)
        assert gap.min() >= -1e-9 and row["ellipsoid_slack_N"] >= -1e-9
        end = np.asarray(panda.point_position(jnp.asarray(row["q_rad"])))
        np.testing.assert_allclose(row["end_point_m"], end, atol=1e-12)


def test_polytope_faces_close_a_cube(tmp_path):
    v = np.array([[x, y, z] for x in (-1.0, 2.0) for y in (-1.0, 1.0) for z in (-3.0, 1.0)])
    n = np.concatenate([np.eye(3), -np.eye(3), np.eye(3)])  # the last three repeat planes
    o = np.array([2.0, 1.0, 1.0, 1.0, 1.0, 3.0, 2.0, 1.0, 1.0])
    faces, normals = figures.polytope_faces(v, n, o)
    assert len(faces) == 6 and all(len(f) == 4 for f in faces)
    for f, m in zip(faces, normals, strict=True):
        # Counter-clockwise seen from outside: the loop's area vector points along the normal.
        area = sum(np.cross(f[i], f[(i + 1) % 4]) for i in range(4))
        assert area @ m > 0


@pytest.mark.slow  # the posture search compiles for the grid's batch: about a minute on 2 cores
def test_spatial_step_writes_every_figure_and_the_heatmap_cells_hold_their_targets(tmp_path, panda, monkeypatch):
    from jaxime.figures import _spatial_map

    monkeypatch.setattr(_spatial_map, "QUICK", (2, 1, 2, 3))
    out = _spatial_map.spatial_figures(str(tmp_path), quick=True)
    names = {"spatial_panda_polytopes", "spatial_panda_heatmap", "spatial_panda_vs_pycapacity"}
    assert {p.stem for p in tmp_path.glob("*.png")} == names and {p.stem for p in tmp_path.glob("*.json")} == names
    assert set(out["captions"]) == {n + ".png" for n in names}
    data = json.loads((tmp_path / "spatial_panda_heatmap.json").read_text())
    assert data["reached_cells"] == len(data["cells"]) > 0
    e = np.asarray(panda.effort)
    for cell in data["cells"]:
        target = np.array([cell["x_m"], data["y_m"], cell["z_m"]])
        q = jnp.asarray([cell["q_rad"]])
        assert np.linalg.norm(np.asarray(panda.point_position(q))[0] - target) <= 1e-6
        dyn = panda.dynamics(q)
        J, g = np.asarray(dyn.jacobian[0]), np.asarray(dyn.bias[0])
        with np.errstate(divide="ignore"):
            margins = np.minimum(e - g, e + g) / np.linalg.norm(J, axis=0)
        assert cell["zero_margin_N"] == pytest.approx(margins.min(), rel=1e-10)
        assert cell["limiting_joint"] == int(np.argmin(margins)) + 1
    peer = json.loads((tmp_path / "spatial_panda_vs_pycapacity.json").read_text())
    assert peer["vertices_ours"] == peer["vertices_pycapacity"] and peer["worst_vertex_difference_relative"] < 1e-8
