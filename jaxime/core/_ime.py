"""The extended impedance-matching ellipsoid (IME) and its indices, from any source of dynamics.

The conventions are those of ``docs/MATH.md``: ``tau = Q F + b`` in force
space (``Q = J^T + inv_mass M J^+``) and ``tau = R xdd + b`` in acceleration
space (``R = mass J^T + M J^+``); see :mod:`jaxime.core` for the two readings
of a redundant arm. The ellipse is the torque ellipse
``{tau : (tau - tau_c)^T E (tau - tau_c) <= 1}`` (:func:`~jaxime.torque_ellipse`)
carried into task space:

- square arm: ``(x - center)^T Q^T E Q (x - center) <= 1``, computed from its
  shape matrix ``T E^-1 T^T`` with ``T = Q^-1 = J K^-1``,
  ``K = alpha J^T J + beta M`` (positive definite whenever ``beta > 0``), so every
  value stays finite at singular postures; the held end point (``beta = 0``)
  uses ``J E J^T``;
- redundant arm, min-norm reading: the exact slice of the torque ellipse by
  the plane ``tau = Q x + b``. With ``K = Q^T E Q`` and ``d = b - tau_c`` it is
  ``(x - x0)^T K (x - x0) <= 1 - r^2``, ``x0 = -K^-1 Q^T E d`` and
  ``r^2 = min_x (Q x + d)^T E (Q x + d)``: the share of the actuators' capacity
  spent holding the arm itself. ``r^2 >= 1``: the ellipse is empty;
- redundant arm, dynamic reading: the image of the torque ellipse under
  ``x = S^-1 (B tau - c)``: ``(S x + c - B tau_c)^T (B E^-1 B^T)^-1 (S x + c - B tau_c) <= 1``.
"""

import functools

import jax
import jax.numpy as jnp

from .._cache import stored_jit
from . import _actuation as act_lib
from . import _linalg as la
from ._dynamics import batch_shape, check_dynamics, check_reading, held_end_point, load_parameter, reading_for
from ._ellipse import TorqueEllipse, torque_ellipse
from ._maps import dynamic_map, min_norm_map, square_map, with_load_derivative
from ._polygon import strip_point
from ._pytree import pytree_dataclass


@pytree_dataclass
class ExtendedIME:
    """An extended IME at each posture; leading axes ``...`` are the batch.

    The ellipse is ``{x : (x - center)^T matrix (x - center) <= 1}``, in force
    (N) or acceleration (m/s^2) space.

    Attributes:
      matrix: ``(..., m, m)``; entries are ``+-inf`` where the ellipse is flat
        (a singular posture with a finite load) or empty.
      shape_matrix: ``(..., m, m)``, ``matrix^-1``: the ellipse is
        ``center + shape_matrix^(1/2) u``, ``|u| <= 1``; entries are ``+-inf`` where
        it is unbounded (a singular posture at the held end point).
      center: ``(..., m)``, the ellipse's centre.
      bias: ``(..., m)``, the force (acceleration) at zero joint torque; for a
        redundant arm in the min-norm reading, where zero torque may be out of
        reach, the one whose torque ``Q x + b`` comes nearest to zero in the
        ellipse's metric.
      c_omp: ``(...)``, the compensation factor.
      sigma: ``(..., m)``, descending singular values of ``c_omp P Q``, divided by
        ``sqrt(1 - holding)``.
      w_v: ``(...)``, ``prod 1 / sigma_i``, proportional to the ellipse's volume.
      w_m: ``(...)``, ``1 / sigma_1``, the shortest semi-axis: the force
        (acceleration) guaranteed in every direction about ``center``.
      w_r: ``(...)``, ``sigma_m / sigma_1``, 1 for a circle.
      holding: ``(...)``, ``r^2``: the squared normalised distance from the torque
        ellipse's centre to the torques the arm can put into the task (0 for a
        square arm and in the dynamic reading).
      empty: ``(...)`` bool, ``holding >= 1``: the torque ellipse misses those
        torques altogether; the indices are 0.
    """

    matrix: jnp.ndarray
    shape_matrix: jnp.ndarray
    center: jnp.ndarray
    bias: jnp.ndarray
    c_omp: jnp.ndarray
    sigma: jnp.ndarray
    w_v: jnp.ndarray
    w_m: jnp.ndarray
    w_r: jnp.ndarray
    holding: jnp.ndarray
    empty: jnp.ndarray


def _indices_from_shape(sig, det_sig):
    """``(sigma, w_v, w_m, w_r)`` from the shape matrix, whose eigenvalues are ``1 / sigma^2``."""
    mu = la.eigvalsh_desc(sig, det_sig)
    mu_min, mu_max = mu[..., -1], mu[..., 0]
    sigma = la.safe_div(jnp.ones_like(mu), la.safe_sqrt(mu))[..., ::-1]
    w_r = la.safe_sqrt(jnp.where(mu_max == 0, 0, mu_min / jnp.where(mu_max == 0, 1, mu_max)))
    return sigma, la.safe_sqrt(det_sig), la.safe_sqrt(mu_min), w_r


def _indices_from_matrix(g, det_g):
    """``(sigma, w_v, w_m, w_r)`` from the ellipse matrix, whose eigenvalues are ``sigma^2``."""
    lam = la.eigvalsh_desc(g, det_g)
    lam_max, lam_min = lam[..., 0], lam[..., -1]
    w_v = la.safe_div(jnp.ones_like(det_g), la.safe_sqrt(det_g))
    w_m = la.safe_div(jnp.ones_like(lam_max), la.safe_sqrt(lam_max))
    w_r = la.safe_sqrt(jnp.where(lam_max == 0, 0, lam_min / jnp.where(lam_max == 0, 1, lam_max)))
    return la.safe_sqrt(lam), w_v, w_m, w_r


def _pick(cond, a, b):
    return jax.tree_util.tree_map(
        lambda x, y: jnp.where(cond.reshape(cond.shape + (1,) * (x.ndim - cond.ndim)), x, y), a, b
    )


def _result(matrix, shape, center, bias, ell, indices, holding=None, empty=None):
    sigma, w_v, w_m, w_r = indices
    batch = w_m.shape
    c = jnp.broadcast_to(ell.c_omp, batch) if ell.c_omp.ndim <= len(batch) else ell.c_omp
    holding = jnp.zeros_like(w_m) if holding is None else holding
    empty = jnp.zeros(batch, bool) if empty is None else empty
    return ExtendedIME(matrix, shape, center, bias, c, sigma, w_v, w_m, w_r, holding, empty)


def _square_finite(sm, ell):
    """The finite-load formulas: shape ``T E^-1 T^T``, finite at every posture for ``beta > 0``."""
    sig = la.quad(sm.T, ell.shape_matrix)
    det_sig = (sm.det_j / sm.det_k) ** 2 * la.det(ell.shape_matrix)
    matrix = la.safe_div(la.adj(sig), det_sig[..., None, None])
    return _result(matrix, sig, sm.finite_center, sm.finite_bias, ell, _indices_from_shape(sig, det_sig))


def _square(dyn, ell, alpha, beta, gamma, scale):
    J = dyn.jacobian
    sm = square_map(dyn, ell.center, alpha, beta, gamma, ell.weight)
    held, det_j = sm.held, sm.det_j
    loads = _square_finite(sm, ell)
    # Held end point: J E J^T, finite at every posture. At a singular one the torques the arm
    # can use form a line, and the ellipse is the exact slice by it (shrunk by 1 - r^2).
    a2 = alpha[..., None, None]
    g0 = a2 * a2 * la.quad(J, ell.weight)
    det_g0 = alpha**4 * det_j**2 * la.det(ell.weight)
    shape = la.safe_div(la.adj(g0), det_g0[..., None, None])
    sigma, w_v, w_m, w_r = _indices_from_matrix(g0, det_g0)
    r2 = sm.strip_r2 / scale**2  # ell is in units of the generators
    empty = r2 >= 1
    level = jnp.maximum(1 - r2, 0)
    root = la.safe_sqrt(level)
    zero = jnp.zeros_like(w_m)
    indices = (
        jnp.where(empty[..., None], jnp.inf, sigma / jnp.where(empty, 1, root)[..., None]),
        jnp.where(empty, zero, w_v),
        jnp.where(empty, zero, w_m * root),
        jnp.where(empty, zero, w_r),
    )
    matrix = jnp.where(empty[..., None, None], jnp.inf, g0 / jnp.where(empty, 1, level)[..., None, None])
    shape = jnp.where(empty[..., None, None], 0, shape * level[..., None, None])
    sensor = _result(matrix, shape, sm.center, sm.bias, ell, indices, r2, empty)
    finite = lambda b, ops: _square_finite(square_map(ops[0], ops[1].center, ops[2], b, ops[3]), ops[1])
    sensor = with_load_derivative(sensor, finite, beta, held & ~sm.singular, (dyn, ell, alpha, gamma))
    return _pick(held, sensor, loads)


def _min_norm(dyn, ell, alpha, beta, gamma, scale):
    """The exact slice of the torque ellipse by ``tau = Q x + b`` (redundant arm).

    ``ell`` is the torque ellipse with its weight multiplied by ``scale^2``; ``Q``
    is divided by its largest entry, so that ``Q^T E Q`` neither overflows nor
    underflows for huge loads or near-singular postures; the result is in the
    units of ``ell``.
    """
    mn = min_norm_map(dyn, alpha, beta, gamma)
    m, n = dyn.jacobian.shape[-2:]
    qs = la.scale_of(mn.Q, (-1, -2))
    Q, E = mn.Q / qs[..., None, None], ell.weight
    g = la.mm(la.mm(la.mT(Q), E), Q)
    det_g = la.det_congruence2(Q, E) if m == 2 else la.det(g)
    det_g = jnp.where(mn.singular & (beta == 0), 0, jnp.maximum(det_g, 0))
    # The plane's nearest points to the torque ellipse's centre, and to zero torque, in the
    # E metric; the column space of Q is taken from its well-conditioned basis.
    tol = 16 * max(m, n) * jnp.finfo(Q.dtype).eps
    (coef_c, r2), (coef_b, _) = la.weighted_least_squares_many(mn.span, (ell.center - mn.b, -mn.b), E, tol)
    r2 = r2 / scale**2
    center, bias = la.mv(mn.to_task, coef_c), la.mv(mn.to_task, coef_b)
    sigma, w_v, w_m, w_r = _indices_from_matrix(g, det_g)
    flat = mn.singular & (beta > 0)
    empty = r2 >= 1
    level = jnp.maximum(1 - r2, 0)  # the slice is K (x - center) . (x - center) <= level
    root = la.safe_sqrt(level)
    gone = flat | empty
    zero = jnp.zeros_like(w_m)
    w_m = jnp.where(gone, zero, w_m * root / qs)
    w_v = jnp.where(gone, zero, w_v * (root / qs) ** m)
    w_r = jnp.where(gone, zero, w_r)
    # At a flat (singular, finite-load) posture the smaller singular values have no unique
    # limit (it depends on the approach): report the ellipse collapsed.
    sigma = jnp.where(gone[..., None], jnp.inf, sigma * (qs / jnp.where(empty, 1, root))[..., None])
    q2 = (qs * qs)[..., None, None]
    matrix = jnp.where(
        gone[..., None, None],
        la.safe_div(la.adj(g), jnp.zeros_like(g)),
        g * q2 / jnp.where(gone, 1, level)[..., None, None],
    )
    shape = jnp.where(
        gone[..., None, None], 0, la.safe_div(la.adj(g), det_g[..., None, None]) * level[..., None, None] / q2
    )
    return _result(matrix, shape, center, bias, ell, (sigma, w_v, w_m, w_r), r2, empty)


def _dynamic(dyn, ell, alpha, beta, gamma):
    """The image of the torque ellipse under ``x = S^-1 (B tau - c)`` (redundant arm)."""
    dm = dynamic_map(dyn, alpha, beta, gamma)
    S, B = dm.S, dm.B
    W = la.quad(B, ell.shape_matrix)  # the torque ellipse's image under B: its shape
    W = 0.5 * (W + la.mT(W))
    det_s, adj_s = la.det(S), la.adj(S)
    held = beta == 0
    # Finite loads: shape S^-1 W S^-1, finite at every posture (S >= beta I). At a singular posture
    # B = J M^-1 loses rank and the ellipse is flat: its area is exactly 0, not det(W)'s round-off.
    det_sl = jnp.where(held, 1, det_s)
    sig = la.quad(adj_s, W) / (det_sl**2)[..., None, None]
    det_sig = jnp.where(dm.singular & ~held, 0, la.det(W) / det_sl**2)
    loads = _indices_from_shape(sig, det_sig)
    # Held end point: matrix S W^-1 S, finite at every posture; at a singular one W is singular
    # along S's null space, which S removes: a tiny ridge keeps W invertible there.
    unbounded = held & dm.singular
    eye = jnp.eye(S.shape[-1], dtype=S.dtype)
    ridge = 16 * S.shape[-1] * jnp.finfo(S.dtype).eps * jnp.trace(W, axis1=-2, axis2=-1)
    W_h = W + jnp.where(unbounded, ridge, 0)[..., None, None] * eye
    W_h = jnp.where(held[..., None, None], W_h, eye)  # finite-load rows take the other branch
    det_wh = la.det(W_h)
    g0 = la.quad(S, la.adj(W_h)) / det_wh[..., None, None]
    det_g0 = jnp.where(unbounded, 0, det_s**2 / det_wh)
    sensor = _indices_from_matrix(g0, det_g0)
    indices = _pick(held, sensor, loads)
    matrix = jnp.where(held[..., None, None], g0, la.safe_div(la.adj(sig), det_sig[..., None, None]))
    shape = jnp.where(held[..., None, None], la.safe_div(la.adj(g0), det_g0[..., None, None]), sig)
    tz = la.mv(B, ell.center)
    det_s = jnp.where(unbounded, 0, det_s)
    strip = unbounded[..., None]
    if S.shape[-1] == 2:
        point = strip_point
    else:  # S^+ x: the least-squares point with no component along null(S)
        point = lambda a, x: la.mv(la.null_pinv3(a)[0], x)
    center = jnp.where(strip, point(S, tz - dm.c), la.safe_div(la.mv(adj_s, tz - dm.c), det_s[..., None]))
    bias = jnp.where(strip, point(S, -dm.c), la.safe_div(la.mv(adj_s, -dm.c), det_s[..., None]))
    return _result(matrix, shape, center, bias, ell, indices)


def _normalised(ell, actuation):
    """The torque ellipse in units of the generators' largest entry ``s``: weight ``s^2 E``, shape ``E^-1 / s^2``.

    The measures are computed in these units, where the ellipse's matrices are of
    order one whatever the units of the limits, and scaled back at the end.
    """
    s = act_lib.generator_scale(actuation)
    s2 = (s * s)[..., None, None]
    return TorqueEllipse(ell.weight * s2, ell.shape_matrix / s2, ell.center, ell.c_omp), s


def _in_torque_units(ime, s, m):
    """``ime`` of the ellipse normalised by :func:`_normalised`, in the units of the limits."""
    s2 = (s * s)[..., None, None]
    return ime.replace(
        matrix=ime.matrix / s2,
        shape_matrix=ime.shape_matrix * s2,
        sigma=ime.sigma / s[..., None],
        w_v=ime.w_v * s**m,
        w_m=ime.w_m * s,
    )


def nan_inputs(dyn, actuation, load):
    """``(...)`` bool: a NaN anywhere in the inputs of one batch entry (its outputs are made NaN)."""
    # Vectors (gravity, or Jd qd and the bias at rest) too by elementwise ORs: of a broadcast
    # constant, XLA keeps a broadcast of a scalar, where a reduce is constant-folded over the grid.
    mat, vec = (-2, -1), (-1,)
    leaves = ((dyn.jacobian, mat), (dyn.mass_matrix, mat), (actuation.alignment, mat), (actuation.lower, vec))
    leaves += ((actuation.upper, vec), (load, ()), (dyn.jdot_qd, vec), (dyn.bias, vec), (dyn.gravity, vec))
    return functools.reduce(jnp.logical_or, (la.any_nan(x, axes) for x, axes in leaves))


def propagate_nan(result, bad):
    """Every float field of ``result`` NaN where ``bad``: a NaN input never hides behind a guard."""

    def one(x):
        if not jnp.issubdtype(x.dtype, jnp.inexact):
            return x
        b = bad.reshape(bad.shape + (1,) * (x.ndim - bad.ndim)) if x.ndim >= bad.ndim else bad
        return jnp.where(b, jnp.nan, x)

    return jax.tree_util.tree_map(one, result)


def _ime(dyn, actuation, alpha, beta, gamma, weighting, redundancy):
    m, n = dyn.jacobian.shape[-2:]
    ell, s = _normalised(torque_ellipse(actuation, weighting), actuation)
    if n == m:
        out = _square(dyn, ell, alpha, beta, gamma, s)
    elif redundancy == "dynamic":
        out = _dynamic(dyn, ell, alpha, beta, gamma)
    else:
        out = _min_norm(dyn, ell, alpha, beta, gamma, s)
    return _in_torque_units(out, s, m)


@functools.partial(stored_jit, static_argnames=("weighting", "space", "redundancy"))
def _ime_jit(dyn, actuation, load, weighting, space, redundancy):
    # The load over the whole batch: every mask derived from it then has the batch's shape.
    load = jnp.broadcast_to(load, batch_shape(dyn, actuation, load))
    one, zero = jnp.ones_like(load), jnp.zeros_like(load)
    if space == "force":
        out = _ime(held_end_point(dyn, load), actuation, one, load, zero, weighting, redundancy)
    else:
        out = _ime(dyn, actuation, load, one, one, weighting, redundancy)
    return propagate_nan(out, nan_inputs(dyn, actuation, load))


def extended_ime_from_dynamics(
    dyn, actuation, inv_mass=0.0, *, weighting="min-norm", redundancy="min-norm", check=False
):
    """The extended IME in force space from any source of dynamics.

    ``tau = Q F + b`` with ``Q = J^T + inv_mass M J^+`` (eqs. 14-15, with eq. 4's
    ``Jd qdd`` read as ``Jd qd``) and the torque ellipse
    ``{tau : (tau - tau_c)^T E (tau - tau_c) <= 1}``, ``E = c_omp^2 P^T P``. For a
    square arm the ellipse is ``(F - center)^T Q^T E Q (F - center) <= 1``.

    The load: a point mass ``Mp = 1 / inv_mass`` on the end point obeys
    ``F = Mp (xdd - gravity)``, its weight part of ``F``. ``inv_mass = 0`` is the
    end point held still (``xdd = 0``: a force sensor, an immovable object), where
    the ellipse is the manipulating-force ellipsoid and ``F_bias = -J^-T (C + G)``
    at rest. Under gravity this is not the limit of ever heavier loads, which
    fall with the end point (MATH.md, "Decided"); so under gravity the derivative
    with respect to ``inv_mass`` at 0 is that of the finite-load formula, with the
    end point held. Without gravity the measure is continuous in ``inv_mass``.

    A redundant arm (``N > m``) has two readings (``redundancy``):

    - ``"min-norm"`` (default): the joint acceleration is the minimum-norm one,
      ``qdd = J^+ (xdd - Jd qd)``. Then ``b`` keeps the torque the arm spends
      holding its own posture, which can leave the range of ``Q``; the ellipse is
      the exact slice of the torque ellipse, shrunk by ``1 - holding``. At rest and
      held, this is the static force ellipsoid of the literature.
    - ``"dynamic"``: every command moves the arm as its dynamics dictate (null
      space included): ``F = (inv_mass I + J M^-1 J^T)^-1 (J M^-1 (tau - h) + Jd qd - gravity)``,
      the ellipse the image of the torque ellipse. It contains the min-norm one.

    For a square arm the readings coincide.

    Args:
      dyn: a :class:`~jaxime.Dynamics` with batch axes ``B``.
      actuation: an :class:`~jaxime.Actuation` (batch axes allowed: a
        posture-dependent alignment).
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``, broadcasting against ``B``.
      weighting: ``"min-norm"`` (default) or ``"paper"``; see :func:`~jaxime.torque_ellipse`.
      redundancy: ``"min-norm"`` (default) or ``"dynamic"``.
      check: check traced values too (``inv_mass >= 0``, finite) through
        :mod:`jax.experimental.checkify` (wrap your jitted function in
        ``checkify.checkify``); concrete values are always checked. Without it, a
        traced negative load gives a NaN-free but meaningless result.

    Returns:
      An :class:`ExtendedIME` [N] whose batch shape is ``B`` broadcast with ``inv_mass``.
      Singular postures give the exact limits: with a finite load
      ``w_v = w_m = w_r = 0``; at the held end point ``w_v = inf``, ``w_r = 0`` and
      ``w_m`` finite. Never NaN for finite input; NaN input gives NaN.
    """
    check_dynamics(dyn, actuation)
    act_lib.check_weighting(weighting)
    check_reading(redundancy)
    load = load_parameter("inv_mass", inv_mass, dyn.jacobian.dtype, check)
    batch_shape(dyn, actuation, load)  # raises, naming the shapes, before tracing
    return _ime_jit(dyn, actuation, load, weighting, "force", reading_for(dyn, redundancy))


def extended_ime_acceleration_from_dynamics(
    dyn, actuation, mass=0.0, *, weighting="min-norm", redundancy="min-norm", check=False
):
    """The extended IME in acceleration space [m/s^2]: ``mass = 0`` is the dynamic-manipulability ellipsoid.

    ``tau = R xdd + b`` with ``R = mass J^T + M J^+``, finite and exact at
    ``mass = 0``; for ``mass > 0`` it is the force-space ellipse through
    ``xdd = F / mass + gravity``. ``redundancy`` as in
    :func:`extended_ime_from_dynamics`; in the dynamic reading at ``mass = 0`` it
    is Yoshikawa's ``xdd = J M^-1 (tau - h) + Jd qd``.

    Args:
      dyn, actuation, weighting, redundancy, check: as :func:`extended_ime_from_dynamics`.
      mass: the load ``Mp`` [kg], ``>= 0``, broadcasting against the batch.

    Returns:
      An :class:`ExtendedIME` [m/s^2].
    """
    check_dynamics(dyn, actuation)
    act_lib.check_weighting(weighting)
    check_reading(redundancy)
    load = load_parameter("mass", mass, dyn.jacobian.dtype, check)
    batch_shape(dyn, actuation, load)  # raises, naming the shapes, before tracing
    return _ime_jit(dyn, actuation, load, weighting, "acceleration", reading_for(dyn, redundancy))
