"""MuJoCo models (MJCF, MJB, URDF) as a source of :class:`Dynamics` and :class:`Actuation`, through MJX.

A :class:`MujocoArm` picks an end point (a site, or a point on a body), the
task axes to keep and the joints to vary, and evaluates at any batch of
postures, through MJX (so under ``jit``, ``vmap`` and ``grad``):

- ``J(q)``: the end point's Jacobian in a fixed task frame (``mjx.jac``),
- ``Jd qd`` (MJX's ``jac_dot``, through :mod:`jaxime.models.mjx_compat`),
- ``M(q)`` restricted to the chosen joints (armature included),
- the bias ``C + G`` less the passive forces (MJX ``qfrc_bias - qfrc_passive``),
- the alignment ``A(q)``: the transposed actuator moment arms (gear included),
- the actuator-force bounds at the posture: the force at the two ends of each
  actuator's input range (control, or activation for stateful actuators),
  clipped to ``forcerange`` as MuJoCo does. For a muscle that is ``[F(act=1),
  F(act=0)]``: the active force (negative: muscles pull) plus the passive one,
  both through the force-length curve at the posture.

Joints not chosen are held at ``qpos0`` (the model's reference posture unless
given), at rest; their reaction is not modelled (as if locked). Equality
constraints and contacts are not modelled either.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation, Dynamics, extended_ime_from_dynamics, force_polytope_from_dynamics
from ..core.internal import as_float_array, check_finite, is_concrete, pytree_dataclass, static_field
from . import mjx_compat
from ._setup import (
    ACT,
    AXES,
    CTRL,
    FORCE,
    ModelRef,
    _mujoco,
    actuator_input,
    actuator_label,
    check_unmodelled,
    choose_actuators,
    choose_joints,
    held_posture,
    joint_ranges,
    load_model,
    lookup,
    object_names,
    parse_axes,
    task_frame,
)


@pytree_dataclass
class MujocoArm:
    """A MuJoCo model seen from one end point, as an arm with actuators.

    Build one with :meth:`from_model`, :meth:`from_mjcf` or :meth:`from_urdf`. Its postures ``q``
    are the values of :attr:`joints` (by default the hinge and slide joints that
    move the end point, in the model's qpos order); every other joint is held at
    :attr:`qpos0`. Methods take ``q`` with any leading batch axes ``(..., N)`` and
    are jit-compiled (once per arm and batch shape); they trace under ``jit``,
    ``vmap`` and ``grad``.

    Example:
      >>> import mujoco
      >>> planar, bi = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> model = mujoco.MjModel.from_xml_string(jaxime.sim.mjcf(planar, bi))  # or from_mjcf("arm.xml", ...)
      >>> arm = jaxime.models.MujocoArm.from_model(model, site="end", axes="xy")
      >>> q = jnp.array([0.765, 1.567])                           # (..., N)
      >>> dyn, act = arm.evaluate(q)  # compiles the MJX model, ~15 s  # doctest: +SKIP
      >>> ime = jaxime.extended_ime_from_dynamics(dyn, act, inv_mass=0.0)  # doctest: +SKIP
      >>> round(float(ime.w_m), 3)  # as jaxime.extended_ime on the planar arm  # doctest: +SKIP
      0.941

    Attributes:
      qpos0: ``(nq,)`` posture of the joints that are not varied.
      point: ``(3,)`` end point's offset in the site's (or body's) frame [m].
      frame: ``(3, 3)`` task frame: its rows are the task x, y, z axes in world coordinates.
      input_lower, input_upper: ``(M,)`` each actuator's input range (control,
        activation, or force where only ``forcerange`` bounds it).
      joints: names of the ``N`` joints that ``q`` sets, in qpos order.
      actuators: names of the ``M`` actuators (the columns of ``A``).
      axes: task axes kept, e.g. ``("x", "y")``.
    """

    qpos0: jnp.ndarray
    point: jnp.ndarray
    frame: jnp.ndarray
    input_lower: jnp.ndarray
    input_upper: jnp.ndarray
    ref: ModelRef = static_field()
    joints: tuple = static_field()
    actuators: tuple = static_field()
    axes: tuple = static_field()
    site_id: int = static_field()
    body_id: int = static_field()
    qpos_ids: tuple = static_field()
    dof_ids: tuple = static_field()
    actuator_ids: tuple = static_field()
    input_kinds: tuple = static_field()

    @classmethod
    def from_mjcf(cls, path, **kwargs):
        """:meth:`from_model` on the model in an MJCF file."""
        return cls.from_model(load_model(path), **kwargs)

    @classmethod
    def from_urdf(
        cls,
        path,
        *,
        site=None,
        body=None,
        point=None,
        axes="xyz",
        joints=None,
        efforts=None,
        default_effort=None,
        locked=None,
        frame="world",
        drop_meshes=True,
        package_dirs=None,
        fuse_static=True,
    ):
        """An arm from a URDF robot, ending at a point on one of its links.

        The URDF goes through :func:`~jaxime.models.load_urdf` with one motor per
        kept joint (its ``<limit effort>`` as the force range), and every other
        movable joint locked out of the model; then :meth:`from_model`. Every URDF
        link has a site of its name at its link frame, so ``site`` and ``body``
        both name a link, fused or not (``panda_hand_tcp``, ``tool0``).

        Args:
          path: the ``.urdf`` file.
          site, body: the end point's link (give one).
          point: ``(3,)`` offset in the link's frame [m].
          axes: task axes (default ``"xyz"``); see :meth:`from_model`.
          joints: the actuated joints ``q`` sets; default every actuated joint
            between the root and the link. Every other movable joint is locked at
            ``locked`` (default 0) and leaves the model.
          efforts: ``{name: limit}`` overriding the URDF's effort limits [N m or N].
          default_effort: the limit for kept joints whose ``<limit effort>`` is missing or 0.
          locked: ``{name: position}`` of the locked joints [rad or m].
          frame: ``"world"`` (default), ``"plane"`` or a ``(3, 3)`` rotation; see :meth:`from_model`.
          drop_meshes, package_dirs, fuse_static: see :func:`~jaxime.models.load_urdf`.

        Raises:
          FileNotFoundError: no such file (or, with ``drop_meshes=False``, a mesh).
          ValueError: before MuJoCo or MJX is called: the file is not a URDF; it
            has no actuated joint; an unknown link (the message lists them); a
            kept joint without an effort limit (the message says how to give one);
            a joint name that does not fit; a lock position outside a joint's limits.
            Then those of :meth:`from_model`.
        """
        from . import _urdf, _urdf_read, _urdf_select

        if (site is None) == (body is None):
            raise ValueError("site, body: give exactly one end point, a link of the URDF (as site= or body=)")
        link = str(site if site is not None else body)
        tree = _urdf_read.urdf_tree(path)
        kept = _urdf_select.path_joints(tree, link, joints)
        model = _urdf.load_urdf(
            tree.path,
            drop_meshes=drop_meshes,
            package_dirs=package_dirs,
            joints=kept,
            default_effort=default_effort,
            efforts=efforts,
            locked=locked,
            fuse_static=fuse_static,
        )
        return cls.from_model(model, site=link, point=point, axes=axes, frame=frame)

    @classmethod
    def from_model(
        cls,
        model,
        *,
        site=None,
        body=None,
        point=None,
        axes="xy",
        joints=None,
        actuators=None,
        frame="world",
        qpos0=None,
    ):
        """An arm from a MuJoCo model, ending at a site or a point on a body.

        Args:
          model: a ``mujoco.MjModel`` or the path of an MJCF, MJB or URDF file (a
            URDF through :func:`~jaxime.models.load_model`: every actuated joint
            kept, with a motor; :meth:`from_urdf` locks the joints that do not
            move the end point instead, which MJX evaluates faster). Build the arm
            after choosing the precision (``jax_enable_x64``): MJX copies the
            model in the default float dtype.
          site: name of the end-point site (give ``site`` or ``body``).
          body: name of the end-point body.
          point: ``(3,)`` offset of the end point in the site's or body's frame [m]
            (default: its origin).
          axes: task axes to keep, from ``x, y, z`` (position, m) and ``rx, ry, rz``
            (rotation, rad): ``"xy"`` (default), ``"xyz"``, ``"xyrz"``, ...
          joints: names of the joints that ``q`` sets (hinge or slide); default:
            every joint between the end point's body and the world, which must
            then all be hinges or slides. They are ordered as in the model's qpos.
          actuators: names of the actuators to keep; default: every actuator
            whose moment arm on the chosen joints is not zero (checked at
            ``qpos0`` and at 8 random postures).
          frame: ``"world"`` (default), ``"plane"`` (x and y span the plane normal
            to the chain's mean hinge axis, y up where gravity lies in it, z the
            axis), or a ``(3, 3)`` rotation whose rows are the task axes.
          qpos0: posture of the other joints: an ``(nq,)`` array or a dict of
            joint values (default: the model's ``qpos0``).

        Raises:
          ValueError: an unknown site, body, joint or actuator (the message lists
            the valid names), a free or ball joint in the chain, a joint that no
            actuator moves, an actuator whose force is unbounded or a muscle whose
            force or length range is unset.
        """
        mujoco = _mujoco()
        model = load_model(model)
        obj = mujoco.mjtObj
        if (site is None) == (body is None):
            raise ValueError("site, body: give exactly one end point, a site or a body")
        if site is not None:
            site_id = lookup(model, obj.mjOBJ_SITE, "site", site, model.nsite)
            body_id = int(model.site_bodyid[site_id])
        else:
            site_id = -1
            body_id = lookup(model, obj.mjOBJ_BODY, "body", body, model.nbody)
        where = f"site {site!r}" if site is not None else f"body {body!r}"
        axes = parse_axes(axes)
        pt = np.zeros(3) if point is None else np.asarray(point, float)
        if pt.shape != (3,) or not np.all(np.isfinite(pt)):
            raise ValueError(
                f"point: expected 3 finite numbers (an offset in the {where.split()[0]}'s frame, m), got {point!r}"
            )
        held = held_posture(model, qpos0)
        jnames = object_names(model, obj.mjOBJ_JOINT, model.njnt)

        joint_ids = choose_joints(model, body_id, joints, where, jnames)
        dof_ids = [int(model.jnt_dofadr[j]) for j in joint_ids]
        qpos_ids = [int(model.jnt_qposadr[j]) for j in joint_ids]

        labels = [actuator_label(model, i) for i in range(model.nu)]
        act_ids = choose_actuators(model, held, joint_ids, actuators, jnames)

        kinds, lower, upper = zip(*(actuator_input(model, i, labels[i]) for i in act_ids), strict=False)
        check_unmodelled(model, joint_ids, act_ids, jnames)

        rot = task_frame(model, frame, joint_ids, held)

        mjx = mjx_compat.mjx()
        try:
            mx = mjx.put_model(model)
            data0 = mjx.make_data(mx)
        except (NotImplementedError, ValueError) as e:
            raise ValueError(f"MJX cannot evaluate this model: {' '.join(str(e).split())}") from None
        dtype = jnp.asarray(0.0).dtype
        return cls(
            qpos0=jnp.asarray(held, dtype),
            point=jnp.asarray(pt, dtype),
            frame=jnp.asarray(rot, dtype),
            input_lower=jnp.asarray(lower, dtype),
            input_upper=jnp.asarray(upper, dtype),
            ref=ModelRef(model, mx, data0),
            joints=tuple(jnames[j] for j in joint_ids),
            actuators=tuple(labels[i] for i in act_ids),
            axes=axes,
            site_id=int(site_id),
            body_id=int(body_id),
            qpos_ids=tuple(qpos_ids),
            dof_ids=tuple(dof_ids),
            actuator_ids=tuple(act_ids),
            input_kinds=tuple(kinds),
        )

    @property
    def model(self):
        """The ``mujoco.MjModel``."""
        return self.ref.mj

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_actuators(self) -> int:
        return len(self.actuators)

    @property
    def joint_ranges(self):
        """``(N, 2)`` numpy ranges of :attr:`joints`: their limits, else ``[-pi, pi]`` (hinge) or ``[-1, 1]`` m (slide)."""
        mujoco = _mujoco()
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in self.joints]
        return joint_ranges(self.model, ids)

    @property
    def default_q(self):
        """``(N,)`` the chosen joints' values in :attr:`qpos0`."""
        return self.qpos0[jnp.array(self.qpos_ids)]

    def evaluate(self, q, qd=None):
        """Dynamics and actuation at postures ``q`` in one pass.

        Args:
          q: ``(..., N)`` values of :attr:`joints` [rad or m].
          qd: ``(..., N)`` their velocities, or ``None`` (rest); broadcasts with ``q``.

        On a CPU the postures run in a loop (``lax.map``) inside one compiled
        program: vectorised MJX is far slower there. Pass batches to this
        method rather than ``vmap`` it.

        Returns:
          ``(Dynamics, Actuation)`` with batch axes ``...``: ``jacobian (..., m, N)``,
          ``jdot_qd (..., m)``, ``mass_matrix (..., N, N)``, ``bias (..., N)``
          (``C + G`` less passive forces), ``gravity (..., m)``; ``alignment
          (..., N, M)``, ``lower``, ``upper`` ``(..., M)`` [actuator force units].
        """
        q, qd = self._check_q(q, qd)
        return _chunked(_evaluate, self, q, qd)

    def dynamics(self, q, qd=None):
        """:class:`~jaxime.Dynamics` at postures ``q`` ``(..., N)`` (see :meth:`evaluate`)."""
        return self.evaluate(q, qd)[0]

    def actuation(self, q, qd=None):
        """:class:`~jaxime.Actuation` at postures ``q`` ``(..., N)``: ``A (..., N, M)`` and bounds ``(..., M)``.

        ``qd`` sets the actuator velocities (muscles' force-velocity curve); default rest.
        """
        return self.evaluate(q, qd)[1]

    def point_position(self, q):
        """``(..., 3)`` world position of the end point [m]."""
        q, qd = self._check_q(q, None)
        return _chunked(_point_position, self, q, qd)

    def ime(self, q, qd=None, inv_mass=0.0, *, weighting="min-norm", redundancy="min-norm"):
        """:func:`~jaxime.extended_ime_from_dynamics` at postures ``q`` ``(..., N)``, ``c_omp`` per posture."""
        dyn, act = self.evaluate(q, qd)
        return extended_ime_from_dynamics(dyn, act, inv_mass, weighting=weighting, redundancy=redundancy)

    def force_polytope(self, q, qd=None, inv_mass=0.0, *, redundancy="min-norm"):
        """The exact force polytope at postures ``q`` ``(..., N)``."""
        dyn, act = self.evaluate(q, qd)
        return force_polytope_from_dynamics(dyn, act, inv_mass, redundancy=redundancy)

    def _check_q(self, q, qd):
        dtype = self.qpos0.dtype
        n = self.n_joints
        q = as_float_array("q", q, dtype)
        if q.ndim < 1 or q.shape[-1] != n:
            raise ValueError(
                f"q: expected shape (..., {n}), the values of the joints {', '.join(self.joints)}, got {tuple(q.shape)}"
            )
        check_finite("q", q)
        if qd is None:
            return q, jnp.zeros_like(q)
        qd = as_float_array("qd", qd, dtype)
        if qd.ndim < 1 or qd.shape[-1] != n:
            raise ValueError(f"qd: expected shape (..., {n}), got {tuple(qd.shape)}")
        check_finite("qd", qd)
        try:
            shape = jnp.broadcast_shapes(q.shape, qd.shape)
        except ValueError:
            raise ValueError(f"qd: shape {tuple(qd.shape)} does not broadcast against q's {tuple(q.shape)}") from None
        return jnp.broadcast_to(q, shape), jnp.broadcast_to(qd, shape)


def _forward(arm, q, qd):
    """MJX position and velocity stages at one posture."""
    mjx = mjx_compat.mjx()
    m, d = arm.ref.mjx, arm.ref.data
    qpos = arm.qpos0.at[jnp.array(arm.qpos_ids)].set(q)
    qvel = jnp.zeros(m.nv, q.dtype).at[jnp.array(arm.dof_ids)].set(qd)
    d = d.replace(qpos=qpos, qvel=qvel)
    for stage in (mjx.kinematics, mjx.com_pos, mjx.tendon, mjx.crb, mjx.tendon_armature, mjx.transmission):
        d = stage(m, d)
    return mjx.fwd_velocity(m, d), qvel


def _end_point(arm, d):
    if arm.site_id >= 0:
        return d.site_xpos[arm.site_id] + d.site_xmat[arm.site_id] @ arm.point
    return d.xpos[arm.body_id] + d.xmat[arm.body_id] @ arm.point


def _one(arm, q, qd):
    mjx = mjx_compat.mjx()
    mujoco = _mujoco()
    m = arm.ref.mjx
    d, qvel = _forward(arm, q, qd)
    dofs = jnp.array(arm.dof_ids)
    rows = jnp.array([AXES.index(a) for a in arm.axes])
    point = _end_point(arm, d)
    jacp, jacr = mjx.jac(m, d, point, arm.body_id)  # (nv, 3) each: the transpose of mj_jac's
    jdp, jdr = mjx_compat.jac_dot(m, d, point, arm.body_id)
    rot = arm.frame
    jac = jnp.concatenate([rot @ jacp.T, rot @ jacr.T])[rows][:, dofs]
    jdqd = jnp.concatenate([rot @ (jdp.T @ qvel), rot @ (jdr.T @ qvel)])[rows]
    gravity = jnp.asarray(m.opt.gravity, q.dtype)
    if arm.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY):
        gravity = jnp.zeros_like(gravity)
    gravity = jnp.concatenate([rot @ gravity, jnp.zeros(3, q.dtype)])[rows]
    mass = mjx.full_m(m, d)[dofs][:, dofs]
    bias = (d.qfrc_bias - d.qfrc_passive)[dofs]

    acts = jnp.array(arm.actuator_ids)
    alignment = mjx_compat.actuator_moment(d)[acts][:, dofs].T  # (N, M): tau = A f, gear included

    kinds = np.array(arm.input_kinds)
    ctrl_sel, act_sel = np.nonzero(kinds == CTRL)[0], np.nonzero(kinds == ACT)[0]
    ctrl_ids = np.array(arm.actuator_ids)[ctrl_sel]
    mjm = arm.model
    act_adr = (mjm.actuator_actadr + mjm.actuator_actnum - 1)[np.array(arm.actuator_ids)[act_sel]]

    def force_at(u):
        ctrl = d.ctrl.at[ctrl_ids].set(u[ctrl_sel])
        act = d.act.at[act_adr].set(u[act_sel]) if act_sel.size else d.act
        return mjx.fwd_actuation(m, d.replace(ctrl=ctrl, act=act)).actuator_force[acts]

    # One traced copy of the actuation stage for both ends of the input ranges.
    f_lo, f_hi = jax.vmap(force_at)(jnp.stack([arm.input_lower, arm.input_upper]))
    force_only = jnp.asarray(kinds == FORCE)
    lower = jnp.where(force_only, arm.input_lower, jnp.minimum(f_lo, f_hi))
    upper = jnp.where(force_only, arm.input_upper, jnp.maximum(f_lo, f_hi))
    return jac, jdqd, mass, bias, gravity, alignment, lower, upper


def _batched(fn, q, qd):
    batch, n = q.shape[:-1], q.shape[-1]
    flat = (q.reshape(-1, n), qd.reshape(-1, n))
    if jax.default_backend() == "cpu":
        # Vectorised MJX kinematics can run thousands of times slower than a loop on XLA:CPU
        # (the 7-joint gymnasium pusher: 50 s against 0.02 s for 256 postures).
        out = jax.lax.map(lambda x: fn(*x), flat)
    else:
        out = jax.vmap(fn)(*flat)
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), out)


@jax.jit
def _evaluate(arm, q, qd):
    # MJX relies on implicit dtype promotion.
    with jax.numpy_dtype_promotion("standard"):
        jac, jdqd, mass, bias, gravity, alignment, lower, upper = _batched(functools.partial(_one, arm), q, qd)
    return Dynamics(jac, jdqd, mass, bias, gravity), Actuation(alignment, lower, upper, arm.actuators)


@jax.jit
def _point_position(arm, q, qd):
    with jax.numpy_dtype_promotion("standard"):
        return _batched(lambda a, b: _end_point(arm, _forward(arm, a, b)[0]), q, qd)


def _chunk_sizes():
    """Batch sizes compiled for concrete postures; larger batches run in chunks of the last."""
    return (1, 64) if jax.default_backend() == "cpu" else (1, 4096)


def _chunked(fn, arm, q, qd):
    """``fn(arm, q, qd)`` over any batch, compiling at most one program per size in ``_CHUNKS``.

    MJX programs take 10-30 s to compile on a CPU; padding concrete batches to
    two sizes keeps that to two per arm and function. Traced postures (inside a user's
    ``jit``) go through as they are.
    """
    if not (is_concrete(q) and is_concrete(qd)):
        return fn(arm, q, qd)
    batch, n = q.shape[:-1], q.shape[-1]
    total = int(np.prod(batch, dtype=int))
    fq, fqd = q.reshape(total, n), qd.reshape(total, n)
    sizes = _chunk_sizes()
    size = next((c for c in sizes if c >= total), sizes[-1])
    parts = []
    for start in range(0, max(total, 1), size):
        cq, cqd = fq[start : start + size], fqd[start : start + size]
        k = cq.shape[0]
        if k < size:
            fill = jnp.broadcast_to(arm.default_q, (size - k, n)).astype(q.dtype)
            cq, cqd = jnp.concatenate([cq, fill]), jnp.concatenate([cqd, jnp.zeros_like(fill)])
        out = fn(arm, cq, cqd)
        parts.append(jax.tree_util.tree_map(lambda x, k=k: x[:k], out))
    out = parts[0] if len(parts) == 1 else jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs), *parts)
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), out)


def mujoco_ime(
    model,
    q,
    *,
    site=None,
    body=None,
    point=None,
    axes="xy",
    joints=None,
    frame="world",
    qd=None,
    inv_mass=0.0,
    weighting="min-norm",
    redundancy="min-norm",
):
    """The extended IME of a MuJoCo model's end point at postures ``q``, in one call.

    Builds a :class:`MujocoArm` (see :meth:`MujocoArm.from_model` for the
    arguments) and evaluates :func:`~jaxime.extended_ime_from_dynamics` with the
    posture-dependent actuation, so ``c_omp`` is computed per posture. For many
    calls, build the arm once and use :meth:`MujocoArm.ime`.

    Args:
      model: a ``mujoco.MjModel`` or the path of an MJCF file.
      q: ``(..., N)`` values of the joints that move the end point, in the
        model's qpos order (see :attr:`MujocoArm.joints`).
      qd: ``(..., N)`` joint velocities or ``None`` (rest).
      inv_mass: ``1 / Mp`` [1/kg] of the load at the end point; 0 (default) is an immovable load.

    Returns:
      An :class:`~jaxime.ExtendedIME` with batch axes ``...``.
    """
    arm = MujocoArm.from_model(model, site=site, body=body, point=point, axes=axes, joints=joints, frame=frame)
    return arm.ime(q, qd, inv_mass, weighting=weighting, redundancy=redundancy)
