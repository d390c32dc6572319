"""The claims behind the study figures, against the numpy reference, and the figures' files."""

import os

import numpy as np
import pytest

import jax.numpy as jnp

import jaxime
import reference as ref
from jaxime.figures import _plot, _studies

SIM = dict(lengths=np.array([1.0, 1.0]), masses=np.array([1.0, 0.5]), com=np.array([0.5, 0.5]), inertia=np.array([1.0, 0.5]) / 12)
CASES = {"conventional": (np.eye(2), np.ones(2)), "bi-articular": (np.array([[1.0, 0, 1], [0, 1, 1]]), np.full(3, 2 / 3))}


def _ref_arm(gravity=(0.0, 0.0)):
    return ref.Arm(**SIM, gravity=np.asarray(gravity, float))


def _ref_indices(arm, A, lim, q, inv_mass):
    dyn = ref.dynamics(arm, q)
    e = ref.ime(dyn, A, -lim, lim, inv_mass)
    inradius = ref.force_polytope(dyn, A, -lim, lim, inv_mass)[3]
    return np.array([e.w_v, e.w_m, e.w_r, inradius])


def _lib(act_name):
    return jaxime.Actuation.conventional((1.0, 1.0)) if act_name == "conventional" else jaxime.Actuation.biarticular((2 / 3,) * 3)


@pytest.mark.parametrize("case", list(CASES))
def test_indices_depend_on_q2_only_and_are_even_in_q2(case, rng):
    A, lim = CASES[case]
    arm = _ref_arm()
    q2 = rng.choice([-1, 1], 5) * rng.uniform(0.2, np.pi - 0.2, 5)
    q1 = rng.uniform(-np.pi, np.pi, (5, 3))
    for j in range(5):
        base = _ref_indices(arm, A, lim, [0.0, q2[j]], 2.0)
        for a in q1[j]:
            np.testing.assert_allclose(_ref_indices(arm, A, lim, [a, q2[j]], 2.0), base, rtol=1e-10)
            np.testing.assert_allclose(_ref_indices(arm, A, lim, [a, -q2[j]], 2.0), base, rtol=1e-10)
    # The library's grid values (as the joint-space figure computes them) agree with the reference.
    q = np.stack([q1[:, 0], q2], -1)
    lib = _studies._maps(jaxime.PlanarArm.paper_simulation(), _lib(case), q, 2.0)
    got = np.stack([lib[k] for k in ("w_v", "w_m", "w_r", "inradius")], -1)
    want = np.array([_ref_indices(arm, A, lim, p, 2.0) for p in q])
    np.testing.assert_allclose(got, want, rtol=1e-9)


def test_inverse_kinematics_branches_reach_the_point_and_agree(rng):
    arm = jaxime.PlanarArm.paper_simulation()
    r = rng.uniform(0.1, 1.95, 8)
    phi = rng.uniform(-np.pi, np.pi, 8)
    x = np.stack([r * np.cos(phi), r * np.sin(phi)], -1)
    for elbow in (1, -1):
        q, ok = jaxime.two_link_inverse_kinematics(arm, x, elbow)
        assert np.all(np.asarray(ok))
        assert np.all(elbow * np.asarray(q)[:, 1] > 0)
        np.testing.assert_allclose(np.asarray(jaxime.planar.forward_kinematics(arm, q)), x, atol=1e-12)
    qp, _ = jaxime.two_link_inverse_kinematics(arm, x, 1)
    qm, _ = jaxime.two_link_inverse_kinematics(arm, x, -1)
    A, lim = CASES["bi-articular"]
    for a, b in zip(np.asarray(qp), np.asarray(qm)):
        np.testing.assert_allclose(_ref_indices(_ref_arm(), A, lim, a, 2.0), _ref_indices(_ref_arm(), A, lim, b, 2.0), rtol=1e-10)
    _, ok = jaxime.two_link_inverse_kinematics(arm, np.array([[2.01, 0.0], [0.0, 0.0]]))
    np.testing.assert_array_equal(np.asarray(ok), [False, True])


@pytest.mark.parametrize("case", list(CASES))
def test_vertical_plane_margin_matches_static_reference_and_depends_on_q1(case, rng):
    A, lim = CASES[case]
    lim = 6 * lim
    arm = _ref_arm((0.0, -9.81))
    q = np.stack([rng.uniform(-np.pi, np.pi, 12), rng.choice([-1, 1], 12) * rng.uniform(0.3, np.pi - 0.3, 12)], -1)
    q[:, 0] = np.repeat(q[:6, 0], 2)
    q[1::2, 1] = q[::2, 1]  # pairs that differ in q1 only
    q[1::2, 0] += rng.uniform(0.5, 2.5, 6)
    want = []
    for p in q:
        # End point against a fixed object, at rest: tau = J^T F + G.
        d = ref.dynamics(arm, p)
        d.gravity = np.zeros(2)
        _, _, offsets, _ = ref.force_polytope(d, A, -lim, lim, 0.0)
        want.append(max(0.0, float(np.min(offsets))))
    act = jaxime.Actuation.create(A, lim)
    got = _studies._maps(jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81)), act, q, 0.0, fixed_object=True)["margin"]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(np.subtract(want[::2], want[1::2]))) > 0.1


def test_gradient_points_uphill_and_matches_central_differences(rng):
    d = _studies.gradient_data(n=8)
    w, g = d["w_m"], d["grad"]
    assert np.all(np.isfinite(g))
    moving = np.linalg.norm(g, axis=-1) > 0
    assert np.mean(d["w_m_step"][moving] > w[moving]) >= 0.98
    np.testing.assert_allclose(d["w_m_q1"], w, rtol=1e-9)
    # Central differences of the reference's w_m at a few grid points (3 joints, 6 actuators).
    arm = ref.Arm(np.array([0.5, 0.4, 0.3]), np.array([0.5, 0.4, 0.3]), np.array([0.25, 0.2, 0.15]),
                  np.array([0.5, 0.4, 0.3]) * np.array([0.5, 0.4, 0.3]) ** 2 / 12, np.zeros(2))
    act = _studies.animal_actuation()
    A, lo, hi = (np.asarray(a, float) for a in (act.alignment, act.lower, act.upper))
    c = ref.c_omp(A, lo, hi)

    def w_m(q23):
        return ref.ime(ref.dynamics(arm, np.concatenate([[0.0], q23])), A, lo, hi, 2.0, c=c).w_m

    for i, j in rng.integers(0, 8, (3, 2)):
        q23 = np.array([d["q2"][j], d["q3"][i]])
        np.testing.assert_allclose(w[i, j], w_m(q23), rtol=1e-9)
        np.testing.assert_allclose(g[i, j], ref_grad := np.array([
            (w_m(q23 + h) - w_m(q23 - h)) / 2e-6 for h in (np.array([1e-6, 0]), np.array([0, 1e-6]))]),
            rtol=1e-5, atol=1e-7 * np.max(np.abs(ref_grad)))


def test_study_figures_writes_every_file(tmp_path):
    out = _studies.study_figures(str(tmp_path), quick=True)
    names = sorted(os.listdir(tmp_path))
    assert names == sorted(out["files"])
    assert len(names) == 12 and sum(n.endswith(".png") for n in names) == 6
    for n in names:
        path = tmp_path / n
        if n.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        else:
            with np.load(path) as z:
                assert len(z.files) > 0
    assert set(out["captions"]) == {n for n in names if n.endswith(".png")}
    js = out["joint_space"]
    assert js["q1_spread_rel"] < 1e-9 and js["q2_odd_part_rel"] < 1e-9
    assert out["workspace"]["branch_max_rel_diff"] < 1e-9
    assert out["gradient"]["uphill_fraction"] >= 0.98
    for tag in ("conventional", "bi-articular"):
        assert out["ellipse_field"][tag]["min_inradius_minus_w_m"] >= 0
        assert out["load_sweep"][tag]["mfe_vs_1e9kg_matrix"] < 1e-6
        assert out["load_sweep"][tag]["dme_vs_1e-9kg_matrix"] < 1e-6


def test_a_failed_figure_leaves_no_partial_file(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def failing(self, f, **kwargs):
        f.write(b"partial")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        _studies.ellipse_field_figure(str(tmp_path / "ellipse_field.png"))
    # The numbers were written (complete) before the figure; the figure left no file, nor a temporary one.
    assert os.listdir(tmp_path) == ["ellipse_field.npz"]
    with np.load(tmp_path / "ellipse_field.npz") as z:
        assert z["points"].shape == (15, 2)


def test_save_figure_is_atomic(tmp_path):
    path = tmp_path / "a.png"
    fig = _plot.figure(2, 2)
    fig.subplots().plot([0, 1], [0, 1])
    _plot.save_figure(fig, str(path))
    first = path.read_bytes()

    class Boom(Exception):
        pass

    def bad(f):
        f.write(b"half")
        raise Boom

    with pytest.raises(Boom):
        _plot._atomic_write(str(path), bad)
    assert path.read_bytes() == first
    assert os.listdir(tmp_path) == ["a.png"]


def test_float32_inputs_keep_their_dtype():
    arm = jaxime.PlanarArm.paper_simulation(dtype=jnp.float32)
    q, ok = jaxime.two_link_inverse_kinematics(arm, np.array([[1.0, 0.5], [0.2, -1.5]]), -1)
    assert q.dtype == jnp.float32 and bool(np.all(np.asarray(ok)))
    poly = jaxime.force_polytope(arm, jaxime.Actuation.biarticular(dtype=jnp.float32), q, inv_mass=2.0)
    margin = jaxime.zero_force_margin(poly)
    assert margin.dtype == jnp.float32
    # Without gravity or motion zero force is the polygon's centre, so the margin is its inradius.
    np.testing.assert_allclose(np.asarray(margin), np.asarray(poly.inradius), rtol=1e-6)
