"""The torque ellipse inscribed in the actuators' joint-torque zonotope (the paper's Fig. 3)."""

import jax.numpy as jnp

from . import _actuation as act_lib
from . import _linalg as la
from ._pytree import pytree_dataclass


@pytree_dataclass
class TorqueEllipse:
    """The inscribed normalised-torque ellipse ``{tau : (tau - center)^T E (tau - center) <= 1}``.

    Attributes:
      weight: ``E = c_omp^2 P^T P``, ``(..., N, N)``.
      shape_matrix: ``E^-1``, ``(..., N, N)``: the ellipse is ``center + E^(-1/2) u``, ``|u| <= 1``.
      center: ``(..., N)``, the zonotope's centre ``A (lower + upper) / 2``.
      c_omp: ``(...)``, the compensation factor.
    """

    weight: jnp.ndarray
    shape_matrix: jnp.ndarray
    center: jnp.ndarray
    c_omp: jnp.ndarray


def torque_ellipse(actuation, weighting="min-norm"):
    """The torque ellipse inscribed in the actuation's zonotope.

    ``P`` normalises joint torques to actuator commands and ``c_omp``
    (:func:`~jaxime.compensation_factor`) scales the ellipse
    ``{tau : |P (tau - center)| <= 1}`` until it touches the zonotope.

    Args:
      actuation: an :class:`~jaxime.Actuation` (leading batch axes allowed).
      weighting: ``"min-norm"`` (default): ``P = (A L)^+``, the image of the unit
        ball of normalised commands; ``"paper"``: ``P = L^-1 A^+`` (eq. 12). With
        equal limits the two agree.

    Returns:
      A :class:`TorqueEllipse`.

    Example:
      >>> ell = jaxime.torque_ellipse(jaxime.Actuation.biarticular())
      >>> round(float(ell.c_omp), 4)   # 1/sqrt(2) for equal limits
      0.7071
    """
    act_lib.check_weighting(weighting)
    # In units of the generators, then back: no determinant of N torques over- or underflows.
    s2 = (act_lib.generator_scale(actuation) ** 2)[..., None, None]
    unit = act_lib.in_units_of_generators(actuation)
    k0 = act_lib.torque_shape(unit, weighting)
    c = act_lib.compensation_factor(unit, weighting)
    shape = k0 / (c * c)[..., None, None]
    return TorqueEllipse(la.inv(shape) / s2, shape * s2, act_lib.torque_center(actuation), c)
