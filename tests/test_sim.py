"""MuJoCo models of the arms and MJX simulations of the paper's two set-ups, against the theory.

References: MuJoCo's C engine for the built model (mass matrix, Jacobian,
actuator moment arms, bias forces), and the numpy float64 reference of
``tests/reference.py`` (Newton-Euler dynamics, pseudo-inverses) for the forces.
"""

import json

import numpy as np
import pytest

import jax.numpy as jnp

import helpers
import jaxime
import reference as ref

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("mujoco.mjx")


def _ref_arm(arm):
    return ref.Arm(*(np.asarray(getattr(arm, k), float) for k in ("lengths", "masses", "com", "inertia", "gravity")))


def _reference_force(arm, actuation, q, qd, inv_mass, ctrl):
    """``F_bias + Q^+ A tau_act`` from the numpy reference (no jaxime)."""
    dyn = ref.dynamics(_ref_arm(arm), q, qd)
    qm = ref.q_matrix(dyn, inv_mass)
    return ref.f_bias(dyn, inv_mass) + np.linalg.pinv(qm) @ (np.asarray(actuation.alignment) @ ctrl)


def _dense_moment(model, data):
    moment = np.zeros((model.nu, model.nv))
    mujoco.mju_sparse2dense(moment, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    return moment


# ------------------------------------------------------------------ the model


MODEL_CASES = {
    "paper-sim-vertical-biarticular": lambda rng: (jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81)), jaxime.Actuation.biarticular()),
    "paper-exp-conventional": lambda rng: (jaxime.PlanarArm.paper_experiment(), jaxime.Actuation.conventional((0.3, 0.3))),
    "random-3link-tendons": lambda rng: (
        jaxime.PlanarArm.create(**helpers.random_arm_params(rng, 3)),
        jaxime.Actuation.create(helpers.random_alignment(rng, 3, 5), lower=-rng.uniform(0.2, 1, 5), upper=rng.uniform(0.2, 1, 5)),
    ),
}


@pytest.mark.parametrize("name", list(MODEL_CASES))
def test_built_model_has_the_arms_mass_matrix_jacobian_moment_arms_and_bias(name, rng):
    arm, act = MODEL_CASES[name](rng)
    n = arm.n_links
    model = mujoco.MjModel.from_xml_string(jaxime.sim.mjcf(arm, act))
    data = mujoco.MjData(model)
    site = model.site("end").id
    for _ in range(4):
        q, qd = helpers.random_regular_posture(rng, n), rng.normal(size=n)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        mass = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, mass)
        helpers.assert_close(mass, jaxime.planar.mass_matrix(arm, jnp.asarray(q)), rtol=1e-13)
        jacp = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, None, site)
        # mj_jacSite fills (3, nv): rows are x, y, z; jaxime's J is (2, N).
        helpers.assert_close(jacp[:2], jaxime.planar.jacobian(arm, jnp.asarray(q)), rtol=1e-13)
        np.testing.assert_array_equal(jacp[2], 0)
        # Actuator moments are (nu, nv): row i is what actuator i does to the joints, column i of A.
        helpers.assert_close(_dense_moment(model, data).T, act.alignment, rtol=1e-15)
        h = jaxime.planar.coriolis(arm, jnp.asarray(q), jnp.asarray(qd)) + jaxime.planar.gravity_torque(arm, jnp.asarray(q))
        helpers.assert_close(data.qfrc_bias, h, rtol=1e-12)
    np.testing.assert_array_equal(model.actuator_ctrlrange, np.stack([np.asarray(act.lower), np.asarray(act.upper)], 1))
    assert model.actuator_ctrllimited.all()
    assert np.all(model.dof_armature == 0) and np.all(model.dof_damping == 0)


def test_mjcf_writes_every_parameter_at_full_precision():
    arm = jaxime.PlanarArm.paper_experiment()
    act = jaxime.Actuation.biarticular((0.2, 0.2, 0.2))
    model = mujoco.MjModel.from_xml_string(jaxime.sim.mjcf(arm, act, load_mass=1 / 3))
    np.testing.assert_array_equal(model.body_mass[1:3], np.asarray(arm.masses))
    np.testing.assert_array_equal(model.body_inertia[1:3, 2], np.asarray(arm.inertia))
    np.testing.assert_array_equal(model.body_ipos[1:3, 0], np.asarray(arm.com))
    assert model.body("load").mass[0] == 1 / 3
    assert model.ntendon == 1 and model.nu == 3


@pytest.mark.parametrize(
    "field, value, kwargs",
    [("masses", [0.72, 0.0], {}), ("inertia", [0.03, 0.0], {}), ("lengths", [0.165, -0.1], {}), (None, None, {"load_mass": 0.0})],
)
def test_mjcf_rejects_zero_mass_or_inertia_naming_the_parameter(field, value, kwargs):
    arm = jaxime.PlanarArm.paper_experiment()
    if field is not None:
        arm = arm.replace(**{field: jnp.asarray(value)})
    name = field or "load_mass"
    with pytest.raises(ValueError, match=f"^{name}: expected positive"):
        jaxime.sim.mjcf(arm, jaxime.Actuation.conventional((0.3, 0.3)), **kwargs)


def test_mjcf_rejects_an_actuator_on_no_joint_and_a_load_with_a_sensor():
    arm = jaxime.PlanarArm.paper_simulation()
    act = jaxime.Actuation.create([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], 1.0)
    with pytest.raises(ValueError, match="column 2 is zero"):
        jaxime.sim.mjcf(arm, act)
    with pytest.raises(ValueError, match="not both"):
        jaxime.sim.mjcf(arm, jaxime.Actuation.biarticular(), load_mass=1.0, sensor=True)


# ------------------------------------------------------- commands (no MJX)


@pytest.mark.parametrize("kind", ["symmetric", "asymmetric", "one-sided"])
def test_vertex_commands_generate_the_zonotope_vertices_in_order(kind, rng):
    for m in (2, 3, 5):
        lo, hi = helpers.random_limits(rng, m, kind)
        act = jaxime.Actuation.create(helpers.random_alignment(rng, 2, m), lower=lo, upper=hi)
        c = np.asarray(jaxime.sim.vertex_commands(act))
        assert np.all((c == lo) | (c == hi))
        helpers.assert_close(c @ np.asarray(act.alignment).T, jaxime.core.zonotope_vertices(act), rtol=1e-14)
        # Consecutive corners differ in one actuator: the edges' commands stay in the bounds.
        assert np.all(np.sum(c != np.roll(c, -1, 0), 1) == 1)


def test_support_commands_reach_the_polygons_extreme_force_in_each_direction(rng):
    arm = jaxime.PlanarArm.paper_experiment()
    act = jaxime.Actuation.biarticular((0.15, 0.15, 0.3))
    q = jnp.asarray(helpers.random_regular_posture(rng, 2))
    angles = np.linspace(0, 2 * np.pi, 40, endpoint=False) + 0.01
    for inv_mass in (0.0, 2.0):
        c = jaxime.sim.support_commands(arm, act, q, jnp.asarray(angles), inv_mass=inv_mass)
        f, _ = jaxime.sim.predicted_forces(arm, act, q, c, inv_mass=inv_mass)
        poly = jaxime.force_polytope(arm, act, q, inv_mass=inv_mass)
        u = np.stack([np.cos(angles), np.sin(angles)], 1)
        best = np.max(u @ np.asarray(poly.vertices).T, 1)
        helpers.assert_close(np.sum(u * np.asarray(f), 1), best, rtol=1e-12)


# ------------------------------------------------------------ set-up 1 (MJX)


@pytest.fixture(scope="module")
def biarticular_load_runs():
    """The paper's bi-articular arm, three cases with identical batch shapes (one compilation)."""
    act = jaxime.Actuation.biarticular()
    q = np.array([[np.pi / 6, 2 * np.pi / 3], [-1.1, -0.9]])
    masses = np.array([0.5, 3.0])
    cases = {
        "horizontal-at-rest": ((0.0, 0.0), np.zeros((1, 2))),
        "vertical-gravity-at-rest": ((0.0, -9.81), np.zeros((1, 2))),
        "vertical-moving": ((0.0, -9.81), np.array([[1.5, -2.0]])),
    }
    out = {}
    for name, (gravity, qd) in cases.items():
        arm = jaxime.PlanarArm.paper_simulation(gravity=gravity)
        out[name] = (arm, act, q, qd, masses, jaxime.sim.check_load(arm, act, q, qd, masses, per_edge=2, ellipse_count=8))
    return out


@pytest.mark.parametrize("case", ["horizontal-at-rest", "vertical-gravity-at-rest", "vertical-moving"])
def test_load_forces_match_the_theory_and_the_polygon(case, biarticular_load_runs):
    arm, act, q, qd, masses, r = biarticular_load_runs[case]
    assert not r["clipped"].any()
    ctrl = np.concatenate([np.asarray(jaxime.sim.vertex_commands(act)), np.asarray(jaxime.sim.edge_commands(act, 2)), jaxime.sim.ellipse_commands(act, 8)[0]])
    biggest = 0.0
    for i, j, k in np.ndindex(r["force"].shape[:3]):
        expected = np.stack([_reference_force(arm, act, q[i], qd[j], 1 / masses[k], c) for c in ctrl])
        bias = ref.f_bias(ref.dynamics(_ref_arm(arm), q[i], qd[j]), 1 / masses[k])
        err = np.linalg.norm(r["force"][i, j, k] - expected, axis=1) / np.maximum(np.linalg.norm(expected, axis=1), np.linalg.norm(expected - bias, axis=1))
        biggest = max(biggest, err.max())
        # The simulated vertex forces are the library's polygon, in the same cyclic order.
        verts, count = r["polygon"][0][i, j, k], r["polygon"][1][i, j, k]
        sim_vertices = r["force"][i, j, k][r["kind"] == 0]
        if np.linalg.det(np.asarray(jaxime.planar.jacobian(arm, jnp.asarray(q[i])))) < 0:
            sim_vertices = sim_vertices[::-1]
        assert helpers.same_cyclic_polygon(sim_vertices, verts[:count], atol=1e-9 * np.abs(verts).max())
        if case != "horizontal-at-rest":
            assert np.linalg.norm(bias) > 0.1  # the bias is exercised
    assert biggest <= 1e-9
    assert r["rel_error"].max() <= 1e-9


def test_load_forces_from_torque_ellipse_commands_lie_on_the_extended_ime(biarticular_load_runs):
    for arm, act, q, qd, masses, r in biarticular_load_runs.values():
        on = r["kind"] == 2
        np.testing.assert_allclose(r["level"][..., on], 1, rtol=0, atol=1e-9)
        # ... and inside the polygon (the ellipse is inscribed), touching it nowhere outside.
        assert np.all(r["level"][..., ~on] >= 1 - 1e-9)
        for i, j, k in np.ndindex(r["force"].shape[:3]):
            hull = helpers.convex_hull_2d(r["force"][i, j, k][r["kind"] == 0])
            normals, offsets = helpers.hull_hrep_2d(hull)
            assert helpers.polygon_contains(normals, offsets, r["force"][i, j, k][on], tol=1e-9 * np.abs(hull).max()).all()


def test_load_acceleration_agrees_with_the_joint_accelerations(biarticular_load_runs):
    """The load sensor's xdd equals J qdd + Jd qd from MJX's own qacc, and F_e = Mp (xdd - g)."""
    for arm, act, q, qd, masses, r in biarticular_load_runs.values():
        qb, qdb = jnp.asarray(q[:, None, None, None]), jnp.asarray(qd[None, :, None, None])
        xdd = jnp.einsum("...ij,...j->...i", jaxime.planar.jacobian(arm, qb), r["qacc"]) + jaxime.planar.jacobian_dot_qd(arm, qb, qdb)
        helpers.assert_close(r["acceleration"], xdd, rtol=1e-12)
        helpers.assert_close(r["force"], masses[:, None, None] * (xdd - arm.gravity), rtol=1e-12)


def test_load_commands_outside_the_bounds_are_flagged_as_clipped():
    arm = jaxime.PlanarArm.paper_simulation()
    act = jaxime.Actuation.biarticular()
    sim = jaxime.sim.mjx_arm(arm, act, load_mass=0.5)
    q = jnp.asarray([np.pi / 6, 2 * np.pi / 3])
    ctrl = jnp.asarray([[2 / 3, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -0.7, 0.0]])
    out = jaxime.sim.simulate_load_forces(sim, q, jnp.zeros_like(q), ctrl)
    np.testing.assert_array_equal(np.asarray(out.clipped), [False, True, True])
    helpers.assert_close(out.force[1], out.force[0], rtol=1e-12)
    assert out.force.shape == (3, 2)


def test_load_rotational_inertia_does_not_change_the_force():
    """The load's hinge carries no torque, so its inertia (which MuJoCo needs positive) drops out exactly."""
    arm = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81))
    act = jaxime.Actuation.biarticular()
    q, qd = jnp.asarray([0.4, 1.9]), jnp.asarray([1.0, -2.0])
    ctrl = jnp.asarray(jaxime.sim.vertex_commands(act))
    forces = [jaxime.sim.simulate_load_forces(jaxime.sim.mjx_arm(arm, act, load_mass=0.5, load_inertia=i), q, qd, ctrl).force for i in (1e-6, 1e-2, 10.0)]
    helpers.assert_close(forces[0], forces[1], rtol=1e-12)
    helpers.assert_close(forces[2], forces[1], rtol=1e-12)


# ------------------------------------------------------------ set-up 2 (MJX)


@pytest.fixture(scope="module")
def sensor_run():
    arm = jaxime.PlanarArm.paper_experiment()
    acts = {"conventional": jaxime.Actuation.conventional((0.3, 0.3)), "big bi-articular": jaxime.Actuation.biarticular((0.15, 0.15, 0.3))}
    postures = {"flexed": (0.460, 2.213)}
    return arm, acts, postures, jaxime.sim.check_sensor(arm, acts, postures, directions=8, steps=100)


def test_sensor_readings_are_within_one_percent_of_the_polygon_vertices(sensor_run):
    arm, acts, postures, r = sensor_run
    for (aname, pname), d in r["cases"].items():
        poly = jaxime.force_polytope(arm, acts[aname], jnp.asarray(postures[pname]))
        verts = np.asarray(poly.vertices)[: int(poly.count)]
        # Every aimed-at force is a vertex of the library's polygon ...
        assert np.min(np.linalg.norm(d["expected"][:, None] - verts[None], axis=-1), 1).max() <= 1e-12 * np.abs(verts).max()
        # ... the reference gives it for that command ...
        q = np.asarray(postures[pname], float)
        ref_f = np.stack([_reference_force(arm, acts[aname], q, np.zeros(2), 0.0, c) for c in d["ctrl"]])
        helpers.assert_close(d["expected"], ref_f, rtol=1e-12)
        # ... and the sensor reads it.
        assert np.all(np.linalg.norm(d["force"] - ref_f, axis=1) <= 1e-2 * np.linalg.norm(ref_f, axis=1))
    assert r["max_rel_error"] <= 1e-2
    assert all(row["clipped"] == 0 for row in r["rows"])


def test_sensor_force_sign_convention(sensor_run):
    """The reading is the force the arm applies to the sensor: J^T F = A tau_act at rest, qfrc_constraint = -J^T F."""
    arm, acts, postures, r = sensor_run
    for (aname, pname), d in r["cases"].items():
        jt_f = np.asarray(jaxime.planar.jacobian(arm, jnp.asarray(postures[pname]))).T @ d["force"].T
        helpers.assert_close(jt_f.T, d["ctrl"] @ np.asarray(acts[aname].alignment).T, rtol=1e-4)
        helpers.assert_close(d["qfrc_constraint"], -jt_f.T, rtol=1e-6)


# ------------------------------------------------------------------ command line


def test_cli_mjcf_prints_a_model_mujoco_compiles(capsys):
    from jaxime.cli import main

    assert main(["mjcf", "--arm", "paper-exp", "--limits", "0.15,0.15,0.3", "--sensor", "--q", "0.765,1.567"]) == 0
    model = mujoco.MjModel.from_xml_string(capsys.readouterr().out)
    assert model.neq == 1 and model.nu == 3
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], [0.15, 0.15, 0.3])
    assert main(["mjcf", "--load-mass", "0.5"]) == 0
    assert mujoco.MjModel.from_xml_string(capsys.readouterr().out).body("load").mass[0] == 0.5
    assert main(["mjcf", "--load-mass", "0"]) == 2
    assert "--load-mass" in capsys.readouterr().err
    assert main(["mjcf", "--masses", "1,0", "--lengths", "1,1"]) == 2
    assert "masses" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_verify_quick_writes_figures_and_json(tmp_path, capsys):
    from jaxime.cli import main

    assert main(["verify", "--quick", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["load_max_rel_error"] <= 1e-6
    assert out["sensor_max_rel_error"] <= 1e-2
    assert out["clipped_commands"] == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["load_fig5.png", "sensor_fig12.png", "sensor_fig13.png", "sensor_fig14.png"]
