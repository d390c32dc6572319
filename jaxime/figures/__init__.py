"""Pictures: drawing helpers for your own axes, the paper's figures, the extended studies, and ``reproduce``.

Needs matplotlib, imported on first use. Nothing else in jaxime imports this package.
"""

from ._models import heatmap_figure as heatmap_figure
from ._models import index_grid as index_grid
from ._models import mujoco_model_figures as mujoco_model_figures
from ._optim import optimisation_figures as optimisation_figures
from ._paper import paper_tables as paper_tables
from ._paper import torque_sets_figure as torque_sets_figure
from ._plot import draw_ellipse as draw_ellipse
from ._plot import draw_polygon as draw_polygon
from ._reproduce import check_output_folder as check_output_folder
from ._reproduce import reproduce as reproduce
from ._sim import load_forces_figure as load_forces_figure
from ._sim import sensor_forces_figures as sensor_forces_figures
from ._studies import ellipse_field_figure as ellipse_field_figure
from ._studies import gradient_figure as gradient_figure
from ._studies import joint_space_figure as joint_space_figure
from ._studies import load_sweep_figure as load_sweep_figure
from ._studies import study_figures as study_figures
from ._studies import vertical_plane_figure as vertical_plane_figure
from ._studies import workspace_figure as workspace_figure

__all__ = [
    "check_output_folder",
    "draw_ellipse",
    "draw_polygon",
    "ellipse_field_figure",
    "gradient_figure",
    "heatmap_figure",
    "index_grid",
    "joint_space_figure",
    "load_forces_figure",
    "load_sweep_figure",
    "mujoco_model_figures",
    "optimisation_figures",
    "paper_tables",
    "reproduce",
    "sensor_forces_figures",
    "study_figures",
    "torque_sets_figure",
    "vertical_plane_figure",
    "workspace_figure",
]
