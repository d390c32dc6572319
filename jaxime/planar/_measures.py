"""The measures of :mod:`jaxime.core` for a :class:`~jaxime.PlanarArm`, over any batch of postures."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._cache import stored_jit
from ..core import (
    Actuation,
    acceleration_polytope_from_dynamics,
    extended_ime_acceleration_from_dynamics,
    extended_ime_from_dynamics,
    force_polytope_from_dynamics,
)
from ..core.internal import Unsupported, as_float_array, check_finite, elementwise_call, is_concrete, load_parameter
from ._arm import PlanarArm, dynamics


def check_arm(arm, actuation=None):
    """Raises unless ``arm`` is a :class:`PlanarArm` and ``actuation`` (if given) drives its joints."""
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    if actuation is None:
        return
    if not isinstance(actuation, Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if actuation.n_joints != arm.n_links:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has {arm.n_links} links")


def joint_array(name, x, arm, check=False):
    """``x`` as an ``(..., N)`` array of the arm's dtype, checked finite (see ``check`` of :func:`extended_ime`)."""
    x = as_float_array(name, x, arm.lengths.dtype)
    n = arm.n_links
    if x.ndim < 1 or x.shape[-1] != n:
        raise ValueError(f"{name}: expected shape (..., {n}) for a {n}-link arm, got {tuple(x.shape)}")
    check_finite(name, x, check)
    return x


def _check_velocities(arm, qd):
    """Refuses concrete velocities whose torques ``m l^2 qd^2`` would overflow the dtype."""
    if qd is None or not is_concrete(qd):
        return
    big = float(np.max(np.abs(np.asarray(qd)), initial=0.0))
    scale = float(np.max(np.asarray(arm.masses) * np.asarray(arm.lengths) ** 2)) * arm.n_links**2
    if np.log(max(big, 1e-300)) * 2 + np.log(max(scale, 1e-300)) > np.log(float(jnp.finfo(qd.dtype).max) / 16):
        raise ValueError(
            f"qd: the arm's velocity torques overflow {qd.dtype} at these velocities (|qd| up to {big:.3g} rad/s); "
            "give velocities whose squares the dtype can hold"
        )


def checked_postures(arm, actuation, q, qd=None, check=False):
    """``(q, qd)`` after checking the arguments of an arm-level measure."""
    check_arm(arm, actuation)
    q = joint_array("q", q, arm, check)
    if qd is not None:
        qd = joint_array("qd", qd, arm, check)
        try:
            np.broadcast_shapes(q.shape, qd.shape)
        except ValueError:
            raise ValueError(f"qd: shape {tuple(qd.shape)} does not broadcast against q's {tuple(q.shape)}") from None
        _check_velocities(arm, qd)
    return q, qd


_MEASURES = {
    "ime": extended_ime_from_dynamics,
    "ime_acceleration": extended_ime_acceleration_from_dynamics,
    "polytope": force_polytope_from_dynamics,
    "polytope_acceleration": acceleration_polytope_from_dynamics,
}


#: The measures evaluated as one flat elementwise program over the batch (see :func:`elementwise_call`),
#: for batches of at least ``FLAT_MIN`` entries: it runs faster, but takes longer to trace and compile.
_FLAT = ("ime", "ime_acceleration")
FLAT_MIN = 4096


@functools.partial(stored_jit, static_argnames=("measure", "options"))
def _measure(arm, actuation, q, qd, load, measure, options):
    # One program for the dynamics and the measure: no eager dispatch of the arm's small products.
    def run(arm, actuation, q, qd, load):
        return _MEASURES[measure](dynamics(arm, q, qd), actuation, load, **dict(options))

    args = (arm, actuation, q, qd, load)
    if measure in _FLAT:
        # Every arm parameter is a vector; then the alignment, its bounds, q, qd (if any), the load.
        cores = (1,) * len(jax.tree_util.tree_leaves(arm)) + (2, 1, 1) + (1,) * (2 if qd is not None else 1) + (0,)
        try:
            return elementwise_call(run, args, cores, min_batch=FLAT_MIN)
        except Unsupported:
            pass
    return run(*args)


def arm_measure(measure, arm, actuation, q, qd, load, load_name, check, **options):
    """``measure`` of the arm at postures ``q``, after the checks, in one compiled call."""
    q, qd = checked_postures(arm, actuation, q, qd, check)
    load = load_parameter(load_name, load, arm.lengths.dtype, check)
    return _measure(arm, actuation, q, qd, load, measure, tuple(sorted(options.items())))


def extended_ime(arm, actuation, q, qd=None, inv_mass=0.0, *, weighting="min-norm", redundancy="min-norm", check=False):
    """The extended IME of a planar arm, in force space, over any batch of postures.

    See :func:`~jaxime.extended_ime_from_dynamics` for the conventions, the load
    and the two readings of a redundant arm.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links.
      actuation: an :class:`~jaxime.Actuation` on ``N`` joints.
      q: ``(..., N)`` joint angles [rad].
      qd: ``(..., N)`` joint velocities [rad/s] or ``None`` (rest); broadcasts with ``q``.
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``; ``0`` (default) holds the end point
        still (the manipulating-force ellipsoid). Broadcasts with the batch of ``q``.
      weighting: ``"min-norm"`` (default, ``P = (A L)^+``) or ``"paper"`` (eq. 12).
      redundancy: ``"min-norm"`` (default) or ``"dynamic"`` (arms with ``N > 2``).
      check: check traced values too (finite postures, ``inv_mass >= 0``) through
        :mod:`jax.experimental.checkify`; concrete values are always checked.

    Returns:
      An :class:`~jaxime.ExtendedIME` [N].

    Example:
      >>> arm = jaxime.PlanarArm.paper_simulation()
      >>> act = jaxime.Actuation.biarticular()
      >>> th = jnp.linspace(-jnp.pi, jnp.pi, 16)
      >>> q = jnp.stack(jnp.meshgrid(th, th, indexing="ij"), -1)   # (16, 16, 2)
      >>> ime = jaxime.extended_ime(arm, act, q, inv_mass=jnp.array([0.0, 2.0])[:, None, None])
      >>> ime.w_m.shape
      (2, 16, 16)
    """
    return arm_measure(
        "ime", arm, actuation, q, qd, inv_mass, "inv_mass", check, weighting=weighting, redundancy=redundancy
    )


def extended_ime_acceleration(
    arm, actuation, q, qd=None, mass=0.0, *, weighting="min-norm", redundancy="min-norm", check=False
):
    """The extended IME of a planar arm in acceleration space [m/s^2]; ``mass = 0`` is the DME.

    Arguments as :func:`extended_ime`, with the load ``mass`` [kg] (``>= 0``) in place of ``inv_mass``.
    """
    return arm_measure(
        "ime_acceleration", arm, actuation, q, qd, mass, "mass", check, weighting=weighting, redundancy=redundancy
    )


def force_polytope(arm, actuation, q, qd=None, inv_mass=0.0, *, redundancy="min-norm", check=False):
    """The exact set of end-point forces of a planar arm over any batch of postures.

    ``{F : Q F + b in A box(lower, upper)}`` (or its dynamic reading); arguments
    as :func:`extended_ime`. Its inradius about the ellipse's centre is the force
    the arm guarantees in every direction, which ``w_m`` approximates from below.

    Example:
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> poly = jaxime.force_polytope(arm, act, jnp.array([0.765, 1.567]), inv_mass=2.0)
      >>> poly.vertices.shape, poly.inradius.shape   # a hexagon: 3 actuators on 2 joints
      ((6, 2), ())
      >>> round(float(poly.inradius), 3)   # the force it can apply in every direction [N]
      0.447
    """
    return arm_measure("polytope", arm, actuation, q, qd, inv_mass, "inv_mass", check, redundancy=redundancy)


def acceleration_polytope(arm, actuation, q, qd=None, mass=0.0, *, redundancy="min-norm", check=False):
    """The exact set of end-point accelerations [m/s^2] of a planar arm carrying ``mass`` [kg].

    Arguments as :func:`extended_ime_acceleration`.
    """
    return arm_measure("polytope_acceleration", arm, actuation, q, qd, mass, "mass", check, redundancy=redundancy)
