"""jaxime: extended impedance-matching ellipsoids for arms with multi-joint actuators."""

from ._actuation import Actuation as Actuation
from ._actuation import compensation_factor as compensation_factor
from ._actuation import facet_normals as facet_normals
from ._actuation import generators as generators
from ._actuation import torque_center as torque_center
from ._actuation import torque_shape as torque_shape
from ._actuation import zonotope_corners as zonotope_corners
from ._actuation import zonotope_vertex_signs as zonotope_vertex_signs
from ._actuation import zonotope_vertices as zonotope_vertices
from ._arm import Dynamics as Dynamics
from ._arm import PlanarArm as PlanarArm
from ._arm import coriolis as coriolis
from ._arm import dynamics as dynamics
from ._arm import forward_kinematics as forward_kinematics
from ._arm import gravity_torque as gravity_torque
from ._arm import jacobian as jacobian
from ._arm import jacobian_dot_qd as jacobian_dot_qd
from ._arm import joint_positions as joint_positions
from ._arm import mass_matrix as mass_matrix
from ._ime import ExtendedIME as ExtendedIME
from ._ime import TorqueEllipse as TorqueEllipse
from ._ime import extended_ime as extended_ime
from ._ime import extended_ime_acceleration as extended_ime_acceleration
from ._ime import extended_ime_acceleration_from_dynamics as extended_ime_acceleration_from_dynamics
from ._ime import extended_ime_from_dynamics as extended_ime_from_dynamics
from ._ime import torque_ellipse as torque_ellipse
from ._polytope import ForcePolytope as ForcePolytope
from ._polytope import force_polytope as force_polytope
from ._polytope import force_polytope_from_dynamics as force_polytope_from_dynamics
from ._planar2 import Planar2Indices as Planar2Indices
from ._planar2 import planar2_indices as planar2_indices
from ._planar2 import planar2_polytope as planar2_polytope
from ._sweep import SweepResult as SweepResult
from ._sweep import sweep as sweep
from ._studies import animal_actuation as animal_actuation
from ._studies import ellipse_field_figure as ellipse_field_figure
from ._studies import gradient_figure as gradient_figure
from ._studies import joint_space_figure as joint_space_figure
from ._studies import load_sweep_figure as load_sweep_figure
from ._studies import study_figures as study_figures
from ._studies import two_link_inverse_kinematics as two_link_inverse_kinematics
from ._studies import vertical_plane_figure as vertical_plane_figure
from ._studies import workspace_figure as workspace_figure
from ._studies import zero_force_margin as zero_force_margin
from ._mjcf import mjcf as mjcf
from ._sim import LoadForces as LoadForces
from ._sim import MjxArm as MjxArm
from ._sim import SensorForces as SensorForces
from ._sim import mjx_arm as mjx_arm
from ._sim import simulate_load_forces as simulate_load_forces
from ._sim import simulate_sensor_forces as simulate_sensor_forces
from ._sim_figures import load_forces_figure as load_forces_figure
from ._sim_figures import sensor_forces_figures as sensor_forces_figures
from ._verify import check_load as check_load
from ._verify import check_sensor as check_sensor
from ._verify import edge_commands as edge_commands
from ._verify import ellipse_commands as ellipse_commands
from ._verify import predicted_forces as predicted_forces
from ._verify import support_commands as support_commands
from ._verify import verify_load as verify_load
from ._verify import verify_sensor as verify_sensor
from ._verify import vertex_commands as vertex_commands
from ._optimize import PostureResult as PostureResult
from ._optimize import ellipse_support as ellipse_support
from ._optimize import grid_search_posture as grid_search_posture
from ._optimize import optimisation_figures as optimisation_figures
from ._optimize import optimize_posture as optimize_posture
from ._optimize import polytope_support as polytope_support
from ._optimize import posture_objective as posture_objective
from ._reach import posture_at_target as posture_at_target
from ._reach import self_motion_loops as self_motion_loops
from ._reach import self_motion_posture as self_motion_posture
from ._reach import workspace_radii as workspace_radii
from ._design import DesignResult as DesignResult
from ._design import design_actuation as design_actuation
from ._design import region_points as region_points
from ._design import scan_budget_split as scan_budget_split
from ._design import workspace_objective as workspace_objective
from ._mujoco import MujocoArm as MujocoArm
from ._mujoco import mujoco_ime as mujoco_ime
from ._mujoco import mujoco_model_figures as mujoco_model_figures

__version__ = "0.1.0"

__all__ = [
    "Actuation",
    "Dynamics",
    "ExtendedIME",
    "ForcePolytope",
    "PlanarArm",
    "TorqueEllipse",
    "compensation_factor",
    "coriolis",
    "dynamics",
    "extended_ime",
    "extended_ime_acceleration",
    "extended_ime_acceleration_from_dynamics",
    "extended_ime_from_dynamics",
    "facet_normals",
    "force_polytope",
    "force_polytope_from_dynamics",
    "forward_kinematics",
    "generators",
    "gravity_torque",
    "jacobian",
    "jacobian_dot_qd",
    "joint_positions",
    "mass_matrix",
    "torque_center",
    "torque_ellipse",
    "torque_shape",
    "zonotope_corners",
    "zonotope_vertex_signs",
    "zonotope_vertices",
    "Planar2Indices",
    "SweepResult",
    "planar2_indices",
    "planar2_polytope",
    "sweep",
    "animal_actuation",
    "ellipse_field_figure",
    "gradient_figure",
    "joint_space_figure",
    "load_sweep_figure",
    "study_figures",
    "two_link_inverse_kinematics",
    "vertical_plane_figure",
    "workspace_figure",
    "zero_force_margin",
    "LoadForces",
    "MjxArm",
    "SensorForces",
    "check_load",
    "check_sensor",
    "edge_commands",
    "ellipse_commands",
    "load_forces_figure",
    "mjcf",
    "mjx_arm",
    "predicted_forces",
    "sensor_forces_figures",
    "simulate_load_forces",
    "simulate_sensor_forces",
    "support_commands",
    "verify_load",
    "verify_sensor",
    "vertex_commands",
    "PostureResult",
    "ellipse_support",
    "grid_search_posture",
    "optimize_posture",
    "polytope_support",
    "posture_objective",
    "posture_at_target",
    "self_motion_loops",
    "self_motion_posture",
    "workspace_radii",
    "DesignResult",
    "design_actuation",
    "region_points",
    "scan_budget_split",
    "workspace_objective",
    "MujocoArm",
    "mujoco_ime",
    "mujoco_model_figures",
    "optimisation_figures",
]
