"""The facets of a zonotope in R^N pulled back through ``Q``: the H-representation of cases (a) and (c).

``{F : Q F + b in Z}``, ``Z = tc + sum_k [-1, 1] G_k`` (``G = A diag((hi - lo)/2)``,
``tc = A (lo + hi)/2``), is the intersection of the slabs ``|m . (Q F + b - tc)| <= sum_k |m . G_k|``
over Z's facet normals ``m``: the generalised cross products of all ``(N - 1)``-subsets of
generators, built from all minors by Laplace expansion (:func:`pullback_slabs`). That is
``C(M, N - 1)`` slabs (``H = 2 C(M, N - 1)`` half-spaces) for ``sum_k k C(N, k) C(M, k)``
multiply-adds (2.2e5 for ``N = 7, M = 12``). :func:`check_slice_args` checks the arguments of
both cases and refuses a flat torque set (``M < N`` or, for a concrete alignment, rank below ``N``).
"""

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np

from . import _linalg as la
from ._batch3 import as_array, float_dtype
from ._polytope3_common import TOL_DEP, safe_div0


@functools.cache
def _minor_plan(N, M):
    """Static plan for all ``k x k`` minors of an ``N x M`` matrix, ``k = 1 .. N - 1``, by Laplace
    expansion along the last column: ``minor(R, C) = sum_p (-1)^(p + k - 1) G[R_p, C_-1]
    minor(R - R_p, C[:-1])``. Level ``k`` holds all row subsets times the column subsets that
    are prefixes of an ``(N - 1)``-subset."""
    levels = []
    prev_rows = prev_cols = None
    for k in range(1, N):
        rows = list(itertools.combinations(range(N), k))
        cols = [c for c in itertools.combinations(range(M), k) if c[-1] <= M - (N - 1 - k) - 1]
        if k == 1:
            levels.append({"rows": rows, "cols": cols})
        else:
            rid = {r: n for n, r in enumerate(prev_rows)}
            cid = {c: n for n, c in enumerate(prev_cols)}
            terms = []
            for p in range(k):
                terms.append(
                    {
                        "row": np.array([r[p] for r in rows], np.int32),
                        "rsub": np.array([rid[r[:p] + r[p + 1 :]] for r in rows], np.int32),
                        "sign": (-1) ** (p + k - 1),
                    }
                )
            levels.append(
                {
                    "rows": rows,
                    "cols": cols,
                    "last": np.array([c[-1] for c in cols], np.int32),
                    "csub": np.array([cid[c[:-1]] for c in cols], np.int32),
                    "terms": terms,
                }
            )
        prev_rows, prev_cols = rows, cols
    return levels


def _facet_normals(G):
    """Normals of the facets of ``Z = sum_k [-1, 1] G_k`` in R^N (batch-minor ``G (N, M, B)``).

    Returns ``(m (T, N, B), subsets (T, N - 1) static)``, one per ``(N - 1)``-subset of generators:
    the generalised cross product ``m . y = det[G_subset, y]`` (cofactors), zero where the subset is
    dependent. All ``k x k`` minors are built level by level from the ``(k - 1)``-minors (exact
    polynomials, so gradients are smooth and dependent subsets give exact zeros); the cost is
    ``sum_k k C(N, k) C(M, k)`` multiply-adds, 2.2e5 for ``N = 7, M = 12``.
    """
    N, M = G.shape[0], G.shape[1]
    plan = _minor_plan(N, M)
    minors = G[:, np.array([c[0] for c in plan[0]["cols"]], np.int32)]  # (N, C1, B)
    for lev in plan[1:]:
        col = G[:, lev["last"]]  # (N, Ck, B)
        out = 0
        for t in lev["terms"]:
            out = out + t["sign"] * col[t["row"]] * minors[t["rsub"]][:, lev["csub"]]
        minors = out  # (C(N, k), Ck, B)
    top = plan[-1]
    # rows of the last level are the (N-1)-subsets of rows: "all but row r" is index N - 1 - r
    rows = top["rows"]
    m = []
    for r in range(N):
        idx = rows.index(tuple(i for i in range(N) if i != r))
        m.append(((-1) ** (r + N - 1)) * minors[idx])
    m = jnp.stack(m, 1)  # (T, N, B)
    return m, np.array(top["cols"], np.int32).reshape(-1, N - 1)


def pullback_slabs(Q, b, G, tc):
    """``{F : Q F + b in Z}`` as slabs: Z's facet pairs pulled back through ``Q``.

    Args (batch-minor): Q ``(N, 3, B)``, b ``(N, B)``, G ``(N, M, B)``, tc ``(N, B)``.

    Returns ``(R (T, 3, B), lo (T, B), hi (T, B), exists (T, B))`` with, per ``(N - 1)``-subset,
    unit ``m``, ``R = Q^T m``, ``lo, hi = m . (tc - b) -+ sum_{k not in subset} |m . G_k|``.
    """
    N, M = G.shape[0], G.shape[1]
    dt = G.dtype
    eps = jnp.finfo(dt).eps
    # Scale G to unit size first: the minors are products of N - 1 entries.
    gmax = jnp.max(jnp.abs(G), (0, 1))
    Gs = G * safe_div0(jnp.ones_like(gmax), gmax)[None, None]
    m, subsets = _facet_normals(Gs)
    mn = la.safe_sqrt(jnp.sum(m * m, 1))
    gn = la.safe_sqrt(jnp.sum(Gs * Gs, 0))  # (M, B)
    bound = jnp.prod(gn[subsets], 1) if subsets.shape[1] else jnp.ones_like(mn)  # Hadamard
    exists = mn > TOL_DEP * eps * (N - 1) * bound
    mh = m * safe_div0(jnp.ones_like(mn), jnp.where(exists, mn, 0))[:, None]
    rest = np.array([[k for k in range(M) if k not in s] for s in subsets], np.int32).reshape(len(subsets), M - N + 1)
    hw = 0
    for j in range(rest.shape[1]):
        hw = hw + jnp.abs(jnp.sum(mh * G[:, rest[:, j]].swapaxes(0, 1), 1))
    mid = jnp.sum(mh * (tc - b)[None], 1)
    R = jnp.stack([jnp.sum(mh * Q[:, a][None], 1) for a in range(3)], 1)  # (T, 3, B)
    return R, mid - hw, mid + hw, exists


def check_slice_args(Q, b, lo, hi, A):
    dtype = float_dtype(Q, b, A, lo, hi)
    Q = as_array("Q", Q, dtype, (None, 3))
    N = Q.shape[-2]
    if N < 3:
        raise ValueError(f"Q: expected N >= 3 rows (joints), got shape {tuple(Q.shape)}")
    b = as_array("b", b, dtype, (N,))
    A = jnp.eye(N, dtype=dtype) if A is None else as_array("A", A, dtype, (N, None))
    M = A.shape[-1]
    if M < N:
        raise ValueError(
            f"A: shape {tuple(A.shape)} has M = {M} < N = {N} actuators, so the torque set A box(lo, hi) "
            f"is flat in R^{N}; "
            "the slice needs a full-dimensional zonotope (rank A = N)"
        )
    lo = as_array("lo", lo, dtype, (M,))
    hi = as_array("hi", hi, dtype, (M,))
    _check_rank(A)
    return Q, b, A, lo, hi, N, M


def _check_rank(A):
    """A flat torque set (rank A < N) has facets that no (N-1)-subset of generators gives."""
    try:
        An = np.asarray(A)
    except (TypeError, jax.errors.TracerArrayConversionError, jax.errors.ConcretizationTypeError):  # a tracer
        return
    An = An.reshape((-1,) + An.shape[-2:])
    N = An.shape[-2]
    ranks = [np.linalg.matrix_rank(a) for a in An[: min(len(An), 64)]]
    if min(ranks) < N:
        raise ValueError(
            f"A: the alignment has rank {min(ranks)} < N = {N}, so the torque set A box(lo, hi) is flat; "
            "the facets of a flat zonotope are not (N-1)-subsets of its generators. Give an alignment of full row rank"
        )
