"""Case (b): the H-polytope ``lo <= Q F + b <= hi`` in R^3, a box-actuated arm (``A = I``, any ``N``).

:func:`box_polytope3`. The ``8 C(N, 3)`` corners of slab triples, each tested against the other
slabs with the ``C(N, 3)`` determinants only (no division). ``K = 4N - 4`` vertex slots,
``H = 2N`` half-spaces; ``N = 7``: 35 triples, 280 candidates, at most 24 vertices, 14
half-spaces.

Slab polytopes (this case, and the H-representation of (a), (c)): rows normalised; a corner where
more than three planes meet is reported once, by the lexicographically first independent triple
of its active planes (a single-exchange test on the same determinants). The kept corners are
packed into the ``K`` slots (Euler: ``V <= 2F - 4``) group by group, with ``K x groups``
comparisons instead of a sort.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ._batch3 import any_nan, as_array, call_batched, float_dtype, per_platform
from ._polytope3_common import TOL, TOL_ACT, TOL_DEP, TOL_SWAP, compact, cross, dot, finish, take
from ._slab3 import row_rank, slab_finish, slab_rows, slab_tables, with_section

# Off a CPU, test the corners with the unrolled formulation (one elementwise fusion) instead of
# the vectorised one. Same numbers, but slower on a GPU: 2.16e7 against 2.39e7 postures/s for
# case (b), N = 7, vertices, facets and inradius, on an H200 (2026-12-24).
_GPU_UNROLLED = False


def _slab_size(S):
    """Vertex slots for ``S`` slabs: ``2F - 4`` with ``F <= 2S`` facets (Euler), at least ``2S``."""
    return max(4 * S - 4, 2 * S, 2)


def _group_corners(D, Lam, members, others, swap, ind_sw, rows):
    """Kept corners of ``g`` groups of ``r`` slabs, as a bit code ``(g, B)`` int32.

    Args:
      D: ``(g, B)`` the group's determinant.
      Lam: ``(g, n, r, B)``: row ``others[:, o]`` has value ``sum_m s_m Lam[:, o, m] / D`` at the
        corner where member ``m`` is at bound ``s_m``.
      members, others: static ``(g, r)``, ``(g, n)`` row indices.
      swap: static ``(g, n, r)``: index into ``ind_sw`` of the group that exchanges member ``m``
        for row ``others[:, o]`` (a sentinel, False, unless that row has the lower index).
      ind_sw: ``(G + 1, B)`` bool, well-conditioned groups (the sentinel last).
      rows: ``(l, h, ex, zero_width, eps)``, normalised bounds ``(S, B)`` and row flags.

    A corner is feasible if every other existing row is within its bounds, to a tolerance
    proportional to the round-off in ``sum_m s_m Lam_m`` and ``D``; it is kept unless a row of
    lower index is active there and exchanging it for a member gives a well-conditioned group
    (then that group, of lower lexicographic order, reports the same vertex). Written as ``(g, B)``
    arithmetic unrolled over corners and rows, so XLA fuses it and materialises nothing of size
    ``2^r n``.
    """
    l, h, ex, zero_width, eps = rows
    dt = D.dtype
    r = members.shape[1]
    bits = np.array([[(c >> (r - 1 - m)) & 1 for m in range(r)] for c in range(2**r)], bool)
    s_lo, s_hi = l[members], h[members]  # (g, r, B)
    s_c = jnp.where(bits[None, :, :, None], s_hi[:, None], s_lo[:, None])  # (g, 2^r, r, B)
    sig = jnp.where(D < 0, -1, 1).astype(dt)[:, None, None]
    absD = jnp.abs(D)[:, None, None]
    y = sig * sum(s_c[:, :, m, None] * Lam[:, None, :, m] for m in range(r))  # (g, 2^r, n, B)
    abs_s = sum(jnp.abs(s_c[:, :, m]) for m in range(r))[:, :, None]
    lo_o, hi_o, ex_o = l[others][:, None], h[others][:, None], ex[others][:, None]  # (g, 1, n, B)
    tol = TOL * eps * (abs_s + absD * (jnp.abs(lo_o) + jnp.abs(hi_o)))
    lower = y - lo_o * absD
    upper = hi_o * absD - y
    sw = ind_sw[swap[:, :, 0]]
    for m in range(1, r):
        sw = sw | ind_sw[swap[:, :, m]]  # (g, n, B)
    # Reductions over the other rows, each fused with its elementwise producer: nothing of size
    # 2^r n is materialised.
    feasible = jnp.all(~ex_o | ((lower >= -tol) & (upper >= -tol)), 2)
    atol = tol * (TOL_ACT / TOL)
    dup = jnp.any(ex_o & ((jnp.abs(lower) <= atol) | (jnp.abs(upper) <= atol)) & sw[:, None], 2)
    # A slab of zero width: keep only the corners at its lower plane.
    dup = dup | jnp.any(bits[None, :, :, None] & zero_width[members][:, None], 2)
    keep = feasible & ~dup & (jnp.abs(D) > TOL_DEP * eps)[:, None]  # (g, 2^r, B)
    b3 = np.concatenate([bits, np.zeros((2**r, 3 - r), bool)], 1).astype(np.int64)
    weight = (1 << (4 * b3[:, 0] + 2 * b3[:, 1] + b3[:, 2])).astype(np.int32)
    return jnp.sum(jnp.where(keep, weight[None, :, None], 0), 1, dtype=jnp.int32)


def _group_corners_unrolled(D, Lam, members, others, swap, ind_sw, rows):
    """:func:`_group_corners` as ``(g, B)`` arithmetic unrolled over corners and other rows: one
    elementwise fusion on a GPU (the intermediates stay in registers)."""
    l, h, ex, zero_width, eps = rows
    dt = D.dtype
    r = members.shape[1]
    n = others.shape[1]
    s_lo, s_hi = l[members], h[members]  # (g, r, B)
    absD = jnp.abs(D)
    sig = jnp.where(D < 0, -1, 1).astype(dt)
    ok = absD > TOL_DEP * eps
    zw = zero_width[members]
    lo_o, hi_o, ex_o = l[others], h[others], ex[others]  # (g, n, B)
    sw = []
    for o in range(n):
        x = ind_sw[swap[:, o, 0]]
        for m in range(1, r):
            x = x | ind_sw[swap[:, o, m]]
        sw.append(x)
    code = jnp.zeros(D.shape, jnp.int32)
    for c in range(2**r):
        bits = [(c >> (r - 1 - m)) & 1 for m in range(r)]
        s_c = [s_hi[:, m] if bits[m] else s_lo[:, m] for m in range(r)]
        abs_s = sum(jnp.abs(x) for x in s_c)
        valid, dup = ok, None
        for m in range(r):
            if bits[m]:
                dup = zw[:, m] if dup is None else dup | zw[:, m]
        for o in range(n):
            y = sig * sum(s_c[m] * Lam[:, o, m] for m in range(r))
            tol = TOL * eps * (abs_s + absD * (jnp.abs(lo_o[:, o]) + jnp.abs(hi_o[:, o])))
            lower = y - lo_o[:, o] * absD
            upper = hi_o[:, o] * absD - y
            valid = valid & (~ex_o[:, o] | ((lower >= -tol) & (upper >= -tol)))
            atol = tol * (TOL_ACT / TOL)
            act = ex_o[:, o] & ((jnp.abs(lower) <= atol) | (jnp.abs(upper) <= atol)) & sw[o]
            dup = act if dup is None else dup | act
        keep = valid if dup is None else valid & ~dup
        b3 = bits + [0] * (3 - r)
        code = code | (keep.astype(jnp.int32) << (4 * b3[0] + 2 * b3[1] + b3[2]))
    return code


def _corner_vertices(K, code, members, W, D, l, h):
    """Compact kept corners into ``K`` slots: ``(vertices (K, 3, B), count (B,))``.

    The corner of group ``g`` with members at bounds ``s`` is ``sum_m s_m W[g, m] / D[g]``;
    ``W`` is a list of ``(g, 3, B)`` arrays (one per member).
    """
    group, combo, valid, count = compact(code, K)
    r = members.shape[1]
    # One gather of everything a slot needs: W (3r), the members' bounds (2r) and D.
    data = jnp.concatenate(list(W) + [l[members], h[members], D[:, None]], 1)  # (g, 5r + 1, B)
    dk = take(data, group)  # (K, 5r + 1, B)
    out = 0
    for m in range(r):
        bit = ((combo >> (2 - m)) & 1) == 1
        s = jnp.where(bit, dk[:, 3 * r + r + m], dk[:, 3 * r + m])
        out = out + s[:, None] * dk[:, 3 * m : 3 * m + 3]
    Dk = jnp.where(valid, dk[:, 5 * r], 1)
    out = out / Dk[:, None]
    first = jnp.where(count[None] > 0, out[:1], 0)
    return jnp.where(valid[:, None], out, first), count


def _slab_polytope(R, lo, hi, exists, gpu=False):
    """Vertices and facets of ``{F : lo <= R F <= hi}`` (batch-minor), the rows being the map's.

    Args:
      R: ``(S, 3, B)`` rows; lo, hi: ``(S, B)`` bounds; exists: ``(S, B)`` bool, which slabs are
        constraints at all.

    Returns:
      ``(vertices (K, 3, B), vertex_mask (K, B), normals (2S, 3, B), offsets (2S, B),
      facet_mask (2S, B), empty (B,), unbounded (B,), lineality (3, 3, B))``, ``K = 4S - 4``.

    Algorithm: rows are normalised (``u = R/|R|``); a row that is (round-off) zero is a constant
    constraint ``lo <= 0 <= hi`` (violated: empty). Candidate vertices are the ``8 C(S, 3)`` corners
    where three slabs meet: with ``T3`` the ``C(S, 3)`` determinants of unit-row triples and the
    pair cross products ``P``, the corner of rows ``(i, j, k)`` at bounds ``(s_i, s_j, s_k)`` is
    ``F = (s_i P_jk - s_j P_ik + s_k P_ij) / D`` (Cramer), and every other row's value is
    ``u_l . F = (s_i T3[l,j,k] - s_j T3[l,i,k] + s_k T3[l,i,j]) / D``: the feasibility test needs no
    division and only the ``C(S, 3)`` determinants. A corner where more than three planes meet is
    kept once: only for the lexicographically first independent triple of its active planes (a
    basis is lexicographically first iff no single exchange with an active plane of lower index
    gives another basis), a test on the same determinants. The kept corners are packed into
    ``K = 4S - 4`` slots (Euler: ``V <= 2F - 4``). If the rows have rank 2 (a singular map) the set
    is a prism along the unit null direction ``z``, and the vertices reported are those of its
    cross-section ``z . F = 0`` (:func:`_section_vertices`, under a ``lax.cond``, so only when some
    posture of the chunk needs them); for rank 1 the cross-section is a segment.
    """
    S = R.shape[0]
    dt = R.dtype
    eps = jnp.finfo(dt).eps
    tb = slab_tables(S)
    K = _slab_size(S)
    rows = slab_rows(R, lo, hi, exists)
    u = rows.u
    P = cross(u[tb["pa"]], u[tb["pb"]])  # (npr, 3, B)
    T3 = dot(P[tb["t_pjk"]], u[tb["tri"][:, 0]])  # (nt, B)
    ind3_sw = jnp.concatenate([jnp.abs(T3) > TOL_SWAP * eps, jnp.zeros_like(T3[:1], bool)], 0)
    Lam = T3[tb["lam_i"]] * tb["lam_s"].astype(dt)[..., None]  # (nt, S-3, 3, B)
    corners = _group_corners_unrolled if (gpu and _GPU_UNROLLED) else _group_corners
    code3 = corners(
        T3, Lam, tb["tri"], tb["t_oth"], tb["swap"], ind3_sw, (rows.l, rows.h, rows.ex, rows.zero_width, eps)
    )
    W3 = [P[tb["t_pjk"]], -P[tb["t_pik"]], P[tb["t_pij"]]]
    verts, count = _corner_vertices(K, code3, tb["tri"], W3, T3, rows.l, rows.h)
    rank = row_rank(u, rows.ex, P, T3)
    verts, count = with_section(rows, rank, verts, count, K)
    return slab_finish(rows, rank, verts, count, K)


@jax.jit
def _box_jit(Q, b, lo, hi):
    Qm, bm, lom, him = (jnp.moveaxis(x, 0, -1) for x in (Q, b, lo, hi))
    bad = any_nan(Qm, bm, lom, him)
    exists = jnp.ones(bm.shape, bool)
    out = per_platform(_slab_polytope, (Qm, lom - bm, him - bm, exists))
    return finish(*out, bad)


def box_polytope3(Q, b, lo, hi):
    """Case (b): ``{F in R^3 : lo <= Q F + b <= hi}``, the min-norm force set of a box-actuated arm.

    Args:
      Q: ``(..., N, 3)`` the task map (``tau = Q F + b``), ``N >= 3``.
      b: ``(..., N)`` the bias torque.
      lo, hi: ``(..., N)`` the actuator (= joint torque) limits.

    Returns:
      A :class:`Polytope3` with ``K = 4N - 4`` vertex slots and ``H = 2N`` half-spaces
      (``normals[:N] = Q_i/|Q_i|``, offsets ``(hi - b)_i/|Q_i|``; then their negatives with
      ``(b - lo)_i/|Q_i|``).

    Cost: ``C(N, 3)`` 3x3 determinants (from ``C(N, 2)`` cross products), ``8 C(N, 3) (N - 3)``
    multiply-adds to test every corner against every other slab, ``(2N)^2`` ratio tests more for
    the cross-section of a singular map (only when a posture of the chunk is singular); for
    ``N = 7``: 35 determinants, 280 candidate corners (1120 tests), at most 24 vertices.
    """
    dtype = float_dtype(Q, b, lo, hi)
    Q = as_array("Q", Q, dtype, (None, 3))
    N = Q.shape[-2]
    if N < 3:
        raise ValueError(f"Q: expected N >= 3 rows (joints), got shape {tuple(Q.shape)}")
    b = as_array("b", b, dtype, (N,))
    lo = as_array("lo", lo, dtype, (N,))
    hi = as_array("hi", hi, dtype, (N,))
    return call_batched(_box_jit, [("Q", Q), ("b", b), ("lo", lo), ("hi", hi)], [2, 1, 1, 1])
