"""Planar arm kinematics and dynamics against MuJoCo's C engine and a numpy Newton-Euler reference.

MuJoCo is a pinned dependency of jaxime: a broken install fails here rather than skipping.
"""

import helpers
import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
import reference as ref

import jaxime

# Through jax.jit: one compilation per shape (eagerly, every primitive compiles on its own).
planar = jaxime.planar
forward_kinematics, joint_positions, jacobian = (
    jax.jit(f) for f in (planar.forward_kinematics, planar.joint_positions, planar.jacobian)
)
jacobian_dot_qd, mass_matrix, coriolis, gravity_torque = (
    jax.jit(f) for f in (planar.jacobian_dot_qd, planar.mass_matrix, planar.coriolis, planar.gravity_torque)
)

N_POSTURES = 6


def _case(seed, n):
    rng = np.random.default_rng(seed)
    params = helpers.random_arm_params(rng, n)
    arm = jaxime.PlanarArm.create(**params)
    model = mujoco.MjModel.from_xml_string(helpers.planar_arm_mjcf(**params))
    q = rng.uniform(-np.pi, np.pi, (N_POSTURES, n))
    qd = rng.normal(size=(N_POSTURES, n)) * 2
    return params, arm, model, q, qd


CASES = [(11, 2), (12, 2), (21, 3), (22, 3)]
IDS = [f"{n}link-seed{s}" for s, n in CASES]


def _mujoco_state(model, q, qd, gravity=None):
    data = mujoco.MjData(model)
    if gravity is not None:
        model.opt.gravity[:2] = gravity
    data.qpos[:] = q
    data.qvel[:] = qd
    mujoco.mj_forward(model, data)
    return data


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_forward_kinematics_matches_mujoco_end_site(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(forward_kinematics(arm, jnp.asarray(q)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        helpers.assert_close(got[k], data.site_xpos[0, :2], 1e-12, atol=1e-14)
        helpers.assert_close(got[k], ref.fk(ref.Arm(**params), q[k]), 1e-12)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_joint_positions_match_mujoco_body_origins(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(joint_positions(arm, jnp.asarray(q)))
    assert got.shape == (N_POSTURES, n + 1, 2)
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        # Body origins are the joints (the first at the base), then the end site.
        want = np.concatenate([data.xpos[1:, :2], data.site_xpos[:1, :2]])
        helpers.assert_close(got[k], want, 1e-12, atol=1e-14)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_jacobian_matches_mujoco_site_jacobian(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(jacobian(arm, jnp.asarray(q)))
    assert got.shape == (N_POSTURES, 2, n)
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jacp, jacr, 0)  # rows: x, y, z; columns: dofs
        helpers.assert_close(got[k], jacp[:2], 1e-12)
        np.testing.assert_allclose(jacr[2], np.ones(n))  # every hinge turns the end site about z


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_jacobian_dot_qd_matches_finite_differences_of_J_along_qd(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(jacobian_dot_qd(arm, jnp.asarray(q), jnp.asarray(qd)))
    rarm = ref.Arm(**params)
    h = 1e-5
    for k in range(N_POSTURES):
        jd = (ref.jacobian(rarm, q[k] + h * qd[k]) - ref.jacobian(rarm, q[k] - h * qd[k])) / (2 * h)
        helpers.assert_close(got[k], jd @ qd[k], 1e-8)
        helpers.assert_close(got[k], ref.jdot_qd(rarm, q[k], qd[k]), 1e-12)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_jacobian_dot_qd_matches_mujoco_jac_dot(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(jacobian_dot_qd(arm, jnp.asarray(q), jnp.asarray(qd)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacDot(model, data, jacp, jacr, data.site_xpos[0], model.nbody - 1)
        helpers.assert_close(got[k], jacp[:2] @ qd[k], 1e-10)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_mass_matrix_matches_mujoco_full_inertia(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    got = np.asarray(mass_matrix(arm, jnp.asarray(q)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        full = np.zeros((n, n))
        mujoco.mj_fullM(model, data, full)
        helpers.assert_close(got[k], full, 1e-12)
        helpers.assert_close(got[k], ref.mass_matrix(ref.Arm(**params), q[k]), 1e-12)
        np.testing.assert_array_equal(got[k], got[k].T)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_coriolis_plus_gravity_matches_mujoco_bias_force(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    c = np.asarray(coriolis(arm, jnp.asarray(q), jnp.asarray(qd)))
    g = np.asarray(gravity_torque(arm, jnp.asarray(q)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k])
        helpers.assert_close(c[k] + g[k], data.qfrc_bias, 1e-11)
        rarm = ref.Arm(**params)
        helpers.assert_close(c[k], ref.coriolis(rarm, q[k], qd[k]), 1e-12)
        helpers.assert_close(g[k], ref.gravity_torque(rarm, q[k]), 1e-12)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_gravity_torque_alone_matches_mujoco_bias_at_rest(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    g = np.asarray(gravity_torque(arm, jnp.asarray(q)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], np.zeros(n))
        helpers.assert_close(g[k], data.qfrc_bias, 1e-11)


@pytest.mark.parametrize("seed,n", CASES, ids=IDS)
def test_coriolis_alone_matches_mujoco_bias_without_gravity(seed, n):
    params, arm, model, q, qd = _case(seed, n)
    c = np.asarray(coriolis(arm, jnp.asarray(q), jnp.asarray(qd)))
    for k in range(N_POSTURES):
        data = _mujoco_state(model, q[k], qd[k], gravity=(0.0, 0.0))
        helpers.assert_close(c[k], data.qfrc_bias, 1e-11)


def test_coriolis_is_quadratic_in_qd_and_zero_at_rest(rng):
    params = helpers.random_arm_params(rng, 3)
    arm = jaxime.PlanarArm.create(**params)
    q, qd = rng.normal(size=3), rng.normal(size=3)
    c1 = np.asarray(coriolis(arm, jnp.asarray(q), jnp.asarray(qd)))
    c3 = np.asarray(coriolis(arm, jnp.asarray(q), jnp.asarray(-3 * qd)))
    helpers.assert_close(c3, 9 * c1, 1e-12)
    np.testing.assert_array_equal(np.asarray(coriolis(arm, jnp.asarray(q), jnp.zeros(3))), 0)


def test_mass_matrix_time_derivative_minus_twice_coriolis_matrix_is_skew(rng):
    """Passivity: ``qd^T (Md - 2 C(q, qd)) qd = 0``, i.e. ``qd . C = 1/2 qd^T Md qd``."""
    params = helpers.random_arm_params(rng, 3)
    arm = jaxime.PlanarArm.create(**params)
    rarm = ref.Arm(**params)
    for _ in range(4):
        q, qd = rng.normal(size=3), rng.normal(size=3)
        h = 1e-5
        md = (ref.mass_matrix(rarm, q + h * qd) - ref.mass_matrix(rarm, q - h * qd)) / (2 * h)
        c = np.asarray(coriolis(arm, jnp.asarray(q), jnp.asarray(qd)))
        np.testing.assert_allclose(qd @ c, 0.5 * qd @ md @ qd, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("batch", [(), (1,), (3, 1, 2)])
def test_dynamics_bundle_batches_like_a_loop_over_postures(batch, rng):
    params = helpers.random_arm_params(rng, 2)
    arm = jaxime.PlanarArm.create(**params)
    rarm = ref.Arm(**params)
    q = rng.normal(size=batch + (2,))
    qd = rng.normal(size=batch + (2,))
    dyn = jaxime.dynamics(arm, jnp.asarray(q), jnp.asarray(qd))
    assert dyn.jacobian.shape == batch + (2, 2)
    assert dyn.jdot_qd.shape == batch + (2,)
    assert dyn.mass_matrix.shape == batch + (2, 2)
    assert dyn.bias.shape == batch + (2,)
    assert dyn.gravity.shape == batch + (2,)
    for idx in np.ndindex(batch):
        r = ref.dynamics(rarm, q[idx], qd[idx])
        helpers.assert_close(dyn.jacobian[idx], r.J, 1e-12)
        helpers.assert_close(dyn.jdot_qd[idx], r.jdqd, 1e-12)
        helpers.assert_close(dyn.mass_matrix[idx], r.M, 1e-12)
        helpers.assert_close(dyn.bias[idx], r.h, 1e-12)
        helpers.assert_close(dyn.gravity[idx], params["gravity"], 0)


def test_dynamics_at_rest_has_no_velocity_terms(rng):
    params = helpers.random_arm_params(rng, 3)
    arm = jaxime.PlanarArm.create(**params)
    q = rng.normal(size=3)
    dyn = jaxime.dynamics(arm, jnp.asarray(q))
    np.testing.assert_array_equal(np.asarray(dyn.jdot_qd), 0)
    helpers.assert_close(dyn.bias, ref.gravity_torque(ref.Arm(**params), q), 1e-12)


def test_default_links_are_uniform_thin_rods(rng):
    lengths = rng.uniform(0.5, 1.5, 3)
    arm = jaxime.PlanarArm.create(lengths)
    helpers.assert_close(arm.masses, np.ones(3), 0)
    helpers.assert_close(arm.com, lengths / 2, 1e-15)
    helpers.assert_close(arm.inertia, lengths**2 / 12, 1e-15)


def test_paper_simulation_arm_is_table_one():
    arm = jaxime.PlanarArm.paper_simulation()
    helpers.assert_close(arm.lengths, [1.0, 1.0], 0)
    helpers.assert_close(arm.masses, [1.0, 0.5], 0)
    helpers.assert_close(arm.com, [0.5, 0.5], 0)
    helpers.assert_close(arm.inertia, [1.0 / 12, 0.5 / 12], 1e-15)
    helpers.assert_close(arm.gravity, [0.0, 0.0], 0)


def test_paper_experiment_arm_inertia_about_joint_two_is_table_four():
    """Table IV: link 2's inertia about joint 2 is 0.0058 kg m^2, so ``M[1, 1] = 0.0058``."""
    arm = jaxime.PlanarArm.paper_experiment()
    helpers.assert_close(arm.lengths, [0.165, 0.185], 0)
    helpers.assert_close(arm.masses, [0.72, 0.27], 0)
    m = np.asarray(mass_matrix(arm, jnp.array([0.765, 1.567])))
    np.testing.assert_allclose(m[1, 1], 0.0058, rtol=1e-12)
    r = ref.Arm(*(np.asarray(x) for x in (arm.lengths, arm.masses, arm.com, arm.inertia, arm.gravity)))
    # Link 1 about joint 1 (the reading documented by the library): I_1 + m_1 r_1^2 = 0.034.
    np.testing.assert_allclose(r.inertia[0] + r.masses[0] * r.com[0] ** 2, 0.034, rtol=1e-12)
