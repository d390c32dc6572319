"""Planar serial arms in closed form: kinematics, dynamics, the 2-link closed form, reach and self-motion.

A :class:`~jaxime.PlanarArm` produces :class:`~jaxime.Dynamics` for the core's
measures; the measures here take the arm and postures directly.
"""

from ._arm import PlanarArm as PlanarArm
from ._arm import coriolis as coriolis
from ._arm import dynamics as dynamics
from ._arm import forward_kinematics as forward_kinematics
from ._arm import gravity_torque as gravity_torque
from ._arm import jacobian as jacobian
from ._arm import jacobian_dot_qd as jacobian_dot_qd
from ._arm import joint_positions as joint_positions
from ._arm import mass_matrix as mass_matrix
from ._closed_form import Planar2Indices as Planar2Indices
from ._closed_form import planar2_indices as planar2_indices
from ._measures import acceleration_polytope as acceleration_polytope
from ._measures import extended_ime as extended_ime
from ._measures import extended_ime_acceleration as extended_ime_acceleration
from ._measures import force_polytope as force_polytope
from ._presets import PAPER_INV_MASS as PAPER_INV_MASS
from ._presets import PAPER_POSTURES as PAPER_POSTURES
from ._presets import animal_actuation as animal_actuation
from ._presets import experiment_actuations as experiment_actuations
from ._presets import simulation_actuations as simulation_actuations
from ._presets import three_link_arm as three_link_arm
from ._reach import posture_at_target as posture_at_target
from ._reach import self_motion_loops as self_motion_loops
from ._reach import self_motion_posture as self_motion_posture
from ._reach import workspace_radii as workspace_radii

__all__ = [
    "PAPER_INV_MASS",
    "PAPER_POSTURES",
    "Planar2Indices",
    "PlanarArm",
    "acceleration_polytope",
    "animal_actuation",
    "coriolis",
    "dynamics",
    "experiment_actuations",
    "extended_ime",
    "extended_ime_acceleration",
    "force_polytope",
    "forward_kinematics",
    "gravity_torque",
    "jacobian",
    "jacobian_dot_qd",
    "joint_positions",
    "mass_matrix",
    "planar2_indices",
    "posture_at_target",
    "self_motion_loops",
    "self_motion_posture",
    "simulation_actuations",
    "three_link_arm",
    "workspace_radii",
]
