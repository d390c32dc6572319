"""Gradients at work: the best posture for an index, and the best actuator design over a task region.

Both run as one compiled optax loop for every target and restart at once.
"""

from ._design import DesignResult as DesignResult
from ._design import design_actuation as design_actuation
from ._design import region_points as region_points
from ._design import scan_budget_split as scan_budget_split
from ._design import workspace_objective as workspace_objective
from ._posture import OBJECTIVES as OBJECTIVES
from ._posture import PostureResult as PostureResult
from ._posture import grid_search_posture as grid_search_posture
from ._posture import optimize_posture as optimize_posture
from ._posture import posture_objective as posture_objective

__all__ = [
    "OBJECTIVES",
    "DesignResult",
    "PostureResult",
    "design_actuation",
    "grid_search_posture",
    "optimize_posture",
    "posture_objective",
    "region_points",
    "scan_budget_split",
    "workspace_objective",
]
