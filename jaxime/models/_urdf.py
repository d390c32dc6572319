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
"""

from __future__ import annotations

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .mjx_compat import mujoco as _mujoco

if TYPE_CHECKING:
    import mujoco

__all__ = [
    "UrdfInertial",
    "UrdfJoint",
    "is_urdf",
    "load_urdf",
    "load_urdf_spec",
    "read_urdf_inertials",
    "read_urdf_joints",
    "read_urdf_links",
]

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")
_MOVABLE_TYPES = ACTUATED_TYPES + ("floating", "planar")
# Formats MuJoCo 3.x reads without a decoder plugin.
_MESH_FORMATS = (".stl", ".obj", ".msh")


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>`` of a URDF, as written in the file.

    Attributes:
      name: the joint's name.
      type: ``revolute``, ``continuous``, ``prismatic``, ``fixed``, ``floating`` or ``planar``.
      parent: the parent link's name.
      child: the child link's name.
      effort: ``<limit effort>`` (N m or N), or ``None`` where absent.
      lower: ``<limit lower>`` (rad or m), or ``None`` where absent.
      upper: ``<limit upper>``, or ``None`` where absent.
      mimic: the leader joint's name for a ``<mimic>`` follower, else ``None``.
      multiplier: ``<mimic multiplier>`` (default 1).
      offset: ``<mimic offset>`` (default 0).
      xyz: ``<origin xyz>``, the joint frame's position in the parent link's frame (m).
      rpy: ``<origin rpy>``, its roll, pitch, yaw (rad): ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
      axis: ``<axis xyz>`` in the joint frame, as written (URDF's default ``(1, 0, 0)``;
        not normalised, and meaningless for fixed joints).
    """

    name: str
    type: str
    parent: str
    child: str
    effort: float | None = None
    lower: float | None = None
    upper: float | None = None
    mimic: str | None = None
    multiplier: float = 1.0
    offset: float = 0.0
    xyz: tuple = (0.0, 0.0, 0.0)
    rpy: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (1.0, 0.0, 0.0)

    @property
    def actuated(self) -> bool:
        """Whether the loader gives this joint a motor: revolute, continuous or prismatic, and not a mimic follower."""
        return self.type in ACTUATED_TYPES and self.mimic is None

    @property
    def limited(self) -> bool:
        """Whether the joint has position limits (revolute and prismatic with ``lower < upper``)."""
        return (
            self.type in ("revolute", "prismatic")
            and self.lower is not None
            and self.upper is not None
            and self.lower < self.upper
        )


@dataclasses.dataclass(frozen=True)
class UrdfInertial:
    """One link's ``<inertial>``, in the link frame.

    Attributes:
      mass: the mass (kg).
      com: ``(3,)`` the centre of mass in the link frame (m).
      inertia: ``(3, 3)`` the inertia tensor about the centre of mass, in link-frame axes
        (``R I_origin R^T`` with ``R`` from ``<origin rpy>``), kg m^2.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray


def is_urdf(path: str | os.PathLike) -> bool:
    """Whether ``path`` names a URDF file: a ``.urdf`` extension, or an XML root tag ``<robot>``.

    Never raises: a missing or unreadable file is not a URDF.

    Args:
      path: a file path.

    Returns:
      ``True`` for a ``.urdf`` file, or a file whose root element is ``<robot>``.
    """
    path = os.fspath(path)
    if path.lower().endswith(".urdf"):
        return True
    if not os.path.isfile(path):
        return False
    try:
        for _, element in ET.iterparse(path, events=("start",)):
            return _local(element.tag) == "robot"
    except (ET.ParseError, OSError, UnicodeDecodeError):
        return False
    return False


def read_urdf_joints(path: str | os.PathLike) -> tuple[UrdfJoint, ...]:
    """The joints of a URDF file, in file order, without compiling anything.

    Args:
      path: the URDF file.

    Returns:
      One :class:`UrdfJoint` per ``<joint>`` element.

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ValueError: the file is not XML, or its root element is not ``<robot>``.
    """
    return urdf_joints(parse_urdf(path)[1])


def read_urdf_links(path: str | os.PathLike) -> tuple[str, ...]:
    """The names of a URDF file's links, in file order.

    Args:
      path: the URDF file.

    Returns:
      One name per ``<link>`` element.

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ValueError: the file is not a URDF.
    """
    return tuple(link.get("name") for link in parse_urdf(path)[1].findall("link"))


def read_urdf_inertials(path: str | os.PathLike) -> dict[str, UrdfInertial]:
    """Each link's ``<inertial>`` in its link frame, for checking a loaded model against the file.

    Links without ``<inertial>`` are left out (they are massless, in URDF and in
    :func:`load_urdf`).

    Args:
      path: the URDF file.

    Returns:
      A dict from link name to :class:`UrdfInertial`.

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ValueError: the file is not a URDF.
    """
    _, root = parse_urdf(path)
    out = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        origin = inertial.find("origin")
        xyz = _floats(origin, "xyz", 3) if origin is not None else np.zeros(3)
        rpy = _floats(origin, "rpy", 3) if origin is not None else np.zeros(3)
        mass_el = inertial.find("mass")
        mass = float(mass_el.get("value", "0")) if mass_el is not None else 0.0
        el = inertial.find("inertia")
        c = {k: float(el.get(k, "0")) if el is not None else 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array(
            [
                [c["ixx"], c["ixy"], c["ixz"]],
                [c["ixy"], c["iyy"], c["iyz"]],
                [c["ixz"], c["iyz"], c["izz"]],
            ]
        )
        rot = rpy_matrix(rpy)
        out[link.get("name")] = UrdfInertial(mass, xyz, rot @ tensor @ rot.T)
    return out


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


# ----------------------------------------------------------------------------- parsing


def _local(tag):
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def parse_urdf(path):
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path: expected a file path (str or os.PathLike), got {type(path).__name__}")
    path = os.path.abspath(os.fspath(path))
    if not os.path.exists(path):
        raise FileNotFoundError(f"path: no such file {path!r}; give the path of a .urdf file")
    if os.path.isdir(path):
        raise ValueError(f"path: {path!r} is a folder; give the path of a .urdf file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise ValueError(f"path: {path!r} is not a URDF: it is not valid XML ({error})") from None
    if _local(root.tag) != "robot":
        hint = " (an MJCF model: load it with mujoco.MjModel.from_xml_path)" if _local(root.tag) == "mujoco" else ""
        raise ValueError(
            f"path: {path!r} is not a URDF: its root element is <{_local(root.tag)}>, expected <robot>{hint}"
        )
    return path, root


def _float_attr(element, key):
    if element is None or element.get(key) is None:
        return None
    try:
        return float(element.get(key))
    except ValueError:
        raise ValueError(f"URDF: attribute {key}={element.get(key)!r} is not a number") from None


def _floats(element, key, n):
    text = element.get(key)
    if text is None:
        return np.zeros(n)
    values = np.array([float(v) for v in text.split()])
    if values.shape != (n,):
        raise ValueError(f"URDF: attribute {key}={text!r} should have {n} numbers")
    return values


def _triple(element, key, default):
    if element is None or element.get(key) is None:
        return default
    return tuple(float(v) for v in _floats(element, key, 3))


def urdf_joints(root):
    out = []
    for element in root.findall("joint"):
        name = element.get("name")
        parent, child, limit, mimic, origin, axis = (
            element.find(t) for t in ("parent", "child", "limit", "mimic", "origin", "axis")
        )
        out.append(
            UrdfJoint(
                name=name,
                type=element.get("type", ""),
                parent=parent.get("link") if parent is not None else "",
                child=child.get("link") if child is not None else "",
                effort=_float_attr(limit, "effort"),
                lower=_float_attr(limit, "lower"),
                upper=_float_attr(limit, "upper"),
                mimic=mimic.get("joint") if mimic is not None else None,
                multiplier=_float_attr(mimic, "multiplier") if _float_attr(mimic, "multiplier") is not None else 1.0,
                offset=_float_attr(mimic, "offset") if _float_attr(mimic, "offset") is not None else 0.0,
                xyz=_triple(origin, "xyz", (0.0, 0.0, 0.0)),
                rpy=_triple(origin, "rpy", (0.0, 0.0, 0.0)),
                axis=_triple(axis, "xyz", (1.0, 0.0, 0.0)),
            )
        )
    return tuple(out)


class UrdfTree(NamedTuple):
    """A URDF's kinematic tree: its joints and links in file order, each link's parent joint, the root link."""

    path: str
    joints: tuple
    links: tuple
    parent_joint: dict
    root: str


def urdf_tree(path):
    """The URDF at ``path`` as a tree, checked: every joint's links exist, one parent joint per link, one root."""
    path, root = parse_urdf(path)
    all_joints = urdf_joints(root)
    links = tuple(element.get("name") for element in root.findall("link"))
    known = set(links)
    parent_joint = {}
    for joint in all_joints:
        for end in (joint.parent, joint.child):
            if end not in known:
                raise ValueError(f"URDF: joint {joint.name!r} names link {end!r}, which the file does not define")
        if joint.child in parent_joint:
            raise ValueError(
                f"URDF: link {joint.child!r} is the child of joints {parent_joint[joint.child].name!r} and "
                f"{joint.name!r}; a URDF is a tree (one parent joint per link)"
            )
        parent_joint[joint.child] = joint
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise ValueError(f"URDF: expected one root link (no joint's child), found {name_listing(roots)}")
    return UrdfTree(path, all_joints, links, parent_joint, roots[0])


def path_joints(tree, link, joints=None):
    """The actuated joints to keep for an end point on ``link``, ordered from the root to the link.

    ``joints=None``: every actuated joint between the root and ``link``. Otherwise
    the names in ``joints``, each of which must be such a joint.

    Raises:
      ValueError: an unknown link (the message lists the links); no actuated joint
        in the file or above the link; a floating or planar joint above the link
        with ``joints=None``; a name in ``joints`` that is unknown, not actuated,
        named twice or not above the link.
    """
    actuated = actuated_joints(tree.path, tree.joints)
    if link not in tree.parent_joint and link != tree.root:
        raise ValueError(f"link {link!r} not found; the URDF's links are: {name_listing(tree.links)}")
    above, at = [], link
    while at != tree.root:
        above.append(tree.parent_joint[at])
        at = tree.parent_joint[at].parent
        if len(above) > len(tree.joints):
            raise ValueError(f"URDF: the joints above link {link!r} form a loop")
    above.reverse()
    names = [j.name for j in above]
    moving = [j.name for j in above if j.actuated]
    if joints is None:
        odd = [j for j in above if j.type in ("floating", "planar")]
        if odd:
            raise ValueError(
                f"joints: {odd[0].type} joint {odd[0].name!r} moves link {link!r} but gets no motor; name the joints "
                f"to keep with joints= (the others are locked); the actuated ones are {name_listing(moving)}"
            )
        if not moving:
            raise ValueError(f"link {link!r}: no actuated joint moves it (it is fixed to the root link {tree.root!r})")
        return moving
    by_name = {j.name: j for j in tree.joints}
    kept = choose_kept(joints, tree.joints, by_name, actuated)
    for name in kept:
        if name not in names:
            raise ValueError(
                f"joints: {name!r} does not move link {link!r}; the actuated joints that do are: {name_listing(moving)}"
            )
    return [n for n in names if n in kept]


def actuated_joints(path, all_joints):
    """Names of the actuated joints, in file order; raises if there is none."""
    actuated = [j.name for j in all_joints if j.actuated]
    if not actuated:
        kinds = sorted({j.type for j in all_joints}) or ["none"]
        raise ValueError(
            f"path: the URDF {path!r} has no actuated joint (revolute, continuous or prismatic, "
            f"not a mimic follower); its joint types are: {', '.join(kinds)}. Nothing to put a motor on"
        )
    return actuated


def name_listing(names):
    return ", ".join(repr(n) for n in names) or "(none)"


def choose_kept(joints, all_joints, by_name, actuated):
    movable = [j.name for j in all_joints if j.type in _MOVABLE_TYPES and j.mimic is None]
    if joints is None:
        odd = [n for n in movable if by_name[n].type not in ACTUATED_TYPES]
        if odd:
            raise ValueError(
                f"joints: the URDF has {by_name[odd[0]].type} joint {odd[0]!r}, which gets no motor; "
                f"lock it by listing the joints to keep with joints= (actuated joints: {name_listing(actuated)})"
            )
        return list(actuated)
    if isinstance(joints, str):
        joints = [joints]
    kept = []
    for name in joints:
        if name not in by_name:
            raise ValueError(
                f"joints: no joint {name!r} in the URDF; its actuated joints are: {name_listing(actuated)}"
            )
        joint = by_name[name]
        if joint.mimic is not None:
            raise ValueError(
                f"joints: {name!r} is a mimic follower of {joint.mimic!r}; list {joint.mimic!r} instead "
                "(a follower is kept or locked with its leader)"
            )
        if joint.type not in ACTUATED_TYPES:
            raise ValueError(
                f"joints: {name!r} is a {joint.type} joint and gets no motor; the actuated joints are: {name_listing(actuated)}"
            )
        if name in kept:
            raise ValueError(f"joints: {name!r} is named twice")
        kept.append(name)
    if not kept:
        raise ValueError(f"joints: expected at least one joint; the actuated joints are: {name_listing(actuated)}")
    return kept


def lock_values(locked, all_joints, by_name, free):
    locked = dict(locked or {})
    for name in locked:
        if name not in by_name:
            raise ValueError(f"locked: no joint {name!r} in the URDF")
        if name in free:
            raise ValueError(f"locked: joint {name!r} is kept (in joints=, or a follower of one); lock only the others")
        if by_name[name].mimic is not None:
            raise ValueError(f"locked: {name!r} follows {by_name[name].mimic!r}; give the leader's position instead")
        if by_name[name].type not in ("revolute", "continuous", "prismatic"):
            raise ValueError(
                f"locked: joint {name!r} is a {by_name[name].type} joint; only 1-DOF joints take a position"
            )
    values = {}
    for joint in all_joints:
        if joint.type not in _MOVABLE_TYPES or joint.name in free:
            continue
        if joint.mimic is not None:
            leader = by_name.get(joint.mimic)
            if leader is None:
                raise ValueError(f"URDF: joint {joint.name!r} mimics {joint.mimic!r}, which is not a joint of the file")
            value = joint.multiplier * float(locked.get(leader.name, 0.0)) + joint.offset
            where = f"(following {leader.name!r}) "
        else:
            value = float(locked.get(joint.name, 0.0))
            where = ""
        if not math.isfinite(value):
            raise ValueError(f"locked: position of {joint.name!r} must be finite, got {value}")
        if joint.limited and not (joint.lower <= value <= joint.upper):
            raise ValueError(
                f"locked: joint {joint.name!r} {where}would be locked at {value}, outside its URDF limits "
                f"[{joint.lower}, {joint.upper}]; give its position with locked={{{(joint.mimic or joint.name)!r}: value}} "
                "or keep it with joints="
            )
        values[joint.name] = value
    return values


def effort_limits(kept, by_name, default_effort, efforts):
    efforts = dict(efforts or {})
    for name, value in efforts.items():
        if name not in kept:
            known = name in by_name
            raise ValueError(
                f"efforts: joint {name!r} is {'not kept' if known else 'not in the URDF'}; "
                f"the kept actuated joints are: {name_listing(kept)}"
            )
        if not (math.isfinite(float(value)) and float(value) > 0):
            raise ValueError(f"efforts: the limit of {name!r} must be a positive finite number, got {value}")
    if default_effort is not None and not (math.isfinite(float(default_effort)) and float(default_effort) > 0):
        raise ValueError(f"default_effort: must be a positive finite number, got {default_effort}")
    out = {}
    for name in kept:
        if name in efforts:
            out[name] = float(efforts[name])
            continue
        effort = by_name[name].effort
        if effort is not None and effort < 0:
            raise ValueError(
                f"URDF: joint {name!r} has a negative effort limit {effort}; give one with efforts={{{name!r}: value}}"
            )
        if effort is None or effort == 0:
            if default_effort is None:
                what = "no <limit effort=...>" if effort is None else "effort limit 0"
                raise ValueError(
                    f"URDF: actuated joint {name!r} has {what}, so its motor has no force range; "
                    f"give one with efforts={{{name!r}: value}} or default_effort=value (N m or N), "
                    "or lock the joint by leaving it out of joints="
                )
            effort = float(default_effort)
        out[name] = float(effort)
    return out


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


def rpy_matrix(rpy):
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    # URDF: fixed-axis roll about x, then pitch about y, then yaw about z: R = Rz(y) Ry(p) Rx(r).
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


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
