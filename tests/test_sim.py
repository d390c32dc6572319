"""MuJoCo models of the arms and MJX simulations of the paper's two set-ups and the redundant arm, against the theory.

References: MuJoCo's C engine for the built model (mass matrix, Jacobian,
actuator moment arms, bias forces, equalities), and the numpy float64 reference
of ``tests/reference.py`` (Newton-Euler dynamics, pseudo-inverses, the coupled
arm-and-load solve of the dynamic reading, the min-norm slice by vertex
enumeration) for the forces.

MJX compiles slowly on a CPU (seconds per program), so the simulations share
programs: one fixed batch shape per set-up and model structure
(``verify_load(quick=True)`` and ``verify_sensor(quick=True)`` as module
fixtures, the other MJX tests on models of the same structure and batches
padded to the same size); the full runs are slow-marked.
"""

import helpers
import jax
import jax.numpy as jnp
import mujoco  # a pinned dependency: a broken install fails here, it does not skip
import numpy as np
import pytest
import reference as ref

import jaxime

# The float64 checks (1e-9 relative) need x64; tests/conftest.py turns it on for every test as well.
jax.config.update("jax_enable_x64", True)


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
    "paper-sim-vertical-biarticular": lambda rng: (
        jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81)),
        jaxime.Actuation.biarticular(),
    ),
    "paper-exp-conventional": lambda rng: (
        jaxime.PlanarArm.paper_experiment(),
        jaxime.Actuation.conventional((0.3, 0.3)),
    ),
    "random-3link-tendons": lambda rng: (
        jaxime.PlanarArm.create(**helpers.random_arm_params(rng, 3)),
        jaxime.Actuation.create(
            helpers.random_alignment(rng, 3, 5), lower=-rng.uniform(0.2, 1, 5), upper=rng.uniform(0.2, 1, 5)
        ),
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
        h = jaxime.planar.coriolis(arm, jnp.asarray(q), jnp.asarray(qd)) + jaxime.planar.gravity_torque(
            arm, jnp.asarray(q)
        )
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
    [
        ("masses", [0.72, 0.0], {}),
        ("inertia", [0.03, 0.0], {}),
        ("lengths", [0.165, -0.1], {}),
        (None, None, {"load_mass": 0.0}),
    ],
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


# ------------------------------------------------------------------ holding joints


def test_mjcf_holds_joints_at_the_sensor_posture_with_joint_equalities():
    arm = jaxime.sim.redundant_arm()
    act = jaxime.Actuation.create(np.eye(3), [6.0, 4.0, 2.0])
    q = np.array([0.3, 0.9, 0.7])
    model = mujoco.MjModel.from_xml_string(jaxime.sim.mjcf(arm, act, sensor=True, posture=q, hold_joints=(0,)))
    assert model.neq == 2
    np.testing.assert_array_equal(model.eq_type, [mujoco.mjtEq.mjEQ_CONNECT, mujoco.mjtEq.mjEQ_JOINT])
    hold = model.equality("hold1").id
    assert model.eq_obj1id[hold] == model.joint("joint1").id and model.eq_obj2id[hold] == -1
    np.testing.assert_array_equal(model.eq_data[hold, :5], [q[0], 0, 0, 0, 0])
    with pytest.raises(ValueError, match="^hold_joints: .*sensor=True"):
        jaxime.sim.mjcf(arm, act, hold_joints=(0,))
    with pytest.raises(ValueError, match=r"^hold_joints: expected distinct joint indices in \[0, 3\)"):
        jaxime.sim.mjcf(arm, act, sensor=True, hold_joints=(3,))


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


#: Alignments whose zonotope facets hold more than N - 1 generators (two mono-articular
#: motors and a bi-articular one on the same two joints).
DEPENDENT_ALIGNMENTS = {
    "biarticular-2": [[1, 0, 1], [0, 1, 1]],
    "mono+bi-3": [[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 0]],
    "animal-3": [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]],
}


def _torque_command_cases(rng):
    yield "asymmetric", np.eye(3)
    yield "asymmetric", helpers.random_alignment(rng, 3, 5)
    for kind, a in zip(("symmetric", "one-sided", "asymmetric"), DEPENDENT_ALIGNMENTS.values(), strict=True):
        yield kind, np.asarray(a, float)


def test_torque_commands_reach_every_torque_of_the_zonotope_within_the_bounds(rng):
    """Interior points, corners, and points on edges and facets (commands with some actuators at a bound)."""
    for kind, a in _torque_command_cases(rng):
        n, m = a.shape
        lo, hi = helpers.random_limits(rng, m, kind)
        act = jaxime.Actuation.create(a, lower=lo, upper=hi)
        u = rng.uniform(lo, hi, (24, m))
        corner = rng.random((24, m)) < 0.5
        at_bound = rng.random((24, m)) < 0.7
        u = np.concatenate([u, np.where(at_bound, np.where(corner, hi, lo), u), np.where(corner, hi, lo)])
        tau = u @ a.T
        got = np.asarray(jaxime.sim.torque_commands(act, jnp.asarray(tau)))
        scale = np.max(np.abs(a) * (hi - lo))
        assert np.all(got >= lo - 1e-13 * scale) and np.all(got <= hi + 1e-13 * scale), (kind, a)
        np.testing.assert_allclose(got @ a.T, tau, rtol=0, atol=1e-12 * scale, err_msg=f"{kind} {a}")
        if np.array_equal(a, np.eye(n)):  # a box: the command is the torque itself
            helpers.assert_close(got, tau, rtol=1e-15)


def test_torque_commands_need_a_concrete_alignment():
    act = jaxime.Actuation.biarticular()
    with pytest.raises(TypeError, match="^actuation: .*concrete alignment"):
        jax.jit(lambda a: jaxime.sim.torque_commands(act.replace(alignment=a), jnp.zeros(2)))(act.alignment)
    with pytest.raises(ValueError, match=r"^tau: expected shape \(\.\.\., 2\)"):
        jaxime.sim.torque_commands(act, jnp.zeros(3))


@pytest.mark.parametrize("kind", ["symmetric", "one-sided"])
def test_ellipse_commands_put_the_torque_on_the_inscribed_ellipse_within_the_bounds(kind, rng):
    for a in (helpers.random_alignment(rng, 2, 3), np.asarray(DEPENDENT_ALIGNMENTS["biarticular-2"], float)):
        lo, hi = helpers.random_limits(rng, 3, kind)
        c = np.asarray(jaxime.sim.ellipse_commands(jaxime.Actuation.create(a, lower=lo, upper=hi), 16))
        assert np.all(c >= lo - 1e-14) and np.all(c <= hi + 1e-14)
        E, tc, _ = ref.torque_ellipse_weight(a, lo, hi)
        d = c @ a.T - tc
        helpers.assert_close(np.einsum("ki,ij,kj->k", d, E, d), np.ones(16), rtol=1e-12)
        t = np.arctan2(*(np.linalg.cholesky(E).T @ d.T)[::-1])  # evenly in the normalised angle
        assert len(np.unique(np.round(np.mod(t, 2 * np.pi), 6))) == 16


def _random_redundant(rng, n, general, kind):
    arm = jaxime.PlanarArm.create(**helpers.random_arm_params(rng, n))
    a = helpers.random_alignment(rng, n, n + 2) if general else np.eye(n)
    lo, hi = helpers.random_limits(rng, a.shape[1], kind)
    # Strong enough actuators to hold the arm up at most postures.
    lo, hi = 20 * lo, 20 * hi
    return arm, jaxime.Actuation.create(a, lower=lo, upper=hi), a, lo, hi


REDUNDANT_CASES = [(3, True, "one-sided")]
MORE_REDUNDANT_CASES = [
    (n, g, k) for n in (3, 4, 5) for g in (False, True) for k in ("symmetric", "asymmetric", "one-sided")
]


@pytest.mark.parametrize(
    "n, general, kind",
    REDUNDANT_CASES
    + [pytest.param(*c, marks=pytest.mark.slow) for c in MORE_REDUNDANT_CASES if c not in REDUNDANT_CASES],
)
def test_polytope_vertex_commands_give_the_reference_polytopes_vertices_in_order(n, general, kind, rng):
    """Dynamic reading: the reference's solved dynamics map the commands to the zonogon's vertices, one actuator
    switching per edge; min-norm: their torques are Q F + b for the reference slice's vertices. Slot for slot
    against the library's polygon: in MJX, below."""
    arm, act, a, lo, hi = _random_redundant(rng, n, general, kind)
    nonempty = 0
    for inv_mass in (0.0, 10.0):
        q, qd = helpers.random_regular_posture(rng, n), rng.normal(size=n)
        dyn = ref.dynamics(_ref_arm(arm), q, qd)
        for reading in ("dynamic", "min-norm"):
            polygon = ref.polytope(dyn, a, lo, hi, inv_mass, redundancy=reading)
            if polygon.empty:
                continue
            nonempty += 1
            c = np.asarray(
                jaxime.sim.polytope_vertex_commands(
                    arm, act, jnp.asarray(q), jnp.asarray(qd), inv_mass, redundancy=reading
                )
            )
            assert np.all(c >= lo - 1e-12 * np.abs(lo).max()) and np.all(c <= hi + 1e-12 * np.abs(hi).max())
            if reading == "dynamic":
                T, t0 = ref.dynamic_affine(dyn, inv_mass)
                force = c @ a.T @ T.T + t0
                assert np.all(np.sum(c != np.roll(c, -1, 0), 1) == 1)  # one actuator switches per edge
            else:
                Qm, b = ref.task_map(dyn, inv_mass)
                tau = c @ a.T
                force = np.linalg.lstsq(Qm, (tau - b).T, rcond=None)[0].T
                np.testing.assert_allclose(force @ Qm.T + b, tau, rtol=0, atol=1e-11 * np.abs(tau).max())
                force = helpers.dedupe_consecutive(
                    force, 1e-9 * np.abs(force).max()
                )  # slots past the count repeat vertex 0
            scale = np.abs(polygon.vertices).max()
            assert helpers.same_cyclic_polygon(
                helpers.drop_collinear(force, 1e-10 * scale), polygon.vertices, atol=1e-10 * scale
            )
    assert nonempty >= 2


def test_square_vertex_commands_follow_the_polygon_where_det_j_is_negative():
    arm = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81))
    act = jaxime.Actuation.biarticular()
    for q in ([0.4, 1.9], [0.4, -1.9]):
        c = jaxime.sim.polytope_vertex_commands(arm, act, jnp.asarray(q), inv_mass=2.0)
        f = np.stack([_reference_force(arm, act, np.asarray(q), np.zeros(2), 2.0, u) for u in np.asarray(c)])
        helpers.assert_close(f, jaxime.force_polytope(arm, act, jnp.asarray(q), inv_mass=2.0).vertices, rtol=1e-12)


def test_predicted_forces_of_any_command_follow_the_arms_dynamics(rng):
    """Dynamic reading: the reference's coupled arm-and-load solve; min-norm: exact only on the plane tau = Q F + b."""
    arm, act, a, lo, hi = _random_redundant(rng, 3, True, "asymmetric")
    q, qd = helpers.random_regular_posture(rng, 3), rng.normal(size=3)
    u = rng.uniform(lo, hi, (8, a.shape[1]))
    dyn = ref.dynamics(_ref_arm(arm), q, qd)
    for inv_mass in (0.0, 2.0):
        dyn_pred = jaxime.sim.predicted_forces(
            arm, act, jnp.asarray(q), jnp.asarray(u), jnp.asarray(qd), inv_mass, redundancy="dynamic"
        )
        helpers.assert_close(dyn_pred.force, ref.dynamic_response(dyn, u @ a.T, inv_mass)[1], rtol=1e-12)
        assert np.all(np.asarray(dyn_pred.residual) == 0)
        mn = jaxime.sim.predicted_forces(arm, act, jnp.asarray(q), jnp.asarray(u), jnp.asarray(qd), inv_mass)
        Qm, b = ref.task_map(dyn, inv_mass)
        off = np.linalg.norm(u @ a.T - np.asarray(mn.force) @ Qm.T - b, axis=1)
        helpers.assert_close(mn.residual, off, rtol=1e-10)
        assert np.all(off > 1e-6)  # random torques leave the plane: the min-norm reading does not apply


def test_support_commands_reach_the_polygons_extreme_force_in_each_direction(rng):
    arm = jaxime.PlanarArm.paper_experiment()
    act = jaxime.Actuation.biarticular((0.15, 0.15, 0.3))
    q = jnp.asarray(helpers.random_regular_posture(rng, 2))
    angles = np.linspace(0, 2 * np.pi, 40, endpoint=False) + 0.01
    u = np.stack([np.cos(angles), np.sin(angles)], 1)
    for inv_mass in (0.0, 2.0):
        c = jaxime.sim.support_commands(arm, act, q, jnp.asarray(angles), inv_mass=inv_mass)
        f = np.stack([_reference_force(arm, act, np.asarray(q), np.zeros(2), inv_mass, x) for x in np.asarray(c)])
        poly = jaxime.force_polytope(arm, act, q, inv_mass=inv_mass)
        helpers.assert_close(np.sum(u * f, 1), np.max(u @ np.asarray(poly.vertices).T, 1), rtol=1e-12)


@pytest.mark.parametrize("reading", ["dynamic", pytest.param("min-norm", marks=pytest.mark.slow)])
def test_support_commands_of_a_redundant_arm_reach_its_polytopes_extreme_force(reading, rng):
    """The min-norm reading's support commands are also checked in MJX (set-up 2, below)."""
    arm = jaxime.sim.redundant_arm()
    act = jaxime.sim.redundant_actuations()["motors 6/4/2 + bi-articular 3"]
    a, lo, hi = (np.asarray(x) for x in (act.alignment, act.lower, act.upper))
    q, qd = np.array([1.2, -0.5, 1.0]), np.array([1.0, -1.5, 2.0])
    dyn = ref.dynamics(_ref_arm(arm), q, qd)
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False) + 0.01
    u = np.stack([np.cos(angles), np.sin(angles)], 1)
    for inv_mass in (0.0, 1.0):
        c = np.asarray(
            jaxime.sim.support_commands(
                arm, act, jnp.asarray(q), jnp.asarray(angles), jnp.asarray(qd), inv_mass, redundancy=reading
            )
        )
        assert np.all(c >= lo - 1e-12) and np.all(c <= hi + 1e-12)
        if reading == "dynamic":
            T, t0 = ref.dynamic_affine(dyn, inv_mass)
            f = c @ a.T @ T.T + t0
        else:
            Qm, b = ref.task_map(dyn, inv_mass)
            f = np.linalg.lstsq(Qm, (c @ a.T - b).T, rcond=None)[0].T
        best = ref.polytope(dyn, a, lo, hi, inv_mass, redundancy=reading).vertices
        helpers.assert_close(np.sum(u * f, 1), np.max(u @ best.T, 1), rtol=1e-10)


def test_ime_commands_put_the_force_on_the_extended_ime_of_a_square_arm(rng):
    """The redundant arm's, in both readings, are checked in MJX (below)."""
    arm = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81))
    act = jaxime.Actuation.biarticular()
    a, lo, hi = (np.asarray(x) for x in (act.alignment, act.lower, act.upper))
    q, qd = np.array([0.4, -1.9]), np.array([1.0, -2.0])
    dyn = ref.dynamics(_ref_arm(arm), q, qd)
    for inv_mass in (0.0, 2.0):
        c = np.asarray(jaxime.sim.ime_commands(arm, act, jnp.asarray(q), jnp.asarray(qd), inv_mass, count=12))
        assert np.all(c >= lo - 1e-14) and np.all(c <= hi + 1e-14)
        f = np.stack([_reference_force(arm, act, q, qd, inv_mass, x) for x in c])
        ell = ref.ellipse(dyn, a, lo, hi, inv_mass)
        d = f - ell.center
        helpers.assert_close(np.einsum("ki,ij,kj->k", d, ell.matrix, d), np.ones(12), rtol=1e-10)
        angle = np.arctan2(*(np.linalg.cholesky(ell.matrix).T @ d.T)[::-1])
        assert len(np.unique(np.round(np.mod(angle, 2 * np.pi), 6))) == 12


# ------------------------------------------------------------ set-up 1 (MJX)


@pytest.fixture(scope="module")
def load_run():
    """``verify_load(quick=True)``: the paper's 2-link cases (one model) and the redundant arm's (one model)."""
    return jaxime.sim.verify_load(quick=True)


def _cases(run, arm):
    return [c for c in run.cases if c.arm == arm]


def test_verify_load_reports_every_case_within_round_off(load_run):
    r = load_run
    assert isinstance(r, jaxime.sim.LoadVerification) and all(isinstance(x, jaxime.sim.LoadRow) for x in r.rows)
    paper, redundant = [x for x in r.rows if x.arm == "paper-sim"], [x for x in r.rows if x.arm == "3-link-vertical"]
    assert {x.case for x in paper} == {
        "horizontal, at rest",
        "horizontal, moving",
        "vertical, at rest",
        "vertical, moving",
    }
    assert {(x.actuation, x.reading) for x in paper} == {(k, "square") for k in jaxime.planar.simulation_actuations()}
    assert {x.case for x in redundant} == {"vertical, at rest", "vertical, moving"}
    assert {(x.actuation, x.reading) for x in redundant} == {
        ("motors 6/4/2 + bi-articular 3", red) for red in ("min-norm", "dynamic")
    }
    for x in r.rows:
        assert x.samples > 0 and x.clipped == 0
        assert x.max_rel_error <= 1e-9 and x.max_vertex_error <= 1e-9 and x.max_ellipse_error <= 1e-9, x
        assert x.min_boundary_level >= 1 - 1e-9 and x.max_residual <= 1e-9, x  # the ellipse lies inside the polygon
    assert r.max_rel_error == max(x.max_rel_error for x in r.rows)
    assert [f.actuation for f in r.figure] == list(jaxime.planar.simulation_actuations())
    for f in r.figure:
        assert set(f.kind) == set(jaxime.sim.KINDS) and f.force.shape == (len(f.kind), 2)
        assert f.of_kind("vertex").sum() == f.count == f.vertices.shape[0]
    # The redundant arm's cases cover the range of loads, at rest and moving.
    checks = [c.check for c in _cases(r, "3-link-vertical")]
    assert all(set(c.load_mass) == {0.1, 10.0} and np.any(c.qd != 0) and np.any(np.all(c.qd == 0, 1)) for c in checks)


def test_paper_load_forces_match_the_reference_and_the_polygon(load_run):
    biggest = 0.0
    for case in _cases(load_run, "paper-sim"):
        r = case.check
        act = jaxime.planar.simulation_actuations()[r.actuation]
        arm = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81) if case.plane == "vertical" else (0.0, 0.0))
        for i, j, k in np.ndindex(r.force.shape[:3]):
            expected = np.stack(
                [_reference_force(arm, act, r.q[i], r.qd[j], 1 / r.load_mass[k], c) for c in r.ctrl[i, j, k]]
            )
            bias = ref.f_bias(ref.dynamics(_ref_arm(arm), r.q[i], r.qd[j]), 1 / r.load_mass[k])
            err = np.linalg.norm(r.force[i, j, k] - expected, axis=1) / np.maximum(
                np.linalg.norm(expected, axis=1), np.linalg.norm(expected - bias, axis=1)
            )
            biggest = max(biggest, err.max())
            # The vertex commands' forces are the library's polygon, slot for slot.
            verts = r.polytope.vertices[i, j, k][: r.polytope.count[i, j, k]]
            helpers.assert_close(r.force[i, j, k][r.of_kind("vertex")], verts, rtol=1e-9)
            if case.plane == "vertical":
                assert np.linalg.norm(bias) > 0.1  # the bias is exercised
    assert biggest <= 1e-9


def _reference_polygon(arm, act, q, qd, inv_mass, reading):
    dyn = ref.dynamics(_ref_arm(arm), q, qd)
    return ref.polytope(
        dyn, *(np.asarray(x) for x in (act.alignment, act.lower, act.upper)), inv_mass, redundancy=reading
    )


@pytest.mark.parametrize("reading", ["dynamic", "min-norm"])
def test_redundant_arm_vertex_commands_give_the_reference_polygons_vertices_in_mjx(reading, load_run):
    """Issue 11, item 3: dynamic, the corners of Z behind the zonogon's vertices; min-norm, tau = Q F + b."""
    arm = jaxime.sim.redundant_arm()
    checked = 0
    for case in _cases(load_run, "3-link-vertical"):
        r = case.check
        if r.reading != reading:
            continue
        act = jaxime.sim.redundant_actuations()[r.actuation]
        a = np.asarray(act.alignment)
        for i, j, k in np.ndindex(r.force.shape[:3]):
            count = r.polytope.count[i, j, k]
            sim = r.force[i, j, k][r.of_kind("vertex")][:count]
            verts = r.polytope.vertices[i, j, k][:count]
            scale = np.max(np.linalg.norm(verts - r.polytope.center[i, j, k], axis=1))
            np.testing.assert_allclose(sim, verts, rtol=0, atol=1e-9 * scale)  # slot for slot, in the polygon's order
            polygon = _reference_polygon(arm, act, r.q[i], r.qd[j], 1 / r.load_mass[k], reading)
            assert helpers.same_cyclic_polygon(
                helpers.drop_collinear(sim, 1e-9 * scale), polygon.vertices, atol=1e-9 * scale
            )
            if reading == "min-norm":
                Qm, b = ref.task_map(ref.dynamics(_ref_arm(arm), r.q[i], r.qd[j]), 1 / r.load_mass[k])
                tau = r.ctrl[i, j, k][r.of_kind("vertex")][:count] @ a.T
                np.testing.assert_allclose(sim @ Qm.T + b, tau, rtol=0, atol=1e-9 * np.abs(tau).max())
            checked += 1
    assert checked == 4  # one posture, two velocities, two loads


@pytest.mark.parametrize("reading", ["dynamic", "min-norm"])
def test_redundant_arm_ellipse_commands_give_forces_on_the_reference_ellipse_in_mjx(reading, load_run):
    """``ime_commands``: the slice of the torque ellipse (min-norm) or its image (dynamic), from the reference."""
    arm = jaxime.sim.redundant_arm()
    for case in _cases(load_run, "3-link-vertical"):
        r = case.check
        if r.reading != reading:
            continue
        act = jaxime.sim.redundant_actuations()[r.actuation]
        a, lo, hi = (np.asarray(x) for x in (act.alignment, act.lower, act.upper))
        for i, j, k in np.ndindex(r.force.shape[:3]):
            ell = ref.ellipse(
                ref.dynamics(_ref_arm(arm), r.q[i], r.qd[j]), a, lo, hi, 1 / r.load_mass[k], redundancy=reading
            )
            d = r.force[i, j, k][r.of_kind("ellipse")] - ell.center
            helpers.assert_close(np.einsum("ki,ij,kj->k", d, ell.matrix, d), np.ones(len(d)), rtol=1e-9)
            ctrl = r.ctrl[i, j, k][r.of_kind("ellipse")]
            assert np.all(ctrl >= lo - 1e-12) and np.all(ctrl <= hi + 1e-12)


def test_load_forces_on_edges_and_on_the_extended_ime(load_run):
    for case in load_run.cases:
        r = case.check
        ell, edge = r.of_kind("ellipse"), r.of_kind("edge")
        assert np.all(r.valid[..., ell]) and np.all(
            r.valid[..., edge]
            == np.repeat(r.valid[..., r.of_kind("vertex")], edge.sum() // r.of_kind("vertex").sum(), -1)
        )
        np.testing.assert_allclose(r.level[..., ell], 1, rtol=0, atol=1e-9)
        assert np.all(r.level[..., ~ell] >= 1 - 1e-9)
        for i, j, k in np.ndindex(r.force.shape[:3]):
            hull = helpers.convex_hull_2d(r.force[i, j, k][r.valid[i, j, k] & r.of_kind("vertex")])
            normals, offsets = helpers.hull_hrep_2d(hull)
            inside = r.force[i, j, k][r.valid[i, j, k] & ~r.of_kind("vertex")]
            assert helpers.polygon_contains(normals, offsets, inside, tol=1e-9 * np.abs(hull).max()).all()
            # An edge command's force lies on the boundary: some edge's line holds it.
            on_edge = r.force[i, j, k][r.valid[i, j, k] & edge]
            assert np.all(np.min(np.abs(on_edge @ normals.T - offsets), 1) <= 1e-9 * np.abs(hull).max())


def test_load_acceleration_agrees_with_the_joint_accelerations(load_run):
    """The load sensor's xdd equals J qdd + Jd qd from MJX's own qacc (reference kinematics), and F_e = Mp (xdd - g)."""
    for case in load_run.cases[::3]:
        r = case.check
        arm = (
            jaxime.sim.redundant_arm()
            if case.arm == "3-link-vertical"
            else jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81) if case.plane == "vertical" else (0.0, 0.0))
        )
        rarm = _ref_arm(arm)
        for i, j in np.ndindex(len(r.q), len(r.qd)):
            xdd = r.qacc[i, j] @ ref.jacobian(rarm, r.q[i]).T + ref.jdot_qd(rarm, r.q[i], r.qd[j])
            helpers.assert_close(r.acceleration[i, j], xdd, rtol=1e-12)
            helpers.assert_close(r.force[i, j], r.load_mass[:, None, None] * (xdd - rarm.gravity), rtol=1e-12)


def test_verify_load_takes_a_custom_arm():
    """Issue 15, item 7: any planar arm; here the redundant arm tilted, lighter, elsewhere (the same programs)."""
    arm = jaxime.sim.redundant_arm().replace(gravity=jnp.asarray([3.0, -9.0]), masses=jnp.asarray([0.7, 0.6, 0.4]))
    q, qd = np.array([[1.2, -0.5, 1.0]]), np.array([[0.0, 0.0, 0.0], [-0.8, 1.2, -1.0]])
    sets = {"mono + bi": jaxime.sim.redundant_actuations()["motors 6/4/2 + bi-articular 3"]}
    r = jaxime.sim.verify_load(arm=arm, actuations=sets, q=q, qd=qd, load_mass=(0.1, 10.0), per_edge=1, ellipse_count=8)
    assert r.figure == () and {x.arm for x in r.rows} == {"custom"} and len(r.rows) == 2 * 2
    assert r.max_rel_error <= 1e-9 and all(x.max_vertex_error <= 1e-9 and x.clipped == 0 for x in r.rows)
    dyn = ref.dynamics(_ref_arm(arm), q[0], qd[1])
    for case in r.cases:
        c = case.check
        if c.reading == "dynamic":  # the reference's solved dynamics for every command
            f = ref.dynamic_response(dyn, c.ctrl[0, 1, 1] @ np.asarray(sets[c.actuation].alignment).T, 0.1)[1]
            helpers.assert_close(c.force[0, 1, 1], f, rtol=1e-9)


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
    # Per-sample bounds: an actuator a set does not have is fixed at 0.
    lower, upper = jnp.asarray([-2 / 3, -2 / 3, 0.0]), jnp.asarray([2 / 3, 2 / 3, 0.0])
    out2 = jaxime.sim.simulate_load_forces(
        sim, q, jnp.zeros_like(q), jnp.asarray([[0.5, 0.2, 0.6]]), lower=lower, upper=upper
    )
    ref_out = jaxime.sim.simulate_load_forces(sim, q, jnp.zeros_like(q), jnp.asarray([[0.5, 0.2, 0.0]]))
    np.testing.assert_array_equal(np.asarray(out2.clipped), [True])
    helpers.assert_close(out2.force, ref_out.force, rtol=1e-13)


def test_load_rotational_inertia_does_not_change_the_force():
    """The load's hinge carries no torque, so its inertia (which MuJoCo needs positive) drops out exactly."""
    arm = jaxime.PlanarArm.paper_simulation(gravity=(0.0, -9.81))
    act = jaxime.Actuation.biarticular()
    q, qd = jnp.asarray([0.4, 1.9]), jnp.asarray([1.0, -2.0])
    ctrl = jnp.asarray(jaxime.sim.vertex_commands(act))
    forces = [
        jaxime.sim.simulate_load_forces(jaxime.sim.mjx_arm(arm, act, load_mass=0.5, load_inertia=i), q, qd, ctrl).force
        for i in (1e-6, 1e-2, 10.0)
    ]
    helpers.assert_close(forces[0], forces[1], rtol=1e-12)
    helpers.assert_close(forces[2], forces[1], rtol=1e-12)


# ------------------------------------------------------------ set-up 2 (MJX)

SENSOR_STEPS = 200


@pytest.fixture(scope="module")
def sensor_run():
    """``verify_sensor(quick=True)``: the experimental arm's 9 cases (one model), the redundant arm's 1 (one model)."""
    return jaxime.sim.verify_sensor(quick=True, steps=SENSOR_STEPS)


def test_verify_sensor_reports_every_case_to_the_soft_constraints_accuracy(sensor_run):
    r = sensor_run
    assert isinstance(r, jaxime.sim.SensorCheck) and len(r.rows) == len(r.cases) == 9 + 1
    for row, case in zip(r.rows, r.cases, strict=True):
        assert (row.arm, row.actuation, row.posture) == (case.arm, case.actuation, case.posture)
        assert row.readings == 12 == len(case.force) and row.clipped == 0 and row.max_drift <= 1e-7
        if row.arm == "paper-exp":
            # 200 steps settle the soft sensor to about 1e-6 (the full run's 2e-8 takes more steps).
            assert row.reading == "square" and row.max_rel_error <= 3e-6 and row.max_holding <= 1e-9
        else:
            assert row.arm == "3-link-vertical" and row.reading == "min-norm"
            # The same 200 steps: about 1e-6 here too (1.4e-6 with float64 on an H200).
            assert row.max_rel_error <= 3e-6 and row.max_holding <= 1e-5  # [N m], of commands up to 6 N m
    assert {(c.arm, c.posture) for c in r.cases} == {("paper-exp", p) for p in jaxime.planar.PAPER_POSTURES} | {
        ("3-link-vertical", "q_a")
    }
    assert r.max_rel_error == max(x.max_rel_error for x in r.rows)
    assert r.case("big bi-articular 0.15/0.15/0.3", "Fig. 12").ctrl.shape == (12, 3)


def test_sensor_readings_are_the_reference_polygons_vertices(sensor_run):
    for case in sensor_run.cases:
        verts = case.polytope.vertices[: case.polytope.count]
        scale = np.abs(verts).max()
        # Every aimed-at force is a vertex of the library's polygon ...
        assert np.min(np.linalg.norm(case.expected[:, None] - verts[None], axis=-1), 1).max() <= 1e-12 * scale
        if case.arm == "paper-exp":
            act = jaxime.planar.experiment_actuations()[case.actuation]
            expected = np.stack(
                [
                    _reference_force(jaxime.PlanarArm.paper_experiment(), act, case.q, np.zeros(2), 0.0, c)
                    for c in case.ctrl
                ]
            )
            tol = 3e-6  # the soft sensor after 200 steps (see the accuracy test above)
        else:
            act = jaxime.sim.redundant_actuations()[case.actuation]
            polygon = _reference_polygon(jaxime.sim.redundant_arm(), act, case.q, np.zeros(3), 0.0, "min-norm")
            near = np.argmin(np.linalg.norm(case.expected[:, None] - polygon.vertices[None], axis=-1), 1)
            expected = polygon.vertices[near]
            tol = 3e-6  # the same 200 steps
        # ... the reference's too, for that command ...
        helpers.assert_close(case.expected, expected, rtol=1e-10)
        # ... and the sensor reads it.
        assert np.all(np.linalg.norm(case.force - expected, axis=1) <= tol * np.linalg.norm(expected, axis=1))


def test_sensor_force_sign_convention(sensor_run):
    """The reading is the force the arm applies to the sensor.

    At rest ``J^T F + G = A tau_act`` and ``qfrc_constraint = -J^T F + holds``.
    """
    for case in sensor_run.cases:
        if case.arm == "paper-exp":
            arm, act = jaxime.PlanarArm.paper_experiment(), jaxime.planar.experiment_actuations()[case.actuation]
        else:
            arm, act = jaxime.sim.redundant_arm(), jaxime.sim.redundant_actuations()[case.actuation]
        rarm = _ref_arm(arm)
        jt_f = case.force @ ref.jacobian(rarm, case.q)
        helpers.assert_close(
            jt_f + ref.gravity_torque(rarm, case.q), case.ctrl @ np.asarray(act.alignment).T, rtol=1e-5
        )
        helpers.assert_close(case.qfrc_constraint, -jt_f + case.holding, rtol=1e-7)  # J at the settled posture


def test_joint_holds_carry_the_torque_a_command_leaves_to_the_null_space():
    """A command off the min-norm plane: the held arm is static only with the joint hold, which carries the difference.

    Reference: at rest ``A tau_act = G + J^T F - lambda e_1`` (``lambda``: the hold's torque on the arm),
    three equations for three unknowns.
    """
    arm = jaxime.sim.redundant_arm()
    act = jaxime.sim.redundant_actuations()["motors 6/4/2 + bi-articular 3"]
    sim = jaxime.sim.mjx_arm(arm, act, sensor=True, hold_joints=(0,), refine=5)  # as verify_sensor builds it
    q = np.array([0.3, 0.9, 0.7])
    angles = jnp.linspace(0, 2 * np.pi, 12, endpoint=False)
    ctrl = np.asarray(jaxime.sim.support_commands(arm, act, jnp.asarray(q), angles, redundancy="dynamic"))
    out = jaxime.sim.simulate_sensor_forces(sim, jnp.asarray(q), jnp.asarray(ctrl), steps=SENSOR_STEPS)
    rarm = _ref_arm(arm)
    lhs = np.concatenate([ref.jacobian(rarm, q).T, -np.eye(3)[:, :1]], 1)  # the hold's torque acts on the arm
    sol = np.linalg.solve(lhs, (ctrl @ np.asarray(act.alignment).T - ref.gravity_torque(rarm, q)).T).T
    # The settled soft hold's accuracy after 200 steps: 1.1e-6 of the largest force on an AMD EPYC,
    # under 1e-6 on an Intel Xeon (MuJoCo's solver rounds differently on each).
    helpers.assert_close(out.force, sol[:, :2], rtol=2e-6)
    helpers.assert_close(out.holding[:, 0], sol[:, 2], rtol=2e-6)
    assert np.abs(sol[:, 2]).max() > 0.1  # the dynamic reading's commands do need the hold
    np.testing.assert_allclose(np.asarray(out.holding)[:, 1:], 0, atol=1e-9)


def test_simulate_sensor_forces_reads_the_static_force_for_any_batch():
    """Issue 16, item 7: a direct, small call (the experimental arm's model, shared with verify_sensor)."""
    arm, act = jaxime.PlanarArm.paper_experiment(), jaxime.Actuation.biarticular((0.2, 0.2, 0.2))
    sim = jaxime.sim.mjx_arm(arm, act, sensor=True)
    q = jnp.asarray([[0.765, 1.567], [0.460, 2.213]])[:, None, :]  # (2, 1, 2)
    ctrl = jnp.asarray([[0.0, 0.0, 0.0], [0.2, -0.1, 0.05], [0.1, 0.1, 0.3]])  # (3, 3); the last one is clipped
    out = jaxime.sim.simulate_sensor_forces(sim, q, ctrl, steps=SENSOR_STEPS)
    assert out.force.shape == (2, 3, 2) and out.qfrc_constraint.shape == (2, 3, 2) and out.drift.shape == (2, 3)
    np.testing.assert_array_equal(np.asarray(out.clipped), [[False, False, True]] * 2)
    applied = np.clip(np.asarray(ctrl), -0.2, 0.2) @ np.asarray(act.alignment).T
    for i in range(2):
        jt = ref.jacobian(_ref_arm(arm), np.asarray(q)[i, 0]).T
        helpers.assert_close(np.asarray(out.force)[i], np.linalg.solve(jt, applied.T).T, rtol=1e-6)
    assert float(np.max(out.drift)) <= 1e-7 and float(np.max(out.speed)) <= 1e-5
    # No holds on a square arm: what is left is 200 steps' rounding (4.7e-12 N m seen on an H200).
    np.testing.assert_allclose(np.asarray(out.holding), 0, atol=1e-10)


def test_verify_sensor_takes_a_custom_arm():
    """Issue 15, item 7: any planar arm; here the redundant arm, heavier, at another posture (the same programs)."""
    arm = jaxime.sim.redundant_arm().replace(masses=jnp.asarray([1.2, 0.9, 0.6]))
    sets = {"mono + bi": jaxime.sim.redundant_actuations()["motors 6/4/2 + bi-articular 3"]}
    r = jaxime.sim.verify_sensor(
        arm=arm, actuations=sets, postures=np.array([[1.2, -0.5, 1.0]]), steps=SENSOR_STEPS, directions=12
    )
    assert [(x.arm, x.posture, x.reading) for x in r.rows] == [("custom", "q1", "min-norm")]
    assert r.max_rel_error <= 1e-6 and all(x.clipped == 0 and x.max_holding <= 1e-5 for x in r.rows)
    with pytest.raises(ValueError, match="^actuations, postures: "):
        jaxime.sim.verify_sensor(arm=arm)


# ------------------------------------------------------------ the full runs


@pytest.mark.slow
def test_full_verification_runs_reach_round_off_and_the_soft_constraints_accuracy():
    load = jaxime.sim.verify_load()
    assert load.max_rel_error <= 1e-9 and all(
        x.clipped == 0 and x.max_vertex_error <= 1e-9 and x.max_ellipse_error <= 1e-9 for x in load.rows
    )
    assert {c.check.load_mass.size for c in load.cases} == {4}
    sensor = jaxime.sim.verify_sensor()
    assert all(x.readings == 40 and x.clipped == 0 for x in sensor.rows)
    assert max(x.max_rel_error for x in sensor.rows if x.arm == "paper-exp") <= 1e-7
    # The settled soft holds of the redundant arm: 1.1e-6 on an AMD EPYC, under 1e-6 on an Intel Xeon.
    assert max(x.max_rel_error for x in sensor.rows if x.arm == "3-link-vertical") <= 2e-6
