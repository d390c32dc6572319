"""A serial chain of rigid links read from a URDF, in pure JAX: ``J``, ``Jd qd``, ``M``, ``h``, gravity.

MJX evaluates a Panda posture in about 8.6 ms on a CPU and compiles in tens of
seconds (longer the deeper the body tree); a 7-joint chain needs a few
thousand multiply-adds. :class:`ChainArm` holds the chain's parameters as
arrays and computes :class:`~jaxime.Dynamics` with small unrolled products,
batched by ``vmap`` and jit-compiled, differentiable in the posture, the
velocity and the parameters (masses, inertias, origins: identification).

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
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation, Dynamics, extended_ime_from_dynamics, force_polytope_from_dynamics
from ..core.internal import as_float_array, is_concrete, linalg, pytree_dataclass, static_field
from . import _urdf
from ._setup import AXES, parse_axes

#: Standard gravity, as URDF tools (pinocchio, MuJoCo) assume it: ``(0, 0, -9.81)`` m/s^2.
GRAVITY = (0.0, 0.0, -9.81)


@pytree_dataclass
class ChainArm:
    """A serial chain of rigid links, seen from a point on its tip link.

    Build one with :meth:`from_urdf`. Its postures ``q`` are the values of
    :attr:`joints` (revolute, continuous [rad] or prismatic [m]), from the base
    to the tip; every other joint of the URDF is locked. Methods take ``q`` with
    any leading batch axes ``(..., N)`` and are jit-compiled once per arm
    structure and batch size (concrete batches are padded to a size with three
    significant bits, so any batch reuses a few programs, at most 25% more
    work); they trace under ``jit``, ``vmap`` and ``grad``. NaN postures give
    NaN results (no error). A ``ChainArm`` is itself a pytree: ``jax.grad``
    with respect to it gives the derivatives in its masses, inertias, origins.

    Example:
      >>> from jaxime.models import ChainArm, example_robot
      >>> path = example_robot("panda")  # needs example-robot-data, jaxime[robots]  # doctest: +SKIP
      >>> arm = ChainArm.from_urdf(path, link="panda_hand_tcp", axes="xyz")  # doctest: +SKIP
      >>> q, qd = jnp.zeros(7), jnp.zeros(7)                       # (..., 7)
      >>> dyn = arm.dynamics(q, qd)  # doctest: +SKIP
      >>> poly = jaxime.force_polytope_from_dynamics(dyn, arm.actuation())  # doctest: +SKIP

    Attributes:
      origin_rotation: ``(N, 3, 3)`` joint ``k``'s frame at ``q_k = 0`` in its
        parent body's frame (the world's for the first joint): rotation...
      origin_position: ``(N, 3)`` ...and position [m].
      axis: ``(N, 3)`` unit joint axes in the joint frames.
      mass: ``(N,)`` body masses [kg] (each the child link of a joint, with the links fixed to it).
      com: ``(N, 3)`` centres of mass in the body frames [m].
      inertia: ``(N, 3, 3)`` inertias about the centres of mass, in body axes [kg m^2].
      tip: ``(3,)`` the end point in the frame of the last body [m].
      frame: ``(3, 3)`` task frame: its rows are the task x, y, z axes in world coordinates.
      gravity: ``(3,)`` gravity acceleration in the world [m/s^2].
      effort: ``(N,)`` effort limits of the joints' motors [N m or N].
      joint_range: ``(N, 2)`` joint ranges (limits, else ``[-pi, pi]`` or ``[-1, 1]`` m).
      joints: names of the ``N`` joints, base to tip.
      kinds: ``"revolute"`` (revolute or continuous) or ``"prismatic"``, per joint.
      parents: each joint's parent joint index (``-1``: attached to the world).
      link: the tip link's name.
      axes: task axes kept, e.g. ``("x", "y", "z")``.
    """

    origin_rotation: jnp.ndarray
    origin_position: jnp.ndarray
    axis: jnp.ndarray
    mass: jnp.ndarray
    com: jnp.ndarray
    inertia: jnp.ndarray
    tip: jnp.ndarray
    frame: jnp.ndarray
    gravity: jnp.ndarray
    effort: jnp.ndarray
    joint_range: jnp.ndarray
    joints: tuple = static_field()
    kinds: tuple = static_field()
    parents: tuple = static_field()
    link: str = static_field()
    axes: tuple = static_field()

    @classmethod
    def from_urdf(
        cls,
        path,
        *,
        link=None,
        site=None,
        body=None,
        point=None,
        axes="xyz",
        joints=None,
        locked=None,
        efforts=None,
        default_effort=None,
        frame="world",
        gravity=GRAVITY,
        dtype=None,
    ):
        """A chain from a URDF file, ending at a point on one of its links.

        Links hung on ``fixed`` joints, and on joints left out of ``joints``
        (locked like :func:`~jaxime.models.load_urdf` locks them), are fused into
        the moving link before them: exact for the dynamics.

        Args:
          path: the ``.urdf`` file.
          link: the tip link's name (``site`` and ``body`` are synonyms, as in
            :meth:`MujocoArm.from_urdf`, where every link has a site of its name).
          point: ``(3,)`` offset of the end point in the link's frame [m] (default its origin).
          axes: task axes to keep, from ``x, y, z`` (position, m) and ``rx, ry, rz``
            (rotation, rad): ``"xyz"`` (default), ``"xy"``, ``"xyzrxryrz"``, ...
          joints: names of the joints that ``q`` sets (revolute, continuous or
            prismatic, each between the root and ``link``); default: every such
            joint on that path. They are ordered from the base to the tip.
            Every other joint is locked.
          locked: ``{name: value}`` positions of the locked joints (default 0,
            which must lie within a joint's URDF limits).
          efforts: ``{name: value}`` effort limits overriding the URDF's ``<limit effort>``.
          default_effort: the limit for kept joints whose ``<limit effort>`` is missing or 0.
          frame: ``"world"`` (default) or a ``(3, 3)`` rotation whose rows are the task axes.
          gravity: ``(3,)`` gravity in the world [m/s^2] (default ``(0, 0, -9.81)``).
          dtype: float dtype of the arrays (default: JAX's default float).

        Raises:
          FileNotFoundError: ``path`` does not exist.
          ValueError: the file is not a URDF or not a tree; it has no actuated
            joint; an unknown link (the message lists the links), or one fixed to
            the world; a joint in ``joints`` that is unknown, not actuated, off
            the path to ``link`` or drives a mimic follower; a kept joint
            without an effort limit (the message says how to give one); a lock
            position outside a joint's limits; a bad ``point``, ``frame`` or ``gravity``.
        """
        names = [n for n in (link, site, body) if n is not None]
        if len(names) != 1:
            raise ValueError("link: give exactly one tip link (link=, or its synonyms site= or body=)")
        axes = parse_axes(axes)
        pt = np.zeros(3) if point is None else np.asarray(point, float)
        if pt.shape != (3,) or not np.all(np.isfinite(pt)):
            raise ValueError(f"point: expected 3 finite numbers (an offset in the link's frame, m), got {point!r}")
        g = np.asarray(gravity, float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity: expected 3 finite numbers (m/s^2, world frame), got {gravity!r}")
        rot = _task_frame(frame)
        chain = _read_chain(path, str(names[0]), pt, joints, locked, efforts, default_effort)
        dtype = jnp.asarray(0.0).dtype if dtype is None else jnp.dtype(dtype)
        arrays = {k: jnp.asarray(v, dtype) for k, v in chain["arrays"].items()}
        return cls(
            **arrays,
            frame=jnp.asarray(rot, dtype),
            gravity=jnp.asarray(g, dtype),
            joints=chain["joints"],
            kinds=chain["kinds"],
            parents=chain["parents"],
            link=str(names[0]),
            axes=axes,
        )

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_actuators(self) -> int:
        return len(self.joints)

    @property
    def actuators(self):
        """Names of the motors: one per joint, named as the joint."""
        return self.joints

    @property
    def input_lower(self):
        """``(N,)`` the motors' lower bounds, ``-effort`` (as :attr:`MujocoArm.input_lower`)."""
        return -self.effort

    @property
    def input_upper(self):
        """``(N,)`` the motors' upper bounds, ``effort``."""
        return self.effort

    @property
    def joint_ranges(self):
        """``(N, 2)`` numpy ranges of :attr:`joints`."""
        return np.asarray(self.joint_range)

    @property
    def default_q(self):
        """``(N,)`` zero, clipped into the joint ranges (the Panda's joint 4 has no 0)."""
        return jnp.clip(jnp.zeros_like(self.effort), self.joint_range[:, 0], self.joint_range[:, 1])

    def actuation(self, q=None):
        """The joints' motors as a box: ``A = I``, ``|tau| <= effort``.

        Args:
          q: optional ``(..., N)`` postures; the result is then broadcast to their batch shape.

        Returns:
          An :class:`~jaxime.Actuation` with ``alignment (N, N)`` (or ``(..., N, N)``).
        """
        n = self.n_joints
        eye = jnp.eye(n, dtype=self.effort.dtype)
        act = Actuation(eye, -self.effort, self.effort, self.joints)
        if q is None:
            return act
        batch = jnp.shape(q)[:-1]
        return Actuation(
            jnp.broadcast_to(eye, batch + (n, n)),
            jnp.broadcast_to(-self.effort, batch + (n,)),
            jnp.broadcast_to(self.effort, batch + (n,)),
            self.joints,
        )

    def dynamics(self, q, qd=None):
        """:class:`~jaxime.Dynamics` at postures ``q``.

        Args:
          q: ``(..., N)`` values of :attr:`joints` [rad or m].
          qd: ``(..., N)`` their velocities, or ``None`` (rest); broadcasts with ``q``.

        Returns:
          ``Dynamics`` with batch axes ``...``: ``jacobian (..., m, N)`` (rows: the
          task axes in :attr:`frame`; rotational rows are the angular velocity's),
          ``jdot_qd (..., m)``, ``mass_matrix (..., N, N)``, ``bias (..., N)``
          (``C(q, qd) qd + G(q)``), ``gravity (..., m)`` (0 on rotational axes).
        """
        q, qd = self._check_q(q, qd)
        return _batched(_dynamics_jit, self, q, qd)

    def evaluate(self, q, qd=None):
        """``(Dynamics, Actuation)`` at postures ``q``, as :meth:`MujocoArm.evaluate` gives them."""
        return self.dynamics(q, qd), self.actuation(q)

    def point_position(self, q):
        """``(..., 3)`` world position of the end point [m]."""
        q, _ = self._check_q(q, None)
        return _batched(_position_jit, self, q)

    def ime(self, q, qd=None, inv_mass=0.0, *, weighting="min-norm", redundancy="min-norm"):
        """:func:`~jaxime.extended_ime_from_dynamics` at postures ``q`` ``(..., N)``."""
        return extended_ime_from_dynamics(
            self.dynamics(q, qd), self.actuation(), inv_mass, weighting=weighting, redundancy=redundancy
        )

    def force_polytope(self, q, qd=None, inv_mass=0.0, *, redundancy="min-norm"):
        """:func:`~jaxime.force_polytope_from_dynamics` at postures ``q`` ``(..., N)``."""
        return force_polytope_from_dynamics(self.dynamics(q, qd), self.actuation(), inv_mass, redundancy=redundancy)

    def _check_q(self, q, qd):
        dtype = self.effort.dtype
        n = self.n_joints
        q = as_float_array("q", q, dtype)
        if q.ndim < 1 or q.shape[-1] != n:
            raise ValueError(
                f"q: expected shape (..., {n}), the values of the joints {', '.join(self.joints)}, got {tuple(q.shape)}"
            )
        if qd is None:
            return q, jnp.zeros_like(q)
        qd = as_float_array("qd", qd, dtype)
        if qd.ndim < 1 or qd.shape[-1] != n:
            raise ValueError(
                f"qd: expected shape (..., {n}), the velocities of {', '.join(self.joints)}, got {tuple(qd.shape)}"
            )
        try:
            shape = jnp.broadcast_shapes(q.shape, qd.shape)
        except ValueError:
            raise ValueError(f"qd: shape {tuple(qd.shape)} does not broadcast against q's {tuple(q.shape)}") from None
        return jnp.broadcast_to(q, shape), jnp.broadcast_to(qd, shape)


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


def _batched(fn, arm, *xs):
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
def _dynamics_jit(arm, q, qd):
    return Dynamics(*jax.vmap(functools.partial(_one, arm))(q, qd))


def _tip_position(arm, q):
    rot, pos, _, _ = _frames(arm, q)
    return pos[-1] + linalg.mv(rot[-1], arm.tip)


@jax.jit
def _position_jit(arm, q):
    return jax.vmap(functools.partial(_tip_position, arm))(q)


# ----------------------------------------------------------------------------- reading the URDF


def _task_frame(frame):
    if isinstance(frame, str):
        if frame != "world":
            raise ValueError(f"frame: expected 'world' or a (3, 3) rotation, got {frame!r}")
        return np.eye(3)
    rot = np.asarray(frame, float)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9):
        raise ValueError(
            f"frame: expected a (3, 3) rotation (orthonormal rows: the task axes in world coordinates), got {frame!r}"
        )
    return rot


def _axis_turn(axis, angle):
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1 - c
    return np.array(
        [
            [c + t * x * x, t * x * y - s * z, t * x * z + s * y],
            [t * x * y + s * z, c + t * y * y, t * y * z - s * x],
            [t * x * z - s * y, t * y * z + s * x, c + t * z * z],
        ]
    )


def _unit_axis(joint):
    a = np.asarray(joint.axis, float)
    norm = float(np.linalg.norm(a))
    if not norm > 0 or not math.isfinite(norm):
        raise ValueError(f"URDF: joint {joint.name!r} ({joint.type}) has axis {joint.axis}, which has no direction")
    return a / norm


def _read_chain(path, tip_link, point, joints, locked, efforts, default_effort):
    """The chain's parameters as float64 numpy arrays, with every check done on the host."""
    tree = _urdf.urdf_tree(path)
    path, all_joints, links, _, root = tree
    by_name = {j.name: j for j in all_joints}
    kept = _urdf.path_joints(tree, tip_link, joints)
    for joint in all_joints:
        if joint.mimic in kept:
            raise ValueError(
                f"joints: {joint.mimic!r} drives the mimic joint {joint.name!r}, a coupling a ChainArm does not model; "
                f"lock both by leaving {joint.mimic!r} out of joints=, or use MujocoArm.from_urdf"
            )
    lock = _urdf.lock_values(locked, all_joints, by_name, set(kept))
    limits = _urdf.effort_limits(kept, by_name, default_effort, efforts)

    # Each link's frame in its body's: (body index or -1 for the world, rotation, position).
    index = {name: k for k, name in enumerate(kept)}
    place = {root: (-1, np.eye(3), np.zeros(3))}
    children = {}
    for joint in all_joints:
        children.setdefault(joint.parent, []).append(joint)
    n = len(kept)
    origin_rot, origin_pos, axes, kinds, parents = ([None] * n for _ in range(5))
    todo = [root]
    while todo:
        link = todo.pop()
        body, rot, pos = place[link]
        for joint in children.get(link, ()):
            r_o = _urdf.rpy_matrix(joint.rpy)
            p_o = np.asarray(joint.xyz, float)
            if joint.name in index:
                k = index[joint.name]
                origin_rot[k], origin_pos[k] = rot @ r_o, pos + rot @ p_o
                axes[k] = _unit_axis(joint)
                kinds[k] = "prismatic" if joint.type == "prismatic" else "revolute"
                parents[k] = body
                place[joint.child] = (k, np.eye(3), np.zeros(3))
            else:
                value = lock.get(joint.name, 0.0)
                r_m, p_m = np.eye(3), np.zeros(3)
                if value != 0.0 and joint.type == "prismatic":
                    p_m = _unit_axis(joint) * value
                elif value != 0.0 and joint.type in ("revolute", "continuous"):
                    r_m = _axis_turn(_unit_axis(joint), value)
                place[joint.child] = (body, rot @ r_o @ r_m, pos + rot @ (p_o + r_o @ p_m))
            todo.append(joint.child)
    if len(place) != len(links):
        lost = [name for name in links if name not in place]
        raise ValueError(f"URDF: links {_urdf.name_listing(lost)} are not connected to the root {root!r}")

    parts = [[] for _ in range(n)]  # (mass, com, inertia about the com) of each link, in its body's frame
    for name, inertial in _urdf.read_urdf_inertials(path).items():
        body, rot, pos = place[name]
        if body >= 0:  # links fixed to the world do not move
            parts[body].append((inertial.mass, pos + rot @ inertial.com, rot @ inertial.inertia @ rot.T))
    mass, com, inertia = np.zeros(n), np.zeros((n, 3)), np.zeros((n, 3, 3))
    for k, items in enumerate(parts):
        total = sum(m for m, _, _ in items)
        centre = sum(m * c for m, c, _ in items) / total if total > 0 else np.zeros(3)
        tensor = np.zeros((3, 3))
        for m, c, i in items:
            d = c - centre  # parallel axes, about the fused centre of mass
            tensor = tensor + i + m * (d @ d * np.eye(3) - np.outer(d, d))
        mass[k], com[k], inertia[k] = total, centre, tensor

    body, rot, pos = place[tip_link]
    if body < 0:
        raise ValueError(f"link {tip_link!r} is fixed to the root {root!r}: no joint moves it")
    if body != n - 1:
        raise ValueError(f"link {tip_link!r} is not moved by the last kept joint {kept[-1]!r}")  # cannot happen
    ranges = []
    for name in kept:
        joint = by_name[name]
        if joint.limited:
            ranges.append((joint.lower, joint.upper))
        elif joint.type == "prismatic":
            ranges.append((-1.0, 1.0))
        else:
            ranges.append((-math.pi, math.pi))
    arrays = {
        "origin_rotation": np.array(origin_rot),
        "origin_position": np.array(origin_pos),
        "axis": np.array(axes),
        "mass": mass,
        "com": com,
        "inertia": inertia,
        "tip": pos + rot @ point,
        "effort": np.array([limits[name] for name in kept]),
        "joint_range": np.array(ranges, float),
    }
    return {"arrays": arrays, "joints": tuple(kept), "kinds": tuple(kinds), "parents": tuple(int(p) for p in parents)}
