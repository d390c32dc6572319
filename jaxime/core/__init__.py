"""The numerical core: any arm's :class:`Dynamics` in, ellipses, polytopes and indices out.

Every model produces a :class:`Dynamics` at each posture (the planar arms of
:mod:`jaxime.planar`, MuJoCo models through :mod:`jaxime.models`, or a user's own
code); every measure here consumes one, batched over leading axes, jit-compiled
and differentiable.
"""

from ._actuation import Actuation as Actuation
from ._actuation import compensation_factor as compensation_factor
from ._actuation import facet_normals as facet_normals
from ._actuation import generators as generators
from ._actuation import torque_center as torque_center
from ._actuation import torque_shape as torque_shape
from ._actuation import zonogon_vertex_signs as zonogon_vertex_signs
from ._actuation import zonotope_corners as zonotope_corners
from ._actuation import zonotope_vertex_signs as zonotope_vertex_signs
from ._actuation import zonotope_vertices as zonotope_vertices
from ._dynamics import Dynamics as Dynamics
from ._ellipse import TorqueEllipse as TorqueEllipse
from ._ellipse import torque_ellipse as torque_ellipse
from ._ime import ExtendedIME as ExtendedIME
from ._ime import extended_ime_acceleration_from_dynamics as extended_ime_acceleration_from_dynamics
from ._ime import extended_ime_from_dynamics as extended_ime_from_dynamics
from ._polytope import Polytope as Polytope
from ._polytope import acceleration_polytope_from_dynamics as acceleration_polytope_from_dynamics
from ._polytope import force_polytope_from_dynamics as force_polytope_from_dynamics
from ._support import ellipse_support as ellipse_support
from ._support import polytope_support as polytope_support
from ._sweep import SweepResult as SweepResult
from ._sweep import sweep as sweep

__all__ = [
    "Actuation",
    "Dynamics",
    "ExtendedIME",
    "Polytope",
    "SweepResult",
    "TorqueEllipse",
    "acceleration_polytope_from_dynamics",
    "compensation_factor",
    "ellipse_support",
    "extended_ime_acceleration_from_dynamics",
    "extended_ime_from_dynamics",
    "facet_normals",
    "force_polytope_from_dynamics",
    "generators",
    "polytope_support",
    "sweep",
    "torque_center",
    "torque_ellipse",
    "torque_shape",
    "zonogon_vertex_signs",
    "zonotope_corners",
    "zonotope_vertex_signs",
    "zonotope_vertices",
]
