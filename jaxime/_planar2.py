"""Closed-form indices and force-polygon inradius of a 2-link planar arm.

For two links every quantity the indices need is a short scalar expression of
``c2 = cos q2``, ``s2 = sin q2`` and the inverse load mass ``beta``: rotating
the whole arm (changing ``q1``) rotates the ellipse and the polygon without
changing their shape, so ``q1``, the joint velocities and gravity drop out.
With ``G = J^T J`` and ``M`` both affine in ``c2``,

    K = G + beta M = [[a + 2 h c2, d + h c2], [d + h c2, d]],
    det K = d (a - d) - h^2 c2^2,      det J = l1 l2 s2,

and ``Q = J^T + beta M J^-1 = K adj(J) / det J``. Writing ``J'`` for the
Jacobian at ``q1 = 0``, ``W = K adj(J')`` (``W = J'^T`` at ``beta = 0``) and
``E = R^T R`` (the torque weight ``c_omp^2 P^T P``, Cholesky factor ``R``), the
singular values of ``c_omp P Q`` are those of ``Z = R W`` divided by
``s = |det J|`` (``s = 1`` at ``beta = 0``). ``Z`` is 2x2, so its largest
singular value is ``(|z11 + z22, z21 - z12| + |z11 - z22, z21 + z12|) / 2``
and its smallest follows from ``|det Z| = sqrt(det E) p`` with
``p = det K |det J|`` (``p = |det J|`` at ``beta = 0``), free of cancellation:

    w_m = s / sigma_max(Z),   w_v = s / (sqrt(det E) p'),   w_r = sqrt(det E) p' s / sigma_max(Z)^2,

``p' = det K`` for ``beta > 0`` and ``|det J|`` at ``beta = 0``. ``Z`` never
vanishes, so the only divisions that can see 0 are the infinite-load ones at a
singular posture (``w_v = inf``, ``sigma_2 = 0``): no ``0/0`` or ``inf - inf``
arises and the limits are exact.

The polygon's inradius about ``F_bias`` is ``min_i r_i / |Q^T n_i|`` over the
torque zonotope's facet normals ``n_i`` (one per actuator), with
``r_i = h_i - |n_i . tau_c|`` the slack of ``tau = 0``; ``|Q^T n_i| = |W^T n_i| / s``.
The polygon itself (:func:`planar2_polytope`) needs the world frame: its
vertices are ``F_bias + J adj(K) v / det K`` (``adj(J)^T v / det J`` at
``beta = 0``) for the zonotope's vertices ``v``, written out entry by entry.
"""

import functools

import jax
import jax.numpy as jnp

from . import _actuation as act_lib
from . import _linalg as la
from ._arm import PlanarArm
from ._dataclass import pytree_dataclass
from ._ime import _load_parameter, torque_ellipse
from ._polytope import ForcePolytope
from ._validate import as_float_array, check_finite


@pytree_dataclass
class Planar2Indices:
    """Indices of a 2-link arm at each posture; leading axes ``...`` are the batch.

    Attributes:
      w_v: ``(...)``, ``prod 1 / sigma_i``, proportional to the ellipse's area.
      w_m: ``(...)``, ``1 / sigma_1`` [N], the ellipse's shortest semi-axis.
      w_r: ``(...)``, ``sigma_2 / sigma_1``, 1 for a circle.
      sigma: ``(..., 2)``, descending singular values of ``c_omp P Q``.
      c_omp: ``(...)``, the compensation factor (the same at every posture).
      inradius: ``(...)`` [N], the exact force polygon's inradius about
        ``F_bias``: the force guaranteed in every direction.
    """

    w_v: jnp.ndarray
    w_m: jnp.ndarray
    w_r: jnp.ndarray
    sigma: jnp.ndarray
    c_omp: jnp.ndarray
    inradius: jnp.ndarray


def _hypot(x, y):
    return jnp.sqrt(x * x + y * y)


def _constants(arm, actuation, weighting):
    """Everything that does not depend on the posture, as arrays of the parameters' batch shape."""
    l1, l2 = arm.lengths[..., 0], arm.lengths[..., 1]
    m1, m2 = arm.masses[..., 0], arm.masses[..., 1]
    r1, r2 = arm.com[..., 0], arm.com[..., 1]
    i1, i2 = arm.inertia[..., 0], arm.inertia[..., 1]
    ell = torque_ellipse(actuation, weighting)
    e = ell.weight
    e11, e12, e22 = e[..., 0, 0], 0.5 * (e[..., 0, 1] + e[..., 1, 0]), e[..., 1, 1]
    # E = R^T R with R = [[r11, r12], [0, r22]].
    r11 = jnp.sqrt(e11)
    r12 = e12 / r11
    r22 = jnp.sqrt(jnp.maximum(e22 - r12 * r12, 0))
    normals = act_lib.facet_normals(actuation)  # (..., M, 2), orthogonal to each generator
    h = act_lib.support_offsets(actuation, normals)
    nc = jnp.sum(normals * act_lib.torque_center(actuation)[..., None, :], -1)
    slack = h - jnp.abs(nc)  # distance of tau = 0 to each facet pair, times |n|
    exists = jnp.sum(normals * normals, -1) > 0
    inv_slack2 = jnp.where(exists, 1 / jnp.where(slack != 0, slack * slack, 1), 0)
    inv_slack2 = jnp.where(exists & (slack == 0), jnp.inf, inv_slack2)
    outside = jnp.any(exists & (slack < 0), -1)
    return dict(
        l1=l1,
        l2=l2,
        l1l2=l1 * l2,
        # K = G + beta M: the constant and cos(q2) parts of its entries.
        a_g=l1 * l1 + l2 * l2,
        a_m=m1 * r1 * r1 + i1 + m2 * (l1 * l1 + r2 * r2) + i2,
        d_g=l2 * l2,
        d_m=m2 * r2 * r2 + i2,
        h_g=l1 * l2,
        h_m=m2 * l1 * r2,
        tol=16 * jnp.finfo(arm.lengths.dtype).eps,
        r11=r11,
        r12=r12,
        r22=r22,
        sqrt_det_e=r11 * r22,
        c_omp=ell.c_omp,
        normals=normals,
        inv_slack2=inv_slack2,
        outside=outside,
    )


def _indices(k, q2, beta):
    c2, s2 = jnp.cos(q2), jnp.sin(q2)
    l1, l2 = k["l1"], k["l2"]
    det_j = k["l1l2"] * s2
    # The generic path's cut-off: |det J| <= 16 eps |J|_F^2 counts as singular.
    frob2 = k["a_g"] + k["d_g"] + 2 * k["h_g"] * c2
    det_j = jnp.where(jnp.abs(det_j) <= k["tol"] * frob2, 0, det_j)
    mfe = beta == 0
    a = k["a_g"] + beta * k["a_m"]
    d = k["d_g"] + beta * k["d_m"]
    h = k["h_g"] + beta * k["h_m"]
    hc = h * c2
    det_k = d * (a - d) - hc * hc
    # W = K adj(J') with adj(J') = [[l2 c2, l2 s2], [-(l1 + l2 c2), -l2 s2]]; J'^T at beta = 0.
    l2c, l2s = l2 * c2, l2 * s2
    u = a - d + hc  # K11 - K12
    w11 = jnp.where(mfe, -l2s, u * l2c - (d + hc) * l1)
    w12 = jnp.where(mfe, l1 + l2c, u * l2s)
    w21 = jnp.where(mfe, -l2s, hc * l2c - d * l1)
    w22 = jnp.where(mfe, l2c, hc * l2s)
    z11 = k["r11"] * w11 + k["r12"] * w21
    z12 = k["r11"] * w12 + k["r12"] * w22
    z21 = k["r22"] * w21
    z22 = k["r22"] * w22
    zmax = 0.5 * (_hypot(z11 + z22, z21 - z12) + _hypot(z11 - z22, z21 + z12))
    abs_j = jnp.abs(det_j)
    s = jnp.where(mfe, 1, abs_j)
    p = jnp.where(mfe, abs_j, det_k) * k["sqrt_det_e"]
    w_m = s / zmax
    w_v = jnp.where(p > 0, s / jnp.where(p > 0, p, 1), jnp.inf)
    w_r = p * s / (zmax * zmax)
    sigma1 = jnp.where(s > 0, zmax / jnp.where(s > 0, s, 1), jnp.inf)
    sigma2 = p / zmax
    return (w11, w12, w21, w22, s), (w_v, w_m, w_r, sigma1, sigma2)


def _inradius(k, w, s):
    w11, w12, w21, w22 = w
    normals, inv_slack2 = k["normals"], k["inv_slack2"]
    worst = 0
    for i in range(normals.shape[-2]):
        n1, n2 = normals[..., i, 0], normals[..., i, 1]
        x, y = w11 * n1 + w21 * n2, w12 * n1 + w22 * n2
        qn2 = x * x + y * y  # |W^T n_i|^2
        # A facet whose normal W^T maps to 0 lies at infinity (the singular direction at beta = 0).
        term = jnp.where(qn2 > 0, qn2 * inv_slack2[..., i], 0)
        worst = jnp.maximum(worst, term)
    ok = (worst > 0) & (s > 0) & ~k["outside"]
    return jnp.where(ok, s * jax.lax.rsqrt(jnp.where(ok, worst, 1)), 0)


@functools.partial(jax.jit, static_argnames=("weighting",))
def _planar2_jit(arm, actuation, q, beta, weighting):
    k = _constants(arm, actuation, weighting)
    q2 = q[..., 1]
    (w11, w12, w21, w22, s), (w_v, w_m, w_r, sigma1, sigma2) = _indices(k, q2, beta)
    inradius = _inradius(k, (w11, w12, w21, w22), s)
    batch = w_m.shape
    c_omp = jnp.broadcast_to(k["c_omp"], batch)
    return Planar2Indices(w_v, w_m, w_r, jnp.stack([sigma1, sigma2], -1), c_omp, inradius)


def _check(arm, actuation, q, inv_mass):
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    if arm.n_links != 2:
        raise ValueError(f"arm: the closed form is for 2 links, got {arm.n_links}; use jaxime.extended_ime")
    if not isinstance(actuation, act_lib.Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if actuation.n_joints != 2:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has 2 links")
    dtype = arm.lengths.dtype
    q = as_float_array("q", q, dtype)
    if q.ndim < 1 or q.shape[-1] != 2:
        raise ValueError(f"q: expected shape (..., 2) for a 2-link arm, got {tuple(q.shape)}")
    check_finite("q", q)
    return q, _load_parameter("inv_mass", inv_mass, dtype)


@jax.jit
def _polytope_jit(arm, actuation, q, beta):
    k = _constants(arm, actuation, "min-norm")
    l1, l2 = k["l1"], k["l2"]
    c1, s1 = jnp.cos(q[..., 0]), jnp.sin(q[..., 0])
    c12, s12 = jnp.cos(q[..., 0] + q[..., 1]), jnp.sin(q[..., 0] + q[..., 1])
    (w11, w12, w21, w22, s), _ = _indices(k, q[..., 1], beta)
    inradius = _inradius(k, (w11, w12, w21, w22), s)
    c2 = c1 * c12 + s1 * s12  # cos q2
    # J in the world frame; K = G + beta M as in _indices.
    j11, j12, j21, j22 = -l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12
    det_j = k["l1l2"] * (c1 * s12 - s1 * c12)
    frob2 = k["a_g"] + k["d_g"] + 2 * k["h_g"] * c2
    det_j = jnp.where(jnp.abs(det_j) <= k["tol"] * frob2, 0, det_j)
    mfe = beta == 0
    b = jnp.where(mfe, 1, beta)
    a, d, hc = k["a_g"] + b * k["a_m"], k["d_g"] + b * k["d_m"], (k["h_g"] + b * k["h_m"]) * c2
    k11, k12, k22 = a + 2 * hc, d + hc, d
    det_k = d * (a - d) - hc * hc
    # Gravity torque G and M (at rest the bias torque is G alone).
    g = arm.gravity
    gx, gy = g[..., 0], g[..., 1]
    m1, m2, r1, r2 = arm.masses[..., 0], arm.masses[..., 1], arm.com[..., 0], arm.com[..., 1]
    g2 = -m2 * r2 * (-s12 * gx + c12 * gy)
    g1 = -m1 * r1 * (-s1 * gx + c1 * gy) - m2 * ((-l1 * s1 - r2 * s12) * gx + (l1 * c1 + r2 * c12) * gy)
    mm11 = k["a_m"] + 2 * k["h_m"] * c2
    mm12 = k["d_m"] + k["h_m"] * c2
    mm22 = k["d_m"]
    # Finite load: T = J adj(K) / det K, F_bias = -Lambda g - T G with Lambda^-1 = J M^-1 J^T + beta I.
    t11 = (j11 * k22 - j12 * k12) / det_k
    t12 = (j12 * k11 - j11 * k12) / det_k
    t21 = (j21 * k22 - j22 * k12) / det_k
    t22 = (j22 * k11 - j21 * k12) / det_k
    det_m = mm11 * mm22 - mm12 * mm12
    # J adj(M) J^T / det M
    p11, p12 = j11 * mm22 - j12 * mm12, j12 * mm11 - j11 * mm12
    p21, p22 = j21 * mm22 - j22 * mm12, j22 * mm11 - j21 * mm12
    li11 = (p11 * j11 + p12 * j12) / det_m + b
    li12 = (p11 * j21 + p12 * j22) / det_m
    li22 = (p21 * j21 + p22 * j22) / det_m + b
    det_li = li11 * li22 - li12 * li12
    fb_x = -(li22 * gx - li12 * gy) / det_li - (t11 * g1 + t12 * g2)
    fb_y = -(li11 * gy - li12 * gx) / det_li - (t21 * g1 + t22 * g2)
    # Infinite load, the end point held still: -J^-T G, over det J^2 as adjugates.
    aj11, aj12, aj21, aj22 = j22, -j12, -j21, j11  # adj(J)
    mv1 = -det_j * g1
    mv2 = -det_j * g2
    den = det_j * det_j
    fb_x = jnp.where(mfe, la.safe_div(aj11 * mv1 + aj21 * mv2, den), fb_x)
    fb_y = jnp.where(mfe, la.safe_div(aj12 * mv1 + aj22 * mv2, den), fb_y)

    vz = act_lib.zonotope_vertices(actuation)  # (..., 2M, 2), hoisted
    xs, ys = [], []
    for v in range(vz.shape[-2]):
        tx, ty = vz[..., v, 0], vz[..., v, 1]
        x = jnp.where(mfe, la.safe_div(aj11 * tx + aj21 * ty, det_j), t11 * tx + t12 * ty)
        y = jnp.where(mfe, la.safe_div(aj12 * tx + aj22 * ty, det_j), t21 * tx + t22 * ty)
        x, y = fb_x + x, fb_y + y
        xs.append(jnp.where(jnp.isnan(x), fb_x, x))
        ys.append(jnp.where(jnp.isnan(y), fb_y, y))
    flip = det_j < 0
    nv = len(xs)
    # Counter-clockwise: reversed order (starting from the old last vertex) where det J < 0.
    xs = [jnp.where(flip, xs[(nv - i) % nv], xs[i]) for i in range(nv)]
    ys = [jnp.where(flip, ys[(nv - i) % nv], ys[i]) for i in range(nv)]
    vertices = jnp.stack([jnp.stack(xs, -1), jnp.stack(ys, -1)], -1)

    normals_t = k["normals"]
    h = act_lib.support_offsets(actuation, normals_t)
    nc = jnp.sum(normals_t * act_lib.torque_center(actuation)[..., None, :], -1)
    sign = jnp.where(flip, -1, 1)
    units, plus, minus = [], [], []
    for i in range(normals_t.shape[-2]):
        n1, n2 = normals_t[..., i, 0], normals_t[..., i, 1]
        jx, jy = j11 * n1 + j12 * n2, j21 * n1 + j22 * n2
        kn1, kn2 = k11 * n1 + k12 * n2, k12 * n1 + k22 * n2
        ax_, ay_ = j22 * kn1 - j21 * kn2, -j12 * kn1 + j11 * kn2  # adj(J)^T K n
        dx, dy = jnp.where(mfe, jx, sign * ax_), jnp.where(mfe, jy, sign * ay_)
        size = la.safe_sqrt(dx * dx + dy * dy)
        ux, uy = dx / jnp.where(size > 0, size, 1), dy / jnp.where(size > 0, size, 1)
        qtn = jnp.where(mfe, size, la.safe_div(size, jnp.abs(det_j)))
        rp, rm = la.safe_div(h[..., i] + nc[..., i], qtn), la.safe_div(h[..., i] - nc[..., i], qtn)
        cp = jnp.where(ux == 0, 0, ux * fb_x) + jnp.where(uy == 0, 0, uy * fb_y)
        units.append((ux, uy))
        plus.append(cp + rp)
        minus.append(-cp + rm)
    normals = jnp.stack(
        [
            jnp.stack([u[0] for u in units] + [-u[0] for u in units], -1),
            jnp.stack([u[1] for u in units] + [-u[1] for u in units], -1),
        ],
        -1,
    )
    offsets = jnp.stack(plus + minus, -1)
    offsets = jnp.where(jnp.isnan(offsets), jnp.inf, offsets)
    center = jnp.stack([fb_x, fb_y], -1)
    count = jnp.full(inradius.shape, nv, jnp.int32)
    return ForcePolytope(vertices, normals, offsets, inradius, center, count)


def planar2_polytope(arm, actuation, q, inv_mass=0.0):
    """The exact force polygon of a 2-link arm at rest, in closed form.

    The same polygon as :func:`~jaxime.force_polytope` with ``qd = None``
    (vertices ``F_bias + Q^-1 v`` for the torque zonotope's ``2M`` vertices
    ``v``, counter-clockwise; one facet pair per actuator), written as
    elementwise expressions of ``q`` and ``inv_mass`` with the zonotope's data
    computed once. Gravity enters ``F_bias`` only; the inradius is that of
    :func:`planar2_indices`.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`.
      actuation: an :class:`~jaxime.Actuation` on 2 joints (``M`` actuators).
      q: ``(..., 2)`` joint angles [rad].
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``, broadcasting with the batch of ``q``.

    Returns:
      A :class:`~jaxime.ForcePolytope` with ``2M`` vertices and ``2M`` facets.
    """
    q, beta = _check(arm, actuation, q, inv_mass)
    return _polytope_jit(arm, actuation, q, beta)


def planar2_indices(arm, actuation, q, inv_mass=0.0, *, weighting="min-norm"):
    """The extended IME's indices and the exact polygon's inradius of a 2-link arm, in closed form.

    The same numbers as :func:`~jaxime.extended_ime` (``w_v``, ``w_m``, ``w_r``,
    ``sigma``, ``c_omp``) and :func:`~jaxime.force_polytope` (``inradius``), as
    elementwise expressions of ``q2`` and ``inv_mass`` with everything that does
    not depend on the posture computed once. None of them depends on ``q1``, the
    joint velocities or gravity (those move and turn the ellipse and the
    polygon without changing their shape), so none is asked for. Singular
    postures (``sin q2`` within the generic path's cut-off) give the exact
    limits: all indices 0 with a finite load; ``w_v = inf``, ``w_r = 0``,
    ``sigma_2 = 0`` at ``inv_mass = 0``. Never NaN; gradients are finite
    wherever the value is.

    Under ``jax.jit`` only the fields used are computed.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`.
      actuation: an :class:`~jaxime.Actuation` on 2 joints with any number ``M``
        of actuators.
      q: ``(..., 2)`` joint angles [rad].
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``, broadcasting with the batch of ``q``.
      weighting: ``"min-norm"`` (default) or ``"paper"``; see :func:`~jaxime.torque_ellipse`.

    Returns:
      A :class:`Planar2Indices` of the batch shape of ``q[..., 0]`` broadcast with ``inv_mass``.

    Example:
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> q = jnp.stack(jnp.meshgrid(th1, th2, indexing="ij"), -1)   # (n1, n2, 2)
      >>> jaxime.planar2_indices(arm, act, q, inv_mass=2.0).w_m.shape  # (n1, n2)
    """
    if weighting not in act_lib.WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {act_lib.WEIGHTINGS}, got {weighting!r}")
    q, beta = _check(arm, actuation, q, inv_mass)
    return _planar2_jit(arm, actuation, q, beta, weighting)
