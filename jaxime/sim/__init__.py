"""MJX simulations of planar arms that check the forces against the theory.

Two set-ups, the paper's: a point load riding on the end point (section III),
and a force sensor holding it (section IV). Commands that hit the force
polytope and the extended IME of either reading of a redundant arm come from
:func:`polytope_vertex_commands`, :func:`support_commands`, :func:`ime_commands`
and :func:`torque_commands`; :func:`predicted_forces` is the theory's force for
any command. :func:`verify_load` and :func:`verify_sensor` run the paper's cases
and the redundant arm's (or a custom arm's) and report the errors.
"""

from ._checks import SENSOR_DIRECTIONS as SENSOR_DIRECTIONS
from ._checks import check_load as check_load
from ._checks import check_loads as check_loads
from ._checks import check_sensor as check_sensor
from ._checks import relative_error as relative_error
from ._commands import edge_commands as edge_commands
from ._commands import ellipse_commands as ellipse_commands
from ._commands import ime_commands as ime_commands
from ._commands import interpolate_edges as interpolate_edges
from ._commands import polytope_vertex_commands as polytope_vertex_commands
from ._commands import support_commands as support_commands
from ._commands import vertex_commands as vertex_commands
from ._mjcf import mjcf as mjcf
from ._predict import READINGS as READINGS
from ._predict import ForcePrediction as ForcePrediction
from ._predict import LoadMaps as LoadMaps
from ._predict import load_maps as load_maps
from ._predict import predicted_forces as predicted_forces
from ._results import KINDS as KINDS
from ._results import LoadCase as LoadCase
from ._results import LoadCheck as LoadCheck
from ._results import LoadFigure as LoadFigure
from ._results import LoadRow as LoadRow
from ._results import LoadVerification as LoadVerification
from ._results import SensorCase as SensorCase
from ._results import SensorCheck as SensorCheck
from ._results import SensorRow as SensorRow
from ._simulate import LoadForces as LoadForces
from ._simulate import MjxArm as MjxArm
from ._simulate import SensorForces as SensorForces
from ._simulate import mjx_arm as mjx_arm
from ._simulate import simulate_load_forces as simulate_load_forces
from ._simulate import simulate_sensor_forces as simulate_sensor_forces
from ._verify import FIG5_POSTURE as FIG5_POSTURE
from ._verify import LOAD_MASSES as LOAD_MASSES
from ._verify import REDUNDANT_POSTURES as REDUNDANT_POSTURES
from ._verify import REDUNDANT_VELOCITIES as REDUNDANT_VELOCITIES
from ._verify import redundant_actuations as redundant_actuations
from ._verify import redundant_arm as redundant_arm
from ._verify import verify_load as verify_load
from ._verify import verify_sensor as verify_sensor
from ._zonotope import torque_commands as torque_commands

__all__ = [
    "FIG5_POSTURE",
    "KINDS",
    "LOAD_MASSES",
    "READINGS",
    "REDUNDANT_POSTURES",
    "REDUNDANT_VELOCITIES",
    "SENSOR_DIRECTIONS",
    "ForcePrediction",
    "LoadCase",
    "LoadCheck",
    "LoadFigure",
    "LoadForces",
    "LoadMaps",
    "LoadRow",
    "LoadVerification",
    "MjxArm",
    "SensorCase",
    "SensorCheck",
    "SensorForces",
    "SensorRow",
    "check_load",
    "check_loads",
    "check_sensor",
    "edge_commands",
    "ellipse_commands",
    "ime_commands",
    "interpolate_edges",
    "load_maps",
    "mjcf",
    "mjx_arm",
    "polytope_vertex_commands",
    "predicted_forces",
    "redundant_actuations",
    "redundant_arm",
    "relative_error",
    "simulate_load_forces",
    "simulate_sensor_forces",
    "support_commands",
    "torque_commands",
    "verify_load",
    "verify_sensor",
    "vertex_commands",
]
