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

import functools

import jax
import jax.numpy as jnp

from . import _linalg as la
from ._polygon import strip_point, strip_slice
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
    # Cauchy-Binet: a sum of squared minors, whose round-off at a rank-deficient J is eps^2, not
    # the eps of det(J J^T) formed from the product.
    if m == 2:
        det_w = la.sum_last(la.row_minors2(JT) ** 2)
    elif m == 3:
        det_w = la.sum_last(la.row_minors3(JT) ** 2)
    else:
        det_w = la.det(la.mm(J, JT))
    return det_w <= singular_tolerance(J) ** 2, det_w


def with_load_derivative(held, finite, beta, active, operands):
    """``held`` (values at ``beta = 0``) given the derivative in ``beta`` of ``finite(beta, operands)`` where ``active``.

    The held end point has formulas of its own, exact at singular postures, in
    which ``beta`` does not appear; the finite-load formulas are continuous at
    ``beta = 0`` away from singular postures, so their one-sided derivative is
    the derivative there. ``finite`` closes over no arrays: what it reads is
    ``operands`` (a pytree), whose derivative is not taken. The value is
    ``held`` itself: ``finite`` is evaluated only where ``beta`` is
    differentiated, and then only ``d / d beta`` is added. Integer and boolean
    leaves pass through.
    """
    step = _load_step(finite, beta, jax.lax.stop_gradient(operands))

    def add(v, d):
        if not _inexact(v):
            return v
        return v + jnp.where(active.reshape(active.shape + (1,) * (d.ndim - active.ndim)), d, 0)

    return jax.tree_util.tree_map(add, held, step)


def _inexact(x):
    return jnp.issubdtype(x.dtype, jnp.inexact)


def _zeros_like_inexact(tree, dtype):
    """Zeros shaped like ``tree``'s float leaves; scalar zeros of ``dtype`` for the others."""
    zero = lambda x: jnp.zeros(x.shape, x.dtype) if _inexact(x) else jnp.zeros((), dtype)
    return jax.tree_util.tree_map(zero, tree)


# Zero, with the derivative of ``finite`` in ``beta``: the forward pass, and derivatives in
# anything but ``beta``, never evaluate the finite-load formulas.
@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _load_step(finite, beta, operands):
    return _zeros_like_inexact(jax.eval_shape(finite, beta, operands), beta.dtype)


@_load_step.defjvp
def _load_step_jvp(finite, primals, tangents):
    (beta, operands), (beta_dot, _) = primals, tangents
    out, out_dot = jax.jvp(lambda b: finite(b, operands), (beta,), (beta_dot,))
    keep = lambda x, t: t if _inexact(x) else jnp.zeros((), beta.dtype)
    return _zeros_like_inexact(out, beta.dtype), jax.tree_util.tree_map(keep, out, out_dot)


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
      held_torque: ``h - M J^+ Jd qd``, the torque at zero force with the end point held.
      strip_r2: at a singular held posture, ``r^2`` of the torque line (2x2) or plane (3x3)
        against the torque ellipse (``weight`` given), else 0: the strip's (prism's) ellipse is
        the exact slice.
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
    held_torque: jnp.ndarray
    strip_r2: jnp.ndarray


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


def square_map(dyn, ell_center, alpha, beta, gamma, weight=None):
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
    held_bias, held_center = la.safe_div(num_b, den), la.safe_div(num_c, den)
    # The torque at zero force with the end point held, b = h - M J^+ Jd qd (J^+ drops the
    # vanishing singular value at a singular posture): where J^-T does not exist the set is a
    # strip, whose offsets and centre line come from b.
    jjt = la.mm(J, JT)
    if J.shape[-1] == 2:
        pinv = _svd_rows2(JT, jjt, det_j**2, singular)[0]
    else:
        ridge = 16 * J.shape[-1] * jnp.finfo(J.dtype).eps * jnp.trace(jjt, axis1=-2, axis2=-1)
        pinv = la.mm(JT, la.inv(jjt + ridge[..., None, None] * eye))
    torque_bias = dyn.bias - la.mv(M, la.mv(pinv, dyn.jdot_qd))
    strip_r2 = jnp.zeros_like(det_j)
    if J.shape[-1] == 2:
        strip = (held & singular)[..., None]
        if weight is None:
            strip_bias, strip_center = strip_point(J, -torque_bias), strip_point(J, ell_center - torque_bias)
        else:
            strip_bias, _ = strip_slice(J, torque_bias, weight)
            strip_center, strip_r2 = strip_slice(J, torque_bias - ell_center, weight)
        held_bias = jnp.where(strip, strip_bias, held_bias)
        held_center = jnp.where(strip, strip_center, held_center)
        strip_r2 = jnp.where(held & singular, strip_r2, 0)
    elif J.shape[-1] == 3:
        # The torques J^T F + b form a plane; the force set is a prism along null(J^T) = z.
        strip = (held & singular)[..., None]
        strip_bias, strip_center, strip_r2 = _plane_slice3(J, jjt, torque_bias, ell_center, weight)
        held_bias = jnp.where(strip, strip_bias, held_bias)
        held_center = jnp.where(strip, strip_center, held_center)
        strip_r2 = jnp.where(held & singular, strip_r2, 0)
    bias = jnp.where(held[..., None], held_bias, finite_bias)
    center = jnp.where(held[..., None], held_center, finite_center)
    return SquareMap(
        det_j, singular, held, K, b_eff, det_k, T, bias, center, finite_bias, finite_center, torque_bias, strip_r2
    )


def _plane_slice3(J, jjt, torque_bias, ell_center, weight):
    """The 3-D analogue of :func:`strip_slice` for a singular (rank-2) 3x3 ``J`` at the held end point.

    The torques the arm can put into the task form the plane ``J^T F + b``; ``F`` is free along
    the unit null vector ``z`` of ``J^T``. With ``U`` an orthonormal basis of ``z``'s normal plane,
    ``J^T U`` has full column rank, and the nearest points of the plane to zero torque and to the
    torque ellipse's centre in the ``E`` metric (Euclidean without ``weight``) are
    ``U c`` with ``c`` the weighted least-squares coefficients: exact, and with no component
    along ``z``.

    Returns:
      ``(bias (..., 3), center (..., 3), r2 (...))``, ``r2`` the squared ``E`` distance from the
      centre (0 without ``weight``).
    """
    _, _, z = la.null_pinv3(jjt)
    basis = la.plane_basis3(z)
    span = la.mm(la.mT(J), basis)
    e = jnp.broadcast_to(jnp.eye(3, dtype=J.dtype), jjt.shape) if weight is None else weight
    tol = 16 * 3 * jnp.finfo(J.dtype).eps
    (coef_b, _), (coef_c, r2) = la.weighted_least_squares_many(span, (-torque_bias, ell_center - torque_bias), e, tol)
    r2 = jnp.zeros_like(r2) if weight is None else r2
    return la.mv(basis, coef_b), la.mv(basis, coef_c), r2


@pytree_dataclass
class MinNormMap:
    """``tau = Q x + b`` for a redundant arm with the minimum-norm joint acceleration.

    Attributes:
      singular: ``(...)`` bool, ``J`` singular within the cut-off.
      Q: ``(..., N, m)``, ``alpha J^T + beta M J^+`` (finite; meaningless where
        ``singular`` with ``beta > 0``, where it grows without bound).
      span: ``(..., N, m)``, a well-conditioned basis of the column space of
        ``Q = K J^+``, ``K = alpha J^T J + beta M``: ``alpha V + beta M V S^-2`` from
        ``J``'s SVD for 2 task axes, ``K V`` with ``V`` an orthonormal basis of ``J``'s
        rows beyond.
      to_task: ``(..., m, m)``: ``Q x = span c`` for ``x = to_task c``.
      b: ``(..., N)``, the whole bias torque.
    """

    singular: jnp.ndarray
    Q: jnp.ndarray
    span: jnp.ndarray
    to_task: jnp.ndarray
    b: jnp.ndarray


def _svd_rows2(JT, W, det_w, drop):
    """``(J^+, U, s, V)``: the SVD of ``J`` with 2 rows, from the eigen form of ``W = J J^T``.

    ``J^+ = J^T W^-1 = sum_k (J^T u_k) u_k^T / lambda_k`` is accurate to
    ``eps / s_min`` near a singularity, as an SVD is (``adj(W) / det(W)`` loses
    ``eps / s_min^2`` to cancellation). ``U`` ``(..., 2, 2)`` and ``V = [J^T u_k / s_k]``
    ``(..., N, 2)`` hold the singular vectors as columns, ``s`` ``(..., 2)`` the
    singular values. Where ``drop``, the smaller singular value counts as 0: its
    term leaves ``J^+`` and its vector in ``V`` is zero.
    """
    a, b, d = W[..., 0, 0], W[..., 0, 1], W[..., 1, 1]
    flat = (b == 0) & (a == d)
    # Shim to avoid NaNs in atan2's gradient at an isotropic W, where any basis will do.
    theta = 0.5 * jnp.arctan2(jnp.where(flat, 0, 2 * b), jnp.where(flat, 1, a - d))
    c, s = jnp.cos(theta), jnp.sin(theta)
    u1, u2 = jnp.stack([c, s], -1), jnp.stack([-s, c], -1)
    lam1 = la.eigh2(W)
    lam2 = jnp.where(drop, 0, la.safe_div(det_w, lam1, 0))
    ju1, ju2 = la.mv(JT, u1), la.mv(JT, u2)
    pinv = (ju1[..., :, None] * u1[..., None, :]) / lam1[..., None, None]
    pinv = pinv + (ju2[..., :, None] * u2[..., None, :]) * la.safe_div(jnp.ones_like(lam2), lam2, 0)[..., None, None]
    s1, s2 = la.safe_sqrt(lam1), la.safe_sqrt(lam2)
    v1 = la.safe_div(ju1, s1[..., None], 0)
    v2 = la.safe_div(ju2, s2[..., None], 0)
    return pinv, jnp.stack([u1, u2], -1), jnp.stack([s1, s2], -1), jnp.stack([v1, v2], -1)


def min_norm_map(dyn, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    JT = la.mT(J)
    W = la.mm(J, JT)
    singular, det_w = jacobian_singular(J)
    safe_det = jnp.where(singular, 1, det_w)
    a2, b2 = alpha[..., None, None], beta[..., None, None]
    if J.shape[-2] == 2:
        j_pinv, U, sv, V = _svd_rows2(JT, W, det_w, singular)
        # Q = K J^+ = K V S^-1 U^T with K = alpha J^T J + beta M: its column space is spanned by
        # K V S^-2 = alpha V + beta M V S^-2, accurate to J's own conditioning at the held end point
        # (columns v_k) and continuous in beta there.
        inv_s2 = la.safe_div(jnp.ones_like(sv), sv * sv, 0)
        span = a2 * V + b2 * la.mm(M, V) * inv_s2[..., None, :]
        to_task = U * la.safe_div(jnp.ones_like(sv), sv, 0)[..., None, :]  # Q (U S^-1 c) = span c
        # A finite load at a singular posture: Q grows without bound; keep it finite (it is not used).
        j_pinv = jnp.where(singular[..., None, None], _svd_rows2(JT, W, safe_det, jnp.zeros_like(singular))[0], j_pinv)
    else:
        j_pinv = la.mm(JT, la.adj(W) / safe_det[..., None, None])
        V = la.orthonormal_columns(JT, 16 * max(J.shape[-2:]) * jnp.finfo(J.dtype).eps)
        span = a2 * la.mm(JT, la.mm(J, V)) + b2 * la.mm(M, V)
        to_task = la.mm(J, V)
    Q = a2 * JT + b2 * la.mm(M, j_pinv)
    g = dyn.gravity
    b = (
        dyn.bias
        + la.mv(la.mm(M, j_pinv), (1 - gamma)[..., None] * g - dyn.jdot_qd)
        - (gamma * alpha)[..., None] * la.mv(JT, g)
    )
    return MinNormMap(singular, Q, span, to_task, b)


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
