"""MuJoCo models (MJCF) as a source of :class:`Dynamics` and :class:`Actuation`, through MJX.

A :class:`MujocoArm` picks an end point (a site, or a point on a body), the
task axes to keep and the joints to vary, and evaluates at any batch of
postures, through MJX (so under ``jit``, ``vmap`` and ``grad``):

- ``J(q)``: the end point's Jacobian in a fixed task frame (MJX ``support.jac``),
- ``Jd qd`` (MJX ``support.jac_dot``),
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

import contextlib
import functools
import io
import os
import re
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from . import _ime
from ._actuation import Actuation
from ._arm import Dynamics
from ._dataclass import pytree_dataclass, static_field
from ._validate import as_float_array, check_finite, is_concrete

AXES = ("x", "y", "z", "rx", "ry", "rz")
FRAMES = ("world", "plane")

_CTRL, _ACT, _FORCE = 0, 1, 2


@functools.cache
def _mujoco():
    import mujoco

    return mujoco


@functools.cache
def _mjx():
    # MJX prints the absence of the optional Warp backend on stdout at import.
    with contextlib.redirect_stdout(io.StringIO()):
        from mujoco import mjx
        from mujoco.mjx._src import forward, smooth, support
    return mjx, forward, smooth, support


class _ModelRef:
    """A MuJoCo model, its MJX copy and a blank MJX data, compared by identity (a static jit key)."""

    __slots__ = ("data", "mj", "mjx")

    def __init__(self, mj, mjx_model, data):
        self.mj, self.mjx, self.data = mj, mjx_model, data

    def __repr__(self):
        return f"<MuJoCo model: nq={self.mj.nq}, nu={self.mj.nu}>"


def _names(model, objtype, count):
    mujoco = _mujoco()
    return [mujoco.mj_id2name(model, objtype, i) or "" for i in range(count)]


def _listing(names, limit=60):
    names = [n for n in names if n]
    if not names:
        return "(none named)"
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def _lookup(model, objtype, kind, name, count):
    mujoco = _mujoco()
    i = mujoco.mj_name2id(model, objtype, str(name))
    if i < 0:
        raise ValueError(
            f"{kind} {name!r} not found; the model's {kind}s are: {_listing(_names(model, objtype, count))}"
        )
    return i


def _actuator_label(model, i):
    mujoco = _mujoco()
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i)
    if name:
        return name
    trn = int(model.actuator_trntype[i])
    target = int(model.actuator_trnid[i, 0])
    objtype = {
        int(mujoco.mjtTrn.mjTRN_JOINT): mujoco.mjtObj.mjOBJ_JOINT,
        int(mujoco.mjtTrn.mjTRN_JOINTINPARENT): mujoco.mjtObj.mjOBJ_JOINT,
        int(mujoco.mjtTrn.mjTRN_TENDON): mujoco.mjtObj.mjOBJ_TENDON,
        int(mujoco.mjtTrn.mjTRN_SITE): mujoco.mjtObj.mjOBJ_SITE,
    }.get(trn)
    tname = mujoco.mj_id2name(model, objtype, target) if objtype is not None and target >= 0 else None
    return f"actuator {i}" + (f" ({tname})" if tname else "")


def parse_axes(axes):
    """Task axes as a tuple of ``x, y, z`` (position) and ``rx, ry, rz`` (rotation) tokens.

    ``"xy"``, ``"xyz"``, ``"xyrz"`` (planar position and the rotation about z) or a sequence.
    """
    if isinstance(axes, str):
        tokens = tuple(re.findall(r"r?[xyz]", axes.replace(" ", "").replace(",", "")))
        if "".join(tokens) != axes.replace(" ", "").replace(",", ""):
            raise ValueError(
                f"axes: expected letters from x, y, z (position) and rx, ry, rz (rotation), e.g. 'xy' or 'xyz', got {axes!r}"
            )
    else:
        tokens = tuple(str(a) for a in axes)
    bad = [a for a in tokens if a not in AXES]
    if bad or not tokens:
        raise ValueError(f"axes: expected a non-empty choice of {', '.join(AXES)}, got {axes!r}")
    if len(set(tokens)) != len(tokens):
        raise ValueError(f"axes: each axis at most once, got {axes!r}")
    return tokens


def load_model(model_or_path):
    """A ``mujoco.MjModel`` from a model or the path of an MJCF (or MJB) file."""
    mujoco = _mujoco()
    if isinstance(model_or_path, mujoco.MjModel):
        return model_or_path
    if isinstance(model_or_path, (str, os.PathLike)):
        path = os.fspath(model_or_path)
        if not os.path.isfile(path):
            raise ValueError(f"mjcf: no such file: {path}")
        try:
            if path.endswith(".mjb"):
                return mujoco.MjModel.from_binary_path(path)
            return mujoco.MjModel.from_xml_path(path)
        except Exception as e:  # noqa: BLE001  (MuJoCo raises ValueError or its own errors; keep the message, on one line)
            msg = " ".join(str(e).split())
            raise ValueError(f"mjcf: MuJoCo could not load {path}: {msg}") from None
    raise TypeError(f"model: expected a mujoco.MjModel or the path of an MJCF file, got {type(model_or_path).__name__}")


def _chain_joints(model, body):
    """Joints between ``body`` and the world, in qpos order."""
    joints, b = [], int(body)
    while b > 0:
        n = int(model.body_jntnum[b])
        joints.extend(range(int(model.body_jntadr[b]), int(model.body_jntadr[b]) + n))
        b = int(model.body_parentid[b])
    return sorted(joints, key=lambda j: int(model.jnt_qposadr[j]))


def _joint_type_name(t):
    return {0: "free", 1: "ball", 2: "slide", 3: "hinge"}[int(t)]


def _dense_moment(model, data):
    mujoco = _mujoco()
    dense = np.zeros((model.nu, model.nv))
    if model.nu:
        mujoco.mju_sparse2dense(dense, data.actuator_moment, data.moment_rownnz, data.moment_rowadr, data.moment_colind)
    return dense


def joint_ranges(model, joint_ids):
    """``(N, 2)`` ranges of hinge and slide joints: their limits, else ``[-pi, pi]`` for hinges, ``[-1, 1]`` m for slides."""
    out = []
    for j in joint_ids:
        if model.jnt_limited[j]:
            out.append(np.array(model.jnt_range[j], float))
        elif int(model.jnt_type[j]) == 3:
            out.append(np.array([-np.pi, np.pi]))
        else:
            out.append(np.array([-1.0, 1.0]))
    return np.array(out).reshape(-1, 2)


def _sample_postures(model, qpos0, joint_ids, count=8, seed=0):
    rng = np.random.default_rng(seed)
    lo_hi = joint_ranges(model, joint_ids)
    adr = np.array([model.jnt_qposadr[j] for j in joint_ids], int)
    out = [np.array(qpos0, float)]
    for _ in range(count):
        q = np.array(qpos0, float)
        q[adr] = rng.uniform(lo_hi[:, 0], lo_hi[:, 1])
        out.append(q)
    return out


def _moments_at(model, postures):
    mujoco = _mujoco()
    d = mujoco.MjData(model)
    out = []
    for qpos in postures:
        d.qpos[:] = qpos
        d.qvel[:] = 0
        mujoco.mj_kinematics(model, d)
        mujoco.mj_comPos(model, d)
        mujoco.mj_tendon(model, d)
        mujoco.mj_transmission(model, d)
        out.append(_dense_moment(model, d))
    return np.array(out)


def _plane_frame(model, joint_ids, qpos0):
    """Rows ``x, y, n``: ``n`` the mean hinge axis, ``y`` world up in the plane where gravity has a component there."""
    mujoco = _mujoco()
    d = mujoco.MjData(model)
    d.qpos[:] = qpos0
    mujoco.mj_kinematics(model, d)
    hinges = [j for j in joint_ids if int(model.jnt_type[j]) == 3]
    if not hinges:
        raise ValueError(
            "frame: 'plane' needs hinge joints, whose common axis is the plane's normal; give a (3, 3) frame instead"
        )
    axes = [np.array(d.xaxis[j]) for j in hinges]
    ref = axes[0]
    axes = [a if a @ ref >= 0 else -a for a in axes]
    n = np.sum(axes, 0)
    n /= np.linalg.norm(n)
    names = _names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    for j, a in zip(hinges, axes):
        ang = np.degrees(np.arccos(np.clip(a @ n, -1, 1)))
        if ang > 20:
            raise ValueError(
                f"frame: joint {names[j]!r}'s axis is {ang:.0f} degrees from the chain's mean hinge axis, so the point "
                "does not move in a plane; give a (3, 3) frame instead"
            )
    g = np.array(model.opt.gravity, float)
    g_in = g - (g @ n) * n
    if np.linalg.norm(g_in) > 0.1 * np.linalg.norm(g):
        y = -g_in / np.linalg.norm(g_in)
        x = np.cross(y, n)
    else:
        e = np.eye(3)[int(np.argmin(np.abs(n)))] if abs(n[0]) > 0.9 else np.eye(3)[0]
        x = e - (e @ n) * n
        x /= np.linalg.norm(x)
        y = np.cross(n, x)
    return np.stack([x, y, n])


def _intersect(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return np.array([max(a[0], b[0]), min(a[1], b[1])])


def _actuator_input(model, i, label):
    """``(kind, lower, upper)``: what bounds actuator ``i``'s force, per MuJoCo's semantics."""
    mujoco = _mujoco()
    _check_muscle(model, i, label)
    dyn = int(model.actuator_dyntype[i])
    ctrl = np.array(model.actuator_ctrlrange[i], float) if model.actuator_ctrllimited[i] else None
    act = np.array(model.actuator_actrange[i], float) if model.actuator_actlimited[i] else None
    stateful = int(model.actuator_actadr[i]) >= 0
    if not stateful:
        kind, rng = _CTRL, ctrl
    elif dyn == int(mujoco.mjtDyn.mjDYN_MUSCLE):
        kind, rng = _ACT, _intersect(_intersect(np.array([0.0, 1.0]), ctrl), act)
    elif dyn in (int(mujoco.mjtDyn.mjDYN_FILTER), int(mujoco.mjtDyn.mjDYN_FILTEREXACT)):
        kind, rng = _ACT, _intersect(ctrl, act)
    elif dyn == int(mujoco.mjtDyn.mjDYN_INTEGRATOR):
        kind, rng = _ACT, act
    else:
        raise ValueError(
            f"actuator {label!r}: its dynamics type ({mujoco.mjtDyn(dyn).name}) is not supported; use none, filter, integrator or muscle"
        )
    if rng is None:
        if model.actuator_forcelimited[i]:
            return _FORCE, *np.array(model.actuator_forcerange[i], float)
        raise ValueError(
            f"actuator {label!r} has no bounded force: set ctrlrange (or actrange for an integrator) or forcerange in the MJCF"
        )
    if rng[0] > rng[1]:
        raise ValueError(
            f"actuator {label!r}: its control and activation ranges do not overlap ({rng[0]:g} > {rng[1]:g})"
        )
    return kind, float(rng[0]), float(rng[1])


def _check_muscle(model, i, label):
    mujoco = _mujoco()
    muscle = int(mujoco.mjtGain.mjGAIN_MUSCLE)
    if int(model.actuator_gaintype[i]) != muscle and int(model.actuator_biastype[i]) != int(
        mujoco.mjtBias.mjBIAS_MUSCLE
    ):
        return
    lr = model.actuator_lengthrange[i]
    if not lr[1] > lr[0]:
        raise ValueError(
            f"muscle {label!r} has no length range (lengthrange = [{lr[0]:g}, {lr[1]:g}]), so its force-length curve is "
            'undefined: set lengthrange on the muscle or let MuJoCo compute it (<compiler><lengthrange mode="muscle"/>)'
        )
    prm = model.actuator_gainprm[i] if int(model.actuator_gaintype[i]) == muscle else model.actuator_biasprm[i]
    force, scale, acc0 = float(prm[2]), float(prm[3]), float(model.actuator_acc0[i])
    if force == 0:
        raise ValueError(
            f"muscle {label!r} has zero peak force (force = 0): set force to its peak isometric force [N] in the MJCF"
        )
    if force < 0 and not (scale > 0 and acc0 > mujoco.mjMINVAL and np.isfinite(scale / acc0)):
        raise ValueError(
            f"muscle {label!r} has its force unset (force = {force:g}) and MuJoCo's fallback scale / acc0 is undefined "
            f"(scale = {scale:g}, acc0 = {acc0:g}): set force to its peak isometric force [N] in the MJCF"
        )


def _split_names(names):
    return [s for s in re.split(r"[,\s]+", names) if s] if isinstance(names, str) else list(names)


def _choose_joints(model, body_id, joints, where, jnames):
    """Joint ids that ``q`` sets, in qpos order: ``joints`` by name, or the whole chain."""
    obj = _mujoco().mjtObj
    chain = _chain_joints(model, body_id)
    if joints is None:
        for j in chain:
            if int(model.jnt_type[j]) in (0, 1):
                raise ValueError(
                    f"joint {jnames[j] or j!r} ({_joint_type_name(model.jnt_type[j])}) moves the {where} but is not "
                    "supported: name the hinge and slide joints to vary with joints= (the others are held at qpos0)"
                )
        if not chain:
            raise ValueError(f"{where} is fixed to the world: no joint moves it")
        return chain
    ids = []
    for name in _split_names(joints):
        j = _lookup(model, obj.mjOBJ_JOINT, "joint", name, model.njnt)
        if int(model.jnt_type[j]) in (0, 1):
            raise ValueError(
                f"joint {name!r} is a {_joint_type_name(model.jnt_type[j])} joint; only hinge and slide joints are supported"
            )
        if j not in chain:
            raise ValueError(
                f"joint {name!r} does not move the {where}; the joints that do are: {_listing([jnames[k] for k in chain])}"
            )
        if j in ids:
            raise ValueError(f"joints: {name!r} is named twice")
        ids.append(j)
    if not ids:
        raise ValueError("joints: expected at least one joint")
    return sorted(ids, key=lambda j: int(model.jnt_qposadr[j]))


def _choose_actuators(model, held, joint_ids, actuators, jnames):
    """Actuator ids: ``actuators`` by name, or those with a moment arm on the joints (at sampled postures)."""
    mujoco = _mujoco()
    if model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_ACTUATION):
        raise ValueError('the model\'s options disable actuation (<flag actuation="disable"/>): no actuator can act')
    dofs = [int(model.jnt_dofadr[j]) for j in joint_ids]
    moments = _moments_at(model, _sample_postures(model, held, joint_ids))[:, :, dofs]  # (S, nu, N)
    if actuators is None:
        ids = [i for i in range(model.nu) if np.any(moments[:, i] != 0)]
        if not ids:
            raise ValueError(
                f"no actuator acts on the joints {', '.join(jnames[j] for j in joint_ids)} (the model has {model.nu} actuators)"
            )
    else:
        ids = []
        for name in _split_names(actuators):
            i = _lookup(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", name, model.nu)
            if i in ids:
                raise ValueError(f"actuators: {name!r} is named twice")
            ids.append(i)
        if not ids:
            raise ValueError("actuators: expected at least one actuator")
    for k, j in enumerate(joint_ids):
        if not np.any(moments[:, ids, k] != 0):
            raise ValueError(
                f"joint {jnames[j]!r} is moved by none of the actuators (its moment arms are zero), so the torques reachable "
                "are flat and no force ellipse exists: hold it with joints= or add an actuator"
            )
    return ids


def _task_frame(model, frame, joint_ids, held):
    if isinstance(frame, str):
        if frame not in FRAMES:
            raise ValueError(f"frame: expected one of {FRAMES} or a (3, 3) rotation, got {frame!r}")
        return np.eye(3) if frame == "world" else _plane_frame(model, joint_ids, held)
    rot = np.asarray(frame, float)
    if rot.shape != (3, 3) or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-9):
        raise ValueError(
            f"frame: expected a (3, 3) rotation (orthonormal rows: the task axes in world coordinates), got {rot!r}"
        )
    return rot


def _check_unmodelled(model, joint_ids, act_ids, jnames):
    """Raises for limits that couple actuators (not a box of actuator forces); warns for joint couplings."""
    mujoco = _mujoco()
    for i in act_ids:
        if (
            model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_TENDON
            and model.tendon_actfrclimited[model.actuator_trnid[i, 0]]
        ):
            tname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TENDON, int(model.actuator_trnid[i, 0]))
            raise ValueError(
                f"tendon {tname!r} limits the total force of its actuators (actuatorfrcrange), which cannot be represented; remove the limit"
            )
    for j in joint_ids:
        if model.jnt_actfrclimited[j]:
            raise ValueError(
                f"joint {jnames[j]!r} limits its total actuator torque (actuatorfrcrange), which cannot be represented; remove the limit"
            )
    for e in range(model.neq):
        if (
            model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
            and model.eq_active0[e]
            and (model.eq_obj1id[e] in joint_ids or model.eq_obj2id[e] in joint_ids)
        ):
            warnings.warn(f"equality constraint {e} couples joints of the chain; it is not modelled", stacklevel=3)


def _held_posture(model, qpos0):
    mujoco = _mujoco()
    base = np.array(model.qpos0, float)
    if qpos0 is None:
        return base
    if isinstance(qpos0, dict):
        for name, value in qpos0.items():
            j = _lookup(model, mujoco.mjtObj.mjOBJ_JOINT, "joint", name, model.njnt)
            if int(model.jnt_type[j]) not in (2, 3):
                raise ValueError(
                    f"qpos0: joint {name!r} is a {_joint_type_name(model.jnt_type[j])} joint; give the whole (nq,) qpos0 instead"
                )
            base[model.jnt_qposadr[j]] = float(value)
        return base
    q = np.asarray(qpos0, float)
    if q.shape != (model.nq,):
        raise ValueError(
            f"qpos0: expected shape ({model.nq},) (the model's nq) or a dict of joint values, got {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise ValueError(f"qpos0: expected finite values, got {q}")
    return q


@pytree_dataclass
class MujocoArm:
    """A MuJoCo model seen from one end point, as an arm with actuators.

    Build one with :meth:`from_model` or :meth:`from_mjcf`. Its postures ``q``
    are the values of :attr:`joints` (by default the hinge and slide joints that
    move the end point, in the model's qpos order); every other joint is held at
    :attr:`qpos0`. Methods take ``q`` with any leading batch axes ``(..., N)`` and
    are jit-compiled (once per arm and batch shape); they trace under ``jit``,
    ``vmap`` and ``grad``.

    Example:
      >>> arm = jaxime.MujocoArm.from_mjcf("arm.xml", site="hand", axes="xy")
      >>> dyn, act = arm.evaluate(q)          # q: (..., N)
      >>> ime = jaxime.extended_ime_from_dynamics(dyn, act, inv_mass=0.0)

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
    ref: _ModelRef = static_field()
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
          model: a ``mujoco.MjModel`` or the path of an MJCF file. Build the arm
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
            site_id = _lookup(model, obj.mjOBJ_SITE, "site", site, model.nsite)
            body_id = int(model.site_bodyid[site_id])
        else:
            site_id = -1
            body_id = _lookup(model, obj.mjOBJ_BODY, "body", body, model.nbody)
        where = f"site {site!r}" if site is not None else f"body {body!r}"
        axes = parse_axes(axes)
        pt = np.zeros(3) if point is None else np.asarray(point, float)
        if pt.shape != (3,) or not np.all(np.isfinite(pt)):
            raise ValueError(
                f"point: expected 3 finite numbers (an offset in the {where.split()[0]}'s frame, m), got {point!r}"
            )
        held = _held_posture(model, qpos0)
        jnames = _names(model, obj.mjOBJ_JOINT, model.njnt)

        joint_ids = _choose_joints(model, body_id, joints, where, jnames)
        dof_ids = [int(model.jnt_dofadr[j]) for j in joint_ids]
        qpos_ids = [int(model.jnt_qposadr[j]) for j in joint_ids]

        labels = [_actuator_label(model, i) for i in range(model.nu)]
        act_ids = _choose_actuators(model, held, joint_ids, actuators, jnames)

        kinds, lower, upper = zip(*(_actuator_input(model, i, labels[i]) for i in act_ids))
        _check_unmodelled(model, joint_ids, act_ids, jnames)

        rot = _task_frame(model, frame, joint_ids, held)

        mjx, *_ = _mjx()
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
            ref=_ModelRef(model, mx, data0),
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

    def ime(self, q, qd=None, inv_mass=0.0, *, weighting="min-norm"):
        """:func:`~jaxime.extended_ime_from_dynamics` at postures ``q`` ``(..., N)``, ``c_omp`` per posture."""
        dyn, act = self.evaluate(q, qd)
        return _ime.extended_ime_from_dynamics(dyn, act, inv_mass, weighting=weighting)

    def force_polytope(self, q, qd=None, inv_mass=0.0):
        """The exact force polytope (planar task space) at postures ``q`` ``(..., N)``."""
        from ._polytope import force_polytope_from_dynamics

        dyn, act = self.evaluate(q, qd)
        return force_polytope_from_dynamics(dyn, act, inv_mass)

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
    _, forward, smooth, _ = _mjx()
    m, d = arm.ref.mjx, arm.ref.data
    qpos = arm.qpos0.at[jnp.array(arm.qpos_ids)].set(q)
    qvel = jnp.zeros(m.nv, q.dtype).at[jnp.array(arm.dof_ids)].set(qd)
    d = d.replace(qpos=qpos, qvel=qvel)
    for stage in (
        smooth.kinematics,
        smooth.com_pos,
        smooth.tendon,
        smooth.crb,
        smooth.tendon_armature,
        smooth.transmission,
    ):
        d = stage(m, d)
    return forward.fwd_velocity(m, d), qvel


def _end_point(arm, d):
    if arm.site_id >= 0:
        return d.site_xpos[arm.site_id] + d.site_xmat[arm.site_id] @ arm.point
    return d.xpos[arm.body_id] + d.xmat[arm.body_id] @ arm.point


def _one(arm, q, qd):
    _, forward, _, support = _mjx()
    mujoco = _mujoco()
    m = arm.ref.mjx
    d, qvel = _forward(arm, q, qd)
    dofs = jnp.array(arm.dof_ids)
    rows = jnp.array([AXES.index(a) for a in arm.axes])
    point = _end_point(arm, d)
    jacp, jacr = support.jac(m, d, point, arm.body_id)  # (nv, 3) each: the transpose of mj_jac's
    jdp, jdr = support.jac_dot(m, d, point, arm.body_id)
    rot = arm.frame
    jac = jnp.concatenate([rot @ jacp.T, rot @ jacr.T])[rows][:, dofs]
    jdqd = jnp.concatenate([rot @ (jdp.T @ qvel), rot @ (jdr.T @ qvel)])[rows]
    gravity = jnp.asarray(m.opt.gravity, q.dtype)
    if arm.model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_GRAVITY):
        gravity = jnp.zeros_like(gravity)
    gravity = jnp.concatenate([rot @ gravity, jnp.zeros(3, q.dtype)])[rows]
    mass = support.full_m(m, d)[dofs][:, dofs]
    bias = (d.qfrc_bias - d.qfrc_passive)[dofs]

    acts = jnp.array(arm.actuator_ids)
    moment = (
        d._impl.actuator_moment if hasattr(d, "_impl") and hasattr(d._impl, "actuator_moment") else d.actuator_moment
    )
    alignment = moment[acts][:, dofs].T  # (N, M): tau = A f, gear included

    kinds = np.array(arm.input_kinds)
    ctrl_sel, act_sel = np.nonzero(kinds == _CTRL)[0], np.nonzero(kinds == _ACT)[0]
    ctrl_ids = np.array(arm.actuator_ids)[ctrl_sel]
    mjm = arm.model
    act_adr = (mjm.actuator_actadr + mjm.actuator_actnum - 1)[np.array(arm.actuator_ids)[act_sel]]

    def force_at(u):
        ctrl = d.ctrl.at[ctrl_ids].set(u[ctrl_sel])
        act = d.act.at[act_adr].set(u[act_sel]) if act_sel.size else d.act
        return forward.fwd_actuation(m, d.replace(ctrl=ctrl, act=act)).actuator_force[acts]

    # One traced copy of the actuation stage for both ends of the input ranges.
    f_lo, f_hi = jax.vmap(force_at)(jnp.stack([arm.input_lower, arm.input_upper]))
    force_only = jnp.asarray(kinds == _FORCE)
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
    return arm.ime(q, qd, inv_mass, weighting=weighting)


def mujoco_model_figures(out_dir, quick=False):
    """Heat maps, force polygons and a comparison with pycapacity for models written by others.

    Needs the ``models`` extra (``myo-sim``, ``gymnasium``); the comparison runs
    where ``pycapacity`` (the ``peers`` extra) is installed. Writes
    ``models_*.png`` into ``out_dir`` and returns the key numbers (and the
    figures' captions under ``"captions"``).

    Raises:
      ImportError: a model package is missing.
    """
    from ._mujoco_figures import mujoco_model_figures as figures

    return figures(out_dir, quick=quick)
