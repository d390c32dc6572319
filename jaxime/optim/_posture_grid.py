"""Brute-force posture search on a regular grid: the reference for :func:`optimize_posture`."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..planar import forward_kinematics, posture_at_target
from ..planar.internal import edge_posture, project_to_workspace
from ._posture import PostureResult
from ._posture_objectives import group_of, group_value, joint_bounds, posture_objective, prepare, sqrt_eps


@functools.partial(jax.jit, static_argnames=("group", "nf", "has_target"))
def _grid_chunk(arm, actuation, pts, t, im, d, lo, hi, which, *, group, nf, has_target):
    z, br = pts[:, :nf], pts[:, nf]
    if has_target:
        q, gap = posture_at_target(arm, z, t, br)
        ok = (gap <= 1e-3 * sqrt_eps(pts.dtype) * jnp.sum(arm.lengths)) & jnp.all((q >= lo) & (q <= hi), -1)
    else:
        q, ok = z, jnp.ones(z.shape[0], bool)
    f = jax.vmap(lambda q: group_value(arm, actuation, q, group, which, im, d))(q)
    f = jnp.where(ok & ~jnp.isnan(f), f, -jnp.inf)
    i = jnp.argmax(f)
    return q[i], f[i], jnp.any(ok)


def grid_search_posture(
    arm,
    actuation,
    objective="w_m",
    *,
    resolution=201,
    inv_mass=0.0,
    direction=None,
    target=None,
    joint_lower=None,
    joint_upper=None,
    chunk=1 << 16,
):
    """The best posture on a regular grid: the brute-force reference for :func:`optimize_posture`.

    Without a target the grid spans every joint's limits (``resolution^N``
    postures, limits included); with one it spans the first ``N - 2`` joints,
    each with both elbow branches of the last two in closed form (for 3 links:
    a sweep of ``q_1`` along the self-motion manifold). One target, load and
    direction per call, evaluated in chunks of ``chunk`` postures.

    Returns:
      A :class:`PostureResult` without batch axes (its one "restart" is the grid).
    """
    _, im, d, t = prepare(arm, actuation, objective, inv_mass, direction, target)
    group, which = group_of(objective)
    actuation = actuation.replace(names=None)
    if t.shape[0] != 1:
        raise ValueError(f"grid_search_posture: one case per call, got {t.shape[0]} (targets, loads or directions)")
    n, dtype = arm.n_links, arm.lengths.dtype
    lo, hi = joint_bounds(arm, joint_lower, joint_upper)
    has_target = target is not None
    nf = n - 2 if has_target else n
    inside, tt = jnp.array(True), t[0]
    if has_target:
        moved, inside_b, edge_b = project_to_workspace(arm, t, sqrt_eps(dtype) * float(jnp.sum(arm.lengths)))
        tt, inside = moved[0], inside_b[0]
        if bool(edge_b[0]):
            q = edge_posture(arm, tt)
            f = posture_objective(arm, actuation, q, objective, inv_mass=im[0], direction=d[0])
            end = forward_kinematics(arm, q)
            return PostureResult(q, f, jnp.array(True), inside, end, tt, q[None], f[None], jnp.array([-1]))
    axes = [np.linspace(float(lo[i]), float(hi[i]), int(resolution)) for i in range(nf)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, nf) if nf else np.zeros((1, 0))
    branches = (1.0, -1.0) if has_target else (1.0,)
    pts = np.concatenate([np.concatenate([pts, np.full((len(pts), 1), b)], 1) for b in branches])
    size = min(int(chunk), len(pts))
    pad = (-len(pts)) % size
    pts = np.concatenate([pts, np.repeat(pts[:1], pad, 0)]) if pad else pts
    best_q, best_f, any_ok = None, -np.inf, False
    for s in range(0, len(pts), size):
        q, f, ok = _grid_chunk(
            arm,
            actuation,
            jnp.asarray(pts[s : s + size], dtype),
            tt,
            im[0],
            d[0],
            lo,
            hi,
            jnp.asarray(which),
            group=group,
            nf=nf,
            has_target=has_target,
        )
        any_ok |= bool(ok)
        if best_q is None or float(f) > best_f:
            best_q, best_f = q, float(f)
    f = jnp.asarray(best_f, dtype)
    end = forward_kinematics(arm, best_q)
    reachable = jnp.asarray(any_ok) & inside
    return PostureResult(
        best_q, f, jnp.array(True), reachable, end, tt if has_target else end, best_q[None], f[None], jnp.array([-1])
    )
