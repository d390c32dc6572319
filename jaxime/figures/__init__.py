"""Pictures: drawing helpers for your own axes, the paper's figures, the extended studies, and ``reproduce``.

Needs matplotlib, imported on first use. Nothing else in jaxime imports this package. The
figures compute in the precision JAX is set to (float64 once ``jax_enable_x64`` is on).

- the paper: :func:`paper_tables`, :func:`torque_sets_figure` (Fig. 3), :func:`load_forces_figure`
  (Fig. 5), :func:`actuator_torques_figures` (Figs. 10-11), :func:`sensor_forces_figures` (Figs. 12-14);
- studies: :func:`joint_space_figure`, :func:`workspace_figure`, :func:`ellipse_field_figure`,
  :func:`vertical_plane_figure`, :func:`gradient_figure`, :func:`load_sweep_figure`,
  :func:`holding_figure` (a redundant arm holding itself), all written by :func:`study_figures`;
- optimisation: :func:`search_vs_grid_figure`, :func:`best_posture_map_figure`, :func:`design_figure`
  (:func:`optimisation_figures`);
- models written by others: :func:`index_grid`, :func:`heatmap_figure`, :func:`mujoco_model_figures`;
- a spatial arm (the Panda, ``robots`` extra): :func:`panda_polytopes_figure`, :func:`panda_force_map_figure`,
  :func:`panda_vs_pycapacity_figure`, :func:`spatial_figures`; 3-D drawing: :func:`draw_polytope3`,
  :func:`draw_ellipsoid`, :func:`polytope_faces`;
- everything: :func:`reproduce`.
"""

from ._cases import Case as Case
from ._cases import paper_cases as paper_cases
from ._design import DESIGN_REGION as DESIGN_REGION
from ._design import design_figure as design_figure
from ._field import ellipse_field_figure as ellipse_field_figure
from ._files import save_figure as save_figure
from ._gradient import GradientData as GradientData
from ._gradient import gradient_data as gradient_data
from ._gradient import gradient_figure as gradient_figure
from ._holding import HoldingMaps as HoldingMaps
from ._holding import holding_figure as holding_figure
from ._holding import holding_maps as holding_maps
from ._load import load_sweep_figure as load_sweep_figure
from ._maps import joint_space_figure as joint_space_figure
from ._maps import workspace_figure as workspace_figure
from ._model_plots import heatmap_figure as heatmap_figure
from ._models import mujoco_model_figures as mujoco_model_figures
from ._mujoco import IndexGrid as IndexGrid
from ._mujoco import index_grid as index_grid
from ._mujoco import packaged_model as packaged_model
from ._optim import optimisation_figures as optimisation_figures
from ._paper import paper_tables as paper_tables
from ._paper import torque_sets_figure as torque_sets_figure
from ._peers import polygon_deviation as polygon_deviation
from ._plot import BIARTICULAR as BIARTICULAR
from ._plot import CONVENTIONAL as CONVENTIONAL
from ._plot import draw_arm as draw_arm
from ._plot import draw_ellipse as draw_ellipse
from ._plot import draw_polygon as draw_polygon
from ._plot import figure as new_figure
from ._plot import style as style
from ._plot3d import draw_ellipsoid as draw_ellipsoid
from ._plot3d import draw_polytope3 as draw_polytope3
from ._plot3d import polytope_faces as polytope_faces
from ._reproduce import check_output_folder as check_output_folder
from ._reproduce import reproduce as reproduce
from ._search import best_posture_map_figure as best_posture_map_figure
from ._search import search_vs_grid_figure as search_vs_grid_figure
from ._sim import actuator_torques_figures as actuator_torques_figures
from ._sim import load_forces_figure as load_forces_figure
from ._sim import sensor_forces_figures as sensor_forces_figures
from ._spatial import PandaPolytopes as PandaPolytopes
from ._spatial import PeerComparison as PeerComparison
from ._spatial import panda_arm as panda_arm
from ._spatial import peer_figure as panda_vs_pycapacity_figure
from ._spatial import polytopes_figure as panda_polytopes_figure
from ._spatial_map import PandaForceMap as PandaForceMap
from ._spatial_map import force_map_figure as panda_force_map_figure
from ._spatial_map import spatial_figures as spatial_figures
from ._studies import study_figures as study_figures
from ._vertical import vertical_plane_figure as vertical_plane_figure

__all__ = [
    "BIARTICULAR",
    "CONVENTIONAL",
    "DESIGN_REGION",
    "Case",
    "GradientData",
    "HoldingMaps",
    "IndexGrid",
    "PandaForceMap",
    "PandaPolytopes",
    "PeerComparison",
    "actuator_torques_figures",
    "best_posture_map_figure",
    "check_output_folder",
    "design_figure",
    "draw_arm",
    "draw_ellipse",
    "draw_ellipsoid",
    "draw_polygon",
    "draw_polytope3",
    "ellipse_field_figure",
    "gradient_data",
    "gradient_figure",
    "heatmap_figure",
    "holding_figure",
    "holding_maps",
    "index_grid",
    "joint_space_figure",
    "load_forces_figure",
    "load_sweep_figure",
    "mujoco_model_figures",
    "new_figure",
    "optimisation_figures",
    "panda_arm",
    "panda_force_map_figure",
    "panda_polytopes_figure",
    "panda_vs_pycapacity_figure",
    "packaged_model",
    "paper_cases",
    "paper_tables",
    "polygon_deviation",
    "polytope_faces",
    "reproduce",
    "save_figure",
    "search_vs_grid_figure",
    "sensor_forces_figures",
    "spatial_figures",
    "study_figures",
    "style",
    "torque_sets_figure",
    "vertical_plane_figure",
    "workspace_figure",
]
