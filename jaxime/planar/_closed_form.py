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

The polygon's inradius about the ellipse's centre (the image of the torque
zonotope's centre) is ``min_i h_i / |Q^T n_i|`` over the zonotope's facet
normals ``n_i`` (one per actuator) with support ``h_i``; ``|Q^T n_i| = |W^T n_i| / s``.
The polygon itself is :func:`~jaxime.force_polytope`.
"""

import functools

import jax
import jax.numpy as jnp

from ..core import facet_normals, torque_ellipse
from ..core.internal import (
    check_weighting,
    generator_scale,
    in_units_of_generators,
    load_parameter,
    propagate_nan,
    pytree_dataclass,
    singular_cutoff,
    support_offsets,
    with_load_derivative,
)
from ._measures import check_arm, joint_array


@pytree_dataclass
class Planar2Indices:
    """Indices of a 2-link arm at each posture; leading axes ``...`` are the batch.

    Attributes:
      w_v: ``(...)``, ``prod 1 / sigma_i``, proportional to the ellipse's area.
      w_m: ``(...)``, ``1 / sigma_1`` [N], the ellipse's shortest semi-axis.
      w_r: ``(...)``, ``sigma_2 / sigma_1``, 1 for a circle.
      sigma: ``(..., 2)``, descending singular values of ``c_omp P Q``.
      c_omp: ``(...)``, the compensation factor (the same at every posture).
      inradius: ``(...)`` [N], the exact force polygon's inradius about the
        ellipse's centre: the force guaranteed in every direction.
    """

    w_v: jnp.ndarray
    w_m: jnp.ndarray
    w_r: jnp.ndarray
    sigma: jnp.ndarray
    c_omp: jnp.ndarray
    inradius: jnp.ndarray


def _hypot(x, y):
    # Scaled by the larger entry: x^2 + y^2 would underflow at tiny loads near a singular posture.
    return jnp.hypot(x, y)


@pytree_dataclass
class _Constants:
    """What does not depend on the posture, as arrays of the parameters' batch shape."""

    l1: jnp.ndarray
    l2: jnp.ndarray
    l1l2: jnp.ndarray
    a_g: jnp.ndarray  # K = G + beta M: the constant and cos(q2) parts of its entries
    a_m: jnp.ndarray
    d_g: jnp.ndarray
    d_m: jnp.ndarray
    h_g: jnp.ndarray
    h_m: jnp.ndarray
    r11: jnp.ndarray  # E = R^T R with R = [[r11, r12], [0, r22]]
    r12: jnp.ndarray
    r22: jnp.ndarray
    sqrt_det_e: jnp.ndarray
    c_omp: jnp.ndarray
    normals: jnp.ndarray  # (..., M, 2), the torque zonotope's facet normals
    inv_h2: jnp.ndarray  # (..., M), 1 / h_i^2 (0 for a missing facet)


def _constants(arm, actuation, weighting):
    l1, l2 = arm.lengths[..., 0], arm.lengths[..., 1]
    m1, m2 = arm.masses[..., 0], arm.masses[..., 1]
    r1, r2 = arm.com[..., 0], arm.com[..., 1]
    i1, i2 = arm.inertia[..., 0], arm.inertia[..., 1]
    ell = torque_ellipse(actuation, weighting)
    e = ell.weight
    e11, e12, e22 = e[..., 0, 0], 0.5 * (e[..., 0, 1] + e[..., 1, 0]), e[..., 1, 1]
    r11 = jnp.sqrt(e11)
    r12 = e12 / r11
    r22 = jnp.sqrt(jnp.maximum(e22 - r12 * r12, 0))
    normals = facet_normals(actuation)
    h = support_offsets(actuation, normals)
    exists = jnp.sum(normals * normals, -1) > 0
    inv_h2 = jnp.where(exists, 1 / jnp.where(exists, h * h, 1), 0)
    return _Constants(
        l1=l1,
        l2=l2,
        l1l2=l1 * l2,
        a_g=l1 * l1 + l2 * l2,
        a_m=m1 * r1 * r1 + i1 + m2 * (l1 * l1 + r2 * r2) + i2,
        d_g=l2 * l2,
        d_m=m2 * r2 * r2 + i2,
        h_g=l1 * l2,
        h_m=m2 * l1 * r2,
        r11=r11,
        r12=r12,
        r22=r22,
        sqrt_det_e=r11 * r22,
        c_omp=ell.c_omp,
        normals=normals,
        inv_h2=inv_h2,
    )


def _indices(k, q2, beta, held):
    """``((w11, w12, w21, w22, s, |det J|), (w_v, w_m, w_r, sigma1, sigma2))``; ``held`` picks the ``beta = 0`` formulas."""
    c2, s2 = jnp.cos(q2), jnp.sin(q2)
    l1, l2 = k.l1, k.l2
    det_j = k.l1l2 * s2
    # The generic path's cut-off, with |J|_F^2 = l1^2 + l2^2 + 2 l1 l2 c2.
    frob2 = k.a_g + k.d_g + 2 * k.h_g * c2
    det_j = jnp.where(jnp.abs(det_j) <= singular_cutoff(frob2, 2, 2, det_j.dtype), 0, det_j)
    mfe = held
    # M = [[a_m + 2 h_m c2, d_m + h_m c2], [d_m + h_m c2, d_m]] (rotation-free part).
    m11, m12, m22 = k.a_m + 2 * k.h_m * c2, k.d_m + k.h_m * c2, k.d_m
    det_m = m11 * m22 - m12 * m12
    # J' = J at q1 = 0 = [[-l2 s2, -l2 s2], [l1 + l2 c2, l2 c2]]; adj(J') = [[l2 c2, l2 s2], [-(l1 + l2 c2), -l2 s2]].
    l2c, l2s = l2 * c2, l2 * s2
    j11, j12, j21, j22 = -l2s, -l2s, l1 + l2c, l2c
    a11, a12, a21, a22 = l2c, l2s, -(l1 + l2c), -l2s
    # det K = det J^2 + beta tr(J adj(M) J^T) + beta^2 det M: positive terms, no cancellation.
    quad = lambda x, y: m22 * x * x - 2 * m12 * x * y + m11 * y * y  # (x, y) adj(M) (x, y)^T
    det_k = det_j * det_j + beta * (quad(j11, j12) + quad(j21, j22)) + beta * beta * det_m
    # W = K adj(J') = det J J'^T + beta M adj(J') (as G adj(J') = det J J'^T); J'^T at beta = 0.
    w11 = jnp.where(mfe, j11, det_j * j11 + beta * (m11 * a11 + m12 * a21))
    w12 = jnp.where(mfe, j21, det_j * j21 + beta * (m11 * a12 + m12 * a22))
    w21 = jnp.where(mfe, j12, det_j * j12 + beta * (m12 * a11 + m22 * a21))
    w22 = jnp.where(mfe, j22, det_j * j22 + beta * (m12 * a12 + m22 * a22))
    z11 = k.r11 * w11 + k.r12 * w21
    z12 = k.r11 * w12 + k.r12 * w22
    z21 = k.r22 * w21
    z22 = k.r22 * w22
    zmax = 0.5 * (_hypot(z11 + z22, z21 - z12) + _hypot(z11 - z22, z21 + z12))
    abs_j = jnp.abs(det_j)
    s = jnp.where(mfe, 1, abs_j)
    p = jnp.where(mfe, abs_j, det_k) * k.sqrt_det_e
    w_m = s / zmax
    w_v = jnp.where(p > 0, s / jnp.where(p > 0, p, 1), jnp.inf)
    w_r = (p / zmax) * (s / zmax)  # as two ratios: zmax^2 would underflow at tiny loads
    sigma1 = jnp.where(s > 0, zmax / jnp.where(s > 0, s, 1), jnp.inf)
    sigma2 = p / zmax
    return (w11, w12, w21, w22, s, abs_j), (w_v, w_m, w_r, sigma1, sigma2)


def _inradius(k, w, s):
    w11, w12, w21, w22 = w
    normals, inv_h2 = k.normals, k.inv_h2
    worst = 0
    for i in range(normals.shape[-2]):
        n1, n2 = normals[..., i, 0], normals[..., i, 1]
        x, y = w11 * n1 + w21 * n2, w12 * n1 + w22 * n2
        qn2 = x * x + y * y  # |W^T n_i|^2
        # A facet whose normal W^T maps to 0 lies at infinity (the singular direction at beta = 0).
        term = jnp.where(qn2 > 0, qn2 * inv_h2[..., i], 0)
        worst = jnp.maximum(worst, term)
    ok = (worst > 0) & (s > 0)
    return jnp.where(ok, s * jax.lax.rsqrt(jnp.where(ok, worst, 1)), 0)


@functools.partial(jax.jit, static_argnames=("weighting",))
def _planar2_jit(arm, actuation, q, beta, weighting):
    # In units of the longest link and of the largest generator, then back: every power of a
    # length or a torque below stays of order one.
    length = jnp.max(arm.lengths, -1)
    torque = generator_scale(actuation)
    unit_arm = arm.replace(
        lengths=arm.lengths / length[..., None],
        com=arm.com / length[..., None],
        inertia=arm.inertia / (length**2)[..., None],
    )
    k = _constants(unit_arm, in_units_of_generators(actuation), weighting)
    q2 = q[..., 1]

    def values(k, q2, beta, held):
        w, (w_v, w_m, w_r, sigma1, sigma2) = _indices(k, q2, beta, held)
        return (w_v, w_m, w_r, sigma1, sigma2, _inradius(k, w[:4], w[4])), w[5]

    (w_v, w_m, w_r, sigma1, sigma2, inradius), abs_j = values(k, q2, beta, beta == 0)
    # At the held end point, d / d inv_mass is the finite-load formulas' one-sided derivative.
    active = (beta == 0) & (abs_j > 0)
    # Inactive entries evaluate the finite-load formulas at beta = 1, where they are finite.
    finite = lambda b, ops: values(ops[0], ops[1], jnp.where(ops[2], b, 1), jnp.zeros_like(b, bool))[0]
    w_v, w_m, w_r, sigma1, sigma2, inradius = with_load_derivative(
        (w_v, w_m, w_r, sigma1, sigma2, inradius), finite, beta, active, (k, q2, active)
    )
    f = torque / length  # the unit of force
    w_v, w_m, inradius, sigma1, sigma2 = w_v * f * f, w_m * f, inradius * f, sigma1 / f, sigma2 / f
    batch = w_m.shape
    c_omp = jnp.broadcast_to(k.c_omp, batch)
    out = Planar2Indices(w_v, w_m, w_r, jnp.stack([sigma1, sigma2], -1), c_omp, inradius)
    params = jnp.concatenate([arm.lengths, arm.masses, arm.com, arm.inertia], -1)
    bad = jnp.isnan(q2) | jnp.isnan(beta) | jnp.any(jnp.isnan(params), -1)
    bad = (
        bad
        | jnp.any(jnp.isnan(actuation.alignment), (-1, -2))
        | jnp.any(jnp.isnan(actuation.lower) | jnp.isnan(actuation.upper), -1)
    )
    return propagate_nan(out, bad)


def _check(arm, actuation, q, inv_mass, check):
    check_arm(arm, actuation)
    if arm.n_links != 2:
        raise ValueError(f"arm: the closed form is for 2 links, got {arm.n_links}; use jaxime.extended_ime")
    return joint_array("q", q, arm, check), load_parameter("inv_mass", inv_mass, arm.lengths.dtype, check)


def planar2_indices(arm, actuation, q, inv_mass=0.0, *, weighting="min-norm", check=False):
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
      check: check traced values too; see :func:`~jaxime.extended_ime`.

    Returns:
      A :class:`Planar2Indices` of the batch shape of ``q[..., 0]`` broadcast with ``inv_mass``.

    Example:
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> th1, th2 = jnp.linspace(-jnp.pi, jnp.pi, 5), jnp.linspace(0.1, 3.0, 4)
      >>> q = jnp.stack(jnp.meshgrid(th1, th2, indexing="ij"), -1)   # (5, 4, 2)
      >>> out = jaxime.planar2_indices(arm, act, q, inv_mass=2.0)
      >>> out.w_m.shape
      (5, 4)
    """
    check_weighting(weighting)
    q, beta = _check(arm, actuation, q, inv_mass, check)
    return _planar2_jit(arm, actuation, q, beta, weighting)
