"""The extended impedance-matching ellipsoid (IME) and its indices.

Conventions (see the project's MATH.md): ``tau = Q (F - F_bias)`` with
``Q = J^T + inv_mass M J^+`` in force space, and ``tau = R (xdd - xdd_bias)``
with ``R = mass J^T + M J^+`` in acceleration space. Both are
``Q = (alpha J^T J + beta M) J^+``: force space ``(alpha, beta) = (1, inv_mass)``,
acceleration space ``(mass, 1)``.

For a square Jacobian (as many joints as task axes) the ellipse is computed
from its shape matrix ``Sigma = T Kbar T^T`` with ``T = Q^-1 = J K^-1``,
``K = alpha J^T J + beta M`` and ``Kbar`` the torque ellipse's shape: ``K`` is
positive definite whenever ``beta > 0``, so every quantity stays finite at
singular postures and tends to its limit there. Only the infinite-load end at a
singular posture (``beta = 0``, ``det J = 0``) is taken from ``J E J^T``
instead. For a redundant arm (more joints than task axes) the joint
acceleration is the minimum-norm one, ``qdd = J^+ (xdd - Jd qd)``, and the
ellipse is ``Q^T E Q`` with ``J^+ = J^T (J J^T)^-1``.
"""

import functools

import jax
import jax.numpy as jnp

from . import _actuation as act_lib
from . import _linalg as la
from ._arm import Dynamics, PlanarArm, dynamics
from ._dataclass import pytree_dataclass
from ._validate import as_float_array, check_finite, check_nonnegative, is_concrete


@pytree_dataclass
class ExtendedIME:
    """An extended IME at each posture; leading axes ``...`` are the batch.

    The ellipse is ``{x : (x - center)^T matrix (x - center) <= 1}``, in force
    (N) or acceleration (m/s^2) space.

    Attributes:
      matrix: ``(..., m, m)``, ``Q^T E Q`` with ``E = c_omp^2 P^T P``; entries are
        ``+-inf`` at a singular posture with a finite load (the ellipse is flat).
      shape: ``(..., m, m)``, ``matrix^-1``: the ellipse is ``center + shape^(1/2) u``,
        ``|u| <= 1``; entries are ``+-inf`` at a singular posture of the
        infinite-load end (the ellipse is unbounded).
      center: ``(..., m)``, the ellipse's centre: ``bias`` shifted by the
        torque zonotope's centre (they coincide for symmetric bounds).
      bias: ``(..., m)``, ``F_bias`` (or ``xdd_bias``): the force (acceleration)
        at zero joint torque.
      c_omp: ``(...)``, the compensation factor.
      sigma: ``(..., m)``, descending singular values of ``c_omp P Q``.
      w_v: ``(...)``, ``prod 1 / sigma_i``, proportional to the ellipse's volume.
      w_m: ``(...)``, ``1 / sigma_1``, the shortest semi-axis.
      w_r: ``(...)``, ``sigma_m / sigma_1``, 1 for a circle.
    """

    matrix: jnp.ndarray
    shape: jnp.ndarray
    center: jnp.ndarray
    bias: jnp.ndarray
    c_omp: jnp.ndarray
    sigma: jnp.ndarray
    w_v: jnp.ndarray
    w_m: jnp.ndarray
    w_r: jnp.ndarray


@pytree_dataclass
class TorqueEllipse:
    """The inscribed normalised-torque ellipse ``{tau : (tau - center)^T E (tau - center) <= 1}``.

    Attributes:
      weight: ``E = c_omp^2 P^T P``, ``(..., N, N)``.
      shape: ``E^-1``, ``(..., N, N)``.
      center: ``(..., N)``, the zonotope's centre ``A (lower + upper) / 2``.
      c_omp: ``(...)``.
    """

    weight: jnp.ndarray
    shape: jnp.ndarray
    center: jnp.ndarray
    c_omp: jnp.ndarray


def torque_ellipse(actuation, weighting="min-norm"):
    """The torque ellipse inscribed in the actuation's zonotope (paper's Fig. 3).

    Args:
      actuation: an :class:`~jaxime.Actuation` (leading batch axes allowed).
      weighting: ``"min-norm"``: ``P = (A L)^+``; ``"paper"``: ``P = L^-1 A^+`` (eq. 12).
    """
    k0 = act_lib.torque_shape(actuation, weighting)
    c = act_lib.compensation_factor(actuation, weighting)
    shape = k0 / (c * c)[..., None, None]
    return TorqueEllipse(la.inv(shape), shape, act_lib.torque_center(actuation), c)


def _eig_indices_from_shape(sig, det_sig):
    """Indices from the shape matrix, whose eigenvalues are ``1 / sigma^2``."""
    mu = la.eigvalsh_desc(sig, det_sig)  # (..., m), largest first
    mu_min, mu_max = mu[..., -1], mu[..., 0]
    sigma = la.safe_div(jnp.ones_like(mu), la.safe_sqrt(mu))[..., ::-1]
    w_v = la.safe_sqrt(det_sig)
    w_m = la.safe_sqrt(mu_min)
    w_r = la.safe_sqrt(jnp.where(mu_max == 0, 0, mu_min / jnp.where(mu_max == 0, 1, mu_max)))
    return sigma, w_v, w_m, w_r


def _eig_indices_from_matrix(g, det_g):
    """Indices from the ellipse matrix, whose eigenvalues are ``sigma^2``."""
    lam = la.eigvalsh_desc(g, det_g)
    lam_max, lam_min = lam[..., 0], lam[..., -1]
    sigma = la.safe_sqrt(lam)
    w_v = la.safe_div(jnp.ones_like(det_g), la.safe_sqrt(det_g))
    w_m = la.safe_div(jnp.ones_like(lam_max), la.safe_sqrt(lam_max))
    w_r = la.safe_sqrt(jnp.where(lam_max == 0, 0, lam_min / jnp.where(lam_max == 0, 1, lam_max)))
    return sigma, w_v, w_m, w_r


def _pick(cond, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond.reshape(cond.shape + (1,) * (x.ndim - cond.ndim)), x, y), a, b)


def _singular_tolerance(x):
    """Cut-off on ``sqrt(det(x x^T))`` for ``x`` of shape ``(..., m, N)``: ``eps * max dims`` times its
    Hadamard bound ``(|x|_F^2 / m)^(m / 2)``, so it scales with the matrix and the dtype."""
    m = x.shape[-2]
    scale = (la.sum_last(la.sum_last(x * x)) / m) ** (m / 2)
    return 16 * max(x.shape[-2:]) * jnp.finfo(x.dtype).eps * scale


@pytree_dataclass
class _SquareMap:
    """``tau = Q (x - bias)`` for a square Jacobian, kept finite at singular postures."""

    det_j: jnp.ndarray  # det J, set to 0 within the singular cut-off
    mfe: jnp.ndarray  # beta == 0: the infinite-load end, where T = J^-T
    K: jnp.ndarray  # alpha J^T J + beta M, positive definite for beta > 0
    T: jnp.ndarray  # Q^-1 = J K^-1 (finite loads only)
    bias: jnp.ndarray
    center: jnp.ndarray


def _square_map(dyn, ell_center, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    JT = la.mT(J)
    a2 = alpha[..., None, None]
    det_j = la.det(J)
    det_j = jnp.where(jnp.abs(det_j) <= _singular_tolerance(J), 0, det_j)
    mfe = beta == 0
    b2 = jnp.where(mfe, 1, beta)[..., None, None]
    K = a2 * la.mm(JT, J) + b2 * M
    T = la.mm(J, la.adj(K)) / la.det(K)[..., None, None]
    # F_bias = Lambda (Jd qd - gravity) + gamma gravity - T h, Lambda = (alpha J M^-1 J^T + beta I)^-1.
    eye = jnp.eye(J.shape[-2], dtype=J.dtype)
    lam_inv = a2 * la.quad(J, la.inv(M)) + b2 * eye
    acc = dyn.jdot_qd - dyn.gravity
    bias = la.mv(la.inv(lam_inv), acc) + gamma[..., None] * dyn.gravity - la.mv(T, dyn.bias)
    center = bias + la.mv(T, ell_center)
    # Infinite load: J^-T (M J^-1 (Jd qd - g) + tau_c - h), as adjugates over det J^2.
    adj_jt = la.mT(la.adj(J))
    num_b = la.mv(adj_jt, la.mv(M, la.mv(la.adj(J), acc)) - det_j[..., None] * dyn.bias)
    num_c = num_b + det_j[..., None] * la.mv(adj_jt, ell_center)
    den = (det_j**2)[..., None]
    bias = jnp.where(mfe[..., None], la.safe_div(num_b, den), bias)
    center = jnp.where(mfe[..., None], la.safe_div(num_c, den), center)
    return _SquareMap(det_j, mfe, K, T, bias, center)


def _square(dyn, ell, alpha, beta, gamma):
    J = dyn.jacobian
    sm = _square_map(dyn, ell.center, alpha, beta, gamma)
    mfe, det_j = sm.mfe, sm.det_j
    # Finite loads: Sigma = T Kbar T^T, finite at every posture.
    sig = la.quad(sm.T, ell.shape)
    det_sig = (det_j / la.det(sm.K)) ** 2 * la.det(ell.shape)
    loads = _eig_indices_from_shape(sig, det_sig)
    # Infinite load (force sensor): J E J^T, finite at every posture.
    a2 = alpha[..., None, None]
    g0 = a2 * a2 * la.quad(J, ell.weight)
    det_g0 = alpha**4 * det_j**2 * la.det(ell.weight)
    sensor = _eig_indices_from_matrix(g0, det_g0)

    sigma, w_v, w_m, w_r = _pick(mfe, sensor, loads)
    matrix = jnp.where(mfe[..., None, None], g0, la.safe_div(la.adj(sig), det_sig[..., None, None]))
    shape = jnp.where(mfe[..., None, None], la.safe_div(la.adj(g0), det_g0[..., None, None]), sig)
    return matrix, shape, sm.center, sm.bias, sigma, w_v, w_m, w_r


@pytree_dataclass
class _RedundantMap:
    """``tau = Q x - b`` for a redundant arm (minimum-norm joint acceleration)."""

    singular: jnp.ndarray  # det(J J^T) within the cut-off
    Q: jnp.ndarray  # (alpha J^T J + beta M) J^+, (..., N, m)
    b: jnp.ndarray  # (..., N)
    q_pinv: jnp.ndarray  # Q^+, (..., m, N)
    bias: jnp.ndarray  # Q^+ b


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


def _redundant_map(dyn, alpha, beta, gamma):
    J, M = dyn.jacobian, dyn.mass_matrix
    JT = la.mT(J)
    W = la.mm(J, JT)
    # det W = s_1^2 ... s_m^2: compare with the square of the cut-off on prod s_i.
    tol = _singular_tolerance(J) ** 2
    if J.shape[-2] == 2:
        det_w = la.sum_last(la.row_minors2(JT) ** 2)  # Cauchy-Binet: no cancellation
        singular = det_w <= tol
        j_pinv = _pinv_rows2(JT, W, jnp.where(singular, 1, det_w))
    else:
        det_w = la.det(W)
        singular = det_w <= tol
        j_pinv = la.mm(JT, la.adj(W) / jnp.where(singular, 1, det_w)[..., None, None])
    Q = alpha[..., None, None] * JT + beta[..., None, None] * la.mm(M, j_pinv)
    # b = M J^+ (Jd qd - (1 - gamma) g) + gamma alpha J^T g - h.
    grav = dyn.gravity
    b = la.mv(la.mm(M, j_pinv), dyn.jdot_qd - (1 - gamma)[..., None] * grav)
    b = b + (gamma * alpha)[..., None] * la.mv(JT, grav) - dyn.bias
    QT = la.mT(Q)
    qtq = la.mm(QT, Q)
    det_qtq = la.det(qtq)
    q_pinv = la.mm(la.adj(qtq), QT) / jnp.where(det_qtq == 0, 1, det_qtq)[..., None, None]
    return _RedundantMap(singular, Q, b, q_pinv, la.mv(q_pinv, b))


def _redundant(dyn, ell, alpha, beta, gamma):
    rm = _redundant_map(dyn, alpha, beta, gamma)
    g = la.mm(la.mm(la.mT(rm.Q), ell.weight), rm.Q)
    det_g = la.det_congruence2(rm.Q, ell.weight) if g.shape[-1] == 2 else la.det(g)
    det_g = jnp.where(rm.singular & (beta == 0), 0, jnp.maximum(det_g, 0))
    sigma, w_v, w_m, w_r = _eig_indices_from_matrix(g, det_g)
    flat = rm.singular & (beta > 0)
    zero = jnp.zeros_like(w_m)
    w_v, w_m, w_r = (jnp.where(flat, zero, x) for x in (w_v, w_m, w_r))
    # The smaller singular values have no unique limit there (it depends on the approach).
    sigma = jnp.where(flat[..., None], jnp.inf, sigma)
    shape = la.safe_div(la.adj(g), det_g[..., None, None])
    # The torques Q y (y = F - F_bias) form a plane through 0 that the torque ellipse's
    # centre tau_c may miss (asymmetric bounds): centre the ellipse at the nearest point in
    # the E metric, y0 = G^-1 Q^T E tau_c (Q^-1 tau_c when Q is square).
    qe = la.mv(la.mT(rm.Q), la.mv(ell.weight, ell.center))
    y0 = la.mv(shape, qe)
    y0 = jnp.where(flat[..., None] | ~jnp.isfinite(y0), 0, y0)
    matrix = jnp.where(flat[..., None, None], la.safe_div(la.adj(g), jnp.zeros_like(g)), g)
    # There the ellipse's limit depends on the approach; report it collapsed, as sigma says.
    shape = jnp.where(flat[..., None, None], 0, shape)
    return matrix, shape, rm.bias + y0, rm.bias, sigma, w_v, w_m, w_r


def _ime(dyn, actuation, alpha, beta, gamma, weighting):
    m, n = dyn.jacobian.shape[-2:]
    ell = torque_ellipse(actuation, weighting)
    if n == m:
        out = _square(dyn, ell, alpha, beta, gamma)
    else:
        out = _redundant(dyn, ell, alpha, beta, gamma)
    matrix, shape, center, bias, sigma, w_v, w_m, w_r = out
    batch = w_m.shape
    c = jnp.broadcast_to(ell.c_omp, batch) if ell.c_omp.ndim <= len(batch) else ell.c_omp
    return ExtendedIME(matrix, shape, center, bias, c, sigma, w_v, w_m, w_r)


def _check_dynamics(dyn, actuation):
    if not isinstance(dyn, Dynamics):
        raise TypeError(f"dynamics: expected a jaxime.Dynamics, got {type(dyn).__name__}")
    if not isinstance(actuation, act_lib.Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if dyn.jacobian.ndim < 2:
        raise ValueError(f"dynamics.jacobian: expected shape (..., m, N), got {dyn.jacobian.shape}")
    m, n = dyn.jacobian.shape[-2:]
    if n < m:
        raise ValueError(
            f"dynamics.jacobian: {n} joints cannot move {m} task axes independently (shape (..., {m}, {n})); "
            "keep at most as many task axes as joints"
        )
    checks = (("mass_matrix", dyn.mass_matrix, (n, n)), ("jdot_qd", dyn.jdot_qd, (m,)), ("bias", dyn.bias, (n,)), ("gravity", dyn.gravity, (m,)))
    for name, x, tail in checks:
        if tuple(x.shape[-len(tail):]) != tail:
            raise ValueError(f"dynamics.{name}: expected shape (..., {', '.join(map(str, tail))}), got {tuple(x.shape)}")
    if actuation.n_joints != n:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has {n} (alignment shape {tuple(actuation.alignment.shape)})")


def _load_parameter(name, x, dtype):
    x = as_float_array(name, x, dtype)
    check_nonnegative(name, x)
    check_finite(name, x)
    return x


def held_at_infinite_mass(dyn, inv_mass):
    """At ``inv_mass = 0`` the end point is held still (``xdd = 0``): the task-space gravity drops out.

    ``F = Mp (xdd - gravity)`` with ``Mp -> inf`` would be a load falling at
    gravity and dragging the arm with it; an immovable load, or a force sensor,
    holds the end point instead. The arm's own weight stays in ``dyn.bias``.
    """
    return dyn.replace(gravity=jnp.where((inv_mass == 0)[..., None], 0, dyn.gravity))


@functools.partial(jax.jit, static_argnames=("weighting", "space"))
def _ime_jit(dyn, actuation, load, weighting, space):
    one, zero = jnp.ones_like(load), jnp.zeros_like(load)
    if space == "force":
        return _ime(held_at_infinite_mass(dyn, load), actuation, one, load, zero, weighting)
    return _ime(dyn, actuation, load, one, one, weighting)


def extended_ime_from_dynamics(dyn, actuation, inv_mass=0.0, *, weighting="min-norm"):
    """The extended IME in force space from any source of dynamics.

    ``(F - center)^T Q^T E Q (F - center) <= 1`` with ``Q = J^T + inv_mass M J^+``
    and ``E = c_omp^2 P^T P`` (eqs. 14-15, with eq. 4's ``Jd qdd`` read as
    ``Jd qd``). ``inv_mass = 0`` is the manipulating-force ellipsoid, exact.

    Gravity: a load of finite mass obeys ``F = Mp (xdd - gravity)``. At
    ``inv_mass = 0`` exactly, the load is immovable: the end point is held still
    (``xdd = 0``, a force sensor or a wall) and ``F_bias = -J^-T (C + G)`` at rest.
    The limit ``inv_mass -> 0`` of a finite load is different under gravity: an
    ever heavier load falls at ``gravity`` and drags the arm along, adding
    ``-J^-T M J^-1 gravity`` to ``F_bias``. Without gravity the two agree and the
    measure is continuous in ``inv_mass``.

    Args:
      dyn: a :class:`~jaxime.Dynamics` with batch axes ``B``.
      actuation: an :class:`~jaxime.Actuation` (batch axes allowed: a
        posture-dependent alignment).
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``, broadcasting against ``B``.
      weighting: ``"min-norm"`` (default) or ``"paper"``; see :func:`torque_ellipse`.

    Returns:
      An :class:`ExtendedIME` whose batch shape is ``B`` broadcast with ``inv_mass``.
    """
    _check_dynamics(dyn, actuation)
    if weighting not in act_lib.WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {act_lib.WEIGHTINGS}, got {weighting!r}")
    load = _load_parameter("inv_mass", inv_mass, dyn.jacobian.dtype)
    return _ime_jit(dyn, actuation, load, weighting, "force")


def extended_ime_acceleration_from_dynamics(dyn, actuation, mass=0.0, *, weighting="min-norm"):
    """The extended IME in acceleration space: ``mass = 0`` is the dynamic-manipulability ellipsoid.

    ``(xdd - center)^T R^T E R (xdd - center) <= 1`` with
    ``R = mass J^T + M J^+``; finite and exact at ``mass = 0``. For ``mass > 0``
    it is the force-space ellipse through ``xdd = F / mass + gravity``.
    """
    _check_dynamics(dyn, actuation)
    if weighting not in act_lib.WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {act_lib.WEIGHTINGS}, got {weighting!r}")
    load = _load_parameter("mass", mass, dyn.jacobian.dtype)
    return _ime_jit(dyn, actuation, load, weighting, "acceleration")


def _arm_dynamics(arm, actuation, q, qd):
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    dtype = arm.lengths.dtype
    q = as_float_array("q", q, dtype)
    n = arm.n_links
    if q.ndim < 1 or q.shape[-1] != n:
        raise ValueError(f"q: expected shape (..., {n}) for a {n}-link arm, got {tuple(q.shape)}")
    check_finite("q", q)
    if qd is not None:
        qd = as_float_array("qd", qd, dtype)
        if qd.ndim < 1 or qd.shape[-1] != n:
            raise ValueError(f"qd: expected shape (..., {n}) for a {n}-link arm, got {tuple(qd.shape)}")
        check_finite("qd", qd)
        try:
            jnp.broadcast_shapes(q.shape, qd.shape)
        except ValueError:
            raise ValueError(f"qd: shape {tuple(qd.shape)} does not broadcast against q's {tuple(q.shape)}") from None
    if not isinstance(actuation, act_lib.Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if actuation.n_joints != n:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has {n} links")
    return dynamics(arm, q, qd)


def extended_ime(arm, actuation, q, qd=None, inv_mass=0.0, *, weighting="min-norm"):
    """The extended IME of a planar arm, in force space, over any batch of postures.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links.
      actuation: an :class:`~jaxime.Actuation` on ``N`` joints.
      q: ``(..., N)`` joint angles [rad].
      qd: ``(..., N)`` joint velocities [rad/s] or ``None`` (rest); broadcasts with ``q``.
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``; ``0`` (default) is an immovable load
        (the manipulating-force ellipsoid). Broadcasts with the batch of ``q``.
      weighting: ``"min-norm"`` (default, ``P = (A L)^+``) or ``"paper"`` (eq. 12).

    Returns:
      An :class:`ExtendedIME` [N].

    Example:
      >>> arm = jaxime.PlanarArm.paper_simulation()
      >>> act = jaxime.Actuation.biarticular()
      >>> q = jnp.stack(jnp.meshgrid(th1, th2, indexing="ij"), -1)   # (n1, n2, 2)
      >>> ime = jaxime.extended_ime(arm, act, q, inv_mass=jnp.array([0.0, 2.0])[:, None, None])
      >>> ime.w_m.shape   # (2, n1, n2)
    """
    dyn = _arm_dynamics(arm, actuation, q, qd)
    return extended_ime_from_dynamics(dyn, actuation, inv_mass, weighting=weighting)


def extended_ime_acceleration(arm, actuation, q, qd=None, mass=0.0, *, weighting="min-norm"):
    """The extended IME of a planar arm in acceleration space [m/s^2]; ``mass = 0`` is the DME.

    Arguments as :func:`extended_ime`, with the load ``mass`` [kg] (``>= 0``) in place of ``inv_mass``.
    """
    dyn = _arm_dynamics(arm, actuation, q, qd)
    return extended_ime_acceleration_from_dynamics(dyn, actuation, mass, weighting=weighting)
