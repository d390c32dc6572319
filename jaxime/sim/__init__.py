"""MJX simulations of planar arms that check the forces against the theory.

Two set-ups, the paper's: a point load riding on the end point (section III),
and a force sensor holding it (section IV). :func:`verify_load` and
:func:`verify_sensor` run the paper's cases and report the errors.
"""

from ._mjcf import mjcf as mjcf
from ._simulate import LoadForces as LoadForces
from ._simulate import MjxArm as MjxArm
from ._simulate import SensorForces as SensorForces
from ._simulate import mjx_arm as mjx_arm
from ._simulate import simulate_load_forces as simulate_load_forces
from ._simulate import simulate_sensor_forces as simulate_sensor_forces
from ._verify import check_load as check_load
from ._verify import check_sensor as check_sensor
from ._verify import edge_commands as edge_commands
from ._verify import ellipse_commands as ellipse_commands
from ._verify import predicted_forces as predicted_forces
from ._verify import support_commands as support_commands
from ._verify import verify_load as verify_load
from ._verify import verify_sensor as verify_sensor
from ._verify import vertex_commands as vertex_commands

__all__ = [
    "LoadForces",
    "MjxArm",
    "SensorForces",
    "check_load",
    "check_sensor",
    "edge_commands",
    "ellipse_commands",
    "mjcf",
    "mjx_arm",
    "predicted_forces",
    "simulate_load_forces",
    "simulate_sensor_forces",
    "support_commands",
    "verify_load",
    "verify_sensor",
    "vertex_commands",
]
