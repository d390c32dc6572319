"""The extended IME and its indices against the numpy float64 reference.

Covers both spaces (force, acceleration), both weightings, 2-link and 3-link
(redundant, minimum-norm) arms, symmetric and asymmetric limits, the MFE and
DME ends and the continuity between them, batching and dtypes, singular
postures, gradients, and the paper's Section III claim.
"""

import functools

import numpy as np
import pytest

import jax
import jax.numpy as jnp
from jax.test_util import check_grads

import helpers
import jaxime
import reference as ref

INV_MASSES = np.array([0.0, 0.3, 2.0, 10.0])  # one per posture of a batch: MFE and finite loads together
MASSES = np.array([0.0, 0.3, 2.0, 10.0])  # acceleration space: DME and finite loads

ACTUATIONS = [(2, 2), (2, 3), (2, 4), (3, 3), (3, 4), (3, 6)]
INDICES = ("w_v", "w_m", "w_r")


def _arm(rng, n, gravity=True):
    params = helpers.random_arm_params(rng, n, gravity)
    return params, jaxime.PlanarArm.create(**params), ref.Arm(**params)


def _actuation(rng, n, m, kind):
    a = np.eye(n) if n == m else helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, kind)
    return a, lo, hi, jaxime.Actuation.create(a, lower=lo, upper=hi)


def _postures(rng, n, k):
    q = np.stack([helpers.random_regular_posture(rng, n) for _ in range(k)])
    return q, rng.normal(size=(k, n)) * 1.5


def _compare(got, want, k, rtol=1e-9, fields=("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r", "c_omp")):
    for f in fields:
        helpers.assert_close(np.asarray(getattr(got, f))[k], getattr(want, f), rtol, err_msg=f"{f} at posture {k}")


# ------------------------------------------------------- against the reference


@pytest.mark.parametrize("weighting", ["min-norm", "paper"])
@pytest.mark.parametrize("kind", ["symmetric", "asymmetric"])
@pytest.mark.parametrize("n,m", ACTUATIONS, ids=[f"{n}x{m}" for n, m in ACTUATIONS])
def test_force_space_ime_matches_reference(n, m, kind, weighting, rng):
    _, arm, rarm = _arm(rng, n)
    a, lo, hi, act = _actuation(rng, n, m, kind)
    q, qd = _postures(rng, n, len(INV_MASSES))
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES), weighting=weighting)
    assert got.w_m.shape == (len(INV_MASSES),)
    for k, inv_mass in enumerate(INV_MASSES):
        want = ref.ime(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, inv_mass, weighting)
        _compare(got, want, k)
        helpers.assert_close(np.asarray(got.shape_matrix)[k], np.linalg.inv(want.matrix), 1e-9)


@pytest.mark.parametrize("weighting", ["min-norm", "paper"])
@pytest.mark.parametrize("kind", ["symmetric", "asymmetric"])
@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_ime_matches_reference(n, m, kind, weighting, rng):
    _, arm, rarm = _arm(rng, n)
    a, lo, hi, act = _actuation(rng, n, m, kind)
    q, qd = _postures(rng, n, len(MASSES))
    got = jaxime.extended_ime_acceleration(
        arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(MASSES), weighting=weighting
    )
    for k, mass in enumerate(MASSES):
        want = ref.ime_acceleration(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, mass, weighting)
        _compare(got, want, k)


def test_ime_from_dynamics_accepts_any_source_of_dynamics(rng):
    """``extended_ime_from_dynamics`` with dynamics computed by the reference (another source)."""
    _, _, rarm = _arm(rng, 3)
    a, lo, hi, act = _actuation(rng, 3, 4, "asymmetric")
    q, qd = _postures(rng, 3, 4)
    ds = [ref.dynamics(rarm, q[k], qd[k]) for k in range(4)]
    fields = ("J", "jdqd", "M", "h", "gravity")
    dyn = jaxime.Dynamics(*(jnp.asarray(np.stack([getattr(d, f) for d in ds])) for f in fields))
    got = jaxime.extended_ime_from_dynamics(dyn, act, jnp.asarray(INV_MASSES))
    for k in range(4):
        _compare(got, ref.ime(ds[k], a, lo, hi, INV_MASSES[k]), k)
    got = jaxime.extended_ime_acceleration_from_dynamics(dyn, act, jnp.asarray(MASSES))
    for k in range(4):
        _compare(got, ref.ime_acceleration(ds[k], a, lo, hi, MASSES[k]), k)


def test_indices_are_the_ellipse_geometry(rng):
    """w_m is the shortest semi-axis, w_v / pi-normalised area, w_r the axis ratio of ``matrix``."""
    _, arm, _ = _arm(rng, 2)
    _, _, _, act = _actuation(rng, 2, 3, "symmetric")
    q, qd = _postures(rng, 2, 4)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    for k in range(4):
        lam = np.linalg.eigvalsh(np.asarray(got.matrix)[k])  # 1 / semi-axis^2, ascending
        axes = 1 / np.sqrt(lam)  # descending
        np.testing.assert_allclose(float(got.w_m[k]), axes[-1], rtol=1e-9)
        np.testing.assert_allclose(float(got.w_v[k]), np.prod(axes), rtol=1e-9)
        np.testing.assert_allclose(float(got.w_r[k]), axes[-1] / axes[0], rtol=1e-9)


# ------------------------------------------------------------ the two ends


def test_inv_mass_zero_is_the_manipulating_force_ellipse(rng):
    """MFE: ``Q = J^T``, matrix ``J E J^T`` (eq. 16)."""
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "symmetric")
    q, qd = _postures(rng, 2, 4)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    p = ref.p_matrix(a, lo, hi)
    e = ref.c_omp(a, lo, hi) ** 2 * p.T @ p
    for k in range(4):
        j = ref.jacobian(rarm, q[k])
        helpers.assert_close(got.matrix[k], j @ e @ j.T, 1e-10)


def test_acceleration_space_at_mass_zero_is_the_dynamic_manipulability_ellipse(rng):
    """DME: ``R = M J^+``, matrix ``(M J^+)^T E (M J^+)`` (eq. 17)."""
    for n, m in ((2, 3), (3, 4)):
        _, arm, rarm = _arm(rng, n)
        a, lo, hi, act = _actuation(rng, n, m, "symmetric")
        q, qd = _postures(rng, n, 4)
        got = jaxime.extended_ime_acceleration(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
        p = ref.p_matrix(a, lo, hi)
        e = ref.c_omp(a, lo, hi) ** 2 * p.T @ p
        for k in range(4):
            d = ref.dynamics(rarm, q[k], qd[k])
            r = d.M @ np.linalg.pinv(d.J)
            helpers.assert_close(got.matrix[k], r.T @ e @ r, 1e-10)
            # At mass 0 the acceleration bias is the arm's own free acceleration: J M^-1 (-h) + Jd qd for N = m.
            if n == 2:
                free = d.J @ np.linalg.solve(d.M, -d.h) + d.jdqd
                helpers.assert_close(got.bias[k], free, 1e-10)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_force_space_approaches_mfe_as_inv_mass_goes_to_zero(n, m, rng):
    """Without gravity in the task plane (with it, a heavy load falls: see below)."""
    _, arm, _ = _arm(rng, n, gravity=False)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n, 1)
    eps = jnp.asarray([0.0, 1e-5, 1e-7, 1e-9])
    got = jaxime.extended_ime(arm, act, jnp.asarray(np.repeat(q, 4, 0)), jnp.asarray(np.repeat(qd, 4, 0)), eps)
    for f in ("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r"):
        x = np.asarray(getattr(got, f))
        err = [np.max(np.abs(x[i] - x[0])) / np.max(np.abs(x[0])) for i in (1, 2, 3)]
        assert err[0] < 1e-3 and err[1] < 1e-5 and err[2] < 1e-7, (f, err)
        assert err[1] < err[0] / 30, (f, err)  # first order in inv_mass


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_approaches_dme_as_mass_goes_to_zero(n, m, rng):
    _, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n, 1)
    eps = jnp.asarray([0.0, 1e-5, 1e-7, 1e-9])
    q4, qd4 = jnp.asarray(np.repeat(q, 4, 0)), jnp.asarray(np.repeat(qd, 4, 0))
    got = jaxime.extended_ime_acceleration(arm, act, q4, qd4, eps)
    for f in ("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r"):
        x = np.asarray(getattr(got, f))
        err = [np.max(np.abs(x[i] - x[0])) / np.max(np.abs(x[0])) for i in (1, 2, 3)]
        assert err[0] < 1e-3 and err[1] < 1e-5 and err[2] < 1e-7, (f, err)


@pytest.mark.parametrize("weighting", ["min-norm", "paper"])
@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_is_force_space_through_xdd_equals_F_over_mass_plus_gravity(n, m, weighting, rng):
    """At load mass m > 0: ``R = m Q``, so matrix_a = m^2 matrix_F, centre_a = gravity + centre_F / m."""
    params, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n, 4)
    mass = np.array([0.2, 1.0, 7.0, 0.05])
    f = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(1 / mass), weighting=weighting)
    a = jaxime.extended_ime_acceleration(
        arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(mass), weighting=weighting
    )
    g = params["gravity"]
    for k, mk in enumerate(mass):
        helpers.assert_close(a.matrix[k], mk**2 * np.asarray(f.matrix[k]), 1e-9)
        helpers.assert_close(a.center[k], g + np.asarray(f.center[k]) / mk, 1e-9)
        helpers.assert_close(a.bias[k], g + np.asarray(f.bias[k]) / mk, 1e-9)
        helpers.assert_close(a.sigma[k], mk * np.asarray(f.sigma[k]), 1e-9)
        helpers.assert_close(a.w_v[k], float(f.w_v[k]) / mk**2, 1e-9)
        helpers.assert_close(a.w_m[k], float(f.w_m[k]) / mk, 1e-9)
        helpers.assert_close(a.w_r[k], float(f.w_r[k]), 1e-9)


def test_conventional_ime_is_the_case_A_equals_identity(rng):
    """Kurazume's IME, eq. (7): matrix ``Q^T L^-2 Q`` and c_omp = 1."""
    for n in (2, 3):
        _, arm, rarm = _arm(rng, n)
        lim = rng.uniform(0.3, 2.0, n)
        act = jaxime.Actuation.conventional(lim)
        q, qd = _postures(rng, n, 4)
        got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
        np.testing.assert_allclose(np.asarray(got.c_omp), 1.0, rtol=1e-12)
        for k, inv_mass in enumerate(INV_MASSES):
            qm = ref.q_matrix(ref.dynamics(rarm, q[k], qd[k]), inv_mass)
            helpers.assert_close(got.matrix[k], qm.T @ np.diag(lim**-2) @ qm, 1e-9)


def test_symmetric_limits_center_the_ellipse_on_the_bias(rng):
    for n, m in ((2, 3), (3, 6)):
        _, arm, _ = _arm(rng, n)
        _, _, _, act = _actuation(rng, n, m, "symmetric")
        q, qd = _postures(rng, n, 4)
        got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
        helpers.assert_close(got.center, got.bias, 1e-12)


def test_bias_is_zero_at_rest_in_a_horizontal_plane(rng):
    """The paper's Section III: qd = 0 and no gravity make F_bias vanish."""
    _, arm, _ = _arm(rng, 2, gravity=False)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    q, _ = _postures(rng, 2, 4)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.asarray(INV_MASSES))
    np.testing.assert_array_equal(np.asarray(got.bias), 0)


def test_force_is_the_torque_map_inverse_plus_bias(rng):
    """Eq. (30) for a square arm: a torque tau gives ``F = Q^-1 tau + F_bias``; check it through the dynamics.

    Apply tau, solve the coupled arm + load equations for qdd directly, and
    compare ``Mp (xdd - gravity)`` with the library's ``Q`` (from its matrix)
    and bias.
    """
    params, arm, rarm = _arm(rng, 2)
    lo, hi = -np.ones(3), np.ones(3)
    a = np.array([[1.0, 0, 1], [0, 1, 1]])
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    q, qd = _postures(rng, 2, 4)
    mp = np.array([1.7, 0.1, 30.0, 1.0])
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(1 / mp))
    p = ref.p_matrix(a, lo, hi)
    c = ref.c_omp(a, lo, hi)
    for k in range(4):
        d = ref.dynamics(rarm, q[k], qd[k])
        tau = rng.normal(size=2)
        # tau = M qdd + h + J^T mp (J qdd + Jd qd - g)  =>  (M + mp J^T J) qdd = tau - h - mp J^T (Jd qd - g)
        qdd = np.linalg.solve(d.M + mp[k] * d.J.T @ d.J, tau - d.h - mp[k] * d.J.T @ (d.jdqd - d.gravity))
        force = mp[k] * (d.J @ qdd + d.jdqd - d.gravity)
        qm = ref.q_matrix(d, 1 / mp[k])
        helpers.assert_close(force, np.linalg.solve(qm, tau) + np.asarray(got.bias[k]), 1e-9)
        # and the ellipse's quadratic form is the normalised-torque norm of that tau
        dF = force - np.asarray(got.center[k])
        np.testing.assert_allclose(dF @ np.asarray(got.matrix[k]) @ dF, c**2 * np.sum((p @ tau) ** 2), rtol=1e-9)


def test_mfe_bias_under_gravity_is_the_static_force_sensor_reading(rng):
    """inv_mass = 0 is an immovable load: the end point is held (``xdd = 0``), so at rest
    ``tau = G + J^T F`` and the force at zero torque is ``-J^-T G``."""
    params, arm, rarm = _arm(rng, 2)
    q, _ = _postures(rng, 2, 4)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.zeros(4))
    poly = jaxime.force_polytope(arm, act, jnp.asarray(q), None, jnp.zeros(4))
    for k in range(4):
        d = ref.dynamics(rarm, q[k])
        helpers.assert_close(got.bias[k], -np.linalg.solve(d.J.T, d.h), 1e-9)
        helpers.assert_close(poly.center[k], -np.linalg.solve(d.J.T, d.h), 1e-9)


def test_a_heavy_finite_load_under_gravity_falls_and_drags_the_arm(rng):
    """The limit inv_mass -> 0 of a finite load differs from the held end point by
    ``-J^-T M J^-1 gravity`` (the load falls at gravity; the arm follows it)."""
    params, arm, rarm = _arm(rng, 2)
    q, _ = _postures(rng, 2, 4)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    heavy = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.full(4, 1e-10))
    for k in range(4):
        d = ref.dynamics(rarm, q[k])
        falling = -np.linalg.solve(d.J.T, d.M @ np.linalg.solve(d.J, d.gravity) + d.h)
        helpers.assert_close(heavy.bias[k], falling, 1e-7)


def test_mfe_bias_is_the_force_sensor_reading_without_gravity(rng):
    """Horizontal plane (the paper's case): a held end point moving with qd, ``xdd = 0``."""
    params, arm, rarm = _arm(rng, 2, gravity=False)
    q, qd = _postures(rng, 2, 4)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    for k in range(4):
        d = ref.dynamics(rarm, q[k], qd[k])
        # xdd = J qdd + Jd qd = 0 => qdd = -J^-1 Jd qd; tau = M qdd + h + J^T F = 0 at the bias force.
        qdd = -np.linalg.solve(d.J, d.jdqd)
        helpers.assert_close(got.bias[k], -np.linalg.solve(d.J.T, d.M @ qdd + d.h), 1e-9)


# ---------------------------------------------------------- batch and dtype


@pytest.mark.parametrize("batch", [(), (1,), (3, 1, 2)])
def test_batch_shapes_are_the_posture_batch(batch, rng):
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "asymmetric")
    q = rng.uniform(0.3, 2.5, batch + (2,))
    qd = rng.normal(size=batch + (2,))
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), 0.5)
    assert got.matrix.shape == batch + (2, 2)
    assert got.shape_matrix.shape == batch + (2, 2)
    assert got.center.shape == got.bias.shape == got.sigma.shape == batch + (2,)
    assert got.w_v.shape == got.w_m.shape == got.w_r.shape == got.c_omp.shape == batch
    for idx in np.ndindex(batch):
        want = ref.ime(ref.dynamics(rarm, q[idx], qd[idx]), a, lo, hi, 0.5)
        for f in ("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r", "c_omp"):
            helpers.assert_close(np.asarray(getattr(got, f))[idx], getattr(want, f), 1e-9, err_msg=f)


def test_inv_mass_broadcasts_against_the_posture_batch(rng):
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "symmetric")
    q = rng.uniform(0.3, 2.5, (4, 2))
    qd = rng.normal(size=(2,))  # one velocity for every posture
    inv_mass = np.array([0.0, 0.5, 4.0])[:, None]
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(inv_mass))
    assert got.w_m.shape == (3, 4) and got.matrix.shape == (3, 4, 2, 2) and got.sigma.shape == (3, 4, 2)
    assert got.center.shape == (3, 4, 2) and got.c_omp.shape == (3, 4)
    for i in range(3):
        for k in range(4):
            want = ref.ime(ref.dynamics(rarm, q[k], qd), a, lo, hi, inv_mass[i, 0])
            for f in ("matrix", "center", "sigma", "w_v", "w_m", "w_r"):
                helpers.assert_close(np.asarray(getattr(got, f))[i, k], getattr(want, f), 1e-9, err_msg=f)


def test_one_posture_broadcasts_against_a_batch_of_loads(rng):
    _, arm, rarm = _arm(rng, 3)
    a, lo, hi, act = _actuation(rng, 3, 4, "symmetric")
    q = helpers.random_regular_posture(rng, 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.asarray(INV_MASSES))
    assert got.w_m.shape == (4,) and got.matrix.shape == (4, 2, 2)
    for k, inv_mass in enumerate(INV_MASSES):
        _compare(got, ref.ime(ref.dynamics(rarm, q), a, lo, hi, inv_mass), k)


def test_posture_dependent_alignment_batches_with_the_postures(rng):
    """An Actuation with a leading batch axis (e.g. moment arms that vary with q)."""
    _, arm, rarm = _arm(rng, 2)
    q, qd = _postures(rng, 2, 4)
    alis = [helpers.random_alignment(rng, 2, 3) for _ in range(4)]
    lo, hi = helpers.random_limits(rng, 3, "asymmetric")
    lower, upper = jnp.asarray(np.tile(lo, (4, 1))), jnp.asarray(np.tile(hi, (4, 1)))
    act = jaxime.Actuation(jnp.asarray(np.stack(alis)), lower, upper)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    for k in range(4):
        _compare(got, ref.ime(ref.dynamics(rarm, q[k], qd[k]), alis[k], lo, hi, INV_MASSES[k]), k)


@pytest.mark.parametrize("space", ["force", "acceleration"])
def test_float32_inputs_give_float32_outputs(space, rng):
    params = helpers.random_arm_params(rng, 2)
    arm = jaxime.PlanarArm.create(**{k: np.asarray(v, np.float32) for k, v in params.items()})
    assert arm.lengths.dtype == jnp.float32
    act = jaxime.Actuation.create(np.array([[1, 0, 1], [0, 1, 1]], np.float32), np.array([0.5, 0.7, 0.9], np.float32))
    assert act.alignment.dtype == jnp.float32
    q = jnp.asarray(rng.uniform(0.3, 2.5, (3, 2)), jnp.float32)
    qd = jnp.asarray(rng.normal(size=(3, 2)), jnp.float32)
    fn = jaxime.extended_ime if space == "force" else jaxime.extended_ime_acceleration
    got = fn(arm, act, q, qd, 0.5)
    for f in ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r"):
        assert getattr(got, f).dtype == jnp.float32, f
    fn64 = ref.ime if space == "force" else ref.ime_acceleration
    rarm = ref.Arm(**{k: np.asarray(v, np.float32).astype(float) for k, v in params.items()})
    for k in range(3):
        lim = np.array([0.5, 0.7, 0.9], np.float32).astype(float)
        d = ref.dynamics(rarm, np.asarray(q[k], float), np.asarray(qd[k], float))
        want = fn64(d, np.array([[1.0, 0, 1], [0, 1, 1]]), -lim, lim, 0.5)
        for f in ("matrix", "center", "sigma", "w_v", "w_m", "w_r"):
            helpers.assert_close(np.asarray(getattr(got, f))[k], getattr(want, f), 2e-4, err_msg=f)


def test_arm_functions_keep_float32(rng):
    params = helpers.random_arm_params(rng, 3)
    arm = jaxime.PlanarArm.create(**params, dtype=jnp.float32)
    q = jnp.asarray(rng.normal(size=3), jnp.float32)
    dyn = jaxime.dynamics(arm, q, q)
    for x in (dyn.jacobian, dyn.jdot_qd, dyn.mass_matrix, dyn.bias, dyn.gravity, jaxime.planar.forward_kinematics(arm, q)):
        assert x.dtype == jnp.float32


# ------------------------------------------------------------------ singular

# 2-link: q2 = 0 (stretched) and +-pi (folded); 3-link: every link collinear (stretched, folded back).
SINGULAR = {
    2: np.array([[0.7, 0.0], [-1.1, np.pi], [2.0, 0.0], [0.3, -np.pi]]),
    3: np.array([[0.4, 0.0, 0.0], [1.2, np.pi, 0.0], [-0.5, 0.0, np.pi], [2.0, np.pi, np.pi]]),
}


def _singular_case(n, gravity=True):
    rng = np.random.default_rng(100 + n)
    params = helpers.random_arm_params(rng, n, gravity)
    m = 3 if n == 2 else 4
    a = helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, "asymmetric")
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    return params, jaxime.PlanarArm.create(**params), ref.Arm(**params), a, lo, hi, act


def _no_nan(res):
    for f in ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r"):
        assert not np.any(np.isnan(np.asarray(getattr(res, f)))), f


@pytest.mark.parametrize("n", [2, 3])
def test_singular_posture_with_a_finite_load_gives_zero_indices(n):
    """Q blows up through J^+: sigma_1 = inf and w_v = w_m = w_r = 0 exactly (MATH.md), in both spaces."""
    _, arm, _, _, _, _, act = _singular_case(n)
    qs = jnp.asarray(SINGULAR[n])
    qd = jnp.asarray(np.random.default_rng(5).normal(size=SINGULAR[n].shape))
    for res in (
        jaxime.extended_ime(arm, act, qs, qd, jnp.asarray([2.0, 0.01, 1e-6, 50.0])),
        jaxime.extended_ime_acceleration(arm, act, qs, qd, jnp.asarray([0.0, 3.0, 1e-6, 50.0])),
    ):
        _no_nan(res)
        for f in INDICES:
            np.testing.assert_array_equal(np.asarray(getattr(res, f)), 0.0, err_msg=f)
        np.testing.assert_array_equal(np.asarray(res.sigma)[:, 0], np.inf)


@pytest.mark.parametrize("n", [2, 3])
def test_singular_posture_of_the_mfe_gives_infinite_volume_and_a_finite_w_m(n):
    """inv_mass = 0: w_v = inf, w_r = 0, sigma_m = 0, and w_m equals its limit from nearby postures."""
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    qs = SINGULAR[n]
    qd = np.random.default_rng(6).normal(size=qs.shape)
    res = jaxime.extended_ime(arm, act, jnp.asarray(qs), jnp.asarray(qd), jnp.zeros(4))
    _no_nan(res)
    np.testing.assert_array_equal(np.asarray(res.w_v), np.inf)
    np.testing.assert_array_equal(np.asarray(res.w_r), 0.0)
    np.testing.assert_array_equal(np.asarray(res.sigma)[:, -1], 0.0)
    for k, q in enumerate(qs):
        near = []
        for delta in (1e-7, -1e-7):
            qn = q.copy()
            qn[1] += delta
            near.append(ref.ime(ref.dynamics(rarm, qn), a, lo, hi, 0.0).w_m)
        assert np.isfinite(float(res.w_m[k]))
        np.testing.assert_allclose(float(res.w_m[k]), near, rtol=1e-6)
        # sigma_1 is that of c P J^T at the singular posture itself
        helpers.assert_close(res.sigma[k, 0], ref.ime(ref.dynamics(rarm, q), a, lo, hi, 0.0).sigma[0], 1e-9)


def test_singular_square_arm_finite_load_sigma_m_is_its_limit():
    """For N = m, sigma_m stays finite at the singular posture and equals the limit from either side."""
    _, arm, rarm, a, lo, hi, act = _singular_case(2)
    inv = np.array([2.0, 2.0, 0.5, 0.5])
    res = jaxime.extended_ime(arm, act, jnp.asarray(SINGULAR[2]), None, jnp.asarray(inv))
    for k, q in enumerate(SINGULAR[2]):
        near = []
        for delta in (1e-6, -1e-6):
            qn = q.copy()
            qn[1] += delta
            near.append(ref.ime(ref.dynamics(rarm, qn), a, lo, hi, inv[k]).sigma[-1])
        np.testing.assert_allclose(float(res.sigma[k, -1]), near, rtol=1e-5)


def _near(n, delta):
    """The first two singular postures, moved by +-delta (every joint beyond the first)."""
    qs = []
    for q in SINGULAR[n][:2]:
        for sgn in (1, -1):
            qn = q.copy()
            qn[1:] += sgn * delta * np.arange(1, n)
            qs.append(qn)
    return np.stack(qs)


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("delta", [1e-6, 1e-3])
def test_near_singular_postures_match_the_reference(n, delta):
    """1e-9 relative at 1e-3 from the singularity; at 1e-6, 1e-6 relative.

    The reference (SVD-based pinv and singular values) is accurate to about
    eps / delta there; a Gram-matrix determinant loses eps / delta^2.
    """
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    qs = _near(n, delta)
    inv = np.array([0.0, 2.0, 0.0, 2.0])
    res = jaxime.extended_ime(arm, act, jnp.asarray(qs), None, jnp.asarray(inv))
    _no_nan(res)
    tol = 1e-9 if delta == 1e-3 else 1e-6
    for k, q in enumerate(qs):
        want = ref.ime(ref.dynamics(rarm, q), a, lo, hi, inv[k])
        for f in INDICES:
            msg = f"{f} at {q}, inv_mass {inv[k]}"
            helpers.assert_close(np.asarray(getattr(res, f))[k], getattr(want, f), tol, err_msg=msg)


def test_redundant_arm_is_not_declared_singular_1e7_rad_away():
    """3 links, 1e-7 rad from stretched: J has full rank (sigma_min ~ 1e-7 |J|), so the indices are finite and nonzero.

    A rank cut-off on det(J J^T) ~ sigma_min^2 at eps scale treats |q| < ~3e-7 as exactly singular.
    """
    params, arm, rarm, a, lo, hi, act = _singular_case(3)
    q = np.array([[0.4, 1e-7, 2e-7], [0.4, -1e-7, -2e-7]])
    inv = np.array([0.0, 2.0])
    res = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.asarray(inv))
    for k in range(2):
        want = ref.ime(ref.dynamics(rarm, q[k]), a, lo, hi, inv[k])
        for f in INDICES:
            got = float(getattr(res, f)[k])
            assert np.isfinite(got) and got > 0, (f, q[k], inv[k], got, getattr(want, f))
            np.testing.assert_allclose(got, getattr(want, f), rtol=1e-3, err_msg=f"{f} at {q[k]}, inv_mass {inv[k]}")


@functools.lru_cache(maxsize=None)
def _index_grads(n):
    """``d w / d q`` of each index for one posture, each its own ``jax.grad`` (as a user would), jitted once."""

    def index(name):
        return lambda arm, act, q, inv_mass: getattr(jaxime.extended_ime(arm, act, q, None, inv_mass), name)

    grads = [jax.grad(index(name), argnums=2) for name in INDICES]
    return jax.jit(lambda *args: tuple(g(*args) for g in grads))


@pytest.mark.parametrize("n", [2, 3])
def test_gradients_are_finite_at_and_near_singular_postures(n):
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    grads = _index_grads(n)
    checked = 0
    for q0 in SINGULAR[n]:
        for delta in (0.0, 1e-6, -1e-6, 1e-3, -1e-3):
            q = q0.copy()
            q[1:] += delta
            for inv_mass in (0.0, 2.0):
                res = jaxime.extended_ime(arm, act, jnp.asarray(q), None, inv_mass)
                gs = grads(arm, act, jnp.asarray(q), jnp.asarray(inv_mass))
                for name, g in zip(INDICES, gs):
                    if np.isfinite(float(getattr(res, name))):
                        assert np.all(np.isfinite(np.asarray(g))), (name, q, inv_mass, g)
                        checked += 1
    assert checked == 4 * 5 * 2 * 3 - 4  # all but w_v of the MFE at the four singular postures


@pytest.mark.parametrize("n", [2, 3])
def test_w_m_gradient_at_the_singular_mfe_matches_finite_differences(n):
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    grads = _index_grads(n)
    for q in SINGULAR[n]:
        g = np.asarray(grads(arm, act, jnp.asarray(q), jnp.asarray(0.0))[1])
        fd = helpers.central_difference(lambda x: ref.ime(ref.dynamics(rarm, x), a, lo, hi, 0.0).w_m, q, 1e-6)
        helpers.assert_close(g, fd, 1e-6, atol=1e-9)


@pytest.mark.parametrize("n", [2, 3])
def test_gradients_near_singular_postures_match_finite_differences(n):
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    grads = _index_grads(n)
    for q in _near(n, 1e-3):
        for inv_mass in (0.0, 2.0):
            gs = grads(arm, act, jnp.asarray(q), jnp.asarray(inv_mass))
            for name, g in zip(INDICES, gs):
                fd = helpers.central_difference(
                    lambda x: getattr(ref.ime(ref.dynamics(rarm, x), a, lo, hi, inv_mass), name), q, 1e-7
                )
                helpers.assert_close(np.asarray(g), fd, 1e-5, err_msg=f"{name} at {q}, inv_mass {inv_mass}")


# ----------------------------------------------------------------- gradients


def _grad_case(n):
    rng = np.random.default_rng(200 + n)
    params = helpers.random_arm_params(rng, n)
    m = 3 if n == 2 else 4
    a = helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, "asymmetric")
    q = np.stack([helpers.random_regular_posture(rng, n) for _ in range(2)])
    return params, a, lo, hi, q, np.array([0.0, 1.5])  # the MFE path and a finite load


def _indices_fn(params, a, inv):
    """``(q (2, N), lengths (N,), bounds (2, M)) -> (2, 3)``: [w_v, w_m, w_r] at each of two postures."""

    def f(q, lengths, bounds):
        arm = jaxime.PlanarArm(lengths, *(jnp.asarray(params[k]) for k in ("masses", "com", "inertia", "gravity")))
        act = jaxime.Actuation(jnp.asarray(a), bounds[0], bounds[1])
        r = jaxime.extended_ime(arm, act, q, None, jnp.asarray(inv))
        return jnp.stack([r.w_v, r.w_m, r.w_r], -1)

    return f


@pytest.mark.parametrize("n", [2, 3])
def test_index_gradients_pass_check_grads(n):
    """w.r.t. postures, link lengths and actuator bounds, forward and reverse mode."""
    params, a, lo, hi, q, inv = _grad_case(n)
    args = (jnp.asarray(q), jnp.asarray(params["lengths"]), jnp.asarray(np.stack([lo, hi])))
    f = jax.jit(_indices_fn(params, a, inv))
    check_grads(f, args, order=1, modes=("fwd", "rev"), eps=1e-6, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("n", [2, 3])
def test_index_gradients_match_central_differences_of_the_reference(n):
    params, a, lo, hi, q, inv = _grad_case(n)
    bounds = np.stack([lo, hi])
    jq, jl, jb = jax.jit(jax.jacfwd(_indices_fn(params, a, inv), argnums=(0, 1, 2)))(
        jnp.asarray(q), jnp.asarray(params["lengths"]), jnp.asarray(bounds))

    def ref_indices(k, q_k=None, lengths=None, b=None):
        p = dict(params, lengths=params["lengths"] if lengths is None else lengths)
        b = bounds if b is None else b
        r = ref.ime(ref.dynamics(ref.Arm(**p), q[k] if q_k is None else q_k), a, b[0], b[1], inv[k])
        return np.array([r.w_v, r.w_m, r.w_r])

    for k in range(2):
        for i, name in enumerate(INDICES):
            fd_q = helpers.central_difference(lambda x: ref_indices(k, q_k=x)[i], q[k])
            fd_l = helpers.central_difference(lambda x: ref_indices(k, lengths=x)[i], params["lengths"])
            fd_b = helpers.central_difference(lambda x: ref_indices(k, b=x)[i], bounds)
            msg = f"{name}, inv_mass {inv[k]}"
            helpers.assert_close(np.asarray(jq)[k, i, k], fd_q, 1e-6, err_msg="d/dq " + msg)
            helpers.assert_close(np.asarray(jl)[k, i], fd_l, 1e-6, err_msg="d/dlengths " + msg)
            helpers.assert_close(np.asarray(jb)[k, i], fd_b, 1e-6, err_msg="d/dbounds " + msg)


# ------------------------------------------------- the paper's Section III


def _section_three():
    arm = jaxime.PlanarArm.paper_simulation()
    ext = jaxime.Actuation.biarticular()
    ignore = jaxime.Actuation.conventional((2 / 3, 2 / 3))
    independent = jaxime.Actuation.conventional((4 / 3, 4 / 3))
    q = jnp.asarray([[0.5, 1.5], [1.0, 1.0], [-0.3, 2.2], [0.8, 0.6], [2.0, -1.8]])
    return [jaxime.extended_ime(arm, a, q, None, 2.0) for a in (ext, ignore, independent)]  # Mp = 0.5 kg


def _major_axis(matrix):
    w, v = np.linalg.eigh(matrix)
    return v[:, 0]  # smallest eigenvalue of the matrix = longest semi-axis


def test_section_three_ellipse_ignoring_the_biarticular_actuator_lies_inside_the_extended_one():
    ext, ignore, _ = _section_three()
    np.testing.assert_array_equal(np.asarray(ext.bias), 0)  # qd = 0, horizontal plane
    for k in range(ext.matrix.shape[0]):
        # {x : x^T G_i x <= 1} inside {x : x^T G_e x <= 1}  <=>  G_i - G_e is positive semi-definite.
        diff = np.asarray(ignore.matrix[k]) - np.asarray(ext.matrix[k])
        assert np.min(np.linalg.eigvalsh(diff)) > 0
        assert float(ignore.w_v[k]) < float(ext.w_v[k])


def test_section_three_independent_joint_torque_ellipse_differs_in_direction_not_only_size():
    ext, _, independent = _section_three()
    for k in range(ext.matrix.shape[0]):
        u, v = _major_axis(np.asarray(ext.matrix[k])), _major_axis(np.asarray(independent.matrix[k]))
        angle = np.degrees(np.arccos(min(1.0, abs(u @ v))))
        assert angle > 5, (k, angle)
        # not a scalar multiple of each other
        ge, gi = np.asarray(ext.matrix[k]), np.asarray(independent.matrix[k])
        ratio = gi / ge
        assert np.ptp(ratio) > 1e-2 * np.max(np.abs(ratio))
        assert abs(float(ext.w_r[k]) - float(independent.w_r[k])) > 1e-3
