"""Choosing a URDF's joints: those kept on the path to a link, the locked ones' positions, the effort limits."""

import math

from ._urdf_read import ACTUATED_TYPES, name_listing

_MOVABLE_TYPES = ACTUATED_TYPES + ("floating", "planar")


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
