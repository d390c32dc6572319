"""Slab polytopes ``{F : l <= u . F <= h}`` in R^3: the rows, their rank, and what every kernel
builds on them.

Each kernel of :mod:`._polytope3` reduces its set to slabs (case (b) directly; cases (a) and (c)
through Z's facets pulled back by ``Q``). This module normalises the rows (:func:`slab_rows`; a
row that is round-off zero is the constant constraint it is), finds their rank
(:func:`row_rank`), replaces the vertices of a singular map by those of the prism's
cross-section ``z . F = 0`` (:func:`with_section`, ``(2S)^2`` ratio tests under a ``lax.cond``
that runs only when a posture of the chunk is singular), and finishes the result
(:func:`slab_finish`: rank-1 and rank-0 sections, emptiness, the H-representation, which planes
touch the set, and the lineality).
"""

import functools
import itertools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._polytope3_common import TOL_DEP, TOL_LOOSE, TOL_ROW, compact, cross, dot, norm, safe_div0, take, touching


def _parity(seq):
    seq, s = list(seq), 1
    for i in range(len(seq)):
        for j in range(i + 1, len(seq)):
            if seq[i] > seq[j]:
                s = -s
    return s


@functools.cache
def slab_tables(S):
    """Static index tables for ``S`` slabs: pairs and triples of rows and their relations."""
    pairs = list(itertools.combinations(range(S), 2))
    pid = {p: n for n, p in enumerate(pairs)}
    tris = list(itertools.combinations(range(S), 3))
    tid = {t: n for n, t in enumerate(tris)}
    nt = len(tris)

    def det3(a, b, c):  # det(u_a, u_b, u_c) = sign * T3[index]
        return tid[tuple(sorted((a, b, c)))], _parity((a, b, c))

    t = {}
    t["pa"] = np.array([p[0] for p in pairs], np.int32).reshape(-1)
    t["pb"] = np.array([p[1] for p in pairs], np.int32).reshape(-1)
    t["tri"] = np.array(tris, np.int32).reshape(-1, 3)
    t["t_pjk"] = np.array([pid[(j, k)] for i, j, k in tris], np.int32).reshape(-1)
    t["t_pik"] = np.array([pid[(i, k)] for i, j, k in tris], np.int32).reshape(-1)
    t["t_pij"] = np.array([pid[(i, j)] for i, j, k in tris], np.int32).reshape(-1)
    oth = [[l for l in range(S) if l not in tr] for tr in tris]
    t["t_oth"] = np.array(oth, np.int32).reshape(nt, S - 3)
    lam_i = np.zeros((nt, S - 3, 3), np.int32)
    lam_s = np.zeros((nt, S - 3, 3), np.float64)
    swap = np.full((nt, S - 3, 3), nt, np.int32)  # nt: a sentinel "dependent" entry
    for n, (i, j, k) in enumerate(tris):
        for o, l in enumerate(oth[n]):
            # u_l . F D = s_i det(l, j, k) - s_j det(l, i, k) + s_k det(l, i, j)  (Cramer)
            for m, (a, b, c, sg) in enumerate([(l, j, k, 1), (l, i, k, -1), (l, i, j, 1)]):
                idx, s = det3(a, b, c)
                lam_i[n, o, m], lam_s[n, o, m] = idx, sg * s
            for m, mem in enumerate((i, j, k)):
                if l < mem:  # swapping plane l in for member m lowers the triple's weight
                    swap[n, o, m] = tid[tuple(sorted({i, j, k} - {mem} | {l}))]
    t["lam_i"], t["lam_s"], t["swap"] = lam_i, lam_s, swap
    return t


class Rows(NamedTuple):
    """Normalised slabs ``l <= u . F <= h`` (batch-minor ``(S, ...)``) and their flags."""

    u: jnp.ndarray  # (S, 3, B) unit rows (zero where a row is absent)
    l: jnp.ndarray  # (S, B)
    h: jnp.ndarray  # (S, B)
    ex: jnp.ndarray  # (S, B) the row is a constraint on F
    zero_width: jnp.ndarray  # (S, B) l == h (to round-off)
    bad: jnp.ndarray  # (B,) a constant constraint is violated, or a slab has h < l
    nr: jnp.ndarray  # (S, B) the rows' lengths


def slab_rows(R, lo, hi, exists):
    """Normalise ``lo <= R . F <= hi``; a row that is (round-off) zero is the constant constraint
    ``lo <= 0 <= hi``, recorded in ``bad`` when violated."""
    eps = jnp.finfo(R.dtype).eps
    nr = norm(R)
    ex = exists & (nr > TOL_ROW * eps * jnp.max(nr, 0))
    inv = jnp.where(ex, 1 / jnp.where(ex, nr, 1), 0)
    lo_f, hi_f = jnp.where(exists, lo, 0), jnp.where(exists, hi, 0)
    wtol = TOL_LOOSE * eps * (jnp.abs(lo_f) + jnp.abs(hi_f))
    bad = jnp.any(exists & ~ex & ((lo_f > wtol) | (hi_f < -wtol)), 0)
    bad = bad | jnp.any(ex & (hi_f < lo_f - wtol), 0)
    zero_width = ex & (hi_f - lo_f <= wtol)
    return Rows(R * inv[:, None], lo_f * inv, hi_f * inv, ex, zero_width, bad, nr)


class Rank(NamedTuple):
    """The rank of a map's rows (batch-minor) and its null directions."""

    mode3: jnp.ndarray  # (B,) rank 3: the set is bounded
    mode2: jnp.ndarray  # (B,) rank 2: a prism along z
    mode1: jnp.ndarray  # (B,) rank 1: a slab region between planes normal to u1
    mode0: jnp.ndarray  # (B,) rank 0: no constraint involves F
    z: jnp.ndarray  # (3, B) unit null direction (rank 2), else 0
    u1: jnp.ndarray  # (3, B) unit row direction (rank 1), else 0


def row_rank(u, ex, P=None, T3=None):
    """Rank of unit rows ``u (S, 3, B)``: triples, pairs and single rows with a (round-off)
    nonzero determinant, cross product or length. ``P`` and ``T3`` may be passed in if known."""
    S = u.shape[0]
    eps = jnp.finfo(u.dtype).eps
    B = u.shape[-1]
    tb = slab_tables(S)
    if P is None and S >= 2:
        P = cross(u[tb["pa"]], u[tb["pb"]])
    if T3 is None and S >= 3:
        T3 = dot(P[tb["t_pjk"]], u[tb["tri"][:, 0]])
    mode3 = jnp.any(jnp.abs(T3) > TOL_DEP * eps, 0) if S >= 3 else jnp.zeros(B, bool)
    if S >= 2:
        Pn = norm(P)
        mode2 = ~mode3 & jnp.any(Pn > TOL_DEP * eps, 0)
        z = take(P, jnp.argmax(Pn, 0)[None])[0]
        z = jnp.where(mode2, z * safe_div0(jnp.ones_like(z[0]), jnp.max(Pn, 0)), 0)
    else:
        mode2, z = jnp.zeros(B, bool), jnp.zeros((3, B), u.dtype)
    any_ex = jnp.any(ex, 0)
    mode1 = ~mode3 & ~mode2 & any_ex
    u1 = take(u, jnp.argmax(jnp.where(ex, norm(u), 0), 0)[None])[0]
    return Rank(mode3, mode2, mode1, ~any_ex, z, jnp.where(mode1, u1, 0))


def _section_vertices(rows, z, K):
    """Vertices of the cross-section ``z . F = 0`` of ``{l <= u . F <= h}``, a prism along the unit
    ``z`` (rows of rank 2, all orthogonal to ``z``). Returns ``(vertices (K, 3, B), count (B,))``.

    In the plane (basis ``e1, e2``) the section is a polygon cut by ``2S`` half-planes
    ``n_k . y <= r_k``. Each line ``y0 + t d`` (``y0 = r_k n_k``, ``d`` = ``n_k`` turned +90 degrees, so
    the boundary runs counter-clockwise) keeps the interval ``t_min <= t <= t_max`` that the other
    half-planes allow; the polygon's edges are the lines with an interval of positive length, and
    every vertex is the ``t_max`` end of exactly one edge. ``(2S)^2`` ratio tests, no sort; a line
    repeating an earlier one is skipped, and a section that is a single point gives one vertex.
    """
    u, l, h, ex = rows.u, rows.l, rows.h, rows.ex
    S = u.shape[0]
    dt = u.dtype
    eps = jnp.finfo(dt).eps
    B = u.shape[-1]
    ax = jnp.argmin(jnp.abs(z), 0)
    ea = (jnp.arange(3)[:, None] == ax[None]).astype(dt)
    e1 = cross(z[None], ea[None])[0]
    e1 = e1 * safe_div0(jnp.ones_like(e1[0]), norm(e1[None])[0])
    e2 = cross(z[None], e1[None])[0]
    nu = jnp.stack([jnp.sum(u * e1[None], 1), jnp.sum(u * e2[None], 1)], 1)  # (S, 2, B)
    n = jnp.concatenate([nu, -nu], 0)  # (2S, 2, B)
    r = jnp.concatenate([h, -l], 0)
    live = jnp.concatenate([ex, ex], 0)
    scale = jnp.max(jnp.where(live, jnp.abs(r), 0), 0)
    y0 = r[:, None] * n
    d = jnp.stack([-n[:, 1], n[:, 0]], 1)
    A = jnp.sum(n[None] * d[:, None], 2)  # (k, j, B): n_j . d_k
    C = r[None] - jnp.sum(n[None] * y0[:, None], 2)  # slack of line j at y0_k
    ctol = TOL_LOOSE * eps * (scale + jnp.abs(r))[None]
    par = jnp.abs(A) <= TOL_DEP * eps
    livej = live[None]
    ok_par = jnp.all(~livej | ~par | (C >= -ctol), 1)
    ratio = safe_div0(C, jnp.where(par, 0, A))
    tmax = jnp.min(jnp.where(livej & ~par & (A > 0), ratio, jnp.inf), 1)
    tmin = jnp.max(jnp.where(livej & ~par & (A < 0), ratio, -jnp.inf), 1)
    ttol = TOL_LOOSE * eps * (scale + jnp.abs(r))
    feasible = live & ok_par & (tmin <= tmax + ttol) & jnp.isfinite(tmax) & jnp.isfinite(tmin)
    # A line that repeats an earlier one (same normal and offset) has the same edge.
    k_idx = np.arange(2 * S)
    earlier = (k_idx[None, :] < k_idx[:, None])[..., None]
    same = par & (jnp.sum(n[None] * n[:, None], 2) > 0) & (jnp.abs(C) <= ctol) & livej
    repeat = jnp.any(same & earlier, 1)
    edge = feasible & ~repeat & (tmax - tmin > ttol)
    point = feasible & ~jnp.any(edge, 0)[None]  # the section is a single point
    first_pt = point & (jnp.cumsum(point.astype(jnp.int32), 0) == 1)
    keep = edge | first_pt
    tsel = jnp.where(feasible, tmax, 0)
    y = y0 + tsel[:, None] * d  # (2S, 2, B)
    v3 = y[:, 0:1] * e1[None] + y[:, 1:2] * e2[None]  # (2S, 3, B)
    # pack the kept lines into slots, groups of 8 lines
    G8 = -(-2 * S // 8)
    pad = G8 * 8 - 2 * S
    kp = jnp.concatenate([keep, jnp.zeros((pad, B), bool)], 0).reshape(G8, 8, B).astype(jnp.int32)
    code = jnp.sum(kp << np.arange(8)[None, :, None].astype(np.int32), 1).astype(jnp.int32)
    group, combo, valid, count = compact(code, K)
    line = jnp.clip(group * 8 + combo, 0, 2 * S - 1)
    verts = take(v3, line)
    first = jnp.where(count[None] > 0, verts[:1], 0)
    return jnp.where(valid[:, None], verts, first), count


def with_section(rows, rank, verts, count, K):
    """Replace the vertices of rank-2 postures by their cross-section's, under a ``lax.cond`` that
    skips the work when no posture of the batch (chunk) is singular."""
    B = verts.shape[-1]

    def section(rows, z):
        return _section_vertices(rows, z, K)

    def none(rows, z):
        return jnp.zeros((K, 3, B), verts.dtype), jnp.zeros((B,), jnp.int32)

    v2, c2 = jax.lax.cond(jnp.any(rank.mode2), section, none, rows, rank.z)
    return jnp.where(rank.mode2, v2, verts), jnp.where(rank.mode2, c2, count)


def slab_finish(rows, rank, verts, count, K):
    """Rank-1 and rank-0 cross-sections, emptiness, the H-representation and the lineality.

    Returns the tuple of batch-minor fields of a :class:`Polytope3`.
    """
    u, l, h, ex = rows.u, rows.l, rows.h, rows.ex
    dt = u.dtype
    eps = jnp.finfo(dt).eps
    # Rank 1: every row is +-u1; the set lies between two planes normal to u1 and its cross-section
    # is a segment along u1. Rank 0: no constraint involves F; the cross-section is the origin.
    u1 = rank.u1
    sg = dot(u, u1[None])  # (S, B), +-1 on existing rows
    lows = jnp.where(sg > 0, l, -h)
    highs = jnp.where(sg > 0, h, -l)
    live = ex & (jnp.abs(sg) > 0.5)
    tmin = jnp.max(jnp.where(live, lows, -jnp.inf), 0)
    tmax = jnp.min(jnp.where(live, highs, jnp.inf), 0)
    any_live = jnp.any(live, 0)
    tmin, tmax = jnp.where(any_live, tmin, 0), jnp.where(any_live, tmax, 0)
    t1 = TOL_LOOSE * eps * (jnp.abs(tmin) + jnp.abs(tmax))
    ok1 = tmin <= tmax + t1
    n1 = jnp.where(ok1, jnp.where(tmax - tmin > t1, 2, 1), 0)
    tmin, tmax = jnp.where(ok1, tmin, 0), jnp.where(ok1, tmax, 0)
    seg = jnp.where((jnp.arange(K) == 1)[:, None, None], (tmax * u1)[None], (tmin * u1)[None])
    verts = jnp.where(rank.mode1, seg, jnp.where(rank.mode0, 0, verts))
    count = jnp.where(rank.mode1, n1, jnp.where(rank.mode0, 1, count))
    empty = rows.bad | (count == 0)
    count = jnp.where(empty, 0, count)
    vmask = jnp.arange(K, dtype=jnp.int32)[:, None] < count[None]
    verts = jnp.where(empty, 0, verts)

    normals = jnp.concatenate([u, -u], 0)
    offsets = jnp.concatenate([jnp.where(ex, h, jnp.inf), jnp.where(ex, -l, jnp.inf)], 0)
    verts, vmask = jax.lax.optimization_barrier((verts, vmask))
    fmask = touching(normals, offsets, verts, vmask)
    eye = jnp.eye(3, dtype=dt)[:, :, None]
    z = rank.z
    lin = jnp.where(
        rank.mode2,
        z[:, None] * z[None, :],
        jnp.where(rank.mode1, eye - u1[:, None] * u1[None, :], jnp.where(rank.mode0, eye, 0)),
    )
    lin = jnp.where(empty, 0, lin)
    unbounded = ~empty & ~rank.mode3
    return verts, vmask, normals, offsets, fmask, empty, unbounded, lin
