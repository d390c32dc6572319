"""The objectives a posture search maximises, and the checks of a search's arguments."""

import math

import jax
import jax.numpy as jnp
import numpy as np

from ..core import ellipse_support, polytope_support
from ..core.internal import as_float_array, check_finite, is_concrete
from ..core.internal import linalg as la
from ..planar import extended_ime, force_polytope
from ..planar.internal import check_arm

OBJECTIVES = ("w_v", "w_m", "w_r", "inradius", "force", "polytope_force")
DIRECTIONAL = ("force", "polytope_force")
#: Units of each objective, for reports.
UNITS = {"w_v": "N^2", "w_m": "N", "w_r": "", "inradius": "N", "force": "N", "polytope_force": "N"}


def _check_objective(objective, direction):
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective in DIRECTIONAL and direction is None:
        raise ValueError(f"direction: objective {objective!r} needs a task direction (dx, dy)")


def _unit_direction(direction, dtype):
    d = as_float_array("direction", direction, dtype)
    if d.ndim < 1 or d.shape[-1] != 2:
        raise ValueError(f"direction: expected shape (..., 2), got {tuple(d.shape)}")
    check_finite("direction", d)
    n = la.safe_norm(d)
    if is_concrete(n) and np.any(np.asarray(n) == 0):
        raise ValueError("direction: expected a non-zero vector (dx, dy)")
    return d / jnp.where(n > 0, n, 1)[..., None]


def posture_objective(arm, actuation, q, objective="w_m", *, inv_mass=0.0, direction=None, qd=None):
    """A named objective at postures ``q``: what :func:`optimize_posture` maximises.

    Args:
      arm, actuation: a :class:`~jaxime.PlanarArm` and its :class:`~jaxime.Actuation`.
      q: ``(..., N)`` [rad].
      objective: one of ``OBJECTIVES``.
      inv_mass: ``1 / Mp`` [1/kg], broadcasting with the batch of ``q``.
      direction: ``(..., 2)`` task direction for ``force`` and ``polytope_force``
        (normalised here).
      qd: ``(..., N)`` joint velocities [rad/s] or ``None`` (rest).

    Returns:
      ``(...)``: ``w_v`` [N^2], ``w_m`` [N], ``w_r``, ``inradius`` [N] or the force [N].
    """
    _check_objective(objective, direction)
    if objective in ("w_v", "w_m", "w_r", "force"):
        ime = extended_ime(arm, actuation, q, qd, inv_mass)
        if objective == "force":
            return ellipse_support(ime, _unit_direction(direction, ime.w_m.dtype))
        return getattr(ime, objective)
    q = as_float_array("q", q, arm.lengths.dtype)
    if arm.n_links > 2 and q.ndim > 1:
        # The redundant polygon is written for one posture at a time: map over the batch.
        dtype = q.dtype
        im = jnp.asarray(inv_mass, dtype)
        d = jnp.zeros((2,), dtype) if direction is None else jnp.asarray(direction, dtype)
        qd_ = jnp.zeros_like(q) if qd is None else jnp.asarray(qd, dtype)
        batch = jnp.broadcast_shapes(q.shape[:-1], qd_.shape[:-1], im.shape, d.shape[:-1])
        flat = lambda x, tail: jnp.broadcast_to(x, batch + tail).reshape((-1,) + tail)
        n = q.shape[-1]
        one = lambda q, qd, im, d: posture_objective(
            arm, actuation, q, objective, inv_mass=im, direction=None if direction is None else d, qd=qd
        )
        out = jax.vmap(one)(flat(q, (n,)), flat(qd_, (n,)), flat(im, ()), flat(d, (2,)))
        return out.reshape(batch)
    poly = force_polytope(arm, actuation, q, qd, inv_mass)
    if objective == "inradius":
        return poly.inradius
    return polytope_support(poly, _unit_direction(direction, poly.inradius.dtype))


#: Objectives computed from one core call each: a search compiles once per group and picks the
#: member by a traced index (an exact select, so an infinite or NaN neighbour cannot leak in).
#: The inradius stands alone: without the support, XLA drops the polygon's costly vertices.
GROUPS = {"ellipse": ("w_v", "w_m", "w_r", "force"), "inradius": ("inradius",), "polytope": ("polytope_force",)}


def group_of(objective):
    group = next(g for g, members in GROUPS.items() if objective in members)
    return group, GROUPS[group].index(objective)


def group_value(arm, actuation, q, group, which, inv_mass, direction):
    """The objective ``GROUPS[group][which]`` at one posture (``which`` may be traced)."""
    if group == "ellipse":
        ime = extended_ime(arm, actuation, q, None, inv_mass)
        vals = jnp.stack([ime.w_v, ime.w_m, ime.w_r, ellipse_support(ime, direction)])
    else:
        poly = force_polytope(arm, actuation, q, None, inv_mass)
        vals = jnp.stack([poly.inradius if group == "inradius" else polytope_support(poly, direction)])
    return vals[which]


def joint_bounds(arm, joint_lower, joint_upper):
    n, dtype = arm.n_links, arm.lengths.dtype
    lo = (
        jnp.full((n,), -jnp.pi, dtype)
        if joint_lower is None
        else jnp.broadcast_to(as_float_array("joint_lower", joint_lower, dtype), (n,))
    )
    hi = (
        jnp.full((n,), jnp.pi, dtype)
        if joint_upper is None
        else jnp.broadcast_to(as_float_array("joint_upper", joint_upper, dtype), (n,))
    )
    check_finite("joint_lower", lo)
    check_finite("joint_upper", hi)
    if np.any(np.asarray(lo) > np.asarray(hi)):
        raise ValueError(
            f"joint_lower, joint_upper: expected lower <= upper for every joint, got {np.asarray(lo)} and {np.asarray(hi)}"
        )
    return lo, hi


def prepare(arm, actuation, objective, inv_mass, direction, target):
    check_arm(arm, actuation)
    _check_objective(objective, direction)
    dtype = arm.lengths.dtype
    inv_mass = as_float_array("inv_mass", inv_mass, dtype)
    check_finite("inv_mass", inv_mass)
    if np.any(np.asarray(inv_mass) < 0):
        raise ValueError(f"inv_mass: expected values >= 0, got {np.asarray(inv_mass)}")
    d = jnp.array([1.0, 0.0], dtype) if direction is None else _unit_direction(direction, dtype)
    if target is not None:
        target = as_float_array("target", target, dtype)
        if target.ndim < 1 or target.shape[-1] != 2:
            raise ValueError(f"target: expected shape (..., 2) [m], got {tuple(target.shape)}")
        check_finite("target", target)
        if arm.n_links < 2:
            raise ValueError("target: a 1-link arm reaches only its circle; search without a target")
    tb = () if target is None else target.shape[:-1]
    batch = jnp.broadcast_shapes(inv_mass.shape, d.shape[:-1], tb)
    flat = int(np.prod(batch, dtype=int))
    inv_mass = jnp.broadcast_to(inv_mass, batch).reshape(flat)
    d = jnp.broadcast_to(d, batch + (2,)).reshape(flat, 2)
    t = jnp.zeros((flat, 2), dtype) if target is None else jnp.broadcast_to(target, batch + (2,)).reshape(flat, 2)
    return batch, inv_mass, d, t


def sqrt_eps(dtype):
    return math.sqrt(float(jnp.finfo(dtype).eps))
