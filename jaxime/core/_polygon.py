"""Planar polygons as batched arrays: a zonogon under a linear map, and half-plane intersections."""

import itertools

import numpy as np

import jax.numpy as jnp

from . import _actuation as act_lib
from . import _linalg as la


def unit(v):
    """``(v / |v|, |v|)`` over the last axis; a zero vector stays zero.

    The norm is taken of ``v`` over its largest entry, so that it neither
    overflows nor underflows for vectors of any scale.
    """
    big = jnp.max(jnp.abs(v), -1)
    big = jnp.where(big > 0, big, 1)
    u = v / big[..., None]
    n = la.safe_norm(u)
    return u / jnp.where(n > 0, n, 1)[..., None], n * big


def zonogon_preimage(gens, tz, inv_num, inv_den, qt_num, qt_den, bias):
    """``{x : Q (x - bias) in Zg}`` for the zonogon ``Zg = tz + gens box(-1, 1)`` and an invertible ``Q``.

    ``Q^-1 = inv_num / inv_den`` and ``Q^T = qt_num / qt_den`` are given as finite
    matrices over scalars that may vanish (a singular posture at the held end
    point, where the set is an unbounded strip).

    Args:
      gens: ``(..., 2, M)`` the zonogon's generators; tz: ``(..., 2)`` its centre.
      inv_num, qt_num: ``(..., 2, 2)``; inv_den, qt_den: ``(...)``.
      bias: ``(..., 2)``, ``x`` at ``tau = 0``.

    Returns:
      ``(vertices (..., 2M, 2) counter-clockwise, normals (..., 2M, 2) unit,
      offsets (..., 2M), inradius (...) about the image of tz, exists (..., 2M))``.
      One facet pair per generator; a zero generator is no facet (offset ``inf``).
    """
    s = act_lib.zonogon_vertex_signs(gens)
    vz = tz[..., None, :] + la.mm(s, la.mT(gens))  # (..., 2M, 2) absolute torques
    verts = bias[..., None, :] + la.safe_div(la.mv(inv_num[..., None, :, :], vz), inv_den[..., None, None])
    # At a singular held posture the strip's vertices lie at infinity (inf - inf).
    verts = jnp.where(jnp.isnan(verts), bias[..., None, :], verts)
    flip = la.det(inv_num) < 0  # the map's determinant is det(inv_num) / inv_den^2
    verts = jnp.where(flip[..., None, None], jnp.roll(verts[..., ::-1, :], 1, axis=-2), verts)

    n, h = act_lib.zonogon_facets(gens)  # (..., M, 2), (..., M)
    nc = la.sum_last(n * tz[..., None, :])
    qn = la.mv(qt_num[..., None, :, :], n)
    direction = jnp.where((qt_den < 0)[..., None, None], -qn, qn)
    u, size = unit(direction)
    qtn = la.safe_div(size, jnp.abs(qt_den)[..., None])
    exists = la.safe_norm(n) > 0
    reach_plus = jnp.where(exists, la.safe_div(h + nc, qtn), jnp.inf)  # from bias along +u
    reach_minus = jnp.where(exists, la.safe_div(h - nc, qtn), jnp.inf)
    u_bias = la.sum_last(jnp.where(u == 0, 0, u * bias[..., None, :]))
    normals = jnp.concatenate([u, -u], -2)
    offsets = jnp.concatenate([u_bias + reach_plus, -u_bias + reach_minus], -1)
    offsets = jnp.where(jnp.isnan(offsets), jnp.inf, offsets)
    inradius = jnp.min(jnp.where(exists, la.safe_div(h, qtn), jnp.inf), -1)
    return verts, normals, offsets, inradius, jnp.concatenate([exists, exists], -1)


def halfplane_polygon(normals, offsets, exists):
    """Vertices of ``{x : normals @ x <= offsets}`` (bounded, 2-D) by pairwise intersection.

    Args:
      normals: ``(..., H, 2)`` unit normals; offsets ``(..., H)``; exists ``(..., H)``,
        which half-planes take part.

    Returns:
      ``(vertices (..., H, 2), count (...))``: counter-clockwise about their
      centroid, slots past ``count`` repeating vertex 0; ``count = 0`` where the
      set is empty.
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
    # Order about the vertices' centroid: the reference point may lie outside the polygon.
    n_valid = jnp.maximum(jnp.sum(valid, -1), 1).astype(pts.dtype)
    mid = jnp.sum(jnp.where(valid[..., None], pts, 0), -2) / n_valid[..., None]
    rel = pts - mid[..., None, :]
    ang = jnp.where(valid, jnp.arctan2(rel[..., 1], rel[..., 0]), jnp.inf)
    order = jnp.argsort(ang, -1)
    pts = jnp.take_along_axis(pts, order[..., None], -2)
    valid = jnp.take_along_axis(valid, order, -1)
    # Several lines through one vertex give repeated points: keep the first of each run.
    prev = jnp.roll(pts, 1, -2)
    dup = jnp.all(jnp.abs(pts - prev) <= 1e4 * eps * scale, -1)
    dup = dup.at[..., 0].set(False)
    keep = valid & ~dup
    order = jnp.argsort(~keep, -1, stable=True)
    pts = jnp.take_along_axis(pts, order[..., None], -2)[..., :H, :]
    count = jnp.sum(keep, -1)
    slot = jnp.arange(H)
    pts = jnp.where((slot < count[..., None])[..., None], pts, pts[..., :1, :])
    return pts, count
