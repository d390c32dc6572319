"""jaxime: extended impedance-matching ellipsoids for arms with multi-joint actuators."""

from ._actuation import Actuation as Actuation
from ._actuation import compensation_factor as compensation_factor
from ._actuation import facet_normals as facet_normals
from ._actuation import generators as generators
from ._actuation import torque_center as torque_center
from ._actuation import torque_shape as torque_shape
from ._actuation import zonotope_corners as zonotope_corners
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
    "zonotope_vertices",
]
