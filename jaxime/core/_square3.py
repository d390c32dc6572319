"""Case (a): ``{F : Q F + b in A box(lo, hi)}`` for a square map (``N = 3``), any alignment.

:func:`square_polytope3`: ``Q^-1 (Z - b)``. Vertices: Z's vertex sign vectors
(:func:`~._zonotope3.zonotope_signs`) mapped by ``Q^-1``; half-spaces: Z's facet pairs
``m = G_i x G_j`` pulled back, ``(Q^T m) . F <= h(m) + m . (tc - b)`` (:mod:`._facets3`).
``K = M (M - 1) + 2``, ``H = 2 C(M, 2)``; ``M = 3``: 8 vertices, 6 facets. A singular ``Q``
gives the prism and its cross-section (:mod:`._slab3`).
"""

import jax
import jax.numpy as jnp

from ._batch3 import any_nan, call_batched, per_platform
from ._facets3 import check_slice_args, pullback_slabs
from ._polytope3_common import TOL_ROW, cross, finish, norm, safe_div0, zonotope_generators
from ._slab3 import row_rank, slab_finish, slab_rows, with_section
from ._zonotope3 import zonotope_signs, zonotope_size


def square_kernel(Q, b, G, tc, gpu=False):
    """Case (a), batch-minor: Q ``(3, 3, B)``, b ``(3, B)``, G ``(3, M, B)``, tc ``(3, B)``."""
    M = G.shape[1]
    K = zonotope_size(M)
    R, lo, hi, exists = pullback_slabs(Q, b, G, tc)
    rows = slab_rows(R, lo, hi, exists)
    qn = norm(Q)
    exq = qn > TOL_ROW * jnp.finfo(Q.dtype).eps * jnp.max(qn, 0)
    rank = row_rank(Q * safe_div0(jnp.ones_like(qn), qn)[:, None], exq)
    signs, mask, count = zonotope_signs(jnp.moveaxis(G, 1, 0))
    x = tc[None] + jnp.sum(signs[:, None].astype(G.dtype) * G[None], 2)  # (K, 3, B) torques
    # F = Q^-1 (x - b): the columns of Q^-1 are (r_{a+1} x r_{a+2}) / det for rows r_a of Q.
    cols = jnp.stack([cross(Q[(a + 1) % 3][None], Q[(a + 2) % 3][None])[0] for a in range(3)])  # (3, 3, B)
    det = jnp.sum(Q[0] * cols[0], 0)
    inv_det = safe_div0(jnp.ones_like(det), jnp.where(rank.mode3, det, 0))
    y = x - b[None]
    verts = sum(y[:, a][:, None] * cols[a][None] for a in range(3)) * inv_det
    verts = jnp.where(mask[:, None], verts, verts[:1])
    verts, count = with_section(rows, rank, verts, count, K)
    return slab_finish(rows, rank, verts, count, K)


@jax.jit
def _square_jit(Q, b, lo, hi, A):
    Qm, bm, lom, him, Am = (jnp.moveaxis(x, 0, -1) for x in (Q, b, lo, hi, A))
    bad = any_nan(Qm, bm, Am, lom, him)
    G, tc = zonotope_generators(Am, lom, him)
    out = per_platform(square_kernel, (Qm, bm, G, tc))
    return finish(*out, bad)


def square_polytope3(Q, b, lo, hi, A=None):
    """Case (a): ``{F : Q F + b in A box(lo, hi)}`` for a square map (``N = 3``).

    For invertible ``Q`` the zonotope ``Q^-1 (Z - b)``. Its vertices are those of ``Z`` (sign vectors
    from :func:`zonotope3`'s enumeration on ``G = A diag((hi - lo)/2)``) mapped by ``Q^-1``; its
    half-spaces are Z's facet pairs pulled back, ``(Q^T m) . F <= h(m) + m . (tc - b)`` with
    ``m = G_i x G_j`` (for invertible ``Q`` the same planes as the generators ``Q^-1 G`` give, but
    also exact at a singular ``Q``).

    A singular ``Q`` (the held end point at a singular posture) makes the set unbounded along the
    null direction ``z`` of ``Q``: every existing facet keeps a finite offset, ``unbounded`` is set,
    ``lineality`` is ``z z^T``, and the vertices are those of the cross-section ``z . F = 0``
    (pairs of pulled-back slabs with that plane).

    Args:
      Q: ``(..., 3, 3)``; b: ``(..., 3)``; lo, hi: ``(..., M)``; A: ``(..., 3, M)`` (``None``: ``I``).

    Returns:
      A :class:`Polytope3`, ``K = M (M - 1) + 2`` vertex slots, ``H = 2 C(M, 2)`` half-spaces
      (absent where ``G_i x G_j = 0``).

    Cost: as :func:`zonotope3` for the vertices (``M`` generators); ``C(M, 2)`` half-space pairs.
    """
    Q, b, A, lo, hi, N, _ = check_slice_args(Q, b, lo, hi, A)
    if N != 3:
        raise ValueError(
            f"Q: square_polytope3 needs a square map (N = 3), got shape {tuple(Q.shape)}; use slice_polytope3 for N > 3"
        )
    return call_batched(_square_jit, [("Q", Q), ("b", b), ("lo", lo), ("hi", hi), ("A", A)], [2, 1, 1, 1, 2])
