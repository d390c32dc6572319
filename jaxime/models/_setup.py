"""Reading a MuJoCo model: names, the joints and actuators of an end point, the task frame.

Every check here runs on the host, before anything is traced, and names what
it found and what the model offers instead.
"""

import os
import re
import warnings

import numpy as np

from . import mjx_compat

AXES = ("x", "y", "z", "rx", "ry", "rz")
FRAMES = ("world", "plane")

#: How an actuator's input is bounded: its control range, its activation range, or only its force range.
CTRL, ACT, FORCE = 0, 1, 2


_mujoco = mjx_compat.mujoco


class ModelRef:
    """A MuJoCo model, its MJX copy and a blank MJX data, compared by identity (a static jit key)."""

    __slots__ = ("data", "mj", "mjx")

    def __init__(self, mj, mjx_model, data):
        self.mj, self.mjx, self.data = mj, mjx_model, data

    def __repr__(self):
        return f"<MuJoCo model: nq={self.mj.nq}, nu={self.mj.nu}>"


def object_names(model, objtype, count):
    mujoco = _mujoco()
    return [mujoco.mj_id2name(model, objtype, i) or "" for i in range(count)]


def _listing(names, limit=60):
    names = [n for n in names if n]
    if not names:
        return "(none named)"
    shown = ", ".join(names[:limit])
    return shown + (f", ... ({len(names) - limit} more)" if len(names) > limit else "")


def lookup(model, objtype, kind, name, count):
    mujoco = _mujoco()
    i = mujoco.mj_name2id(model, objtype, str(name))
    if i < 0:
        raise ValueError(
            f"{kind} {name!r} not found; the model's {kind}s are: {_listing(object_names(model, objtype, count))}"
        )
    return i


def actuator_label(model, i):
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


def load_model(model_or_path, **urdf_options):
    """A ``mujoco.MjModel`` from a model or the path of an MJCF, MJB or URDF file.

    A URDF (a ``.urdf`` file, or any file whose root element is ``<robot>``) goes
    through :func:`~jaxime.models.load_urdf`: meshes dropped, the URDF's
    inertias kept as written, one motor per actuated joint with the joint's
    effort limit; ``urdf_options`` are that function's keyword arguments
    (``joints``, ``efforts``, ``default_effort``, ``locked``, ``drop_meshes``, ...).

    Raises:
      ValueError: no such file; MuJoCo could not load it; or one of
        :func:`~jaxime.models.load_urdf`'s errors (no actuated joint, a joint
        without an effort limit, ...).
      TypeError: ``urdf_options`` for a model that is not a URDF, or an argument of the wrong type.
    """
    from . import _urdf, _urdf_read

    mujoco = _mujoco()
    if isinstance(model_or_path, mujoco.MjModel):
        if urdf_options:
            raise TypeError(f"load_model: {', '.join(urdf_options)} apply to a URDF path, not to a loaded model")
        return model_or_path
    if isinstance(model_or_path, (str, os.PathLike)):
        path = os.fspath(model_or_path)
        if not os.path.isfile(path):
            raise ValueError(f"{'urdf' if path.lower().endswith('.urdf') else 'mjcf'}: no such file: {path}")
        if _urdf_read.is_urdf(path):
            return _urdf.load_urdf(path, **urdf_options)
        if urdf_options:
            raise TypeError(f"load_model: {', '.join(urdf_options)} apply to a URDF, and {path} is not one")
        try:
            if path.endswith(".mjb"):
                return mujoco.MjModel.from_binary_path(path)
            return mujoco.MjModel.from_xml_path(path)
        except Exception as e:  # noqa: BLE001  (MuJoCo raises ValueError or its own errors; keep the message, on one line)
            msg = " ".join(str(e).split())
            raise ValueError(f"mjcf: MuJoCo could not load {path}: {msg}") from None
    raise TypeError(
        f"model: expected a mujoco.MjModel or the path of an MJCF, MJB or URDF file, got {type(model_or_path).__name__}"
    )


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
    names = object_names(model, mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
    for j, a in zip(hinges, axes, strict=False):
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


def actuator_input(model, i, label):
    """``(kind, lower, upper)``: what bounds actuator ``i``'s force, per MuJoCo's semantics."""
    mujoco = _mujoco()
    _check_muscle(model, i, label)
    dyn = int(model.actuator_dyntype[i])
    ctrl = np.array(model.actuator_ctrlrange[i], float) if model.actuator_ctrllimited[i] else None
    act = np.array(model.actuator_actrange[i], float) if model.actuator_actlimited[i] else None
    stateful = int(model.actuator_actadr[i]) >= 0
    if not stateful:
        kind, rng = CTRL, ctrl
    elif dyn == int(mujoco.mjtDyn.mjDYN_MUSCLE):
        kind, rng = ACT, _intersect(_intersect(np.array([0.0, 1.0]), ctrl), act)
    elif dyn in (int(mujoco.mjtDyn.mjDYN_FILTER), int(mujoco.mjtDyn.mjDYN_FILTEREXACT)):
        kind, rng = ACT, _intersect(ctrl, act)
    elif dyn == int(mujoco.mjtDyn.mjDYN_INTEGRATOR):
        kind, rng = ACT, act
    else:
        raise ValueError(
            f"actuator {label!r}: its dynamics type ({mujoco.mjtDyn(dyn).name}) is not supported; use none, filter, integrator or muscle"
        )
    if rng is None:
        if model.actuator_forcelimited[i]:
            return FORCE, *np.array(model.actuator_forcerange[i], float)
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


def choose_joints(model, body_id, joints, where, jnames):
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
        j = lookup(model, obj.mjOBJ_JOINT, "joint", name, model.njnt)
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


def choose_actuators(model, held, joint_ids, actuators, jnames):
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
            i = lookup(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "actuator", name, model.nu)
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


def task_frame(model, frame, joint_ids, held):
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


def check_unmodelled(model, joint_ids, act_ids, jnames):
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


def held_posture(model, qpos0):
    mujoco = _mujoco()
    base = np.array(model.qpos0, float)
    if qpos0 is None:
        return base
    if isinstance(qpos0, dict):
        for name, value in qpos0.items():
            j = lookup(model, mujoco.mjtObj.mjOBJ_JOINT, "joint", name, model.njnt)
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
