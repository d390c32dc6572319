"""The extended IME and its indices against the numpy float64 reference.

Covers both spaces (force, acceleration), both weightings, square 2-link arms and
redundant 3-link arms, symmetric and asymmetric limits, the held end point
(``inv_mass = 0``) and the DME ends and the continuity between them, batching and
dtypes, singular postures, gradients (the held end point's derivative in ``inv_mass``
included), ``ellipse_support`` and the paper's Section III claim.

The references (``tests/reference.py``, which imports nothing from jaxime): for a square
arm the SVD of ``c P Q`` with ``F_bias = -Q^-1 b`` (``reference.ime``); for a redundant arm
(MATH.md, "Corrected: redundant arms") the exact slice of the torque ellipse by
``tau = Q F + b`` with the whole bias torque ``b``, by least squares
(``reference.ellipse``): centre ``F0``, matrix ``K / (1 - r^2)``, ``holding = r^2``, empty
when ``r^2 >= 1``; its ``bias`` is the force whose torque comes nearest to zero in the
ellipse's metric (``reference.slice_bias``). A redundant arm spends torque holding itself
up, so its cases have limits large enough to hold the posture (asserted), except where
the empty ellipse is the subject; ``test_redundant.py`` covers the two readings at large.
"""

import functools

import helpers
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref
from jax.test_util import check_grads

import jaxime

# One load per posture of a batch of 4 (the held end point and finite loads together), so
# that each function compiles once per shape.
INV_MASSES = np.array([0.0, 0.3, 2.0, 10.0])
MASSES = np.array([0.0, 0.3, 2.0, 10.0])  # acceleration space: the DME and finite loads
INDICES = ("w_v", "w_m", "w_r")
FIELDS = ("matrix", "shape_matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r", "c_omp", "holding")


def _arm(rng, n, gravity=True):
    params = helpers.random_arm_params(rng, n, gravity)
    return params, jaxime.PlanarArm.create(**params), ref.Arm(**params)


def _actuation(rng, n, m, kind, scale=None):
    """A random actuation; a redundant arm's limits are 10 times larger, so that it can hold itself."""
    a = np.eye(n) if n == m else helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, kind)
    scale = (1.0 if n == 2 else 10.0) if scale is None else scale
    lo, hi = lo * scale, hi * scale
    return a, lo, hi, jaxime.Actuation.create(a, lower=lo, upper=hi)


def _rest(q):
    """Zero joint velocities: the same compiled program as a moving arm's (``qd=None`` is another)."""
    return jnp.zeros(np.shape(q))


def _postures(rng, n, k=4):
    q = np.stack([helpers.random_regular_posture(rng, n) for _ in range(k)])
    return q, rng.normal(size=(k, n)) * (1.5 if n == 2 else 0.3)


def _want(dyn, a, lo, hi, load, space="force", weighting="min-norm", c=None, empty_ok=False):
    """The reference ellipse as a dict of the library's field names (see the module docstring)."""
    n = dyn.J.shape[1]
    if n == 2:
        w = (ref.ime if space == "force" else ref.ime_acceleration)(dyn, a, lo, hi, load, weighting, c=c)
        out = {f: getattr(w, f) for f in ("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r", "c_omp")}
        return dict(out, shape_matrix=np.linalg.inv(w.matrix), holding=0.0, empty=False)
    e = ref.ellipse(dyn, a, lo, hi, load, space, weighting=weighting, c=c)
    assert empty_ok or not e.empty, "the case cannot hold its posture: choose larger limits"
    qm, b = ref.task_map(dyn, load, space)
    out = {
        f: getattr(e, f)
        for f in ("matrix", "shape_matrix", "center", "sigma", "w_v", "w_m", "w_r", "c_omp", "holding", "empty")
    }
    return dict(out, bias=ref.slice_bias(qm, b, a, lo, hi, weighting, c=e.c_omp))


def _compare(got, want, k, rtol=1e-9, fields=FIELDS):
    assert not bool(np.asarray(got.empty)[k]), f"empty at posture {k}"
    for f in fields:
        helpers.assert_close(
            np.asarray(getattr(got, f))[k],
            want[f],
            rtol,
            atol=1e-12 if f == "holding" else 0.0,
            err_msg=f"{f} at posture {k}",
        )


# ------------------------------------------------------- against the reference

# The paper weighting changes only the torque ellipse's weight E, which every path then uses alike.
FORCE_CASES = [(2, 2, "min-norm"), (2, 3, "min-norm"), (2, 3, "paper"), (2, 4, "min-norm"), (3, 4, "min-norm")]


@pytest.mark.parametrize("kind", ["symmetric", "asymmetric"])
@pytest.mark.parametrize("n,m,weighting", FORCE_CASES, ids=[f"{n}x{m}-{w}" for n, m, w in FORCE_CASES])
def test_force_space_ime_matches_reference(n, m, weighting, kind, rng):
    """Under gravity and moving, held and with finite loads."""
    _, arm, rarm = _arm(rng, n)
    a, lo, hi, act = _actuation(rng, n, m, kind)
    q, qd = _postures(rng, n)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES), weighting=weighting)
    assert got.w_m.shape == (4,)
    for k, inv_mass in enumerate(INV_MASSES):
        _compare(got, _want(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, inv_mass, weighting=weighting), k)


@pytest.mark.parametrize("kind", ["symmetric", "asymmetric"])
@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_ime_matches_reference(n, m, kind, rng):
    _, arm, rarm = _arm(rng, n)
    a, lo, hi, act = _actuation(rng, n, m, kind)
    q, qd = _postures(rng, n)
    got = jaxime.extended_ime_acceleration(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(MASSES))
    for k, mass in enumerate(MASSES):
        _compare(got, _want(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, mass, "acceleration"), k)


def test_ime_from_dynamics_accepts_any_source_of_dynamics(rng):
    """``extended_ime_from_dynamics`` with dynamics computed by the reference (another source);
    ``test_redundant.py`` takes redundant arms through it."""
    _, _, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "asymmetric")
    q, qd = _postures(rng, 2)
    ds = [ref.dynamics(rarm, q[k], qd[k]) for k in range(4)]
    fields = ("J", "jdqd", "M", "h", "gravity")
    dyn = jaxime.Dynamics(*(jnp.asarray(np.stack([getattr(d, f) for d in ds])) for f in fields))
    got = jaxime.extended_ime_from_dynamics(dyn, act, jnp.asarray(INV_MASSES))
    for k in range(4):
        _compare(got, _want(ds[k], a, lo, hi, INV_MASSES[k]), k)
    got = jaxime.extended_ime_acceleration_from_dynamics(dyn, act, jnp.asarray(MASSES))
    for k in range(4):
        _compare(got, _want(ds[k], a, lo, hi, MASSES[k], "acceleration"), k)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_indices_are_the_ellipse_geometry(n, m, rng):
    """w_m is the shortest semi-axis, w_v the product of the semi-axes, w_r their ratio, of ``matrix``;
    ``shape_matrix`` is its inverse and ``sigma`` the square roots of its eigenvalues."""
    _, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    for k in range(4):
        matrix = np.asarray(got.matrix)[k]
        lam = np.linalg.eigvalsh(matrix)  # 1 / semi-axis^2, ascending
        axes = 1 / np.sqrt(lam)  # descending
        np.testing.assert_allclose(float(got.w_m[k]), axes[-1], rtol=1e-9)
        np.testing.assert_allclose(float(got.w_v[k]), np.prod(axes), rtol=1e-9)
        np.testing.assert_allclose(float(got.w_r[k]), axes[-1] / axes[0], rtol=1e-9)
        np.testing.assert_allclose(np.asarray(got.sigma)[k], np.sqrt(lam[::-1]), rtol=1e-9)
        helpers.assert_close(np.asarray(got.shape_matrix)[k] @ matrix, np.eye(2), 1e-9, atol=1e-9)


# ------------------------------------------------------------ the two ends


def test_inv_mass_zero_is_the_manipulating_force_ellipse(rng):
    """MFE: ``Q = J^T``, matrix ``J E J^T`` (eq. 16), whatever the velocity and gravity."""
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "symmetric")
    q, qd = _postures(rng, 2)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    p = ref.p_matrix(a, lo, hi)
    e = ref.c_omp(a, lo, hi) ** 2 * p.T @ p
    for k in range(4):
        j = ref.jacobian(rarm, q[k])
        helpers.assert_close(got.matrix[k], j @ e @ j.T, 1e-10)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_at_mass_zero_is_the_dynamic_manipulability_ellipse(n, m, rng):
    """DME: ``R = M J^+``, matrix ``(M J^+)^T E (M J^+)`` (eq. 17), over ``1 - r^2`` for a redundant arm."""
    _, arm, rarm = _arm(rng, n)
    a, lo, hi, act = _actuation(rng, n, m, "symmetric")
    q, qd = _postures(rng, n)
    got = jaxime.extended_ime_acceleration(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    p = ref.p_matrix(a, lo, hi)
    e = ref.c_omp(a, lo, hi) ** 2 * p.T @ p
    for k in range(4):
        d = ref.dynamics(rarm, q[k], qd[k])
        r = d.M @ np.linalg.pinv(d.J)
        level = 1 - _want(d, a, lo, hi, 0.0, "acceleration")["holding"]
        helpers.assert_close(got.matrix[k], r.T @ e @ r / level, 1e-10)
        if n == 2:  # at mass 0 the bias is the arm's own free acceleration, J M^-1 (-h) + Jd qd
            helpers.assert_close(got.bias[k], d.J @ np.linalg.solve(d.M, -d.h) + d.jdqd, 1e-10)


_CONTINUITY_FIELDS = ("matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r")


def _first_order(got):
    for f in _CONTINUITY_FIELDS:
        x = np.asarray(getattr(got, f))
        err = [np.max(np.abs(x[i] - x[0])) / np.max(np.abs(x[0])) for i in (1, 2, 3)]
        assert err[0] < 1e-3 and err[1] < 1e-5 and err[2] < 1e-7, (f, err)
        assert err[1] < err[0] / 30, (f, err)  # first order in the load


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_force_space_approaches_mfe_as_inv_mass_goes_to_zero(n, m, rng):
    """Without gravity in the task plane (with it, a heavy load falls: see below)."""
    _, arm, _ = _arm(rng, n, gravity=False)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n, 1)
    eps = jnp.asarray([0.0, 1e-5, 1e-7, 1e-9])
    got = jaxime.extended_ime(arm, act, jnp.asarray(np.repeat(q, 4, 0)), jnp.asarray(np.repeat(qd, 4, 0)), eps)
    _first_order(got)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_approaches_dme_as_mass_goes_to_zero(n, m, rng):
    """Under gravity: ``mass J^T gravity`` vanishes with the mass, so the DME end is continuous."""
    _, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n, 1)
    eps = jnp.asarray([0.0, 1e-5, 1e-7, 1e-9])
    got = jaxime.extended_ime_acceleration(
        arm, act, jnp.asarray(np.repeat(q, 4, 0)), jnp.asarray(np.repeat(qd, 4, 0)), eps
    )
    _first_order(got)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_acceleration_space_is_force_space_through_xdd_equals_F_over_mass_plus_gravity(n, m, rng):
    """At load mass m > 0: ``R = m Q`` and the same bias torque, so matrix_a = m^2 matrix_F,
    centre_a = gravity + centre_F / m, and the same holding torque."""
    params, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "asymmetric")
    q, qd = _postures(rng, n)
    mass = np.array([0.2, 1.0, 7.0, 0.05])
    f = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(1 / mass))
    a = jaxime.extended_ime_acceleration(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(mass))
    g = params["gravity"]
    assert not np.any(f.empty)
    for k, mk in enumerate(mass):
        helpers.assert_close(a.matrix[k], mk**2 * np.asarray(f.matrix[k]), 1e-9)
        helpers.assert_close(a.center[k], g + np.asarray(f.center[k]) / mk, 1e-9)
        helpers.assert_close(a.bias[k], g + np.asarray(f.bias[k]) / mk, 1e-9)
        helpers.assert_close(a.sigma[k], mk * np.asarray(f.sigma[k]), 1e-9)
        helpers.assert_close(a.w_v[k], float(f.w_v[k]) / mk**2, 1e-9)
        helpers.assert_close(a.w_m[k], float(f.w_m[k]) / mk, 1e-9)
        helpers.assert_close(a.w_r[k], float(f.w_r[k]), 1e-9)
        helpers.assert_close(a.holding[k], float(f.holding[k]), 1e-9, atol=1e-12)


def test_conventional_ime_is_the_case_A_equals_identity(rng):
    """Kurazume's IME, eq. (7): matrix ``Q^T L^-2 Q`` and c_omp = 1."""
    _, arm, rarm = _arm(rng, 2)
    lim = rng.uniform(0.3, 2.0, 2)
    act = jaxime.Actuation.conventional(lim)
    q, qd = _postures(rng, 2)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    np.testing.assert_allclose(np.asarray(got.c_omp), 1.0, rtol=1e-12)
    for k, inv_mass in enumerate(INV_MASSES):
        qm = ref.q_matrix(ref.dynamics(rarm, q[k], qd[k]), inv_mass)
        helpers.assert_close(got.matrix[k], qm.T @ np.diag(lim**-2) @ qm, 1e-9)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_symmetric_limits_center_the_ellipse_on_the_bias(n, m, rng):
    """The zonotope's centre is zero torque: the centre and the bias are one point (for a redundant
    arm, the force whose torque is nearest zero)."""
    _, arm, _ = _arm(rng, n)
    _, _, _, act = _actuation(rng, n, m, "symmetric")
    q, qd = _postures(rng, n)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    helpers.assert_close(got.center, got.bias, 1e-12)


def test_bias_is_zero_at_rest_in_a_horizontal_plane(rng):
    """The paper's Section III: qd = 0 and no gravity make F_bias vanish."""
    _, arm, _ = _arm(rng, 2, gravity=False)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    q, _ = _postures(rng, 2)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.asarray(INV_MASSES))
    np.testing.assert_array_equal(np.asarray(got.bias), 0)


def test_force_is_the_torque_map_inverse_plus_bias(rng):
    """Eq. (30) for a square arm: a torque tau gives ``F = Q^-1 tau + F_bias``; check it through the dynamics.

    Apply tau, solve the coupled arm + load equations for qdd directly, and
    compare ``Mp (xdd - gravity)`` with the library's bias, and the ellipse's
    quadratic form with the normalised torque's norm.
    """
    params, arm, rarm = _arm(rng, 2)
    lo, hi = -np.ones(3), np.ones(3)
    a = np.array([[1.0, 0, 1], [0, 1, 1]])
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    q, qd = _postures(rng, 2)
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
        dF = force - np.asarray(got.center[k])
        np.testing.assert_allclose(dF @ np.asarray(got.matrix[k]) @ dF, c**2 * np.sum((p @ tau) ** 2), rtol=1e-9)


def test_mfe_bias_under_gravity_is_the_static_force_sensor_reading(rng):
    """inv_mass = 0 is an immovable load: the end point is held (``xdd = 0``), so at rest
    ``tau = G + J^T F`` and the force at zero torque is ``-J^-T G``."""
    params, arm, rarm = _arm(rng, 2)
    q, _ = _postures(rng, 2)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), None, jnp.zeros(4))
    for k in range(4):
        d = ref.dynamics(rarm, q[k])
        helpers.assert_close(got.bias[k], -np.linalg.solve(d.J.T, d.h), 1e-9)
        helpers.assert_close(got.center[k], -np.linalg.solve(d.J.T, d.h), 1e-9)


def test_a_heavy_finite_load_under_gravity_falls_and_drags_the_arm(rng):
    """The limit inv_mass -> 0 of a finite load differs from the held end point by
    ``-J^-T M J^-1 gravity`` (the load falls at gravity; the arm follows it)."""
    params, arm, rarm = _arm(rng, 2)
    q, _ = _postures(rng, 2)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    heavy = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.full(4, 1e-10))
    for k in range(4):
        d = ref.dynamics(rarm, q[k])
        falling = -np.linalg.solve(d.J.T, d.M @ np.linalg.solve(d.J, d.gravity) + d.h)
        helpers.assert_close(heavy.bias[k], falling, 1e-7)


def test_mfe_bias_is_the_force_sensor_reading_without_gravity(rng):
    """Horizontal plane (the paper's case): a held end point moving with qd, ``xdd = 0``."""
    params, arm, rarm = _arm(rng, 2, gravity=False)
    q, qd = _postures(rng, 2)
    act = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    for k in range(4):
        d = ref.dynamics(rarm, q[k], qd[k])
        # xdd = J qdd + Jd qd = 0 => qdd = -J^-1 Jd qd; tau = M qdd + h + J^T F = 0 at the bias force.
        qdd = -np.linalg.solve(d.J, d.jdqd)
        helpers.assert_close(got.bias[k], -np.linalg.solve(d.J.T, d.M @ qdd + d.h), 1e-9)


# ------------------------------------------------- a redundant arm holding itself


def test_redundant_arm_that_cannot_hold_itself_has_an_empty_ellipse(rng):
    """Small limits against gravity: ``r^2 >= 1`` at some postures of the batch. There the ellipse
    is flagged ``empty`` with ``w_v = w_m = w_r = 0`` and no NaN; ``holding`` is ``r^2`` everywhere."""
    _, arm, rarm = _arm(rng, 3)
    a, lo, hi, act = _actuation(rng, 3, 4, "asymmetric", scale=1.5)
    q, qd = _postures(rng, 3)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    wants = [_want(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, INV_MASSES[k], empty_ok=True) for k in range(4)]
    assert {w["empty"] for w in wants} == {True, False}, [w["holding"] for w in wants]
    for f in ("matrix", "shape_matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r", "holding", "c_omp"):
        assert not np.any(np.isnan(np.asarray(getattr(got, f)))), f
    for k, want in enumerate(wants):
        helpers.assert_close(got.holding[k], want["holding"], 1e-9)
        assert bool(got.empty[k]) == want["empty"]
        if want["empty"]:
            assert (float(got.w_v[k]), float(got.w_m[k]), float(got.w_r[k])) == (0.0, 0.0, 0.0)
        else:
            _compare(got, want, k)


# ---------------------------------------------------------- batch and dtype


def _check_batch(got, batch, want):
    assert got.matrix.shape == got.shape_matrix.shape == batch + (2, 2)
    assert got.center.shape == got.bias.shape == got.sigma.shape == batch + (2,)
    for f in ("w_v", "w_m", "w_r", "c_omp", "holding", "empty"):
        assert getattr(got, f).shape == batch, f
    for idx in np.ndindex(batch):
        for f in FIELDS:
            helpers.assert_close(np.asarray(getattr(got, f))[idx], want(idx)[f], 1e-9, err_msg=f"{f} at {idx}")


def test_batch_shapes_are_the_posture_batch_broadcast_with_the_loads(rng):
    """Postures ``(4,)`` against loads ``(3, 1)``: the batch ``(3, 4)``, every field shaped by it."""
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "asymmetric")
    q, qd = _postures(rng, 2)
    loads = np.array([0.0, 0.5, 4.0])[:, None]
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(loads))
    _check_batch(got, (3, 4), lambda idx: _want(ref.dynamics(rarm, q[idx[1]], qd[idx[1]]), a, lo, hi, loads[idx[0], 0]))


def test_loads_broadcast_against_a_posture_batch_with_more_axes(rng):
    """Postures ``(3, 1, 2)`` against loads ``(4,)``: the batch ``(3, 4)``, as ``force_polytope`` gives."""
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "asymmetric")
    q, qd = rng.uniform(0.3, 2.5, (3, 1, 2)), rng.normal(size=(3, 1, 2))
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    _check_batch(
        got, (3, 4), lambda idx: _want(ref.dynamics(rarm, q[idx[0], 0], qd[idx[0], 0]), a, lo, hi, INV_MASSES[idx[1]])
    )


def test_one_posture_broadcasts_against_a_batch_of_loads(rng):
    _, arm, rarm = _arm(rng, 2)
    a, lo, hi, act = _actuation(rng, 2, 3, "symmetric")
    q = helpers.random_regular_posture(rng, 2)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.asarray(INV_MASSES))
    assert got.w_m.shape == (4,) and got.matrix.shape == (4, 2, 2)
    for k, inv_mass in enumerate(INV_MASSES):
        _compare(got, _want(ref.dynamics(rarm, q), a, lo, hi, inv_mass), k)


def test_posture_dependent_alignment_batches_with_the_postures(rng):
    """An Actuation with a leading batch axis (e.g. moment arms that vary with q)."""
    _, arm, rarm = _arm(rng, 2)
    q, qd = _postures(rng, 2)
    alis = [helpers.random_alignment(rng, 2, 3) for _ in range(4)]
    lo, hi = helpers.random_limits(rng, 3, "asymmetric")
    lower, upper = jnp.asarray(np.tile(lo, (4, 1))), jnp.asarray(np.tile(hi, (4, 1)))
    act = jaxime.Actuation(jnp.asarray(np.stack(alis)), lower, upper)
    got = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    for k in range(4):
        _compare(got, _want(ref.dynamics(rarm, q[k], qd[k]), alis[k], lo, hi, INV_MASSES[k]), k)


@pytest.mark.parametrize("space", ["force", "acceleration"])
def test_float32_inputs_give_float32_outputs(space, rng):
    params = helpers.random_arm_params(rng, 2)
    arm = jaxime.PlanarArm.create(**{k: np.asarray(v, np.float32) for k, v in params.items()})
    assert arm.lengths.dtype == jnp.float32
    lim32 = np.array([0.5, 0.7, 0.9], np.float32)
    act = jaxime.Actuation.create(np.array([[1, 0, 1], [0, 1, 1]], np.float32), lim32)
    assert act.alignment.dtype == jnp.float32
    q = jnp.asarray(rng.uniform(0.3, 2.5, (4, 2)), jnp.float32)
    qd = jnp.asarray(rng.normal(size=(4, 2)), jnp.float32)
    fn = jaxime.extended_ime if space == "force" else jaxime.extended_ime_acceleration
    got = fn(arm, act, q, qd, jnp.asarray(INV_MASSES, jnp.float32))
    for f in ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r", "holding"):
        assert getattr(got, f).dtype == jnp.float32, f
    rarm = ref.Arm(**{k: np.asarray(v, np.float32).astype(float) for k, v in params.items()})
    lim = lim32.astype(float)
    for k in range(4):
        d = ref.dynamics(rarm, np.asarray(q[k], float), np.asarray(qd[k], float))
        load = float(np.float32(INV_MASSES[k]))
        want = _want(d, np.array([[1.0, 0, 1], [0, 1, 1]]), -lim, lim, load, space)
        for f in ("matrix", "center", "sigma", "w_v", "w_m", "w_r"):
            # float32 throughout: a few hundred eps of the largest entry
            helpers.assert_close(np.asarray(getattr(got, f))[k], want[f], 1e-5, err_msg=f)


def test_arm_functions_keep_float32(rng):
    params = helpers.random_arm_params(rng, 3)
    arm = jaxime.PlanarArm.create(**params, dtype=jnp.float32)
    q = jnp.asarray(rng.normal(size=3), jnp.float32)
    dyn = jaxime.dynamics(arm, q, q)
    for x in (
        dyn.jacobian,
        dyn.jdot_qd,
        dyn.mass_matrix,
        dyn.bias,
        dyn.gravity,
        jaxime.planar.forward_kinematics(arm, q),
    ):
        assert x.dtype == jnp.float32


# ------------------------------------------------------------------ ellipse_support


def test_ellipse_support_is_the_center_plus_the_semi_axis_along_the_direction(rng):
    """``ellipse_support(ime, d) = d . center + sqrt(d^T S d)`` of the reference ellipse; ``-inf`` where
    empty; directions ``(D, 1, 2)`` broadcast against the batch ``(4,)``."""
    d = ref.unit_directions(24)
    empties = 0
    for n, m, scale in ((2, 3, None), (3, 4, None), (3, 4, 1.0)):
        _, arm, rarm = _arm(rng, n)
        a, lo, hi, act = _actuation(rng, n, m, "asymmetric", scale)
        q, qd = _postures(rng, n)
        ime = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
        got = np.asarray(jax.jit(jaxime.ellipse_support)(ime, jnp.asarray(d[:, None, :])))
        assert got.shape == (24, 4)
        for k in range(4):
            want = ref.ellipse(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, INV_MASSES[k])
            if want.empty:
                np.testing.assert_array_equal(got[:, k], -np.inf)
                empties += 1
            else:
                helpers.assert_close(got[:, k], want.support(d), 1e-9)
    assert empties > 0


def test_ellipse_support_of_an_unbounded_ellipse_is_infinite_except_across_it():
    """The held end point at a stretched arm: the ellipse is a strip along the arm, ``J E J^T``
    singular; across it (perpendicular to the last link) the support is the strip's half-width
    ``1 / sqrt(p^T J E J^T p)``, along any other direction ``inf``. At rest without gravity and with
    symmetric bounds the centre is 0."""
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)
    q = np.array([[0.7, 0.0], [-1.1, np.pi], [2.0, 0.0], [0.3, -np.pi]])
    ime = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.zeros(4))
    rarm = ref.Arm(np.ones(2), np.array([1.0, 0.5]), np.full(2, 0.5), np.array([1.0, 0.5]) / 12, np.zeros(2))
    e, _, _ = ref.torque_ellipse_weight(np.array([[1.0, 0, 1], [0, 1, 1]]), -np.full(3, 2 / 3), np.full(3, 2 / 3))
    for k in range(4):
        p, along = ref.perp(ref.e(q[k].sum())), ref.e(q[k].sum())
        j = ref.jacobian(rarm, q[k])
        sup = np.asarray(
            jaxime.ellipse_support(
                jax.tree_util.tree_map(lambda x: x[k], ime),
                jnp.asarray(np.stack([p, -p, along, (p + along) / np.sqrt(2)])),
            )
        )
        helpers.assert_close(sup[:2], np.full(2, 1 / np.sqrt(p @ j @ e @ j.T @ p)), 1e-9)
        np.testing.assert_array_equal(sup[2:], np.inf)


# ------------------------------------------------------------------ singular

# 2-link: q2 = 0 (stretched) and +-pi (folded); 3-link: every link collinear (stretched, folded back).
SINGULAR = {
    2: np.array([[0.7, 0.0], [-1.1, np.pi], [2.0, 0.0], [0.3, -np.pi]]),
    3: np.array([[0.4, 0.0, 0.0], [1.2, np.pi, 0.0], [-0.5, 0.0, np.pi], [2.0, np.pi, np.pi]]),
}


@functools.cache
def _singular_case(n, gravity=True):
    rng = np.random.default_rng(100 + n)
    params = helpers.random_arm_params(rng, n, gravity)
    m = 3 if n == 2 else 4
    a = helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, "asymmetric")
    if n == 3:  # limits that hold the arm up near its singular postures
        lo, hi = 30 * lo, 30 * hi
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    return params, jaxime.PlanarArm.create(**params), ref.Arm(**params), a, lo, hi, act


def _no_nan(res):
    for f in ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r", "holding"):
        assert not np.any(np.isnan(np.asarray(getattr(res, f)))), f


@pytest.mark.parametrize("n", [2, 3])
def test_singular_posture_with_a_finite_load_gives_zero_indices(n):
    """Q blows up through J^+: sigma_1 = inf and w_v = w_m = w_r = 0 exactly (MATH.md), in both spaces."""
    _, arm, _, _, _, _, act = _singular_case(n)
    qs = jnp.asarray(SINGULAR[n])
    qd = jnp.asarray(np.random.default_rng(5).normal(size=SINGULAR[n].shape) * 0.3)
    for res in (
        jaxime.extended_ime(arm, act, qs, qd, jnp.asarray([2.0, 0.01, 1e-6, 50.0])),
        jaxime.extended_ime_acceleration(arm, act, qs, qd, jnp.asarray([0.0, 3.0, 1e-6, 50.0])),
    ):
        _no_nan(res)
        for f in INDICES:
            np.testing.assert_array_equal(np.asarray(getattr(res, f)), 0.0, err_msg=f)
        np.testing.assert_array_equal(np.asarray(res.sigma)[:, 0], np.inf)


def test_singular_redundant_posture_in_the_dynamic_reading_gives_a_flat_ellipse():
    """``B = J M^-1`` loses rank with ``J``: with a finite load (and for the DME) the image of the torque
    ellipse is a segment, so ``w_v = w_m = w_r = 0`` and ``sigma_1 = inf`` exactly, not round-off."""
    _, arm, _, _, _, _, act = _singular_case(3)
    qs = jnp.asarray(SINGULAR[3])
    qd = jnp.asarray(np.random.default_rng(6).normal(size=SINGULAR[3].shape) * 0.3)
    for res in (
        jaxime.extended_ime(arm, act, qs, qd, jnp.asarray([2.0, 0.01, 1e-6, 50.0]), redundancy="dynamic"),
        jaxime.extended_ime_acceleration(arm, act, qs, qd, jnp.asarray([0.0, 3.0, 1e-6, 50.0]), redundancy="dynamic"),
    ):
        _no_nan(res)
        for f in INDICES:
            np.testing.assert_array_equal(np.asarray(getattr(res, f)), 0.0, err_msg=f)
        np.testing.assert_array_equal(np.asarray(res.sigma)[:, 0], np.inf)
    # 1e-4 rad away the ellipse is thin but not flat: the limit is approached, not imposed.
    near = jaxime.extended_ime(arm, act, qs + 1e-4, qd, 2.0, redundancy="dynamic")
    assert np.all(np.asarray(near.w_m) > 0) and np.all(
        np.asarray(near.w_m)
        < 1e-2 * np.asarray(jaxime.extended_ime(arm, act, qs + 0.5, qd, 2.0, redundancy="dynamic").w_m)
    )


def test_singular_square_posture_of_the_mfe_is_the_slice_by_the_torque_line():
    """inv_mass = 0 at a stretched or folded 2-link arm: ``J^T`` has rank 1, the torques the arm can put
    into the task form a line, and the ellipse is the exact slice of the torque ellipse by it
    (``holding = r^2``), unbounded along the arm: ``w_v = inf``, ``w_r = 0``, ``sigma_m = 0`` and
    ``w_m = sqrt(1 - r^2) / sigma_1`` with ``sigma_1`` that of ``c P J^T``; empty where ``r^2 >= 1``. (The
    slice is exact at the posture; the index from nearby postures, whose widest part runs off to
    infinity, is ``1 / sigma_1``.)"""
    params, arm, rarm, a, lo, hi, act = _singular_case(2)
    qs = SINGULAR[2]
    qd = 0.1 * np.random.default_rng(6).normal(size=qs.shape)
    res = jaxime.extended_ime(arm, act, jnp.asarray(qs), jnp.asarray(qd), jnp.zeros(4))
    _no_nan(res)
    for k, q in enumerate(qs):
        dyn = ref.dynamics(rarm, q, qd[k])
        want = ref.slice_ellipse(dyn.J.T, ref.bias_torque(dyn, 0.0), a, lo, hi)
        helpers.assert_close(res.holding[k], want.holding, 1e-9, atol=1e-12)
        assert bool(res.empty[k]) == want.empty
        if want.empty:
            assert res.w_v[k] == res.w_m[k] == res.w_r[k] == 0.0
            continue
        assert res.w_v[k] == np.inf and res.w_r[k] == 0.0 and res.sigma[k, -1] == 0.0
        sigma1 = ref.ime(ref.dynamics(rarm, q), a, lo, hi, 0.0).sigma[0]
        helpers.assert_close(res.sigma[k, 0], sigma1 / np.sqrt(1 - want.holding), 1e-9)
        helpers.assert_close(res.w_m[k], np.sqrt(1 - want.holding) / sigma1, 1e-9)
        p = ref.perp(ref.e(q.sum()))
        helpers.assert_close(p @ np.asarray(res.center[k]), p @ want.center, 1e-9, atol=1e-12)


def test_singular_redundant_posture_of_the_mfe_is_the_slice_by_the_torque_line():
    """A redundant arm held at a posture with every link collinear: ``J^T`` has rank 1, so the torques
    ``J^T F + b`` form a line, not a plane, and the ellipse is the slice of the torque ellipse by it,
    unbounded along the arm: ``w_v = inf``, ``w_r = 0``, ``holding`` the line's ``r^2`` (larger than
    the nearby planes': the ellipse is not continuous here) and ``w_m = sqrt((1 - r^2) / lambda_max)``
    with ``lambda_max`` the nonzero eigenvalue of ``J E J^T``."""
    params, arm, rarm, a, lo, hi, act = _singular_case(3)
    qs = SINGULAR[3]
    res = jaxime.extended_ime(arm, act, jnp.asarray(qs), _rest(qs), jnp.zeros(4))
    _no_nan(res)
    e, _, _ = ref.torque_ellipse_weight(a, lo, hi)
    for k, q in enumerate(qs):
        dyn = ref.dynamics(rarm, q)
        qm, b = ref.task_map(dyn, 0.0)
        w = np.linalg.cholesky(e).T  # r^2 by least squares, which copes with the rank-1 Q
        d = b - ref.torque_center(a, lo, hi)
        x0 = np.linalg.lstsq(w @ qm, -w @ d, rcond=None)[0]
        r2 = float(np.sum((w @ (qm @ x0 + d)) ** 2))
        helpers.assert_close(res.holding[k], r2, 1e-9)
        assert r2 < 1 and float(res.w_v[k]) == np.inf and float(res.w_r[k]) == 0.0
        lam = np.linalg.eigvalsh(qm.T @ e @ qm)[-1]
        helpers.assert_close(res.w_m[k], np.sqrt((1 - r2) / lam), 1e-9)


def test_singular_square_arm_finite_load_sigma_m_is_its_limit():
    """For N = m, sigma_m stays finite at the singular posture and equals the limit from either side."""
    _, arm, rarm, a, lo, hi, act = _singular_case(2)
    inv = np.array([2.0, 2.0, 0.5, 0.5])
    res = jaxime.extended_ime(arm, act, jnp.asarray(SINGULAR[2]), _rest(SINGULAR[2]), jnp.asarray(inv))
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


NEAR = [
    pytest.param(2, 1e-6, id="2link-1e-6"),
    pytest.param(2, 1e-3, id="2link-1e-3"),
    pytest.param(3, 1e-2, id="3link-1e-2"),
    pytest.param(3, 1e-3, id="3link-1e-3"),
    pytest.param(3, 1e-6, id="3link-1e-6"),
]


@pytest.mark.parametrize("n,delta", NEAR)
def test_near_singular_postures_match_the_reference(n, delta):
    """1e-9 relative at 1e-3 from the singularity and beyond; at 1e-6, 1e-6 relative.

    The reference (SVD-based pinv and singular values, SVD least squares) is accurate to
    about eps / delta there; a Gram-matrix determinant loses eps / delta^2.
    """
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    qs = _near(n, delta)
    inv = np.array([0.0, 2.0, 0.0, 2.0])
    res = jaxime.extended_ime(arm, act, jnp.asarray(qs), _rest(qs), jnp.asarray(inv))
    _no_nan(res)
    tol = 1e-9 if delta >= 1e-3 else 1e-6
    for k, q in enumerate(qs):
        want = _want(ref.dynamics(rarm, q), a, lo, hi, inv[k])
        for f in INDICES + ("holding",):
            msg = f"{f} at {q}, inv_mass {inv[k]}"
            helpers.assert_close(
                np.asarray(getattr(res, f))[k], want[f], tol, atol=1e-12 if f == "holding" else 0.0, err_msg=msg
            )


def test_redundant_arm_is_not_declared_singular_1e7_rad_away():
    """3 links, 1e-7 rad from stretched or folded: J has full rank (sigma_min ~ 1e-7 |J|), so the
    indices are finite and nonzero, and they agree with the reference to its accuracy (SVD least
    squares: eps / 1e-7 ~ 2e-9), so to 1e-8.

    A rank cut-off on det(J J^T) ~ sigma_min^2 at eps scale treats |q| < ~3e-7 as exactly singular.
    """
    params, arm, rarm, a, lo, hi, act = _singular_case(3)
    q = np.array([[0.4, 1e-7, 2e-7], [0.4, -1e-7, -2e-7], [1.2, np.pi + 1e-7, 0.0], [1.2, np.pi - 1e-7, 0.0]])
    inv = np.array([0.0, 2.0, 2.0, 0.0])
    res = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.asarray(inv))
    for k in range(4):
        want = _want(ref.dynamics(rarm, q[k]), a, lo, hi, inv[k])
        for f in INDICES:
            got = float(getattr(res, f)[k])
            assert np.isfinite(got) and got > 0, (f, q[k], inv[k], got, want[f])
            np.testing.assert_allclose(got, want[f], rtol=1e-8, err_msg=f"{f} at {q[k]}, inv_mass {inv[k]}")


# ----------------------------------------------------------------- gradients


@functools.cache
def _index_jacobian(n, m):
    """Derivatives of the indices for a batch of 4 postures, velocities and loads of an arm whose
    other parameters are given, one compilation per shape (compiling is what costs), shared by the
    gradient tests and the held end point's derivative below.

    2 links: reverse mode in ``(q, inv_mass)`` of ``[w_v, w_m, w_r]``, each index its own
    ``jax.grad`` (as a user would; a stacked output would carry the held end point's ``w_v = inf``
    into the other rows' cotangents); forward mode in the lengths and bounds is ``check_grads``'.
    3 links: forward mode in ``(q, lengths, bounds, inv_mass)`` of ``[w_v, w_m, w_r, holding]``
    (the reverse pass compiles three times longer).
    """

    def indices(q, qd, lengths, bounds, inv_mass, alignment, params):
        arm = jaxime.PlanarArm(lengths, *params)
        act = jaxime.Actuation(alignment, bounds[0], bounds[1])
        r = jaxime.extended_ime(arm, act, q, qd, inv_mass)
        return r.w_v, r.w_m, r.w_r, r.holding

    if n == 2:
        grads = [jax.grad(lambda *x, i=i: indices(*x)[i], argnums=(0, 4)) for i in range(3)]

        def jac(*args):
            out = [g(*args) for g in grads]
            return {"q": jnp.stack([o[0] for o in out]), "inv_mass": jnp.stack([o[1] for o in out])}

    else:
        fwd = jax.jacfwd(lambda *x: jnp.stack(indices(*x)), argnums=(0, 2, 3, 4))

        def jac(*args):
            return dict(zip(("q", "lengths", "bounds", "inv_mass"), fwd(*args), strict=False))

    return jax.jit(jax.vmap(jac, in_axes=(0, 0, None, None, 0, None, None)))


def _jacobian_at(n, params, a, lo, hi, q, inv, qd=None):
    """``{"q": (4, F, N), "lengths": (4, F, N), "bounds": (4, F, 2, M), "inv_mass": (4, F)}`` (2 links:
    ``q`` and ``inv_mass`` only); ``F`` = 3 indices (and ``holding`` for 3 links)."""
    fn = _index_jacobian(n, a.shape[1])
    rest = tuple(jnp.asarray(params[k]) for k in ("masses", "com", "inertia", "gravity"))
    qd = np.zeros_like(q) if qd is None else qd
    out = fn(
        jnp.asarray(q),
        jnp.asarray(qd),
        jnp.asarray(params["lengths"]),
        jnp.asarray(np.stack([lo, hi])),
        jnp.asarray(inv),
        jnp.asarray(a),
        rest,
    )
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.mark.parametrize("n", [2, 3])
def test_gradients_are_finite_at_and_near_singular_postures(n):
    """Wherever an index is finite, so are its derivatives (in the posture and the load; for 3 links
    also in the lengths and the bounds)."""
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    checked = 0
    for delta in (0.0, 1e-6, -1e-6, 1e-3, -1e-3):
        q = SINGULAR[n].copy()
        q[:, 1:] += delta
        for inv_mass in (0.0, 2.0):
            inv = np.full(4, inv_mass)
            res = jaxime.extended_ime(arm, act, jnp.asarray(q), _rest(q), jnp.asarray(inv))
            jac = _jacobian_at(n, params, a, lo, hi, q, inv)
            for i, name in enumerate(INDICES):
                for k in range(4):
                    if np.isfinite(float(getattr(res, name)[k])):
                        for label, g in jac.items():
                            assert np.all(np.isfinite(g[k, i])), (name, label, q[k], inv_mass, g[k, i])
                        checked += 1
                    else:  # only w_v of the MFE at a singular posture is infinite
                        assert name == "w_v" and inv_mass == 0.0 and delta == 0.0, (name, q[k], inv_mass)
    assert checked >= 4 * 5 * 2 * 3 - 4


def test_w_m_gradient_at_the_singular_square_mfe_matches_finite_differences_along_the_slice():
    """At a singular held posture the measure is the slice by the torque line, which moves with ``q1``
    (the whole arm turning): its ``q1`` derivative matches central differences in ``q1`` alone, which stay
    on the singular set."""
    params, arm, rarm, a, lo, hi, act = _singular_case(2)
    jq = _jacobian_at(2, params, a, lo, hi, SINGULAR[2], np.zeros(4))["q"]
    for k, q in enumerate(SINGULAR[2]):

        def slice_w_m(x):
            dyn = ref.dynamics(rarm, x)
            return ref.slice_ellipse(dyn.J.T, ref.bias_torque(dyn, 0.0), a, lo, hi).w_m

        fd = helpers.central_difference(slice_w_m, q, 1e-6)
        helpers.assert_close(jq[k, 1][0], fd[0], 1e-6, atol=1e-9)
        assert np.all(np.isfinite(jq[k, 1]))


@pytest.mark.parametrize("n", [2, 3])
def test_gradients_near_singular_postures_match_finite_differences(n):
    """1e-3 from the singularity, against the reference's central differences (step 1e-7, 1e-6 for
    3 links, whose least-squares slice is noisier: its differences settle to ~1e-6 there).

    Beside 1e-5 relative, the differences' own rounding floor: 8 ulps of the value over the
    step, ``8 eps |f| / (2 h)`` (the ``q1`` derivative, exactly 0, comes out at one such ulp:
    5.6e-10 for the 2-link ``w_m``; the reference's rounding differs between CPUs).
    """
    params, arm, rarm, a, lo, hi, act = _singular_case(n)
    q = _near(n, 1e-3)
    h = 1e-7 if n == 2 else 1e-6
    for inv_mass in (0.0, 2.0):
        jq = _jacobian_at(n, params, a, lo, hi, q, np.full(4, inv_mass))["q"]
        for k in range(4):
            for i, name in enumerate(INDICES):
                f = lambda x: _want(ref.dynamics(rarm, x), a, lo, hi, inv_mass)[name]
                fd = helpers.central_difference(f, q[k], h)
                floor = 8 * np.finfo(float).eps * abs(f(q[k])) / (2 * h)
                helpers.assert_close(jq[k, i], fd, 1e-5, atol=floor, err_msg=f"{name} at {q[k]}, inv_mass {inv_mass}")


def _grad_case(n):
    rng = np.random.default_rng(200 + n)
    params = helpers.random_arm_params(rng, n)
    m = 3 if n == 2 else 4
    a = helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, "asymmetric")
    if n == 3:
        lo, hi = 10 * lo, 10 * hi
    q = np.stack([helpers.random_regular_posture(rng, n) for _ in range(4)])
    return params, a, lo, hi, q, np.array([0.0, 1.5, 0.0, 0.4])  # the MFE path and finite loads


def test_index_gradients_pass_check_grads():
    """Forward mode w.r.t. postures, link lengths and actuator bounds, 2 links, held and finite loads
    (reverse mode and 3 links: the reference's central differences below)."""
    params, a, lo, hi, q, inv = _grad_case(2)

    def f(q, lengths, bounds):
        arm = jaxime.PlanarArm(lengths, *(jnp.asarray(params[k]) for k in ("masses", "com", "inertia", "gravity")))
        r = jaxime.extended_ime(arm, jaxime.Actuation(jnp.asarray(a), bounds[0], bounds[1]), q, None, jnp.asarray(inv))
        return jnp.stack([r.w_v, r.w_m, r.w_r], -1)

    args = (jnp.asarray(q), jnp.asarray(params["lengths"]), jnp.asarray(np.stack([lo, hi])))
    check_grads(jax.jit(f), args, order=1, modes=("fwd",), eps=1e-6, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("n", [2, 3])
def test_index_gradients_match_central_differences_of_the_reference(n):
    params, a, lo, hi, q, inv = _grad_case(n)
    bounds = np.stack([lo, hi])
    jac = _jacobian_at(n, params, a, lo, hi, q, inv)
    jq, jl, jb = jac["q"], jac.get("lengths"), jac.get("bounds")

    def ref_indices(k, q_k=None, lengths=None, b=None):
        p = dict(params, lengths=params["lengths"] if lengths is None else lengths)
        b = bounds if b is None else b
        w = _want(ref.dynamics(ref.Arm(**p), q[k] if q_k is None else q_k), a, b[0], b[1], inv[k])
        return np.array([w["w_v"], w["w_m"], w["w_r"]])

    for k in range(4):
        for i, name in enumerate(INDICES):
            msg = f"{name}, inv_mass {inv[k]}"
            fd_q = helpers.central_difference(lambda x: ref_indices(k, q_k=x)[i], q[k])
            helpers.assert_close(jq[k, i], fd_q, 1e-6, err_msg="d/dq " + msg)
            if n == 3:
                fd_l = helpers.central_difference(lambda x: ref_indices(k, lengths=x)[i], params["lengths"])
                fd_b = helpers.central_difference(lambda x: ref_indices(k, b=x)[i], bounds)
                helpers.assert_close(jl[k, i], fd_l, 1e-6, err_msg="d/dlengths " + msg)
                helpers.assert_close(jb[k, i], fd_b, 1e-6, err_msg="d/dbounds " + msg)


# --------------------------------------------- the held end point's derivative in inv_mass


@functools.cache
def _load_derivative(path):
    """``d/dinv_mass`` (forward mode) at a batch of loads where :func:`_index_jacobian` has none: the
    dynamic reading's ``[w_v, w_m, w_r, holding]``; for 2 links the polygon's inradius and the closed
    form's ``[w_v, w_m, w_r, inradius]`` (the 3-link polygon compiles for 10 s on 2 cores: left out)."""

    def values(arm, act, q, qd, inv_mass):
        if path == "dynamic":
            ime = jaxime.extended_ime(arm, act, q, qd, inv_mass, redundancy="dynamic")
            return jnp.stack([ime.w_v, ime.w_m, ime.w_r, ime.holding])
        p2 = jaxime.planar2_indices(arm, act, q, inv_mass)
        return jnp.stack(
            [jaxime.force_polytope(arm, act, q, qd, inv_mass).inradius, p2.w_v, p2.w_m, p2.w_r, p2.inradius]
        )

    return jax.jit(jax.vmap(jax.jacfwd(values, argnums=4), in_axes=(None, None, 0, 0, 0)))


def _reference_load_values(n, redundancy, dyn, a, lo, hi, inv_mass):
    e = ref.ellipse(dyn, a, lo, hi, inv_mass, redundancy=redundancy)
    if n == 2:  # the IME's three indices, the polygon's inradius, the closed form's four
        inradius = max(0.0, ref.polytope(dyn, a, lo, hi, inv_mass).margin(e.center))
        return np.array([e.w_v, e.w_m, e.w_r, inradius, e.w_v, e.w_m, e.w_r, inradius])
    return np.array([e.w_v, e.w_m, e.w_r, e.holding])


def test_the_held_values_forward_pass_never_evaluates_the_finite_load_formulas():
    """``with_load_derivative`` adds only ``d / d beta``: the finite-load formulas (here a ``sin``) are
    traced where ``beta`` is differentiated, and nowhere else (not for the value, not for ``d / d x``)."""
    from jaxime.core.internal import with_load_derivative

    finite = lambda b, ops: jnp.sin(b * ops)
    held = lambda x, b: with_load_derivative(x * x, finite, b, jnp.ones((), bool), x)
    x, b = jnp.asarray(0.3), jnp.asarray(0.0)
    assert "sin" not in str(jax.make_jaxpr(held)(x, b))
    assert "sin" not in str(jax.make_jaxpr(jax.grad(held, 0))(x, b))
    assert float(held(x, b)) == pytest.approx(0.09) and float(jax.grad(held, 0)(x, b)) == pytest.approx(0.6)
    # d / d beta at 0: the finite formula's, cos(0) * x.
    assert "cos" in str(jax.make_jaxpr(jax.grad(held, 1))(x, b))
    assert float(jax.grad(held, 1)(x, b)) == pytest.approx(0.3)
    assert float(jax.jit(jax.grad(held, 1))(x, b)) == pytest.approx(0.3)


LOAD_PATHS = [(2, "min-norm"), (3, "min-norm"), (3, "dynamic")]


@pytest.mark.parametrize("gravity", [False, True], ids=["horizontal", "vertical"])
@pytest.mark.parametrize("n,redundancy", LOAD_PATHS, ids=[f"{n}link-{r}" for n, r in LOAD_PATHS])
def test_held_end_point_derivative_in_inv_mass_is_the_one_sided_one(n, redundancy, gravity):
    """``d/dinv_mass`` at ``inv_mass = 0`` (issue 15, item 1), on every path: the generic square
    path, the closed form ``planar2_indices``, a redundant arm's min-norm and dynamic readings
    (with ``holding``), and the (square) polygon's inradius, against one-sided differences
    ``(-3 f(0) + 4 f(h) - f(2h)) / 2h`` of the reference.

    Without gravity the measures are continuous in ``inv_mass`` and this is the derivative.
    Under gravity ``inv_mass = 0`` is the held end point (MATH.md, "Decided"), which is not the
    limit of ever heavier loads (they fall): the derivative is that of the held end point's
    continuation, the finite-load formulas with the load's weight not counted (the arm's own
    weight stays): ``reference.held_continuation``. It is what a gradient step from a held end
    point towards a light load follows, before the load's weight enters.
    """
    rng = np.random.default_rng(300 + n)
    params = helpers.random_arm_params(rng, n, gravity)
    a = helpers.random_alignment(rng, n, n + 1)
    lo, hi = helpers.random_limits(rng, n + 1, "asymmetric")
    lo, hi = lo * (1 if n == 2 else 10), hi * (1 if n == 2 else 10)
    q = np.stack([helpers.random_regular_posture(rng, n) for _ in range(4)])
    qd = rng.normal(size=(4, n)) * 0.3 * np.array([[0.0], [1.0], [1.0], [0.0]])
    arm, act = jaxime.PlanarArm.create(**params), jaxime.Actuation.create(a, lower=lo, upper=hi)
    args = (arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.zeros(4))
    if redundancy == "dynamic":
        got = np.asarray(_load_derivative("dynamic")(*args))
    else:
        got = _jacobian_at(n, params, a, lo, hi, q, np.zeros(4), qd)["inv_mass"]
        if n == 2:
            got = np.concatenate([got, np.asarray(_load_derivative("planar2")(*args))], 1)
    rarm, h = ref.Arm(**params), 1e-6
    for k in range(4):
        dyn = ref.held_continuation(ref.dynamics(rarm, q[k], qd[k]))
        assert not ref.ellipse(dyn, a, lo, hi, 0.0, redundancy=redundancy).empty
        values = functools.partial(_reference_load_values, n, redundancy, dyn, a, lo, hi)
        want, at_zero = helpers.one_sided_difference(values, 0.0, h), values(0.0)
        for i in range(len(want)):  # each to 1e-6 of itself, or of its value where it vanishes
            scale = max(abs(want[i]), 1e-3 * abs(at_zero[i]))
            np.testing.assert_allclose(
                got[k, i], want[i], rtol=0, atol=1e-6 * scale + 1e-12, err_msg=f"value {i} at posture {k}"
            )


# ------------------------------------------------- the paper's Section III


@functools.cache
def _section_three():
    arm = jaxime.PlanarArm.paper_simulation()
    ext = jaxime.Actuation.create([[1.0, 0, 1], [0, 1, 1]], 2 / 3)  # Actuation.biarticular() without names
    ignore = jaxime.Actuation.conventional((2 / 3, 2 / 3))
    independent = jaxime.Actuation.conventional((4 / 3, 4 / 3))
    q = jnp.asarray([[0.5, 1.5], [1.0, 1.0], [-0.3, 2.2], [2.0, -1.8]])
    return [
        jaxime.extended_ime(arm, a, q, _rest(q), jnp.full(4, 2.0)) for a in (ext, ignore, independent)
    ]  # Mp = 0.5 kg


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
        ge, gi = np.asarray(ext.matrix[k]), np.asarray(independent.matrix[k])
        ratio = gi / ge
        assert np.ptp(ratio) > 1e-2 * np.max(np.abs(ratio))
        assert abs(float(ext.w_r[k]) - float(independent.w_r[k])) > 1e-3
