"""URDF robots as MuJoCo models whose dynamics are the URDF's, with one motor per actuated joint.

MuJoCo's compiler reads URDF, but its defaults for URDF change what a user of
the file expects:

- ``fusestatic`` is on for URDF: every link hung on a ``fixed`` (or locked)
  joint is merged into its parent, so frames such as the Panda's ``panda_hand``
  or the UR5's ``tool0`` stop being bodies (the merged inertia is exact). Here
  every URDF link gets a *site* of its own name at its link frame before
  fusing, so each link stays reachable (as a site) whether fused or not.
  Fusing is kept by default (``fuse_static=True``) because MJX's CPU cost grows
  steeply with the depth of the body tree: for the Panda arm, MJX forward
  through the lead adapter was 7-10x slower unfused (see the findings note).
  ``fuse_static=False`` keeps one body per link.
- ``inertiafromgeom`` is ``auto``: a link without ``<inertial>`` would get an
  inertia from its collision geometry, where the URDF (and pinocchio) give it
  none. Turned off here: a link without ``<inertial>`` is massless.
- ``strippath`` is on for URDF: mesh paths lose their folders, and
  ``package://`` paths fail to open. Here meshes are dropped (the default) or
  their paths resolved to absolute ones.
- ``balanceinertia``, ``boundmass`` and ``boundinertia`` would alter bad
  inertias; they are kept off, so an inertia MuJoCo rejects is reported, not
  silently changed.

The masses, centres of mass and inertias are then the URDF's ``<inertial>``
(MuJoCo stores each inertia diagonalised, ``body_inertia`` in the principal
frame ``body_iquat``; the product is the URDF's 3x3 tensor to rounding). Joint
axes, origins and limits are the URDF's; ``continuous`` joints are unlimited
(URDF ignores their ``lower``/``upper``). MuJoCo also imports ``<dynamics
damping friction>`` as ``dof_damping`` and ``dof_frictionloss`` (velocity
terms, not part of ``M`` or of the bias at rest) and ``<mimic>`` as a joint
equality constraint; armature is 0, gravity ``(0, 0, -9.81)``.

Actuation: one ``motor`` per actuated joint (revolute, continuous or
prismatic, not a mimic follower), named as its joint, with gear 1 and
``ctrlrange = forcerange = [-effort, effort]`` from ``<limit effort=...>``
(MuJoCo's import also puts the effort on the joint as ``actuatorfrcrange``;
that is cleared, so the limit is applied once, by the motor, and the joint
carries no force clamp that a Jacobian-based adapter cannot represent).

Joint selection: ``joints=`` names the actuated joints to keep. Every other
movable joint is *locked*: removed, its child link rigidly attached to its
parent at the joint position given by ``locked`` (default 0, the URDF's
origin pose). A mimic follower goes with its leader: kept as a passive joint
tied by MuJoCo's equality constraint when the leader is kept, locked at
``multiplier * q_leader + offset`` when it is locked. Locking removes the
degrees of freedom from the model (``nv`` shrinks), which is what pinocchio's
``buildReducedModel`` does; the alternative, keeping them and letting the
adapter hold them at ``qpos0``, is what ``joints=None`` leaves to the caller.

Reading the XML is in ``_urdf_read``, the choice of joints, locks and effort limits in ``_urdf_select``.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from ._urdf_read import parse_urdf, urdf_joints
from ._urdf_select import actuated_joints, choose_kept, effort_limits, lock_values
from .mjx_compat import mujoco as _mujoco

if TYPE_CHECKING:
    import mujoco
__all__ = [
    "load_urdf",
    "load_urdf_spec",
]

# Formats MuJoCo 3.x reads without a decoder plugin.
_MESH_FORMATS = (".stl", ".obj", ".msh")


def load_urdf(
    path: str | os.PathLike,
    *,
    drop_meshes: bool = True,
    package_dirs: Sequence[str | os.PathLike] | None = None,
    joints: Iterable[str] | None = None,
    default_effort: float | None = None,
    efforts: Mapping[str, float] | None = None,
    locked: Mapping[str, float] | None = None,
    fuse_static: bool = True,
) -> mujoco.MjModel:
    """Compile a URDF into a ``mujoco.MjModel`` with the URDF's dynamics and one motor per actuated joint.

    See the module docstring for the compiler options set and why. The model's
    ``qpos`` is ordered as MuJoCo's depth-first body tree (for a serial arm, the
    URDF's joint order); ``nu`` equals the number of kept actuated joints, and
    actuator ``i`` is a motor named as its joint with ``ctrlrange = forcerange =
    [-effort, effort]`` and gear 1, so ``qfrc_actuator = ctrl`` on that joint.

    Args:
      path: the ``.urdf`` file.
      drop_meshes: if ``True`` (the default), remove every ``<visual>`` and
        ``<collision>`` element: the model has no geoms, hence no contacts, and
        needs no mesh files (geometry plays no part in the dynamics when every
        link has an ``<inertial>``). If ``False``, ``<visual>`` geoms are
        discarded (MuJoCo's ``discardvisual``) and ``<collision>`` geoms kept,
        their mesh paths resolved (``package://`` against ``package_dirs``,
        relative ones against the URDF's folder).
      package_dirs: folders to resolve ``package://NAME/REL`` against: each
        folder ``D`` is tried as ``D/NAME/REL`` and, when ``D`` is itself named
        ``NAME``, as ``D/REL``. The URDF's own ancestor folders are tried after
        them. Used only with ``drop_meshes=False``.
      joints: the actuated joints to keep (names), in any order (the motors
        follow the model's joint order); the others are locked (see
        ``locked``). ``None`` keeps all actuated joints.
      default_effort: the effort limit (N m or N) for kept actuated joints whose
        ``<limit effort>`` is missing or zero.
      efforts: per-joint effort limits ``{name: value}``, overriding the URDF's.
      locked: positions (rad or m) at which to lock the joints not in
        ``joints`` (default 0 each, which must then lie within the joint's URDF
        limits).
      fuse_static: if ``True`` (the default), merge links that no joint moves
        relative to their parent into it (MuJoCo's ``fusestatic``: exact for the
        dynamics, fewer bodies, faster in MJX); if ``False``, keep one body per
        URDF link, named as the link. Either way every URDF link has a site of
        its name at its link frame (the world link excepted).

    Returns:
      The compiled model.

    Raises:
      FileNotFoundError: ``path``, or a mesh it needs, does not exist.
      ValueError: the file is not a URDF; it has no actuated joint; a kept
        joint has no usable effort limit; a name in ``joints``, ``efforts`` or
        ``locked`` is unknown or not allowed there; a lock position lies outside
        the joint's limits; a collision mesh is in a format MuJoCo cannot read;
        or MuJoCo's compiler rejects the model (its message is included).

    Example:
      >>> from jaxime.models import example_robot, load_urdf
      >>> panda_urdf = example_robot("panda")  # needs example-robot-data, jaxime[robots]  # doctest: +SKIP
      >>> model = load_urdf(panda_urdf, joints=[f"panda_joint{i}" for i in range(1, 8)])  # doctest: +SKIP
      >>> model.nv, model.nu  # doctest: +SKIP
      (7, 7)
    """
    spec = load_urdf_spec(
        path,
        drop_meshes=drop_meshes,
        package_dirs=package_dirs,
        joints=joints,
        default_effort=default_effort,
        efforts=efforts,
        locked=locked,
        fuse_static=fuse_static,
    )
    try:
        return spec.compile()
    except ValueError as error:
        message = "; ".join(line for line in str(error).splitlines() if line.strip())
        if "mass and inertia of moving bodies" in message:
            message += (
                " (MuJoCo needs mass on each moving link or on the links fixed to it; pinocchio does not: "
                "give the named link an <inertial>, or lock the joint that moves it by leaving it out of joints=)"
            )
        raise ValueError(f"MuJoCo could not compile the URDF {os.fspath(path)!r}: {message}") from None


def load_urdf_spec(
    path: str | os.PathLike,
    *,
    drop_meshes: bool = True,
    package_dirs: Sequence[str | os.PathLike] | None = None,
    joints: Iterable[str] | None = None,
    default_effort: float | None = None,
    efforts: Mapping[str, float] | None = None,
    locked: Mapping[str, float] | None = None,
    fuse_static: bool = True,
) -> mujoco.MjSpec:
    """As :func:`load_urdf`, but return the ``mujoco.MjSpec`` before compiling (to add sites, say).

    Args and Raises are those of :func:`load_urdf` (except compiler errors,
    which come from ``spec.compile()``).

    Returns:
      The spec, with the compiler options, locked joints and motors set.
    """
    mujoco = _mujoco()
    path, root = parse_urdf(path)
    all_joints = urdf_joints(root)
    by_name = {j.name: j for j in all_joints}
    actuated = actuated_joints(path, all_joints)
    kept = choose_kept(joints, all_joints, by_name, actuated)
    kept_set = set(kept)
    # A follower moves with its leader; every other movable joint not kept is locked.
    passive = [j.name for j in all_joints if j.mimic is not None and j.mimic in kept_set]
    lock_at = lock_values(locked, all_joints, by_name, kept_set | set(passive))
    limits = effort_limits(kept, by_name, default_effort, efforts)

    if drop_meshes:
        for link in root.findall("link"):
            for tag in ("visual", "collision"):
                for element in link.findall(tag):
                    link.remove(element)
    else:
        _resolve_meshes(root, path, package_dirs)
    _set_compiler(root, fuse_static)

    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except ValueError as error:
        raise ValueError(f"MuJoCo could not read the URDF {path!r}: {error}") from None
    # Also on the spec: the URDF parser starts from its own defaults.
    spec.compiler.fusestatic = bool(fuse_static)
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.balanceinertia = False
    spec.compiler.boundmass = 0.0
    spec.compiler.boundinertia = 0.0

    for name, value in lock_at.items():
        _lock_joint(spec, by_name[name], value)
    for equality in list(spec.equalities):
        # MuJoCo's mimic constraints: drop those whose joints are gone.
        names = (equality.name1, equality.name2)
        if any(n and n in lock_at for n in names):
            spec.delete(equality)
    # Motors in the model's joint order (depth-first, as qpos), whatever the order of ``joints``.
    order = {j.name: i for i, j in enumerate(spec.joints)}
    for name in sorted(kept, key=lambda n: order[n]):
        joint = spec.joint(name)
        if by_name[name].type == "continuous":
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        effort = limits[name]
        # MuJoCo's URDF import puts the effort on the joint (actuatorfrcrange); the motor carries it instead.
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.actfrcrange = [0.0, 0.0]
        spec.add_actuator(
            name=name,
            target=name,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            ctrlrange=[-effort, effort],
            forcelimited=mujoco.mjtLimited.mjLIMITED_TRUE,
            forcerange=[-effort, effort],
        )
    for body in spec.bodies:
        # A site per link frame: it survives fusestatic, which moves it into the surviving parent.
        if body.name and body.name != "world":
            body.add_site(name=body.name, pos=[0.0, 0.0, 0.0], size=[0.005, 0.005, 0.005])
    for name in passive:
        joint = spec.joint(name)
        if by_name[name].type == "continuous":
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_FALSE
        joint.actfrcrange = [0.0, 0.0]
    return spec


# ----------------------------------------------------------------------------- meshes and compiler


def _resolve_meshes(root, path, package_dirs):
    base = os.path.dirname(path)
    ancestors = []
    folder = base
    while True:
        ancestors.append(folder)
        up = os.path.dirname(folder)
        if up == folder:
            break
        folder = up
    dirs = [os.path.abspath(os.fspath(d)) for d in (package_dirs or ())] + ancestors
    for link in root.findall("link"):
        for tag in ("visual", "collision"):
            for element in link.findall(tag):
                mesh = element.find("geometry/mesh")
                if mesh is None or mesh.get("filename") is None:
                    continue
                if tag == "visual":
                    # Discarded by MuJoCo (discardvisual); visual formats (.dae) are often unreadable anyway.
                    link.remove(element)
                    continue
                filename = mesh.get("filename")
                resolved = _resolve(filename, base, dirs)
                if resolved is None:
                    raise FileNotFoundError(
                        f"package_dirs: collision mesh {filename!r} of link {link.get('name')!r} not found "
                        f"(tried {len(dirs)} folders: package_dirs, then the URDF's ancestors); "
                        "pass the folder holding the package with package_dirs=, or drop_meshes=True"
                    )
                if os.path.splitext(resolved)[1].lower() not in _MESH_FORMATS:
                    raise ValueError(
                        f"drop_meshes: collision mesh {resolved!r} of link {link.get('name')!r} is in a format "
                        f"MuJoCo cannot read (it reads {', '.join(_MESH_FORMATS)}); use drop_meshes=True"
                    )
                mesh.set("filename", resolved)


def _resolve(filename, base, dirs):
    filename = filename.removeprefix("file://")
    if filename.startswith("package://"):
        package, _, rel = filename[len("package://") :].partition("/")
        for d in dirs:
            for candidate in (
                os.path.join(d, package, rel),
                os.path.join(d, rel) if os.path.basename(d) == package else None,
            ):
                if candidate and os.path.isfile(candidate):
                    return candidate
        return None
    candidate = filename if os.path.isabs(filename) else os.path.join(base, filename)
    return candidate if os.path.isfile(candidate) else None


def _set_compiler(root, fuse_static):
    extension = root.find("mujoco")
    if extension is None:
        extension = ET.SubElement(root, "mujoco")
    compiler = extension.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(extension, "compiler")
    compiler.attrib.update(
        fusestatic="true" if fuse_static else "false",
        inertiafromgeom="false",
        balanceinertia="false",
        boundmass="0",
        boundinertia="0",
        discardvisual="true",
        strippath="false",
        angle="radian",
    )


# ----------------------------------------------------------------------------- locking


def _lock_joint(spec, urdf_joint, value):
    """Remove a joint, moving its child body to where the joint at ``value`` puts it.

    A URDF link has one parent joint, so every MuJoCo joint on the child body
    comes from it (a ``planar`` joint becomes three, a ``floating`` one a free
    joint); all are removed, multi-DOF ones at their zero pose.
    """
    mujoco = _mujoco()
    body = spec.body(urdf_joint.child)
    if body is None or not list(body.joints):
        raise ValueError(f"URDF: joint {urdf_joint.name!r} was not imported by MuJoCo; it cannot be locked")
    if value != 0.0:
        if urdf_joint.type not in ("revolute", "continuous", "prismatic"):
            raise ValueError(
                f"locked: joint {urdf_joint.name!r} is a {urdf_joint.type} joint; it can only be locked at 0"
            )
        joint = spec.joint(urdf_joint.name)
        quat = np.array(body.quat, float)
        quat /= np.linalg.norm(quat)
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        rot = rot.reshape(3, 3)
        axis = np.array(joint.axis, float)
        axis /= np.linalg.norm(axis)
        anchor = np.array(joint.pos, float)
        pos = np.array(body.pos, float)
        if urdf_joint.type == "prismatic":
            pos = pos + rot @ (axis * value)
        else:
            turn = np.zeros(4)
            mujoco.mju_axisAngle2Quat(turn, axis, value)
            turn_mat = np.zeros(9)
            mujoco.mju_quat2Mat(turn_mat, turn)
            # The joint rotates the body about its anchor: x -> anchor + R (x - anchor), in the body frame.
            pos = pos + rot @ (anchor - turn_mat.reshape(3, 3) @ anchor)
            new_quat = np.zeros(4)
            mujoco.mju_mulQuat(new_quat, quat, turn)
            body.quat = new_quat
        body.pos = pos
    for joint in list(body.joints):
        spec.delete(joint)
