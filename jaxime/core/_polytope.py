"""The exact set of task forces (or accelerations) the actuators can produce: a polygon in the plane.

This module holds the planar sets (``m = 2``) and the public measures; a spatial task space
(``m = 3``) is dispatched to :mod:`._polytope_spatial`, which documents its cases.

The actuators reach the joint torques ``Z = A box(lower, upper)`` (a zonotope).
Square arm: the set is the zonogon ``Q^-1 (Z - b)``, one facet pair per
actuator. Redundant arm:

- min-norm reading: ``{x : Q x + b in Z}``, the slice of ``Z`` by the plane of
  torques the arm can put into the task, pulled back to task space; its
  half-planes are ``Z``'s facets (one pair per ``N - 1`` actuators), its vertices
  their pairwise intersections that satisfy all of them. It is empty when no
  command holds the posture.
- dynamic reading: the image ``S^-1 (B Z - c)``, a zonogon with one facet pair per
  actuator; it contains the min-norm set.
"""

import functools

import jax.numpy as jnp

from .._cache import stored_jit
from . import _actuation as act_lib
from . import _linalg as la
from ._dynamics import batch_shape, check_dynamics, check_reading, held_end_point, load_parameter, reading_for
from ._ellipse import torque_ellipse
from ._ime import nan_inputs, propagate_nan
from ._maps import dynamic_map, min_norm_map, square_map, with_load_derivative
from ._polygon import halfplane_polygon, strip_point, unit, zonogon_preimage
from ._polytope_result import Polytope, polytope_result
from ._polytope_spatial import check_spatial, is_box, spatial_polytope

__all__ = ["Polytope", "acceleration_polytope_from_dynamics", "force_polytope_from_dynamics"]


def _square_polygon(sm, J, M, actuation, alpha, finite_only):
    tau_c = act_lib.torque_center(actuation)
    held = jnp.zeros_like(sm.held) if finite_only else sm.held
    det_j = sm.det_j
    adj_jt = la.mT(la.adj(J))
    h2 = held[..., None, None]
    # Q^-1: J K^-1 for finite loads, J^-T / alpha = adj(J)^T / (alpha det J) at the held end point.
    inv_num = jnp.where(h2, adj_jt, sm.T)
    inv_den = jnp.where(held, alpha * det_j, 1)
    # Q^T: adj(J)^T K / det J for finite loads (adj(J)^T J^T = det J I), alpha J at the held end point.
    finite_qt = alpha[..., None, None] * sm.det_j[..., None, None] * J + sm.beta[..., None, None] * la.mm(adj_jt, M)
    qt_num = jnp.where(h2, alpha[..., None, None] * J, finite_qt)
    qt_den = jnp.where(held, 1, det_j)
    bias = jnp.where(held[..., None], sm.bias, sm.finite_bias)
    center = jnp.where(held[..., None], sm.center, sm.finite_center)
    gens = act_lib.generators(actuation)
    strip = held & (det_j == 0)
    verts, normals, offsets, inradius, exists = zonogon_preimage(
        gens, tau_c, inv_num, inv_den, qt_num, qt_den, bias, sm.held_torque, strip
    )
    # A strip's centre need not map to the zonotope's: measure from it directly.
    slack = jnp.where(exists, offsets - la.sum_last(normals * center[..., None, :]), jnp.inf)
    inradius = jnp.where(strip, jnp.min(slack, -1), inradius)
    count = jnp.full(inradius.shape, verts.shape[-2], jnp.int32)
    false = jnp.zeros(inradius.shape, bool)
    return polytope_result(verts, count, normals, offsets, center, bias, inradius, false, strip)


def _square(dyn, actuation, alpha, beta, gamma):
    sm = square_map(dyn, act_lib.torque_center(actuation), alpha, beta, gamma, torque_ellipse(actuation).weight)
    poly = _square_polygon(sm, dyn.jacobian, dyn.mass_matrix, actuation, alpha, False)

    def finite(b, ops):
        dyn, actuation, alpha, gamma = ops
        smf = square_map(dyn, act_lib.torque_center(actuation), alpha, b, gamma, torque_ellipse(actuation).weight)
        return _square_polygon(smf, dyn.jacobian, dyn.mass_matrix, actuation, alpha, True)

    return with_load_derivative(poly, finite, beta, sm.held & ~sm.singular, (dyn, actuation, alpha, gamma))


def _dynamic(dyn, actuation, alpha, beta, gamma):
    dm = dynamic_map(dyn, alpha, beta, gamma)
    S, B = dm.S, dm.B
    unbounded = (beta == 0) & dm.singular
    det_s = jnp.where(unbounded, 0, la.det(S))
    adj_s = la.adj(S)
    gens = la.mm(B, act_lib.generators(actuation))  # the torque zonotope's image under B
    tz = la.mv(B, act_lib.torque_center(actuation))
    strip = unbounded[..., None]
    bias = jnp.where(strip, strip_point(S, -dm.c), la.safe_div(la.mv(adj_s, -dm.c), det_s[..., None]))
    center = jnp.where(strip, strip_point(S, tz - dm.c), la.safe_div(la.mv(adj_s, tz - dm.c), det_s[..., None]))
    one = jnp.ones_like(det_s)
    # S x + c in B Z: the offsets from c are finite at every posture.
    verts, normals, offsets, inradius, _ = zonogon_preimage(gens, tz, adj_s, det_s, S, one, bias, dm.c)
    count = jnp.full(inradius.shape, verts.shape[-2], jnp.int32)
    false = jnp.zeros(inradius.shape, bool)
    return polytope_result(verts, count, normals, offsets, center, bias, inradius, false, unbounded)


def _min_norm(dyn, actuation, alpha, beta, gamma, weighting="min-norm"):
    mn = min_norm_map(dyn, alpha, beta, gamma)
    m, N = dyn.jacobian.shape[-2:]
    tau_c = act_lib.torque_center(actuation)
    n = act_lib.facet_normals(actuation)  # (..., F, N)
    h = act_lib.support_offsets(actuation, n)
    # |n . (Q x + b - tau_c)| <= h  <=>  (Q^T n) . x <= h -+ n . (b - tau_c).
    d = la.sum_last(n * (mn.b - tau_c)[..., None, :])
    u, size = unit(la.mv(la.mT(mn.Q)[..., None, :, :], n))
    normals = jnp.concatenate([u, -u], -2)
    offsets = jnp.concatenate([la.safe_div(h - d, size), la.safe_div(h + d, size)], -1)
    # A facet whose normal maps to (round-off) zero is parallel to the plane of torques: it
    # bounds nothing in task space, but the plane must lie between the pair.
    real = size > 64 * jnp.finfo(size.dtype).eps * jnp.max(size, -1, keepdims=True)
    missed = jnp.any(~real & (jnp.abs(d) > h * (1 + 64 * jnp.finfo(size.dtype).eps)), -1)
    exists = jnp.concatenate([real, real], -1)
    offsets = jnp.where(exists, offsets, jnp.inf)
    verts, count = halfplane_polygon(normals, jnp.where(exists, offsets, 0), exists)
    empty = missed | (count == 0)
    count = jnp.where(empty, 0, count)
    ell = torque_ellipse(actuation, weighting)
    tol = 16 * max(m, N) * jnp.finfo(mn.Q.dtype).eps
    coef_c, _ = la.weighted_least_squares(mn.span, tau_c - mn.b, ell.weight, tol)
    coef_b, _ = la.weighted_least_squares(mn.span, -mn.b, ell.weight, tol)
    center, bias = la.mv(mn.to_task, coef_c), la.mv(mn.to_task, coef_b)
    dist = jnp.where(exists, offsets - la.sum_last(normals * center[..., None, :]), jnp.inf)
    inradius = jnp.where(mn.singular & (beta > 0), 0, jnp.min(dist, -1))
    false = jnp.zeros(inradius.shape, bool)
    return polytope_result(verts, count, normals, offsets, center, bias, inradius, empty, false)


def _polytope(dyn, actuation, alpha, beta, gamma, redundancy, box, space):
    m, n = dyn.jacobian.shape[-2:]
    if m == 3:
        return spatial_polytope(dyn, actuation, alpha, beta, gamma, redundancy, box, space)
    if n == m:
        return _square(dyn, actuation, alpha, beta, gamma)
    if redundancy == "dynamic":
        return _dynamic(dyn, actuation, alpha, beta, gamma)
    return _min_norm(dyn, actuation, alpha, beta, gamma)


@functools.partial(stored_jit, static_argnames=("space", "redundancy", "box"))
def _polytope_jit(dyn, actuation, load, space, redundancy, box=False):
    # The load over the whole batch: every mask derived from it then has the batch's shape.
    load = jnp.broadcast_to(load, batch_shape(dyn, actuation, load))
    one, zero = jnp.ones_like(load), jnp.zeros_like(load)
    if space == "force":
        out = _polytope(held_end_point(dyn, load), actuation, one, load, zero, redundancy, box, space)
    else:
        out = _polytope(dyn, actuation, load, one, one, redundancy, box, space)
    return propagate_nan(out, nan_inputs(dyn, actuation, load))


def _check_task_space(dyn, actuation):
    """Raises unless ``m`` is 2 or 3; returns the static ``box`` flag (``m = 3``, ``A = I`` known on the host)."""
    m = dyn.jacobian.shape[-2]
    if m not in (2, 3):
        raise ValueError(
            f"dynamics.jacobian: the exact polytope needs a planar (m = 2) or spatial position (m = 3) task space, "
            f"got m = {m} (shape {tuple(dyn.jacobian.shape)}); keep 2 or 3 task axes (for m = 6, use the ellipse, "
            "jaxime.extended_ime_from_dynamics)"
        )
    if m == 2:
        return False
    box = is_box(actuation)
    check_spatial(dyn, actuation, box)
    return box


def force_polytope_from_dynamics(dyn, actuation, inv_mass=0.0, *, redundancy="min-norm", check=False):
    """The exact set of end-point forces from any source of dynamics (planar or spatial task space).

    ``{F : Q F + b in A box(lower, upper)}`` (min-norm reading, the default) or the
    image of the torque zonotope under the arm's dynamics (``"dynamic"``); see
    :func:`~jaxime.extended_ime_from_dynamics` for the load, the held end point
    (``inv_mass = 0``) and the two readings.

    Args:
      dyn: a :class:`~jaxime.Dynamics` with ``m = 2`` or ``m = 3`` task axes and ``N >= m`` joints.
      actuation: an :class:`~jaxime.Actuation` on the ``N`` joints (batch axes allowed).
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``; 0 is the end point held still.
      redundancy: ``"min-norm"`` (default) or ``"dynamic"``.
      check: check traced values too; see :func:`~jaxime.extended_ime_from_dynamics`.

    Returns:
      A :class:`Polytope` [N]. In the plane, a square arm and the dynamic reading give ``2M``
      vertices and facets (one pair per actuator); the min-norm reading of a
      redundant arm at most ``2F`` (``F`` facet pairs of the torque zonotope).
      In space (``m = 3``) the vertices are unordered and the counts are, per case
      (``K`` vertex slots, ``H`` facets, padded as :class:`Polytope` says):

      - square arm (``N = 3``): ``K = M (M - 1) + 2``, ``H = 2 C(M, 2)`` (8 and 6 for ``M = 3``);
      - min-norm, ``A = I`` (a concrete identity alignment): ``K = 4N - 4``, ``H = 2N``;
      - min-norm, any other alignment: ``H = 2 C(M, N - 1)``; ``K = 220`` for ``N = 4, M = 8``
        (see :mod:`jaxime.core._polytope_spatial` for the formula), and for ``N >= 5`` no
        vertices inside ``jit`` (``K = 0``; ``jaxime.core._polytope3.slice_vertices_host`` gives
        them on the host);
      - dynamic reading: ``K = (M + 1) M + 2``, ``H = 2 C(M + 1, 2)`` (one extra generator keeps
        the held singular posture exact).

    Raises:
      ValueError: ``m`` not 2 or 3; for ``m = 3`` with a general alignment, more than 4096
        facet pairs ``C(M, N - 1)``, or ``N = 4`` with ``M > 13`` (past the kernels' limits:
        use the host-side vertices).
    """
    check_dynamics(dyn, actuation)
    check_reading(redundancy)
    box = _check_task_space(dyn, actuation)
    load = load_parameter("inv_mass", inv_mass, dyn.jacobian.dtype, check)
    batch_shape(dyn, actuation, load)  # raises, naming the shapes, before tracing
    return _polytope_jit(dyn, actuation, load, "force", reading_for(dyn, redundancy), box)


def acceleration_polytope_from_dynamics(dyn, actuation, mass=0.0, *, redundancy="min-norm", check=False):
    """The exact set of end-point accelerations [m/s^2] under a load of ``mass`` (planar or spatial task space).

    ``{xdd : R xdd + b in Z}`` with ``R = mass J^T + M J^+`` (min-norm), or the
    image of ``Z`` (``"dynamic"``). At ``mass = 0`` the dynamic reading is the set
    ``J M^-1 (Z - h) + Jd qd``: what pycapacity calls the acceleration polytope.

    Args:
      dyn, actuation, redundancy, check: as :func:`force_polytope_from_dynamics`.
      mass: the load ``Mp`` [kg], ``>= 0``.

    Returns:
      A :class:`Polytope` [m/s^2], with the counts of :func:`force_polytope_from_dynamics`
      except in the dynamic reading with ``m = 3``: ``K = M (M - 1) + 2``, ``H = 2 C(M, 2)``
      (no end point is held, so no extra generator).
    """
    check_dynamics(dyn, actuation)
    check_reading(redundancy)
    box = _check_task_space(dyn, actuation)
    load = load_parameter("mass", mass, dyn.jacobian.dtype, check)
    batch_shape(dyn, actuation, load)  # raises, naming the shapes, before tracing
    return _polytope_jit(dyn, actuation, load, "acceleration", reading_for(dyn, redundancy), box)
