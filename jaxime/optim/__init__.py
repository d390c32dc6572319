"""Gradients at work: the best posture for an index, and the best actuator design over a task region.

Each runs as one compiled optax loop for every target and restart at once:
:func:`optimize_posture` (planar arms), :func:`optimize_held_posture` (a spatial arm with its
end point held at a target, moving in its null space, for the 3-D force polytope) and
:func:`design_actuation`.
"""

from ._design import DesignResult as DesignResult
from ._design import design_actuation as design_actuation
from ._design import region_points as region_points
from ._design import scan_budget_split as scan_budget_split
from ._design import workspace_objective as workspace_objective
from ._held import HELD_OBJECTIVES as HELD_OBJECTIVES
from ._held import HeldPostureResult as HeldPostureResult
from ._held import held_objective as held_objective
from ._held import optimize_held_posture as optimize_held_posture
from ._held import project_to_target as project_to_target
from ._posture import PostureResult as PostureResult
from ._posture import optimize_posture as optimize_posture
from ._posture_grid import grid_search_posture as grid_search_posture
from ._posture_objectives import OBJECTIVES as OBJECTIVES
from ._posture_objectives import posture_objective as posture_objective

__all__ = [
    "HELD_OBJECTIVES",
    "OBJECTIVES",
    "DesignResult",
    "HeldPostureResult",
    "PostureResult",
    "design_actuation",
    "grid_search_posture",
    "held_objective",
    "optimize_held_posture",
    "optimize_posture",
    "posture_objective",
    "project_to_target",
    "region_points",
    "scan_budget_split",
    "workspace_objective",
]
