"""Robot models as arms: MuJoCo models (MJCF, MJB, URDF) through MJX, and URDF chains in pure JAX.

- :class:`MujocoArm` turns any MuJoCo model into :class:`~jaxime.Dynamics` and a
  posture-dependent :class:`~jaxime.Actuation` (motors, tendons, muscles), through MJX;
  :meth:`MujocoArm.from_urdf` reads a URDF robot with one motor per joint.
- :class:`ChainArm` is a URDF serial chain evaluated in pure JAX (no MuJoCo):
  ``J``, ``Jd qd``, ``M``, ``h`` and gravity for batches of postures, far faster
  than MJX on a CPU, with the box actuation of the URDF's effort limits.
- :func:`load_model` reads MJCF, MJB and URDF; :func:`load_urdf` and the
  ``read_urdf_*`` functions read URDF files; :func:`example_robot` finds the
  URDFs of the optional ``example-robot-data`` package (``pip install 'jaxime[robots]'``).

Importing this package does not import MuJoCo; the first MuJoCo model loaded does.
"""

from ._arm import MujocoArm as MujocoArm
from ._arm import mujoco_ime as mujoco_ime
from ._chain import ChainArm as ChainArm
from ._robots import example_robot as example_robot
from ._setup import AXES as AXES
from ._setup import load_model as load_model
from ._setup import parse_axes as parse_axes
from ._urdf import load_urdf as load_urdf
from ._urdf import load_urdf_spec as load_urdf_spec
from ._urdf_read import UrdfInertial as UrdfInertial
from ._urdf_read import UrdfJoint as UrdfJoint
from ._urdf_read import is_urdf as is_urdf
from ._urdf_read import read_urdf_inertials as read_urdf_inertials
from ._urdf_read import read_urdf_joints as read_urdf_joints
from ._urdf_read import read_urdf_links as read_urdf_links

__all__ = [
    "AXES",
    "ChainArm",
    "MujocoArm",
    "UrdfInertial",
    "UrdfJoint",
    "example_robot",
    "is_urdf",
    "load_model",
    "load_urdf",
    "load_urdf_spec",
    "mujoco_ime",
    "parse_axes",
    "read_urdf_inertials",
    "read_urdf_joints",
    "read_urdf_links",
]
