"""How joint torques and task forces (or accelerations) relate at one posture.

The arm ``M qdd + h = tau - J^T F``, the load ``F = Mp (xdd - gravity)`` and
``xdd = J qdd + Jd qd`` tie the joint torques ``tau`` to the task variable
``x``: the force ``F`` (force space, parameter ``inv_mass = 1 / Mp``) or the
acceleration ``xdd`` (acceleration space, parameter ``mass = Mp``). Both are
written with three numbers per posture:

- force space: ``(alpha, beta, gamma) = (1, inv_mass, 0)``;
- acceleration space: ``(alpha, beta, gamma) = (mass, 1, 1)``.

A square arm (``N = m``) has one answer, ``tau = Q x + b`` with
``Q = (alpha J^T J + beta M) J^-1``. A redundant arm (``N > m``) has two
readings:

- *min-norm*: the joint acceleration is the minimum-norm one,
  ``qdd = J^+ (xdd - Jd qd)``, so ``tau = Q x + b`` with
  ``Q = alpha J^T + beta M J^+`` and the whole bias torque
  ``b = h + M J^+ ((1 - gamma) gravity - Jd qd) - gamma alpha J^T gravity``;
  ``b`` may leave the range of ``Q``: torque spent holding the arm's posture.
- *dynamic*: the arm moves as its dynamics dictate for every command, so
  ``S x + c = B tau`` with ``B = J M^-1``, ``Lambda^-1 = B J^T``,
  ``S = beta I + alpha Lambda^-1`` and
  ``c = B h - Jd qd + (1 - gamma) gravity - gamma alpha Lambda^-1 gravity``:
  the task set is the image of the torque set under ``S^-1 B``.

For a square arm the two coincide (``Q = B^-1 S``).
"""

import jax
import jax.numpy as jnp

from . import _linalg as la
from ._pytree import pytree_dataclass


def singular_cutoff(frobenius2, m, n, dtype):
    """The cut-off on ``sqrt(det(x x^T))`` for an ``(m, N)`` matrix ``x`` with ``|x|_F^2 = frobenius2``.

    ``16 max(m, N) eps`` times the Hadamard bound ``(|x|_F^2 / m)^(m / 2)``, so it
    scales with the matrix and the dtype. Every measure uses this one cut-off.
    """
    return 16 * max(m, n) * jnp.finfo(dtype).eps * (frobenius2 / m) ** (m / 2)


def singular_tolerance(x):
    """:func:`singular_cutoff` for ``x`` of shape ``(..., m, N)``."""
    return singular_cutoff(la.sum_last(la.sum_last(x * x)), *x.shape[-2:], x.dtype)


def jacobian_singular(J):
    """``(..., )`` bool: ``J`` is singular within :func:`singular_tolerance`, with ``det(J J^T)``."""
    m, n = J.shape[-2:]
    if m == n:
        det_j = la.det(J)
        return jnp.abs(det_j) <= singular_tolerance(J), det_j
    JT = la.mT(J)
    det_w = la.sum_last(la.row_minors2(JT) ** 2) if m == 2 else la.det(la.mm(J, JT))  # Cauchy-Binet for m = 2
    return det_w <= singular_tolerance(J) ** 2, det_w


def with_load_derivative(held, finite, beta, active):
    """``held`` (values at ``beta = 0``) given the derivative in ``beta`` of ``finite(beta)`` where ``active``.

    The held end point has formulas of its own, exact at singular postures, in
    which ``beta`` does not appear; the finite-load formulas are continuous at
    ``beta = 0`` away from singular postures, so their one-sided derivative is
    the derivative there. ``finite`` must close over stop-gradient copies of
    everything but ``beta``: the value is unchanged (the added step is exactly 0)
    and only ``d / d beta`` is added. Integer and boolean leaves pass through.
    """
    inexact = lambda x: jnp.issubdtype(x.dtype, jnp.inexact)
    step = jax.tree_util.tree_map(lambda a, b: a - b if inexact(a) else a, finite(beta), finite(jax.lax.stop_gradient(beta)))

    def add(v, d):
        if not inexact(v):
            return v
        return v + jnp.where(active.reshape(active.shape + (1,) * (d.ndim - active.ndim)), d, 0)

    return jax.tree_util.tree_map(add, held, step)


@pytree_dataclass
class SquareMap:
    """``tau = Q (x - bias)`` for a square Jacobian, kept finite at singular postures.

    Attributes:
      det_j: ``det J``, set to 0 within the singular cut-off.
      singular: ``det_j == 0``.
      held: ``beta == 0`` (the held end point in force space), where ``Q^-1 = J^-T / alpha``.
      K: ``alpha J^T J + beta M``: positive definite for ``beta > 0``, and at
        ``beta = 0`` away from singular postures (``beta = 1`` is used at singular
        held postures, where the finite-load formulas do not apply).
      beta: the ``beta`` of ``K`` (1 at singular held postures).
      det_k: ``det K``, free of cancellation for 2x2 ``J``.
      T: ``Q^-1 = J K^-1`` by the finite-load formula.
      bias, center: ``x`` at ``tau = 0`` and at ``tau = ell_center``, the held
        end point's formulas where ``held``.
      finite_bias, finite_center: the same by the finite-load formulas.
    """

    det_j: jnp.ndarray
    singular: jnp.ndarray
    held: jnp.ndarray
    K: jnp.ndarray
    beta: jnp.ndarray
    det_k: jnp.ndarray
    T: jnp.ndarray
    bias: jnp.ndarray
    center: jnp.ndarray
    finite_bias: jnp.ndarray
    finite_center: jnp.ndarray


def _inverse_map2(J, M, det_j, alpha, beta):
    """``(T, det K, Lambda)`` for 2x2 ``J``, free of cancellation near singular postures.

    With ``K = alpha J^T J + beta M`` the push-through identity gives
    ``T = J K^-1 = (alpha det J adj(J)^T + beta J adj(M)) / det K`` and
    ``det K = alpha^2 det(J)^2 + alpha beta tr(J adj(M) J^T) + beta^2 det M``: sums of
    products and positive terms, with ``det J`` from the one cut-off. The entries
    of ``K`` and ``adj(K)`` would cancel to ``O(det J)`` there instead, which in
    float32 leaves nothing of a small ``beta``.
    """
    adj_m = la.adj(M)
    j_adj_m = la.mm(J, adj_m)
    a, b = alpha[..., None, None], beta[..., None, None]
    trace = la.sum_last(la.sum_last(j_adj_m * J))
    det_m = la.det(M)
    det_k = alpha**2 * det_j**2 + alpha * beta * trace + beta**2 * det_m
    T = (a * det_j[..., None, None] * la.mT(la.adj(J)) + b * j_adj_m) / det_k[..., None, None]
    # Lambda = (alpha J M^-1 J^T + beta I)^-1 = det M adj(S) / det K, S = alpha J adj(M) J^T / det M + beta I.
    s_num = a * la.mm(j_adj_m, la.mT(J)) + b * det_m[..., None, None] * jnp.eye(2, dtype=J.dtype)
    lam = la.adj(s_num) / det_k[..., None, None]
    return T, det_k, lam


def square_map(dyn, ell_center, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    JT = la.mT(J)
    a2 = alpha[..., None, None]
    singular, det_j = jacobian_singular(J)
    det_j = jnp.where(singular, 0, det_j)
    held = beta == 0
    b_eff = jnp.where(held & singular, 1, beta)
    b2 = b_eff[..., None, None]
    K = a2 * la.mm(JT, J) + b2 * M
    eye = jnp.eye(J.shape[-2], dtype=J.dtype)
    if J.shape[-1] == 2:
        T, det_k, lam = _inverse_map2(J, M, det_j, alpha, b_eff)
    else:
        det_k = la.det(K)
        T = la.mm(J, la.adj(K)) / det_k[..., None, None]
        lam = la.inv(a2 * la.quad(J, la.inv(M)) + b2 * eye)
    # bias = Lambda (Jd qd - gravity) + gamma gravity - T h, Lambda = (alpha J M^-1 J^T + beta I)^-1.
    acc = dyn.jdot_qd - dyn.gravity
    finite_bias = la.mv(lam, acc) + gamma[..., None] * dyn.gravity - la.mv(T, dyn.bias)
    finite_center = finite_bias + la.mv(T, ell_center)
    # Held end point: J^-T (M J^-1 (Jd qd - g) + tau_c - h), as adjugates over det J^2.
    adj_jt = la.mT(la.adj(J))
    num_b = la.mv(adj_jt, la.mv(M, la.mv(la.adj(J), acc)) - det_j[..., None] * dyn.bias)
    num_c = num_b + det_j[..., None] * la.mv(adj_jt, ell_center)
    den = (det_j**2)[..., None]
    bias = jnp.where(held[..., None], la.safe_div(num_b, den), finite_bias)
    center = jnp.where(held[..., None], la.safe_div(num_c, den), finite_center)
    return SquareMap(det_j, singular, held, K, b_eff, det_k, T, bias, center, finite_bias, finite_center)


@pytree_dataclass
class MinNormMap:
    """``tau = Q x + b`` for a redundant arm with the minimum-norm joint acceleration.

    Attributes:
      singular: ``(...)`` bool, ``J`` singular within the cut-off.
      Q: ``(..., N, m)``, ``alpha J^T + beta M J^+`` (finite; meaningless where
        ``singular`` with ``beta > 0``, where it grows without bound).
      span: ``(..., N, m)``, ``Q J J^T = alpha J^T J J^T + beta M J^T``: the same
        column space as ``Q``, finite and well scaled at every posture.
      jjt: ``(..., m, m)``, ``J J^T``: ``Q = span (J J^T)^-1``.
      b: ``(..., N)``, the whole bias torque.
    """

    singular: jnp.ndarray
    Q: jnp.ndarray
    span: jnp.ndarray
    jjt: jnp.ndarray
    b: jnp.ndarray


def _pinv_rows2(JT, W, det_w):
    """``J^+ = J^T W^-1 = sum_k (J^T u_k) u_k^T / lambda_k`` with ``W = J J^T`` (2x2) in eigen form.

    Accurate to ``eps / s_min`` near a singularity, as an SVD is; ``adj(W) / det(W)``
    loses ``eps / s_min^2`` to cancellation.
    """
    a, b, d = W[..., 0, 0], W[..., 0, 1], W[..., 1, 1]
    flat = (b == 0) & (a == d)
    # Shim to avoid NaNs in atan2's gradient at an isotropic W, where any basis will do.
    theta = 0.5 * jnp.arctan2(jnp.where(flat, 0, 2 * b), jnp.where(flat, 1, a - d))
    c, s = jnp.cos(theta), jnp.sin(theta)
    u1, u2 = jnp.stack([c, s], -1), jnp.stack([-s, c], -1)
    lam1 = la.eigh2(W)
    lam2 = det_w / lam1
    ju1, ju2 = la.mv(JT, u1), la.mv(JT, u2)
    return (ju1[..., :, None] * u1[..., None, :]) / lam1[..., None, None] + (ju2[..., :, None] * u2[..., None, :]) / lam2[..., None, None]


def min_norm_map(dyn, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    JT = la.mT(J)
    W = la.mm(J, JT)
    singular, det_w = jacobian_singular(J)
    safe_det = jnp.where(singular, 1, det_w)
    if J.shape[-2] == 2:
        j_pinv = _pinv_rows2(JT, W, safe_det)
    else:
        j_pinv = la.mm(JT, la.adj(W) / safe_det[..., None, None])
    a2, b2 = alpha[..., None, None], beta[..., None, None]
    Q = a2 * JT + b2 * la.mm(M, j_pinv)
    span = a2 * la.mm(JT, W) + b2 * la.mm(M, JT)
    g = dyn.gravity
    b = dyn.bias + la.mv(la.mm(M, j_pinv), (1 - gamma)[..., None] * g - dyn.jdot_qd) - (gamma * alpha)[..., None] * la.mv(JT, g)
    return MinNormMap(singular, Q, span, W, b)


@pytree_dataclass
class DynamicMap:
    """``S x + c = B tau``: the task variable the arm's own dynamics give for each command.

    Attributes:
      singular: ``(...)`` bool, ``J`` singular within the cut-off.
      S: ``(..., m, m)``, ``beta I + alpha J M^-1 J^T``, symmetric; singular only
        where ``beta = 0`` and ``J`` is.
      B: ``(..., m, N)``, ``J M^-1``.
      c: ``(..., m)``.
    """

    singular: jnp.ndarray
    S: jnp.ndarray
    B: jnp.ndarray
    c: jnp.ndarray


def dynamic_map(dyn, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    singular, _ = jacobian_singular(J)
    B = la.mT(la.solve_spd(M, la.mT(J)))  # J M^-1
    lam_inv = la.mm(B, la.mT(J))
    lam_inv = 0.5 * (lam_inv + la.mT(lam_inv))
    eye = jnp.eye(J.shape[-2], dtype=J.dtype)
    S = beta[..., None, None] * eye + alpha[..., None, None] * lam_inv
    g = dyn.gravity
    c = la.mv(B, dyn.bias) - dyn.jdot_qd + (1 - gamma)[..., None] * g - (gamma * alpha)[..., None] * la.mv(lam_inv, g)
    return DynamicMap(singular, S, B, c)
