"""Zonotopes in R^3: case (d), the image ``c + Phi Z`` (the dynamic reading), and the vertices of case (a).

- :func:`zonotope3`: ``center + sum_k [-1, 1] g_k``, any ``M`` generators (zero, parallel and
  coplanar ones allowed). ``K = M (M - 1) + 2`` vertex slots, ``H = 2 (C(M, 2) + max(M, 3))``
  half-spaces.
- (d) :func:`image_polytope3`, any ``Phi (3, N)``: the zonotope ``c + Phi Z`` with generators
  ``Phi G``, as :func:`zonotope3`.

Zonotope vertices (:func:`zonotope_signs`, also used by case (a)): every vertex maximises
``w . x`` over an open cell of the arrangement of the planes ``g_k^perp``, and each cell touches a
ray ``+-g_i x g_j``. For each pair and each of 8 sign choices, the signs are those of a
lexicographically perturbed ``w = sigma m + d1 s_j (m x g_i) + d2 s_i g_i``: exactly the 4
corners of each facet in general position, and still genuine vertices (never points inside a
face) when generators are parallel or lie in a facet's plane, as bi-articular alignments make
them. Duplicates are removed by sorting the sign codes (a vertex's sign vector is unique;
:func:`dedupe`). Cost: ``24 C(M, 2) M`` multiply-adds and two sorts of ``8 C(M, 2) + 2M + 1``
integer codes.
"""

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from ._batch3 import any_nan, as_array, call_batched, float_dtype, per_platform
from ._polytope3_common import TOL_DEP, cross, dot, finish, norm, safe_div0, take, touching, zonotope_generators


@functools.cache
def _pair_tables(M):
    pairs = list(itertools.combinations(range(M), 2))
    return np.array([p[0] for p in pairs], np.int32).reshape(-1), np.array([p[1] for p in pairs], np.int32).reshape(-1)


def zonotope_size(M):
    """Vertices of a zonotope of ``M`` generators in R^3: ``M (M - 1) + 2`` in general position."""
    return M * (M - 1) + 2


def code_bits(k):
    return (np.int32(1) << np.asarray(k, np.int32)).astype(np.int32)


def code_words(M, base):
    """Digits per int32 word for codes in ``base`` (binary: 30, ternary: 19)."""
    per = 30 if base == 2 else 19
    return [(w, min(per, M - w)) for w in range(0, M, per)]


def dedupe(codes, valid, K):
    """Distinct valid candidates by their integer codes, first ``K`` of them (sorted by code).

    Args:
      codes: list of ``(C, B)`` int32 words; valid: ``(C, B)`` bool.

    Returns:
      ``(index (K, B) into the candidates, mask (K, B), count (B,))``.

    Two sorts along the candidate axis: by code (invalid ones last), then the first of each run of
    equal codes to the front (stable).
    """
    C = valid.shape[0]
    big = jnp.iinfo(jnp.int32).max
    keys = [jnp.where(valid, w, big) for w in codes]
    ids = jnp.broadcast_to(jnp.arange(C, dtype=jnp.int32)[:, None], valid.shape)
    out = jax.lax.sort(tuple(keys) + (ids,), dimension=0, num_keys=len(keys))
    skeys, sids = out[:-1], out[-1]
    same = None
    for w in skeys:
        eq = jnp.concatenate([jnp.zeros_like(w[:1], bool), w[1:] == w[:-1]], 0)
        same = eq if same is None else same & eq
    first = (skeys[0] != big) & ~same
    if len(skeys) > 1:
        first = first & ~jnp.all(jnp.stack([w == big for w in skeys]), 0)
    order = jax.lax.sort((jnp.where(first, 0, 1).astype(jnp.int32), sids), dimension=0, num_keys=1, is_stable=True)[1]
    count = jnp.sum(first, 0).astype(jnp.int32)
    if C < K:
        order = jnp.concatenate([order, jnp.broadcast_to(order[:1], (K - C,) + order.shape[1:])], 0)
    idx = order[:K]
    mask = jnp.arange(K, dtype=jnp.int32)[:, None] < count[None]
    return jnp.where(mask, idx, idx[:1]), mask, jnp.minimum(count, K)


def zonotope_signs(g):
    """Vertex sign vectors of the zonotope ``sum_k [-1, 1] g_k`` in R^3 (batch-minor ``g (M, 3, B)``).

    Returns ``(signs (K, M, B) int32 in {-1, 0, 1}, mask (K, B), count (B,))``, ``K = M (M - 1) + 2``:
    vertex ``k`` is ``sum_m signs[k, m] g_m``; zero generators get sign 0.

    Algorithm: every vertex maximises ``w . x`` for ``w`` in an open cell of the arrangement of the
    planes ``g_m^perp``, and every cell has a ray ``+-g_i x g_j`` on its boundary. For each pair
    ``(i, j)`` with ``m = g_i x g_j != 0`` (``C(M, 2)`` pairs) and each of the 8 choices
    ``(sigma, s_i, s_j)``, the cell entered from the ray ``sigma m`` is that of the lexicographic
    perturbation ``w = sigma m + d1 s_j (m x g_i) + d2 s_i g_i`` (``d1 >> d2 > 0`` infinitesimal):
    ``sign_k`` is the sign of the first nonzero of ``sigma m.g_k``, ``s_j (m x g_i).g_k``,
    ``s_i g_i.g_k``. In general position these are the 4 corners of each facet pair; with
    generators in a facet's plane (bi-articular alignments: ``g_3 = g_1 + g_2``) or parallel ones,
    they are still genuine vertices (the sectors next to line ``i`` in the facet's zonogon), never a
    point inside a face. The ``8 C(M, 2)`` candidates (plus ``2M + 1`` for generators of rank
    <= 1) are deduplicated by their sign codes (a vertex's sign vector is unique) with two sorts.
    """
    M = g.shape[0]
    B = g.shape[-1]
    dt = g.dtype
    eps = jnp.finfo(dt).eps
    K = zonotope_size(M)
    tau = TOL_DEP * eps
    gn = norm(g)  # (M, B)
    nzg = gn > tau * jnp.max(gn, 0)
    ia, ja = _pair_tables(M)
    npr = len(ia)
    words = code_words(M, 2)
    kidx = np.arange(M)

    def lex_signs(a0, n0, a1, n1, a2, n2, sigma, s1, s2):
        s = jnp.where(n2, s2 * jnp.where(a2 > 0, 1, -1), 0)
        s = jnp.where(n1, s1 * jnp.where(a1 > 0, 1, -1), s)
        return jnp.where(n0, sigma * jnp.where(a0 > 0, 1, -1), s).astype(jnp.int32)

    if npr:
        gi, gj = g[ia], g[ja]
        m = cross(gi, gj)  # (npr, 3, B)
        mn = norm(m)
        exist = (mn > tau * gn[ia] * gn[ja]) & nzg[ia] & nzg[ja]
        mg = cross(m, gi)
        A0 = dot(m[:, None], g[None])  # (npr, M, B)
        A1 = dot(mg[:, None], g[None])
        A2 = dot(gi[:, None], g[None])
        N0 = (jnp.abs(A0) > tau * mn[:, None] * gn[None]) & nzg[None]
        N1 = (jnp.abs(A1) > tau * mn[:, None] * gn[ia][:, None] * gn[None]) & nzg[None]
        N2 = (jnp.abs(A2) > tau * gn[ia][:, None] * gn[None]) & nzg[None]
        combos = (np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)]) * 2 - 1).astype(
            np.int32
        )  # sigma, s_i, s_j
        sig = combos[:, 0][None, :, None, None]
        si = combos[:, 1][None, :, None, None]
        sj = combos[:, 2][None, :, None, None]
        ex = lambda x: x[:, None]
        signs = lex_signs(ex(A0), ex(N0), ex(A1), ex(N1), ex(A2), ex(N2), sig, sj, si)  # (npr, 8, M, B)
        codes = [
            jnp.sum(
                jnp.where(signs[:, :, w0 : w0 + n] > 0, code_bits(kidx[w0 : w0 + n] - w0)[None, None, :, None], 0),
                2,
                dtype=jnp.int32,
            ).reshape(npr * 8, B)
            for w0, n in words
        ]
        valid = jnp.broadcast_to(exist[:, None], (npr, 8, B)).reshape(npr * 8, B)
        rank2 = jnp.any(exist, 0)
    else:
        codes, valid, rank2 = [jnp.zeros((0, B), jnp.int32) for _ in words], jnp.zeros((0, B), bool), jnp.zeros(B, bool)
    # Generators of rank <= 1: the segment's two ends, sigma sgn(g_i . g_k); rank 0: the centre.
    Gr = dot(g[:, None], g[None])  # (M, M, B)
    NG = (jnp.abs(Gr) > tau * gn[:, None] * gn[None]) & nzg[None] & nzg[:, None]
    s1 = jnp.where(NG, jnp.where(Gr > 0, 1, -1), 0).astype(jnp.int32)  # (M, M, B)
    s1 = jnp.stack([s1, -s1], 1).reshape(2 * M, M, B)
    codes1 = [
        jnp.sum(
            jnp.where(s1[:, w0 : w0 + n] > 0, code_bits(kidx[w0 : w0 + n] - w0)[None, :, None], 0), 1, dtype=jnp.int32
        )
        for w0, n in words
    ]
    valid1 = jnp.broadcast_to((~rank2 & nzg)[:, None], (M, 2, B)).reshape(2 * M, B)
    any_g = jnp.any(nzg, 0)
    codes = [jnp.concatenate([c, c1, jnp.zeros((1, B), jnp.int32)], 0) for c, c1 in zip(codes, codes1, strict=True)]
    valid = jnp.concatenate([valid, valid1, ~any_g[None]], 0)
    idx, mask, count = dedupe(codes, valid, K)

    # Recompute the chosen candidates' signs (cheaper than carrying all of them through the sorts).
    n8 = npr * 8
    out = jnp.zeros((K, M, B), jnp.int32)
    if npr:
        p = jnp.clip(idx // 8, 0, npr - 1)
        c = idx % 8
        sig_k = (((c >> 2) & 1) * 2 - 1)[:, None]
        si_k = (((c >> 1) & 1) * 2 - 1)[:, None]
        sj_k = ((c & 1) * 2 - 1)[:, None]
        pick = lambda X: take(X, p)
        sp = lex_signs(pick(A0), pick(N0), pick(A1), pick(N1), pick(A2), pick(N2), sig_k, sj_k, si_k)
        out = jnp.where((idx < n8)[:, None], sp, out)
    q = jnp.clip(idx - n8, 0, 2 * M - 1)
    out = jnp.where(((idx >= n8) & (idx < n8 + 2 * M))[:, None], take(s1, q), out)
    out = jnp.where(mask[:, None], out, out[:1])
    return out, mask, count


def _zono3_hrep(g, c):
    """Half-spaces of ``c + sum_k [-1, 1] g_k`` in R^3 (batch-minor ``g (M, 3, B)``, ``c (3, B)``).

    Returns ``(normals (H, 3, B), offsets (H, B), exists (H, B))``, ``H = 2 (C(M, 2) + max(M, 3))``:
    first the facet pairs ``+-m/|m|``, ``m = g_i x g_j`` (offset ``+-m.c + sum_k |m.g_k|``); then,
    only for a flat zonotope (generators of rank 2), the in-plane edge pairs ``n x g_i``, and for a
    segment (rank 1) or a point the perpendicular slabs of zero width, so that the H-representation
    is exact at every rank.
    """
    M = g.shape[0]
    dt = g.dtype
    eps = jnp.finfo(dt).eps
    tau = TOL_DEP * eps
    gn = norm(g)
    nzg = gn > tau * jnp.max(gn, 0)
    ia, ja = _pair_tables(M)
    E = max(M, 3)

    def slab(n, exists):  # n (h, 3, B) unit (or zero)
        hw = jnp.sum(jnp.abs(dot(n[:, None], g[None])), 1)
        mid = dot(n, c[None])
        return n, mid - hw, mid + hw, exists

    parts = []
    if len(ia):
        m = cross(g[ia], g[ja])
        mn = norm(m)
        exist = (mn > tau * gn[ia] * gn[ja]) & nzg[ia] & nzg[ja]
        mh = m * safe_div0(jnp.ones_like(mn), jnp.where(exist, mn, 0))[:, None]
        parts.append(slab(mh, exist))
        rank2 = jnp.any(exist, 0)
        T = dot(mh[:, None], g[None])  # (npr, M, B)
        flat = rank2 & ~jnp.any(jnp.abs(T) > tau * gn[None], (0, 1))
        nstar = take(mh, jnp.argmax(jnp.where(exist, mn, 0), 0)[None])[0]
    else:
        rank2 = flat = jnp.zeros(g.shape[-1], bool)
        nstar = jnp.zeros_like(c)
    # Flat: the in-plane edge normals n* x g_i.
    e = cross(jnp.broadcast_to(nstar[None], g.shape), g)
    en = norm(e)
    eh = e * safe_div0(jnp.ones_like(en), en)[:, None]
    e_ex = flat[None] & nzg & (en > tau * gn)
    # Rank <= 1: the segment's direction u and two perpendiculars; rank 0: the coordinate axes.
    u = take(g, jnp.argmax(gn, 0)[None])[0] * safe_div0(jnp.ones_like(gn[0]), jnp.max(gn, 0))
    anyg = jnp.any(nzg, 0)
    axis = jnp.where(jnp.abs(u[0]) < 0.6, 0, 1)
    ea = jnp.stack([jnp.where(axis == 0, 1, 0), jnp.where(axis == 1, 1, 0), jnp.zeros_like(axis)]).astype(dt)
    p1 = cross(u[None], ea[None])[0]
    p1 = p1 * safe_div0(jnp.ones_like(p1[0]), norm(p1[None])[0])
    p2 = cross(u[None], p1[None])[0]
    eye = jnp.eye(3, dtype=dt)[:, :, None]
    low = ~rank2
    trio = jnp.where(anyg, jnp.stack([u, p1, p2]), eye)  # (3, 3, B)
    extra = jnp.where(flat[None, None], eh, 0)
    extra_ex = e_ex
    if E > M:
        extra = jnp.concatenate([extra, jnp.zeros((E - M, 3, g.shape[-1]), dt)], 0)
        extra_ex = jnp.concatenate([extra_ex, jnp.zeros((E - M, g.shape[-1]), bool)], 0)
    extra = jnp.where(low[None, None], jnp.concatenate([trio, extra[3:]], 0), extra)
    extra_ex = jnp.where(
        low[None], jnp.concatenate([jnp.ones((3, g.shape[-1]), bool), extra_ex[3:] & False], 0), extra_ex
    )
    parts.append(slab(extra, extra_ex))
    n = jnp.concatenate([p[0] for p in parts], 0)
    lo = jnp.concatenate([p[1] for p in parts], 0)
    hi = jnp.concatenate([p[2] for p in parts], 0)
    ex = jnp.concatenate([p[3] for p in parts], 0)
    normals = jnp.concatenate([jnp.where(ex[:, None], n, 0), jnp.where(ex[:, None], -n, 0)], 0)
    offsets = jnp.concatenate([jnp.where(ex, hi, jnp.inf), jnp.where(ex, -lo, jnp.inf)], 0)
    return normals, offsets, jnp.concatenate([ex, ex], 0)


def _zono3_polytope(g, c, gpu=False):
    """``c + sum_k [-1, 1] g_k`` in R^3 (batch-minor): the fields of a :class:`Polytope3`."""
    signs, mask, _ = zonotope_signs(g)
    verts = c[None] + jnp.sum(signs[:, :, None].astype(g.dtype) * g[None], 1)  # (K, 3, B)
    normals, offsets, exists = _zono3_hrep(g, c)
    verts, mask = jax.lax.optimization_barrier((verts, mask))
    fmask = exists & touching(normals, offsets, verts, mask)
    B = g.shape[-1]
    false = jnp.zeros(B, bool)
    return verts, mask, normals, offsets, fmask, false, false, jnp.zeros((3, 3, B), g.dtype)


@jax.jit
def _zonotope_jit(center, generators):
    c, g = jnp.moveaxis(center, 0, -1), jnp.moveaxis(generators, 0, -1)  # (3, B), (3, M, B)
    bad = any_nan(c, g)
    g = jnp.moveaxis(g, 1, 0)  # (M, 3, B)
    out = per_platform(_zono3_polytope, (g, c))
    return finish(*out, bad)


def zonotope3(center, generators):
    """A zonotope ``center + sum_k [-1, 1] generators[:, k]`` in R^3.

    Args:
      center: ``(..., 3)``.
      generators: ``(..., 3, M)``, one generator per column (any ``M >= 1``; zero, parallel and
        coplanar generators allowed).

    Returns:
      A :class:`Polytope3` with ``K = M (M - 1) + 2`` vertex slots (the count in general position;
      fewer are masked in otherwise) and ``H = 2 (C(M, 2) + max(M, 3))`` half-spaces: the facet pairs
      ``+-(g_i x g_j)/|g_i x g_j|`` (absent where the pair is dependent), then the extra pairs that a
      flat, segment or point zonotope needs (absent otherwise). Never empty or unbounded.

    Cost: ``C(M, 2)`` cross products, ``24 C(M, 2) M`` multiply-adds for the candidates' signs, two
    sorts of ``8 C(M, 2) + 2M + 1`` integer codes, ``3 K M`` multiply-adds for the vertices.
    """
    dtype = float_dtype(center, generators)
    center = as_array("center", center, dtype, (3,))
    generators = as_array("generators", generators, dtype, (3, None))
    if generators.shape[-1] < 1:
        raise ValueError(f"generators: expected shape (..., 3, M) with M >= 1, got {tuple(generators.shape)}")
    return call_batched(_zonotope_jit, [("center", center), ("generators", generators)], [1, 2])


@jax.jit
def _image_jit(Phi, c, lo, hi, A):
    Pm, cm, lom, him, Am = (jnp.moveaxis(x, 0, -1) for x in (Phi, c, lo, hi, A))
    bad = any_nan(Pm, cm, lom, him, Am)
    G, tc = zonotope_generators(Am, lom, him)  # (N, M, B), (N, B)
    g = jnp.moveaxis(dot(Pm[:, :, None], G[None], axis=1), 1, 0)  # (M, 3, B): Phi G
    centre = cm + dot(Pm, tc[None], axis=1)
    out = per_platform(_zono3_polytope, (g, centre))
    return finish(*out, bad)


def image_polytope3(Phi, c, lo, hi, A=None):
    """Case (d), the dynamic reading: the image ``{Phi tau + c : tau in A box(lo, hi)}`` in R^3.

    A zonotope with centre ``Phi A (lo + hi)/2 + c`` and generators ``Phi A diag((hi - lo)/2)``;
    see :func:`zonotope3` for the fields, counts and cost (``M`` = actuators).

    Args:
      Phi: ``(..., 3, N)`` the map from joint torques to task forces (or accelerations).
      c: ``(..., 3)`` the offset (``phi0 - Phi h`` in MATH.md's notation).
      lo, hi: ``(..., M)`` actuator limits.
      A: ``(..., N, M)`` the alignment; ``None`` for box actuation (``M = N``, ``A = I``).
    """
    dtype = float_dtype(Phi, c, lo, hi, A)
    Phi = as_array("Phi", Phi, dtype, (3, None))
    N = Phi.shape[-1]
    c = as_array("c", c, dtype, (3,))
    A = jnp.eye(N, dtype=dtype) if A is None else as_array("A", A, dtype, (N, None))
    M = A.shape[-1]
    lo = as_array("lo", lo, dtype, (M,))
    hi = as_array("hi", hi, dtype, (M,))
    return call_batched(_image_jit, [("Phi", Phi), ("c", c), ("lo", lo), ("hi", hi), ("A", A)], [2, 1, 1, 1, 2])
