"""Case (c): ``{F : Q F + b in A box(lo, hi)}`` for a redundant arm (``N > 3``) with a general alignment.

:func:`slice_polytope3`: the slice of Z by ``range(Q) + b``. Half-spaces: Z's facet pairs
(generalised cross products of all ``(N - 1)``-subsets by Laplace expansion, :mod:`._facets3`)
pulled back, ``H = 2 C(M, N - 1)``; vertices for ``N = 4``: where the hyperplane crosses Z's
edges (:func:`_slice4_vertices`, ``24 C(M, 3)`` candidate edges deduplicated by sorting their
ternary codes). ``N = 4, M = 8``: 112 half-spaces, 1344 candidate edges, ``K = 220``;
``N = 7, M = 12``: 1848 half-spaces and the inradius inside jit, vertices on the host
(:mod:`._polytope3_host`).

Sizes refused with a ``ValueError`` that says what to do: vertices for ``N >= 5`` (use
``vertices=False`` and :func:`~._polytope3_host.slice_vertices_host`), more than 4096 facet pairs
``C(M, N - 1)``, more than 8192 candidate edges for ``N = 4`` (``M > 13``), ``M < N`` or a concrete
alignment of rank below ``N`` (a flat torque set).
"""

import functools
import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._batch3 import any_nan, call_batched, per_platform
from ._facets3 import check_slice_args, pullback_slabs
from ._polytope3_common import (
    TOL_DEP,
    TOL_LOOSE,
    TOL_ROW,
    cross,
    dot,
    finish,
    norm,
    safe_div0,
    take,
    zonotope_generators,
)
from ._slab3 import row_rank, slab_finish, slab_rows, with_section
from ._square3 import square_kernel
from ._zonotope3 import code_words, dedupe


def _left_inverse(Q):
    """``(Q^T Q)^-1 Q^T``, ``(3, N, B)``, for full-column-rank ``Q (N, 3, B)`` (closed form)."""
    K = jnp.stack([jnp.stack([jnp.sum(Q[:, a] * Q[:, c], 0) for c in range(3)]) for a in range(3)])  # (3,3,B)
    adj = jnp.stack([cross(K[(a + 1) % 3][None], K[(a + 2) % 3][None])[0] for a in range(3)], 1)  # cof^T
    det = jnp.sum(K[0] * adj[:, 0], 0)
    inv = adj * safe_div0(jnp.ones_like(det), det)[None, None]
    return jnp.stack([jnp.sum(inv[a][:, None] * jnp.moveaxis(Q, 1, 0), 0) for a in range(3)])


def _cross4(a, b, c):
    """Generalised cross product in R^4 over axis ``-2``: ``n . y = det[a, b, c, y]``."""

    def det3(r):
        i, j, k = [x for x in range(4) if x != r]
        return (
            a[..., i, :] * (b[..., j, :] * c[..., k, :] - b[..., k, :] * c[..., j, :])
            - b[..., i, :] * (a[..., j, :] * c[..., k, :] - a[..., k, :] * c[..., j, :])
            + c[..., i, :] * (a[..., j, :] * b[..., k, :] - a[..., k, :] * b[..., j, :])
        )

    return jnp.stack([(-1) ** (r + 3) * det3(r) for r in range(4)], -2)


@functools.cache
def _edge_tables(M):
    tris = list(itertools.combinations(range(M), 3))
    e_idx, r_idx = [], []
    for t in tris:
        e_idx.append(list(t))
        r_idx.append([min(x for x in t if x != e) for e in t])
    return (
        np.array(tris, np.int32).reshape(-1, 3),
        np.array(e_idx, np.int32).reshape(-1, 3),
        np.array(r_idx, np.int32).reshape(-1, 3),
    )


def _slice4_size(M):
    """Vertex slots of a hyperplane section of a zonotope of ``M`` generators in R^4: at most the
    zonotope's edges, ``M ((M - 1)(M - 2) + 2)``, and ``2F - 4`` with ``F <= 2 C(M, 3)`` facets."""
    return max(min(4 * math.comb(M, 3) - 4, M * ((M - 1) * (M - 2) + 2)), 2 * math.comb(M, 3), 2)


def _slice4_vertices(G, tc, p, beta):
    """Vertices of ``{x in Z : p . x = beta}``, ``Z = tc + sum_k [-1, 1] G_k`` in R^4.

    Args (batch-minor): G ``(M, 4, B)``, tc ``(4, B)``, p ``(4, B)`` (any length), beta ``(B,)``.

    Returns ``(x (K, 4, B), mask (K, B), count (B,))``.

    Algorithm: the section's vertices are where the hyperplane crosses Z's edges. An edge parallel
    to ``g_e`` maximises ``w . x`` for ``w`` generic in ``g_e^perp``; for every facet triple
    ``{e, r, o}`` (normal ``m``), each ``e`` in it, ``r`` the lower other index, the 8 edges next to
    the facet's ray ``sigma m`` in direction ``tau v + s_r w`` (``v = m x g_e x g_r``, ``w`` = ``g_r``
    orthogonal to ``g_e``) have signs given by the first nonzero of ``sigma m.g_k``,
    ``tau v.g_k``, ``s_r w.g_k`` (a lexicographic perturbation: genuine edges also when generators
    lie in a facet), the generators parallel to ``g_e`` being free. That is ``24 C(M, 3)``
    candidates (1344 for ``M = 8``); the crossing ``t`` solves ``p . x = beta`` along the edge.
    Duplicates (an edge seen from several facets, or a crossing at a vertex of Z) share a ternary
    code (each generator at -1, free, or +1) and are removed by sorting the codes.
    """
    M = G.shape[0]
    B = G.shape[-1]
    dt = G.dtype
    eps = jnp.finfo(dt).eps
    tau = TOL_DEP * eps
    K = _slice4_size(M)
    tris, e_idx, r_idx = _edge_tables(M)
    nt = len(tris)
    gn = norm(G)  # (M, B)
    nzg = gn > tau * jnp.max(gn, 0)
    m = _cross4(G[tris[:, 0]], G[tris[:, 1]], G[tris[:, 2]])  # (nt, 4, B)
    mn = norm(m)
    exist = (mn > 3 * tau * gn[tris[:, 0]] * gn[tris[:, 1]] * gn[tris[:, 2]]) & jnp.all(nzg[tris], 1)
    ge, gr = G[e_idx], G[r_idx]  # (nt, 3, 4, B)
    mm = jnp.broadcast_to(m[:, None], ge.shape)
    v = _cross4(mm, ge, gr)
    ghat = ge * safe_div0(jnp.ones_like(gn[e_idx]), gn[e_idx])[:, :, None]
    w = gr - dot(gr, ghat)[:, :, None] * ghat
    vn, wn = norm(v), norm(w)
    A0 = dot(m[:, None], G[None])  # (nt, M, B)
    A1 = dot(v[:, :, None], G[None, None])  # (nt, 3, M, B)
    A2 = dot(w[:, :, None], G[None, None])
    AL = dot(ge[:, :, None], G[None, None])  # alignment with g_e
    N0 = (jnp.abs(A0) > tau * mn[:, None] * gn[None]) & nzg[None]
    N1 = (jnp.abs(A1) > tau * vn[:, :, None] * gn[None, None]) & nzg[None, None]
    N2 = (jnp.abs(A2) > tau * wn[:, :, None] * gn[None, None]) & nzg[None, None]
    NA = (jnp.abs(AL) > tau * gn[e_idx][:, :, None] * gn[None, None]) & nzg[None, None]
    al = jnp.where(NA, jnp.where(AL > 0, 1, -1), 0).astype(dt)
    a = dot(p[None], G)  # (M, B): p . g_k
    babs = jnp.sum(jnp.abs(a), 0)
    rhs = beta - jnp.sum(p * tc, 0)

    def signs_of(A0, N0, A1, N1, A2, N2, sg, tu, sr):
        s = jnp.where(N2, sr * jnp.where(A2 > 0, 1, -1), 0)
        s = jnp.where(N1, tu * jnp.where(A1 > 0, 1, -1), s)
        return jnp.where(N0, sg * jnp.where(A0 > 0, 1, -1), s)

    def crossing(eps_k, free, al, a):  # reductions over k (axis -2)
        base = jnp.sum(eps_k.astype(dt) * a, -2)
        E = jnp.sum(jnp.where(free, al, 0) * a, -2)
        ok = jnp.abs(E) > tau * babs
        t = safe_div0(rhs - base, jnp.where(ok, E, 0))
        ttol = TOL_LOOSE * eps * safe_div0(jnp.abs(rhs) + babs, jnp.where(ok, jnp.abs(E), 0))
        return t, ok, ttol

    combos = (np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)]) * 2 - 1).astype(
        np.int32
    )  # sigma, tau, s_r
    sg, tu, sr = (combos[:, i].reshape(1, 1, 8, 1, 1) for i in range(3))
    X = lambda x: x[:, None, None]
    Y = lambda x: x[:, :, None]
    eps_k = signs_of(X(A0), X(N0), Y(A1), Y(N1), Y(A2), Y(N2), sg, tu, sr)  # (nt, 3, 8, M, B)
    free = ~X(N0) & ~Y(N1) & ~Y(N2) & nzg[None, None, None]
    t, ok, ttol = crossing(eps_k, free, Y(al), a[None, None, None])
    valid = exist[:, None, None] & ok & (jnp.abs(t) <= 1 + ttol)
    end = jnp.abs(t) >= 1 - ttol
    st = jnp.where(t > 0, 1, -1)
    digit = jnp.where(free, jnp.where(end[..., None, :], 1 + st[..., None, :] * Y(al).astype(jnp.int32), 1), 1 + eps_k)
    words = code_words(M, 3)
    pw = (3 ** np.arange(19)).astype(np.int32)
    codes = [
        jnp.sum(digit[..., w0 : w0 + n, :] * pw[:n][:, None], -2, dtype=jnp.int32).reshape(nt * 24, B)
        for w0, n in words
    ]
    idx, mask, count = dedupe(codes, valid.reshape(nt * 24, B), K)

    # Recompute the chosen crossings.
    tri = idx // 24
    e = (idx // 8) % 3
    c = idx % 8
    flat3 = lambda X_: take(X_.reshape((nt * 3,) + X_.shape[2:]), tri * 3 + e)
    sgk, tuk, srk = ((((c >> s) & 1) * 2 - 1)[:, None] for s in (2, 1, 0))
    A0k, N0k = take(A0, tri), take(N0, tri)
    A1k, N1k, A2k, N2k, alk = flat3(A1), flat3(N1), flat3(A2), flat3(N2), flat3(al)
    ek = signs_of(A0k, N0k, A1k, N1k, A2k, N2k, sgk, tuk, srk)  # (K, M, B)
    fk = ~N0k & ~N1k & ~N2k & nzg[None]
    tk, _, _ = crossing(ek, fk, alk, a[None])
    tk = jnp.clip(tk, -1, 1)
    coef = ek.astype(dt) + jnp.where(fk, alk, 0) * tk[:, None]
    x = tc[None] + jnp.sum(coef[:, :, None] * G[None], 1)  # (K, 4, B)
    x = jnp.where(mask[:, None], x, x[:1])
    return x, mask, count


def _slice4_kernel(Q, b, G, tc, gpu=False):
    """Case (c) with ``N = 4``, batch-minor: Q ``(4, 3, B)``, b ``(4, B)``, G ``(4, M, B)``."""
    M = G.shape[1]
    K = _slice4_size(M)
    R, lo, hi, exists = pullback_slabs(Q, b, G, tc)
    rows = slab_rows(R, lo, hi, exists)
    qn = norm(Q)
    exq = qn > TOL_ROW * jnp.finfo(Q.dtype).eps * jnp.max(qn, 0)
    rank = row_rank(Q * safe_div0(jnp.ones_like(qn), qn)[:, None], exq)
    p = _cross4(Q[:, 0][None], Q[:, 1][None], Q[:, 2][None])[0]  # (4, B) normal of range(Q)
    x, _, count = _slice4_vertices(jnp.moveaxis(G, 1, 0), tc, p, jnp.sum(p * b, 0))
    L = _left_inverse(Q)  # (3, 4, B)
    y = x - b[None]
    verts = jnp.stack([jnp.sum(L[a][None] * y, 1) for a in range(3)], 1)  # (K, 3, B)
    count = jnp.where(rank.mode3, count, 0)
    verts, count = with_section(rows, rank, verts, count, K)
    return slab_finish(rows, rank, verts, count, K)


def _halfspace_kernel(Q, b, G, tc, gpu=False):
    """Case (c), H-representation only (any N), batch-minor."""
    R, lo, hi, exists = pullback_slabs(Q, b, G, tc)
    rows = slab_rows(R, lo, hi, exists)
    B = Q.shape[-1]
    dt = Q.dtype
    normals = jnp.concatenate([rows.u, -rows.u], 0)
    offsets = jnp.concatenate([jnp.where(rows.ex, rows.h, jnp.inf), jnp.where(rows.ex, -rows.l, jnp.inf)], 0)
    fmask = jnp.concatenate([rows.ex, rows.ex], 0)
    empty = rows.bad
    return (
        jnp.zeros((0, 3, B), dt),
        jnp.zeros((0, B), bool),
        normals,
        offsets,
        fmask,
        empty,
        jnp.zeros(B, bool),
        jnp.zeros((3, 3, B), dt),
    )


MAX_HALFSPACE_PAIRS = 4096  # C(M, N - 1) facet pairs of Z beyond which the H-rep is refused


MAX_EDGE_CANDIDATES = 8192  # 24 C(M, 3): candidate edges for the N = 4 vertices inside jit


@functools.partial(jax.jit, static_argnums=(5,))
def _slice_jit(Q, b, lo, hi, A, vertices):
    Qm, bm, lom, him, Am = (jnp.moveaxis(x, 0, -1) for x in (Q, b, lo, hi, A))
    bad = any_nan(Qm, bm, Am, lom, him)
    G, tc = zonotope_generators(Am, lom, him)
    N = Q.shape[-2]
    if not vertices:
        kernel = _halfspace_kernel
    elif N == 3:
        kernel = square_kernel
    else:
        kernel = _slice4_kernel
    out = per_platform(kernel, (Qm, bm, G, tc))
    return finish(*out, bad)


def slice_polytope3(Q, b, lo, hi, A=None, *, vertices=True):
    """Case (c): ``{F : Q F + b in A box(lo, hi)}`` for a redundant arm with a general alignment.

    The slice of the zonotope ``Z`` (in R^N) by the 3-dimensional affine range of ``Q``. Its
    half-spaces are Z's facet pairs pulled back through ``Q``: for each ``(N - 1)``-subset of the
    ``M`` generators ``G = A diag((hi - lo)/2)``, the unit normal ``m`` of their span (generalised
    cross product, all minors by Laplace expansion) gives the slab
    ``|m . (Q F + b - tc)| <= sum_k |m . G_k|``, i.e. ``(Q^T m) . F`` between
    ``m . (tc - b) -+ h(m)``. A facet normal with ``Q^T m ~ 0`` is parallel to the slice: it empties
    the set when ``|m . (b - tc)| > h(m)`` and is otherwise absent (offset ``+inf``).

    Vertices (``vertices=True``): for ``N = 3`` as :func:`square_polytope3`; for ``N = 4`` (a slice
    of codimension 1) the points where the hyperplane ``range(Q) + b`` crosses Z's edges, found
    from the facet triples (``24 C(M, 3)`` candidate edges, sorted by their sign codes) and mapped
    back by ``(Q^T Q)^-1 Q^T``; at a singular ``Q`` the cross-section's vertices as in
    :func:`box_polytope3`. For ``N >= 5`` pass ``vertices=False`` (the H-representation, the
    inradius and ``empty``-by-a-parallel-facet only; ``K = 0``) and use
    :func:`slice_vertices_host` for the vertices.

    Args:
      Q: ``(..., N, 3)``; b: ``(..., N)``; lo, hi: ``(..., M)``.
      A: ``(..., N, M)`` of rank ``N``; ``None`` is ``I`` (then the set is :func:`box_polytope3`'s,
        from ``N`` facet pairs).
      vertices: whether to enumerate vertices (static).

    Returns:
      A :class:`Polytope3` with ``H = 2 C(M, N - 1)`` half-spaces and ``K`` vertex slots:
      ``M (M - 1) + 2`` for ``N = 3``; ``max(min(4 C(M, 3) - 4, M ((M-1)(M-2) + 2)), 2 C(M, 3))`` for
      ``N = 4`` (220 for ``M = 8``); 0 with ``vertices=False``. With ``vertices=False``,
      ``facet_mask`` marks the half-spaces that exist (touching is not tested) and ``empty`` only
      the parallel facets that fail (an infeasible set of half-spaces is not detected without
      vertices; the inradius is exact either way, 0 for an empty set).

    Raises:
      ValueError: ``N >= 5`` with ``vertices=True``; ``C(M, N - 1) > 4096`` half-space pairs; more
        than 8192 candidate edges for ``N = 4`` (``M > 13``); ``M < N`` or, for concrete ``A``,
        ``rank A < N`` (a flat torque set).

    Cost: ``sum_k k C(N, k) C(M, k)`` multiply-adds for the normals (2.2e5 for ``N = 7, M = 12``),
    ``C(M, N - 1) (M - N + 4) N`` more for the slabs; vertices for ``N = 4``: ``24 C(M, 3)`` candidates
    of ``O(M)`` work each, two sorts.
    """
    Q, b, A, lo, hi, N, M = check_slice_args(Q, b, lo, hi, A)
    pairs = math.comb(M, N - 1)
    if pairs > MAX_HALFSPACE_PAIRS:
        raise ValueError(
            f"A: N = {N}, M = {M} gives C(M, N-1) = {pairs} facet pairs of the torque zonotope, more than the "
            f"{MAX_HALFSPACE_PAIRS} this kernel builds inside jit; use slice_vertices_host (numpy, on the host) "
            "for this size, or group actuators"
        )
    if vertices and N >= 5:
        raise ValueError(
            f"Q: vertices inside jit are implemented for N <= 4 (a slice of codimension <= 1), got N = {N}; "
            "call slice_polytope3(..., vertices=False) for the half-spaces and inradius, and "
            "slice_vertices_host(...) for the vertices (numpy, on the host)"
        )
    if vertices and N == 4 and 24 * math.comb(M, 3) > MAX_EDGE_CANDIDATES:
        raise ValueError(
            f"A: N = 4 with M = {M} actuators gives {24 * math.comb(M, 3)} candidate edges, more than the "
            f"{MAX_EDGE_CANDIDATES} enumerated inside jit; use slice_vertices_host (numpy, on the host)"
        )
    return call_batched(
        _slice_jit, [("Q", Q), ("b", b), ("lo", lo), ("hi", hi), ("A", A)], [2, 1, 1, 1, 2], bool(vertices)
    )
