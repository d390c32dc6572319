"""A chain's parameters read from a URDF: checked on the host, as float64 numpy arrays."""

import math

import numpy as np

from ._urdf_read import name_listing, read_urdf_inertials, rpy_matrix, urdf_tree
from ._urdf_select import effort_limits, lock_values, path_joints

# ----------------------------------------------------------------------------- reading the URDF


def task_frame(frame):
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


def read_chain(path, tip_link, point, joints, locked, efforts, default_effort):
    """The chain's parameters as float64 numpy arrays, with every check done on the host."""
    tree = urdf_tree(path)
    path, all_joints, links, _, root = tree
    by_name = {j.name: j for j in all_joints}
    kept = path_joints(tree, tip_link, joints)
    for joint in all_joints:
        if joint.mimic in kept:
            raise ValueError(
                f"joints: {joint.mimic!r} drives the mimic joint {joint.name!r}, a coupling a ChainArm does not model; "
                f"lock both by leaving {joint.mimic!r} out of joints=, or use MujocoArm.from_urdf"
            )
    lock = lock_values(locked, all_joints, by_name, set(kept))
    limits = effort_limits(kept, by_name, default_effort, efforts)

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
            r_o = rpy_matrix(joint.rpy)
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
        raise ValueError(f"URDF: links {name_listing(lost)} are not connected to the root {root!r}")

    parts = [[] for _ in range(n)]  # (mass, com, inertia about the com) of each link, in its body's frame
    for name, inertial in read_urdf_inertials(path).items():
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
