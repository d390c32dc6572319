"""Planar polygons as batched arrays: a zonogon under a linear map, and half-plane intersections."""

import itertools

import jax.numpy as jnp
import numpy as np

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


def zonogon_preimage(gens, tz, inv_num, inv_den, qt_num, qt_den, bias, b=None, use_b=None):
    """``{x : Q x + b in Zg}`` for the zonogon ``Zg = tz + gens box(-1, 1)`` and an invertible ``Q``.

    ``Q^-1 = inv_num / inv_den`` and ``Q^T = qt_num / qt_den`` are given as finite
    matrices over scalars that may vanish (a singular posture at the held end
    point, where the set is an unbounded strip).

    Args:
      gens: ``(..., 2, M)`` the zonogon's generators; tz: ``(..., 2)`` its centre.
      inv_num, qt_num: ``(..., 2, 2)``; inv_den, qt_den: ``(...)``.
      bias: ``(..., 2)``, ``x`` at ``tau = 0`` (``-Q^-1 b``).
      b: ``(..., 2)``, the torque at ``x = 0``; where ``use_b`` (or everywhere if
        ``use_b`` is None and ``b`` is given) the facets' offsets come from it,
        ``(h +- n . (tz - b)) / |Q^T n|``, which stay exact where ``bias`` is at
        infinity; elsewhere from ``bias``.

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
    plus, minus = u_bias + reach_plus, -u_bias + reach_minus
    if b is not None:
        nb = la.sum_last(n * b[..., None, :])
        by_b = (
            jnp.where(exists, la.safe_div(h + nc - nb, qtn), jnp.inf),
            jnp.where(exists, la.safe_div(h - nc + nb, qtn), jnp.inf),
        )
        pick = jnp.ones(plus.shape[:-1], bool) if use_b is None else use_b
        plus = jnp.where(pick[..., None], by_b[0], plus)
        minus = jnp.where(pick[..., None], by_b[1], minus)
    normals = jnp.concatenate([u, -u], -2)
    offsets = jnp.concatenate([plus, minus], -1)
    offsets = jnp.where(jnp.isnan(offsets), jnp.inf, offsets)
    inradius = jnp.min(jnp.where(exists, la.safe_div(h, qtn), jnp.inf), -1)
    return verts, normals, offsets, inradius, jnp.concatenate([exists, exists], -1)


def _top_direction(a):
    """``(e, s^2)``: the top left singular vector and squared singular value of 2x2 ``a``, closed form."""
    w = la.mm(a, la.mT(a))
    p, q, r = w[..., 0, 0], 0.5 * (w[..., 0, 1] + w[..., 1, 0]), w[..., 1, 1]
    flat = (q == 0) & (p == r)
    # Shim to avoid NaNs in atan2's gradient at an isotropic w, where any direction will do.
    theta = 0.5 * jnp.arctan2(jnp.where(flat, 0, 2 * q), jnp.where(flat, 1, p - r))
    return jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1), la.eigh2(w)


def strip_slice(a, d, weight):
    """The slice of ``{tau : tau^T E tau <= 1}`` by the line ``tau = a^T x + d``, for 2x2 ``a`` of rank one.

    At a singular posture of the held end point the torques a square arm can
    put into the task form a line, ``a^T x`` with ``a = J``; the force set is a
    strip along ``a``'s null direction. Writing ``a = s e f^T``, ``x = t e + ...``:
    the line is ``t s f + d``, nearest the origin in the ``E`` metric at
    ``t = -(f^T E d) / (s f^T E f)``, where the squared distance is
    ``r^2 = d^T E d - (f^T E d)^2 / (f^T E f)``.

    Returns:
      ``(center (..., 2), r2 (...))``: the point ``t e`` (its component along the
      null direction, which is free, set to 0), and ``r^2``.
    """
    e, s2 = _top_direction(a)
    s = la.safe_sqrt(s2)
    f = la.safe_div(la.mv(la.mT(a), e), s[..., None], 0)
    fe = la.mv(weight, f)
    fef, fed = la.sum_last(f * fe), la.sum_last(fe * d)
    t = -la.safe_div(fed, s * fef, 0)
    r2 = la.sum_last(d * la.mv(weight, d)) - la.safe_div(fed * fed, fef, 0)
    return e * t[..., None], jnp.maximum(r2, 0)


def strip_point(a, x):
    """The point of an unbounded strip's centre line: ``e (e . a x) / |a|^2`` along ``a``'s top singular direction.

    For ``a`` (``(..., 2, 2)``) of rank one, ``a = s e f^T``, this is the
    least-squares solution of ``a^T p = x`` (in the Euclidean metric) with no
    component along the strip's unbounded direction.
    """
    e, lam = _top_direction(a)
    return e * la.safe_div(la.sum_last(e * la.mv(a, x)), lam, 0)[..., None]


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
