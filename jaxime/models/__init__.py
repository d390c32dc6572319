"""MuJoCo models (MJCF) as arms: :class:`MujocoArm` turns any model into :class:`~jaxime.Dynamics`
and a posture-dependent :class:`~jaxime.Actuation` (motors, tendons, muscles), through MJX.

Importing this package does not import MuJoCo; the first model loaded does.
"""

from ._setup import AXES as AXES
from ._arm import MujocoArm as MujocoArm
from ._setup import load_model as load_model
from ._arm import mujoco_ime as mujoco_ime
from ._setup import parse_axes as parse_axes

__all__ = ["AXES", "MujocoArm", "load_model", "mujoco_ime", "parse_axes"]
