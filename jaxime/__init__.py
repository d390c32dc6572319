"""jaxime: extended impedance-matching ellipsoids and force polytopes for arms with multi-joint actuators.

The front door holds the core: arms, actuations, the measures and their result
types. The rest lives in subpackages, loaded on first use:

- :mod:`jaxime.core`: the measures from any :class:`Dynamics`, and their building blocks;
- :mod:`jaxime.planar`: planar arms, the 2-link closed form, reach and self-motion, the paper's presets;
- :mod:`jaxime.models`: MuJoCo models (MJCF, URDF) through MJX;
- :mod:`jaxime.sim`: MJX simulations that check the forces against the theory;
- :mod:`jaxime.optim`: posture search and actuator design by gradient;
- :mod:`jaxime.figures`: plotting helpers, the paper's figures and ``reproduce``;
- :mod:`jaxime.cli`: the ``jaxime`` command line.
"""

import importlib
import typing

__version__ = "0.2.0"

# The front door loads lazily: ``import jaxime`` is instant (the command line's help needs no
# JAX), and the first name used imports the core.
_FRONT = {
    "Actuation": "core",
    "Dynamics": "core",
    "ExtendedIME": "core",
    "Polytope": "core",
    "SweepResult": "core",
    "TorqueEllipse": "core",
    "acceleration_polytope_from_dynamics": "core",
    "compensation_factor": "core",
    "ellipse_support": "core",
    "extended_ime_acceleration_from_dynamics": "core",
    "extended_ime_from_dynamics": "core",
    "force_polytope_from_dynamics": "core",
    "polytope_support": "core",
    "sweep": "core",
    "torque_ellipse": "core",
    "Planar2Indices": "planar",
    "PlanarArm": "planar",
    "acceleration_polytope": "planar",
    "dynamics": "planar",
    "extended_ime": "planar",
    "extended_ime_acceleration": "planar",
    "force_polytope": "planar",
    "planar2_indices": "planar",
    "enable_compilation_cache": "_cache",
}
_SUBPACKAGES = ("core", "planar", "models", "sim", "optim", "figures", "cli")

if typing.TYPE_CHECKING:  # for static tools: the same names, imported eagerly
    from ._cache import enable_compilation_cache as enable_compilation_cache
    from .core import Actuation as Actuation
    from .core import Dynamics as Dynamics
    from .core import ExtendedIME as ExtendedIME
    from .core import Polytope as Polytope
    from .core import SweepResult as SweepResult
    from .core import TorqueEllipse as TorqueEllipse
    from .core import acceleration_polytope_from_dynamics as acceleration_polytope_from_dynamics
    from .core import compensation_factor as compensation_factor
    from .core import ellipse_support as ellipse_support
    from .core import extended_ime_acceleration_from_dynamics as extended_ime_acceleration_from_dynamics
    from .core import extended_ime_from_dynamics as extended_ime_from_dynamics
    from .core import force_polytope_from_dynamics as force_polytope_from_dynamics
    from .core import polytope_support as polytope_support
    from .core import sweep as sweep
    from .core import torque_ellipse as torque_ellipse
    from .planar import Planar2Indices as Planar2Indices
    from .planar import PlanarArm as PlanarArm
    from .planar import acceleration_polytope as acceleration_polytope
    from .planar import dynamics as dynamics
    from .planar import extended_ime as extended_ime
    from .planar import extended_ime_acceleration as extended_ime_acceleration
    from .planar import force_polytope as force_polytope
    from .planar import planar2_indices as planar2_indices


def __getattr__(name):
    if name in _FRONT:
        value = getattr(importlib.import_module(f"{__name__}.{_FRONT[name]}"), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_FRONT) | set(_SUBPACKAGES))


__all__ = [
    "Actuation",
    "Dynamics",
    "ExtendedIME",
    "Planar2Indices",
    "PlanarArm",
    "Polytope",
    "SweepResult",
    "TorqueEllipse",
    "acceleration_polytope",
    "acceleration_polytope_from_dynamics",
    "compensation_factor",
    "dynamics",
    "ellipse_support",
    "enable_compilation_cache",
    "extended_ime",
    "extended_ime_acceleration",
    "extended_ime_acceleration_from_dynamics",
    "extended_ime_from_dynamics",
    "force_polytope",
    "force_polytope_from_dynamics",
    "planar2_indices",
    "polytope_support",
    "sweep",
    "torque_ellipse",
]
