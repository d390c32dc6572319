"""Reading a URDF file's XML, without MuJoCo: its joints, links, inertials and kinematic tree."""

import dataclasses
import math
import os
import xml.etree.ElementTree as ET
from typing import NamedTuple

import numpy as np

__all__ = [
    "UrdfInertial",
    "UrdfJoint",
    "is_urdf",
    "read_urdf_inertials",
    "read_urdf_joints",
    "read_urdf_links",
]

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")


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


def name_listing(names):
    return ", ".join(repr(n) for n in names) or "(none)"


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
