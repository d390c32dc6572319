"""Where a planar arm's end point can go, and the postures that put it at a given point.

- :func:`posture_at_target`: the last two joints in closed form (two-link
  inverse kinematics, one elbow branch) for given first ``N - 2`` joints.
- :func:`self_motion_posture`: for a 3-link arm, the whole self-motion
  manifold of a target as a smooth, exact function of one angle (per loop).
- :func:`workspace_radii`: the annulus a planar arm with unlimited joints reaches.
"""

import jax.numpy as jnp

from ..core.internal import as_float_array
from ..core.internal import linalg as la


def safe_atan2(y, x):
    """``atan2`` with a zero gradient, not NaN, at the origin."""
    zero = (x == 0) & (y == 0)
    return jnp.where(zero, 0, jnp.arctan2(y, jnp.where(zero, 1, x)))


def safe_acos(c):
    """``acos`` of ``clip(c, -1, 1)`` with finite gradients at the ends."""
    c = jnp.clip(c, -1, 1)
    return safe_atan2(la.safe_sqrt(1 - c * c), c)


def wrap_angle(x):
    """Angles into ``[-pi, pi)``."""
    return jnp.mod(x + jnp.pi, 2 * jnp.pi) - jnp.pi


def workspace_radii(arm):
    """``(r_min, r_max)`` [m]: the annulus a planar arm with unlimited joints reaches.

    ``r_max`` is the sum of the link lengths, ``r_min = max(0, 2 l_max - r_max)``.
    """
    l = arm.lengths
    total = jnp.sum(l, -1)
    return jnp.maximum(2 * jnp.max(l, -1) - total, 0), total


def _check_target(arm, target, min_links):
    n = arm.n_links
    if n < min_links:
        raise ValueError(f"arm: expected at least {min_links} links, got {n}")
    target = as_float_array("target", target, arm.lengths.dtype)
    if target.ndim < 1 or target.shape[-1] != 2:
        raise ValueError(f"target: expected shape (..., 2) [m], got {tuple(target.shape)}")
    return target


def posture_at_target(arm, q_free, target, elbow=1.0):
    """The posture whose end point is at ``target``: ``N - 2`` joints given, the last two in closed form.

    The last two links (lengths ``a``, ``b``) reach from their base ``p`` (set
    by ``q_free``) to the target: ``cos q_N = (r^2 - a^2 - b^2) / (2 a b)``,
    ``r = |target - p|``, with ``sign(q_N) = elbow``. Where ``r`` lies outside
    ``[|a - b|, a + b]`` the nearest reachable distance is used instead and the
    gap is returned, so the result is exact where ``gap == 0``.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N >= 2`` links.
      q_free: ``(..., N - 2)`` [rad], the first joints (``(..., 0)`` for 2 links).
      target: ``(..., 2)`` [m].
      elbow: ``+1`` or ``-1`` (``0`` counts as ``+1``), broadcasting with the batch: the sign of ``q_N``.

    Returns:
      ``(q, gap)``: ``q`` ``(..., N)`` [rad] with the last two angles in
      ``[-pi, pi]``, and ``gap`` ``(...)`` [m], 0 where the target is met.

    Example:
      >>> arm = jaxime.PlanarArm.create([0.5, 0.4, 0.3])
      >>> q, gap = jaxime.planar.posture_at_target(arm, jnp.array([0.3]), jnp.array([0.6, 0.4]))
      >>> float(gap)
      0.0
      >>> [round(float(x), 4) for x in jaxime.planar.forward_kinematics(arm, q)]   # on the target
      [0.6, 0.4]
    """
    target = _check_target(arm, target, 2)
    n, dtype = arm.n_links, arm.lengths.dtype
    q_free = as_float_array("q_free", q_free, dtype)
    if q_free.ndim < 1 or q_free.shape[-1] != n - 2:
        raise ValueError(f"q_free: expected shape (..., {n - 2}) for a {n}-link arm, got {tuple(q_free.shape)}")
    l = arm.lengths
    a, b = l[..., n - 2], l[..., n - 1]
    px, py, phi = 0.0, 0.0, 0.0
    for i in range(n - 2):
        phi = phi + q_free[..., i]
        px, py = px + l[..., i] * jnp.cos(phi), py + l[..., i] * jnp.sin(phi)
    dx, dy = target[..., 0] - px, target[..., 1] - py
    r = la.safe_sqrt(dx * dx + dy * dy)
    lo, hi = jnp.abs(a - b), a + b
    gap = jnp.maximum(r - hi, 0) + jnp.maximum(lo - r, 0)
    rc = jnp.clip(r, lo, hi)
    c = jnp.clip((rc * rc - a * a - b * b) / (2 * a * b), -1, 1)
    sign = jnp.where(jnp.asarray(elbow, dtype) < 0, -1.0, 1.0).astype(dtype)
    s = sign * la.safe_sqrt(1 - c * c)
    q_b = safe_atan2(s, c)
    q_a = wrap_angle(safe_atan2(dy, dx) - safe_atan2(b * s, a + b * c) - phi)
    batch = jnp.broadcast_shapes(q_free.shape[:-1], q_a.shape)
    parts = [
        jnp.broadcast_to(q_free, batch + (n - 2,)),
        jnp.broadcast_to(q_a, batch)[..., None],
        jnp.broadcast_to(q_b, batch)[..., None],
    ]
    return jnp.concatenate(parts, -1), jnp.broadcast_to(gap, batch)


def self_motion_loops(arm, target):
    """The arcs of ``alpha = q_1 - atan2(target)`` from which a 3-link arm reaches ``target``.

    The last two links reach the target from their base ``l_1 (cos q_1, sin q_1)``
    iff its distance ``rho`` to the target lies in ``[|l_2 - l_3|, l_2 + l_3]``,
    i.e. ``cos alpha`` lies between two bounds. Each arc ``[c - h, c + h]`` ends
    where the last two links are stretched or folded; the manifold over it is a
    loop (out on one elbow branch, back on the other). When no bound binds,
    every ``alpha`` reaches and each elbow branch is a loop of its own.

    Returns:
      ``(center, half, periodic)``, each ``(..., 2)`` for loops ``0, 1`` (the
      same arc twice when there is one).
    """
    target = _check_target(arm, target, 3)
    l = arm.lengths
    l1, a, b = l[..., 0], l[..., 1], l[..., 2]
    R = la.safe_norm(target)
    den = 2 * l1 * R
    kappa_hi = la.safe_div(R * R + l1 * l1 - (a + b) ** 2, den)
    kappa_lo = la.safe_div(R * R + l1 * l1 - (a - b) ** 2, den)
    free_hi, free_lo = kappa_hi <= -1, kappa_lo >= 1
    c_hi, c_lo = safe_acos(kappa_hi), safe_acos(kappa_lo)
    sign = jnp.array([1.0, -1.0], c_hi.dtype)
    two_arcs = ~free_lo & ~free_hi
    center = jnp.where(free_lo, 0.0, jnp.where(free_hi, jnp.pi, 0.5 * (c_lo + c_hi)))[..., None] * jnp.where(
        two_arcs[..., None], sign, 1.0
    )
    half = jnp.where(free_lo, c_hi, jnp.where(free_hi, jnp.pi - c_lo, 0.5 * (c_hi - c_lo)))[..., None] * jnp.ones(
        2, c_hi.dtype
    )
    periodic = jnp.broadcast_to((free_lo & free_hi)[..., None], half.shape)
    return center, half, periodic


def self_motion_posture(arm, angle, target, loop=0):
    """A posture of a 3-link arm with its end point at ``target``, exact for every ``angle``.

    The self-motion manifold is one or two closed loops (see
    :func:`self_motion_loops`). On an arc ``[c - h, c + h]`` of ``alpha = q_1 -
    atan2(target)``, ``alpha = c + h cos(angle)`` with the elbow branch
    ``sign(sin angle)``: a smooth parametrisation through the points where the
    branch flips (there ``q_3`` passes through 0 or ``pi``). Where every
    ``alpha`` reaches, ``alpha = angle`` on elbow branch ``+1`` (loop 0) or
    ``-1`` (loop 1). Either way ``angle`` is ``2 pi``-periodic.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with 3 links.
      angle: ``(...)`` [rad], the position along the loop.
      target: ``(..., 2)`` [m], inside the workspace annulus.
      loop: ``0`` or ``1`` (broadcasting); both give the same loop when there is one.

    Returns:
      ``(q, gap)`` as :func:`posture_at_target` (``gap`` is 0 up to rounding for
      a target in the workspace).
    """
    target = _check_target(arm, target, 3)
    if arm.n_links != 3:
        raise ValueError(f"arm: self_motion_posture is for 3-link arms, got {arm.n_links} links; use posture_at_target")
    dtype = arm.lengths.dtype
    angle = as_float_array("angle", angle, dtype)
    center, half, periodic = self_motion_loops(arm, target)
    second = jnp.asarray(loop) % 2 == 1
    pick = lambda x: jnp.where(second, x[..., 1], x[..., 0])
    c, h, per = pick(center), pick(half), pick(periodic)
    alpha = jnp.where(per, angle, c + h * jnp.cos(angle))
    elbow = jnp.where(per, jnp.where(second, -1.0, 1.0), jnp.where(jnp.sin(angle) < 0, -1.0, 1.0))
    q1 = wrap_angle(safe_atan2(target[..., 1], target[..., 0]) + alpha)
    return posture_at_target(arm, q1[..., None], target, elbow)


def edge_posture(arm, target):
    """The posture on the edge of the workspace annulus nearest ``target``, ``(..., N)``.

    Outer edge: every link along the target's direction. Inner edge (``r_min >
    0``): the longest link along it and the others folded back.
    """
    l = arm.lengths
    n = arm.n_links
    theta = safe_atan2(target[..., 1], target[..., 0])
    r_min, r_max = workspace_radii(arm)
    r = la.safe_norm(target)
    inner = (r_min > 0) & (r < 0.5 * (r_min + r_max))
    folded = jnp.where(jnp.arange(n) == jnp.argmax(l), 0.0, jnp.pi)
    phi = theta[..., None] + jnp.where(inner[..., None], folded, 0.0)
    return wrap_angle(jnp.concatenate([phi[..., :1], jnp.diff(phi, axis=-1)], -1))


def project_to_workspace(arm, target, tol):
    """``(moved, inside, edge)``: the target moved onto the workspace annulus, whether it was on
    it, and whether it is on its edge, each within ``tol`` [m]."""
    r_min, r_max = workspace_radii(arm)
    r = la.safe_norm(target)
    inside = (r >= r_min - tol) & (r <= r_max + tol)
    edge = (r >= r_max - tol) | ((r_min > 0) & (r <= r_min + tol))
    rc = jnp.clip(r, r_min, r_max)
    unit = jnp.where(
        (r > 0)[..., None], target / jnp.where(r > 0, r, 1)[..., None], jnp.array([1.0, 0.0], target.dtype)
    )
    moved = jnp.where(((r < r_min) | (r > r_max))[..., None], unit * rc[..., None], target)
    return moved, inside, edge
