"""Building blocks that jaxime's subpackages share, and that extensions may use.

Not part of the front door: names here may change between minor versions.

- :mod:`linalg`: small-matrix algebra as fused elementwise arithmetic
  (``mm``, ``mv``, ``det``, ``adj``, ``inv``, ``solve_spd``, ``safe_sqrt``, ``safe_div``, ...).
- :func:`elementwise_call`: a function written for one posture's small matrices, evaluated
  over a whole batch as flat elementwise arithmetic (:class:`Unsupported` where it cannot be).
- pytree dataclasses: :func:`pytree_dataclass`, :func:`static_field`.
- argument checks that name the argument: ``as_float_array``, ``check_shape``,
  ``check_finite``, ``check_positive``, ``check_nonnegative``, ``is_concrete``.
- the core's shared rules: :func:`load_parameter`, :func:`held_end_point`,
  :func:`check_dynamics`, :func:`check_reading`, :func:`singular_tolerance`,
  :func:`jacobian_singular`, :func:`with_load_derivative`, :func:`propagate_nan`, and the 2-D
  polygon helpers.
"""

from . import _linalg as linalg
from ._actuation import (
    WEIGHTINGS,
    check_weighting,
    generator_scale,
    half_range,
    in_units_of_generators,
    support_offsets,
)
from ._dynamics import READINGS, check_dynamics, check_reading, held_end_point, load_parameter
from ._elementwise import Unsupported, elementwise_call
from ._ime import nan_inputs, propagate_nan
from ._maps import jacobian_singular, singular_cutoff, singular_tolerance, with_load_derivative
from ._polygon import halfplane_polygon, unit, zonogon_preimage
from ._pytree import pytree_dataclass, static_field
from ._validate import as_float_array, check_finite, check_nonnegative, check_positive, check_shape, is_concrete

__all__ = [
    "READINGS",
    "Unsupported",
    "WEIGHTINGS",
    "as_float_array",
    "check_dynamics",
    "check_finite",
    "check_nonnegative",
    "check_positive",
    "check_reading",
    "check_shape",
    "check_weighting",
    "elementwise_call",
    "generator_scale",
    "half_range",
    "halfplane_polygon",
    "held_end_point",
    "in_units_of_generators",
    "is_concrete",
    "jacobian_singular",
    "linalg",
    "nan_inputs",
    "propagate_nan",
    "load_parameter",
    "pytree_dataclass",
    "singular_cutoff",
    "singular_tolerance",
    "static_field",
    "support_offsets",
    "unit",
    "with_load_derivative",
    "zonogon_preimage",
]
