"""A chain's kinematics and dynamics at a batch of postures: the recursions, unrolled and compiled.

The math, for one posture, in world coordinates (body ``k`` is the child link
of moving joint ``k``, with every link fixed to it fused in; parents before
children):

- Forward kinematics: joint ``k``'s axis is ``z_k = R_p R0_k a_k`` at
  ``o_k = p_p + R_p p0_k`` (``R0_k, p0_k`` its URDF origin, the fused and locked
  links before it folded in; ``R_p, p_p`` its parent body's pose). A revolute
  joint turns its body, ``R_k = R_p R0_k (I + sin q [a]x + (1 - cos q) [a]x^2)``
  (Rodrigues), a prismatic one slides it, ``p_k = o_k + z_k q``.
- Unit twists at the world origin: ``S_k = (s_w, s_v) = (z_k, o_k x z_k)``
  (revolute) or ``(0, z_k)`` (prismatic). Body ``k`` moves with ``sum_{j above
  k} S_j qd_j``: angular velocity ``w``, and a point ``x`` of it at ``v0 + w x x``.
- Tip Jacobian: column ``j`` (joints above the tip's body) is ``(s_v + s_w x x,
  s_w)``; zero elsewhere.
- Mass matrix by the composite-rigid-body algorithm in world coordinates: each
  body's spatial inertia at the origin, ``(m, h = m c, I_O = I_c + m (|c|^2 E -
  c c^T))`` (``I_c = R I R^T``), summed over subtrees into ``(m, h, I)_j``; then
  ``M_ij = S_i . (f_j, t_j)`` for ``i`` above ``j``, with the composite wrench
  ``f_j = m s_v + s_w x h``, ``t_j = I s_w + h x s_v``.
- Velocity terms by forward-mode autodiff: the bias accelerations (at ``qdd =
  0``) of every centre of mass and of the tip are ``d/dt`` of their velocities,
  one ``jax.jvp`` of ``q -> (velocities at (q, qd))`` along ``qd``. This gives
  ``Jd qd`` directly; nothing is differentiated twice.
- Bias torque ``h = C(q, qd) qd + G(q)`` by Newton-Euler: each body's wrench
  ``f = m (a_c - g)``, ``t = I_c alpha + w x I_c w + c x f`` at the origin,
  summed over subtrees and projected, ``h_j = S_j . (f, t)_j``.

Everything except the batch ``vmap`` and the forward-kinematics products
(see :func:`_frames`) is elementwise arithmetic on ``(3,)`` and ``(3, 3)``
arrays and ``(N, N)`` masks known at trace time; there is no ``jnp.linalg``
call. The model is that of the URDF's ``<inertial>``,
``<joint>`` origins and axes (pinocchio's): no armature, damping or friction.
Cost, N joints: O(N^2) multiply-adds per posture (about 3000 for the Panda).
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Dynamics
from ..core.internal import is_concrete, linalg
from ._setup import AXES

# ----------------------------------------------------------------------------- one posture


def _cross(a, b):
    """``a x b`` over the last axis (length 3), unrolled."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def _dot(a, b):
    """``a . b`` over the last axis (length 3)."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _skew(a):
    """``[a]x`` with ``[a]x b = a x b``, for ``a (..., 3)``."""
    zero = jnp.zeros_like(a[..., 0])
    x, y, z = a[..., 0], a[..., 1], a[..., 2]
    return jnp.stack([jnp.stack([zero, -z, y], -1), jnp.stack([z, zero, -x], -1), jnp.stack([-y, x, zero], -1)], -2)


def _over(mask, x):
    """``out[j] = sum_k mask[j, k] x[k]`` for a static 0/1 ``mask (N, N)``, unrolled over ``k``."""
    out = None
    for k in range(mask.shape[1]):
        if mask[:, k].any():
            term = jnp.asarray(mask[:, k], x.dtype).reshape((-1,) + (1,) * (x.ndim - 1)) * x[k]
            out = term if out is None else out + term
    return out


@functools.cache
def _topology(parents):
    """Static masks: ``above[j, k]``, joint ``j`` is ``k`` or one of its ancestors; its transpose
    ``below[k, j]``, body ``j`` is in joint ``k``'s subtree."""
    n = len(parents)
    above = np.zeros((n, n), bool)
    for k in range(n):
        j = k
        while j >= 0:
            above[j, k] = True
            j = parents[j]
    return above, above.T.copy()


def _matmul(a, b):
    return jnp.matmul(a, b, precision=jax.lax.Precision.HIGHEST)


def _frames(arm, q):
    """Bodies' world rotations ``(N, 3, 3)`` and positions ``(N, 3)``; joints' world axes ``z`` and origins ``o``.

    A revolute joint turns its body by ``Rodrigues(a, q) = I + sin q [a]x + (1 - cos q) [a]x^2``, so
    its frame is ``R_p R0 (I + s K + t K^2)``; ``R0``, ``R0 K`` and ``R0 K^2`` do not depend on ``q``.

    This sequential chain of 3x3 products is the one place that uses ``jnp.matmul`` (at full precision: no TF32 on GPUs) rather than
    the unrolled products: on XLA:CPU it compiled twice as fast and ran 1.5x faster for the Panda
    (4 s against 9 s; 1.9e5 against 1.3e5 postures/s per core, float64), because under ``jvp`` the
    unrolled form triples into thousands of slices and broadcasts.
    """
    k1 = _skew(arm.axis)
    k2 = _matmul(k1, k1)
    r0k1, r0k2 = _matmul(arm.origin_rotation, k1), _matmul(arm.origin_rotation, k2)
    rots, poss, axes, origins = [], [], [], []
    for k, parent in enumerate(arm.parents):
        if arm.kinds[k] == "prismatic":
            local = arm.origin_rotation[k]
        else:
            local = arm.origin_rotation[k] + jnp.sin(q[k]) * r0k1[k] + (1 - jnp.cos(q[k])) * r0k2[k]
        z, o = _matmul(arm.origin_rotation[k], arm.axis[k]), arm.origin_position[k]
        if parent >= 0:
            rot_p, pos_p = rots[parent], poss[parent]
            local, z, o = _matmul(rot_p, local), _matmul(rot_p, z), pos_p + _matmul(rot_p, o)
        rots.append(local)
        poss.append(o + z * q[k] if arm.kinds[k] == "prismatic" else o)
        axes.append(z)
        origins.append(o)
    return jnp.stack(rots), jnp.stack(poss), jnp.stack(axes), jnp.stack(origins)


def _motions(arm, z, o):
    """Joints' unit twists at the world origin ``(s_w, s_v)``, each ``(N, 3)``: ``(z, o x z)``
    (revolute) or ``(0, z)`` (prismatic)."""
    prismatic = np.array([k == "prismatic" for k in arm.kinds])[:, None]
    return jnp.where(prismatic, 0, z), jnp.where(prismatic, z, _cross(o, z))


def _kinematics(arm, q, qd):
    """Velocities of the centres of mass ``(N, 3)``, of the bodies (angular, ``(N, 3)``) and of the tip
    ``(3,)`` at ``(q, qd)``, and as aux the frames they come from.

    Body ``k``'s twist at the world origin is ``sum_{j above k} S_j qd_j``: its angular velocity
    ``w`` and the velocity ``v0`` of its point at the origin; a point ``x`` of it moves at ``v0 + w x x``.
    """
    rot, pos, z, o = _frames(arm, q)
    com = pos + linalg.mv(rot, arm.com)
    tip = pos[-1] + linalg.mv(rot[-1], arm.tip)
    s_w, s_v = _motions(arm, z, o)
    _, below = _topology(arm.parents)
    w = _over(below, s_w * qd[:, None])
    v0 = _over(below, s_v * qd[:, None])
    v_com = v0 + _cross(w, com)
    v_tip = v0[-1] + _cross(w[-1], tip)
    return (v_com, w, v_tip), (rot, com, tip, s_w, s_v)


def _one(arm, q, qd):
    """``(J, Jd qd, M, h, gravity)`` at one posture ``q (N,)``, velocity ``qd (N,)``."""
    above, below = _topology(arm.parents)
    # Forward mode along qd: d/dt of the velocities at qdd = 0 are the bias accelerations (Jd qd
    # for every centre of mass and the tip), in one pass.
    velocities = functools.partial(_kinematics, arm, qd=qd)
    (_, w, _), (a_com, alpha, a_tip), aux = jax.jvp(velocities, (q,), (qd,), has_aux=True)
    rot, com, tip, s_w, s_v = aux

    # The tip's Jacobian: column j is (s_v + s_w x tip, s_w) for the joints above the last body.
    moves = above[:, -1][:, None]
    lin = jnp.where(moves, s_v + _cross(s_w, tip), 0)
    ang = jnp.where(moves, s_w, 0)

    # CRBA in world coordinates. Spatial inertia at the world origin (m, h = m c, I_O = I_c +
    # m (|c|^2 E - c c^T)): a subtree's is the sum of its bodies'. M_ij = S_i . (I_j S_j), the
    # composite wrench I S = (f, t) = (m s_v + s_w x h, I_O s_w + h x s_v), for i above j.
    mass, eye = arm.mass, jnp.eye(3, dtype=q.dtype)
    inertia = linalg.mm(linalg.mm(rot, arm.inertia), linalg.mT(rot))  # about the coms, world axes
    first = mass[:, None] * com
    about_origin = inertia + mass[:, None, None] * (
        _dot(com, com)[:, None, None] * eye - com[:, :, None] * com[:, None, :]
    )
    m_c, h_c, i_c = _over(above, mass), _over(above, first), _over(above, about_origin)
    f = m_c[:, None] * s_v + _cross(s_w, h_c)
    t = linalg.mv(i_c, s_w) + _cross(h_c, s_v)
    m_ij = linalg.mm(s_w, linalg.mT(t)) + linalg.mm(s_v, linalg.mT(f))  # [i, j] = S_i . (I_j S_j)
    mass_matrix = jnp.where(above, m_ij, jnp.where(below, linalg.mT(m_ij), 0))

    # h = C qd + G: each body's Newton-Euler wrench at the world origin, summed over subtrees, on S_j.
    force = mass[:, None] * (a_com - arm.gravity)
    moment = linalg.mv(inertia, alpha) + _cross(w, linalg.mv(inertia, w)) + _cross(com, force)
    force, moment = _over(above, force), _over(above, moment)
    bias = _dot(s_w, moment) + _dot(s_v, force)

    rows = np.array([AXES.index(a) for a in arm.axes])
    frame = arm.frame
    jac = jnp.concatenate([linalg.mm(frame, linalg.mT(lin)), linalg.mm(frame, linalg.mT(ang))])[rows]
    jdqd = jnp.concatenate([linalg.mv(frame, a_tip), linalg.mv(frame, alpha[-1])])[rows]
    gravity = jnp.concatenate([linalg.mv(frame, arm.gravity), jnp.zeros_like(arm.gravity)])[rows]
    return jac, jdqd, mass_matrix, bias, gravity


def _bucket(total):
    """The batch size compiled for ``total`` postures: ``total`` rounded up to three significant bits
    (1, 2, ..., 8, 10, 12, 14, 16, 20, ...): at most 25% more work, four programs per doubling."""
    step = 1 << max(total.bit_length() - 3, 0)
    return -(-total // step) * step


def _padded(q):
    """Concrete postures ``(..., N)`` as ``(B, N)``, ``B = _bucket(total)``, padded with copies of the
    first posture (compiling takes seconds; any batch size then reuses a few programs)."""
    flat = q.reshape(-1, q.shape[-1])
    total = flat.shape[0]
    size = _bucket(total) if total else 0
    if size == total:
        return flat
    return jnp.concatenate([flat, jnp.broadcast_to(flat[:1], (size - total, flat.shape[1]))])


def batched(fn, arm, *xs):
    """``fn(arm, *flat)`` on the flattened batch of ``xs`` (each ``(..., N)``), reshaped back."""
    batch = xs[0].shape[:-1]
    total = int(np.prod(batch, dtype=int))
    if all(is_concrete(x) for x in xs):
        out = fn(arm, *(_padded(x) for x in xs))
    else:
        out = fn(arm, *(x.reshape(-1, x.shape[-1]) for x in xs))
    trim = lambda y: y if y.shape[0] == total else y[:total]
    return jax.tree_util.tree_map(lambda y: trim(y).reshape(batch + y.shape[1:]), out)


@jax.jit
def dynamics_jit(arm, q, qd):
    return Dynamics(*jax.vmap(functools.partial(_one, arm))(q, qd))


def _tip_position(arm, q):
    rot, pos, _, _ = _frames(arm, q)
    return pos[-1] + linalg.mv(rot[-1], arm.tip)


@jax.jit
def position_jit(arm, q):
    return jax.vmap(functools.partial(_tip_position, arm))(q)
