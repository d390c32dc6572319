"""The exact set of end-point forces: a polygon for a planar task space.

The forces an arm can apply are ``{F : Q (F - F_bias) in Z}`` with ``Z`` the
joint-torque zonotope ``A box(lower, upper)``. For a 2-link arm (``Q`` square)
this is the zonogon ``F_bias + Q^-1 Z``: its vertices are the torque zonotope's
vertices mapped by ``Q^-1``, and each facet pair comes from one actuator. For a
redundant arm it is the slice of ``Z`` by the plane of torques the arm can take,
found from the zonotope's facets by pairwise intersection.
"""

import functools
import itertools

import numpy as np

import jax
import jax.numpy as jnp

from . import _actuation as act_lib
from . import _linalg as la
from ._dataclass import pytree_dataclass
from ._ime import _arm_dynamics, _check_dynamics, _load_parameter, _redundant_map, _square_map, held_at_infinite_mass


@pytree_dataclass
class ForcePolytope:
    """The exact end-point force polygon at each posture; leading axes ``...`` are the batch.

    Attributes:
      vertices: ``(..., K, 2)`` [N], counter-clockwise; slots past ``count`` repeat
        the first vertex, so the array always draws a closed polygon.
      normals: ``(..., F, 2)`` unit outward facet normals (zero for a facet that
        does not exist at this posture).
      offsets: ``(..., F)`` [N]: the polygon is ``{F : normals @ F <= offsets}``.
      inradius: ``(...)`` [N]: distance from ``center`` to the nearest facet (0 if
        outside), the force the arm can apply in every direction.
      center: ``(..., 2)``, ``F_bias``: the force at zero actuator command.
      count: ``(...)`` number of distinct vertices.
    """

    vertices: jnp.ndarray
    normals: jnp.ndarray
    offsets: jnp.ndarray
    inradius: jnp.ndarray
    center: jnp.ndarray
    count: jnp.ndarray


def _unit(v):
    n = la.safe_norm(v)
    return v / jnp.where(n > 0, n, 1)[..., None], n


def _square_polytope(dyn, actuation, alpha, beta, gamma):
    J = dyn.jacobian
    tau_c = act_lib.torque_center(actuation)
    sm = _square_map(dyn, tau_c, alpha, beta, gamma)
    det_j, mfe = sm.det_j, sm.mfe
    vz = act_lib.zonotope_vertices(actuation)  # (..., 2M, 2), absolute torques
    # Finite loads: F = F_bias + T tau with T = Q^-1 finite.
    v_loads = la.mv(sm.T[..., None, :, :], vz)
    # Infinite load: Q^-1 = J^-T = adj(J)^T / det J, unbounded at a singular posture.
    adj_jt = la.mT(la.adj(J))
    v_mfe = la.safe_div(la.mv(adj_jt[..., None, :, :], vz), det_j[..., None, None])
    verts = sm.bias[..., None, :] + jnp.where(mfe[..., None, None], v_mfe, v_loads)
    # Infinite load at a singular posture: the strip and its bias lie at infinity (inf - inf).
    verts = jnp.where(jnp.isnan(verts), sm.bias[..., None, :], verts)
    verts = jnp.where((det_j < 0)[..., None, None], verts[..., ::-1, :], verts)
    # Vertex 0 of the reversed order is the old last one; keep the lowest-index start.
    verts = jnp.where((det_j < 0)[..., None, None], jnp.roll(verts, 1, axis=-2), verts)

    n = act_lib.facet_normals(actuation)  # (..., M, 2): facet normals in torque space
    h = act_lib.support_offsets(actuation, n)  # (..., M)
    nc = la.sum_last(n * tau_c[..., None, :])
    # Q^T n: alpha J n at the infinite load, adj(J)^T K n / det J otherwise.
    jn = la.mv(J[..., None, :, :], n)
    akn = la.mv(la.mm(adj_jt, sm.K)[..., None, :, :], n)
    sign = jnp.where(det_j < 0, -1, 1)[..., None, None]
    direction = jnp.where(mfe[..., None, None], alpha[..., None, None] * jn, sign * akn)
    unit, _ = _unit(direction)
    qtn = jnp.where(
        mfe[..., None],
        la.safe_norm(alpha[..., None, None] * jn),
        la.safe_div(la.safe_norm(akn), jnp.abs(det_j)[..., None]),
    )
    # A zero normal (an actuator of zero range) is no facet: it never limits the force.
    exists = la.safe_norm(n) > 0
    reach_plus = jnp.where(exists, la.safe_div(h + nc, qtn), jnp.inf)  # distance from F_bias along +unit
    reach_minus = jnp.where(exists, la.safe_div(h - nc, qtn), jnp.inf)
    c_proj = la.sum_last(jnp.where(unit == 0, 0, unit * sm.bias[..., None, :]))
    normals = jnp.concatenate([unit, -unit], -2)
    offsets = jnp.concatenate([c_proj + reach_plus, -c_proj + reach_minus], -1)
    offsets = jnp.where(jnp.isnan(offsets), jnp.inf, offsets)
    inradius = jnp.maximum(jnp.min(jnp.concatenate([reach_plus, reach_minus], -1), -1), 0)
    count = jnp.full(inradius.shape, vz.shape[-2], jnp.int32)
    return ForcePolytope(verts, normals, offsets, inradius, sm.bias, count)


def _halfplane_polygon(normals, offsets, exists):
    """Vertices of ``{x : normals @ x <= offsets}`` (bounded, 2-D) by pairwise intersection.

    Args:
      normals: ``(..., H, 2)`` unit normals; offsets ``(..., H)``; exists ``(..., H)``,
        which half-planes take part.

    Returns:
      ``(vertices (..., H, 2), count (...))``.
    """
    H = normals.shape[-2]
    eps = jnp.finfo(normals.dtype).eps
    pairs = np.array(list(itertools.combinations(range(H), 2)))
    offsets = jnp.where(exists, offsets, 0)
    a, b = normals[..., pairs[:, 0], :], normals[..., pairs[:, 1], :]
    ra, rb = offsets[..., pairs[:, 0]], offsets[..., pairs[:, 1]]
    det = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    ok = (jnp.abs(det) > 1e3 * eps) & exists[..., pairs[:, 0]] & exists[..., pairs[:, 1]]
    ds = jnp.where(ok, det, 1)
    x = (ra * b[..., 1] - rb * a[..., 1]) / ds
    y = (a[..., 0] * rb - b[..., 0] * ra) / ds
    pts = jnp.stack([x, y], -1)  # (..., P, 2)
    scale = 1 + jnp.max(jnp.abs(offsets), -1)[..., None, None]
    slack = offsets[..., None, :] - jnp.sum(pts[..., :, None, :] * normals[..., None, :, :], -1)
    inside = (slack >= -1e3 * eps * scale) | ~exists[..., None, :]
    valid = ok & jnp.all(inside, -1)
    # Order about the vertices' centroid: F_bias itself may lie outside the polygon.
    n_valid = jnp.maximum(jnp.sum(valid, -1), 1).astype(pts.dtype)
    mid = jnp.sum(jnp.where(valid[..., None], pts, 0), -2) / n_valid[..., None]
    rel = pts - mid[..., None, :]
    ang = jnp.where(valid, jnp.arctan2(rel[..., 1], rel[..., 0]), jnp.inf)
    order = jnp.argsort(ang, -1)
    pts = jnp.take_along_axis(pts, order[..., None], -2)
    valid = jnp.take_along_axis(valid, order, -1)
    # Several lines through one vertex give repeated points: keep the first of each run.
    prev = jnp.roll(pts, 1, -2)
    dup = jnp.all(jnp.abs(pts - prev) <= 1e4 * jnp.finfo(normals.dtype).eps * scale, -1)
    dup = dup.at[..., 0].set(False)
    keep = valid & ~dup
    order = jnp.argsort(~keep, -1, stable=True)
    pts = jnp.take_along_axis(pts, order[..., None], -2)[..., :H, :]
    count = jnp.sum(keep, -1)
    slot = jnp.arange(H)
    pts = jnp.where((slot < count[..., None])[..., None], pts, pts[..., :1, :])
    return pts, count


def _redundant_polytope(dyn, actuation, alpha, beta, gamma):
    rm = _redundant_map(dyn, alpha, beta, gamma)
    tau_c = act_lib.torque_center(actuation)
    n = act_lib.facet_normals(actuation)  # (..., F, N)
    h = act_lib.support_offsets(actuation, n)
    # {F : Q (F - F_bias) in Z}: n . (Q F - Q F_bias - tau_c) <= h  <=>  (Q^T n) . F <= n . (Q F_bias + tau_c) + h.
    qtn = la.mv(la.mT(rm.Q)[..., None, :, :], n)
    unit, size = _unit(qtn)
    nb = la.sum_last(n * (la.mv(rm.Q, rm.bias) + tau_c)[..., None, :])
    plus = la.safe_div(nb + h, size)
    minus = la.safe_div(-nb + h, size)
    normals = jnp.concatenate([unit, -unit], -2)
    offsets = jnp.concatenate([plus, minus], -1)
    # A facet whose normal maps to (round-off) zero is parallel to the plane of forces: none.
    real = size > 64 * jnp.finfo(size.dtype).eps * jnp.max(size, -1, keepdims=True)
    exists = jnp.concatenate([real, real], -1)
    dist = jnp.where(exists, offsets - la.sum_last(normals * rm.bias[..., None, :]), jnp.inf)
    inradius = jnp.maximum(jnp.min(dist, -1), 0)
    inradius = jnp.where(rm.singular & (beta > 0), 0, inradius)
    verts, count = _halfplane_polygon(normals, offsets, exists)
    offsets = jnp.where(exists, offsets, jnp.inf)
    return ForcePolytope(verts, normals, offsets, inradius, rm.bias, count)


@jax.jit
def _polytope_jit(dyn, actuation, load):
    one, zero = jnp.ones_like(load), jnp.zeros_like(load)
    dyn = held_at_infinite_mass(dyn, load)
    if dyn.jacobian.shape[-1] == 2:
        return _square_polytope(dyn, actuation, one, load, zero)
    return _redundant_polytope(dyn, actuation, one, load, zero)


def force_polytope_from_dynamics(dyn, actuation, inv_mass=0.0):
    """The exact force polygon from any source of dynamics (planar task space).

    Args:
      dyn: a :class:`~jaxime.Dynamics` with ``m = 2`` task axes and ``N >= 2`` joints.
      actuation: an :class:`~jaxime.Actuation` on the ``N`` joints (batch axes allowed).
      inv_mass: ``1 / Mp`` [1/kg], ``>= 0``; 0 is an immovable load (the end point
        held still, as by a force sensor).

    Returns:
      A :class:`ForcePolytope`. Its vertex count is ``2M`` for a 2-link arm and at
      most ``2F`` (``F`` torque-zonotope facet pairs) for a redundant one.
    """
    _check_dynamics(dyn, actuation)
    if dyn.jacobian.shape[-2] != 2:
        raise ValueError(f"dynamics.jacobian: the exact polytope needs a planar task space (m = 2), got m = {dyn.jacobian.shape[-2]}")
    load = _load_parameter("inv_mass", inv_mass, dyn.jacobian.dtype)
    return _polytope_jit(dyn, actuation, load)


def force_polytope(arm, actuation, q, qd=None, inv_mass=0.0):
    """The exact force polygon of a planar arm over any batch of postures.

    ``{F : Q (F - F_bias) in A box(lower, upper)}``; arguments as
    :func:`~jaxime.extended_ime`. Its inradius about ``F_bias`` is the force the
    arm guarantees in every direction, which the ellipse's ``w_m`` approximates
    from below (for symmetric bounds).
    """
    dyn = _arm_dynamics(arm, actuation, q, qd)
    return force_polytope_from_dynamics(dyn, actuation, inv_mass)
