"""Planar building blocks that other subpackages share (no stability promise).

- :func:`check_arm`, :func:`joint_array`: the argument checks of every arm-level entry point;
- :func:`edge_posture`, :func:`project_to_workspace`: postures at and targets onto the workspace's edge;
- :func:`safe_atan2`, :func:`safe_acos`, :func:`wrap_angle`: angle helpers with finite gradients.
"""

from ._measures import check_arm, joint_array
from ._reach import edge_posture, project_to_workspace, safe_acos, safe_atan2, wrap_angle

__all__ = ["check_arm", "edge_posture", "joint_array", "project_to_workspace", "safe_acos", "safe_atan2", "wrap_angle"]
