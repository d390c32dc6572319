"""Shared pieces of the exact 3-D polytope kernels (:mod:`._polytope3`): the result type, the
cut-offs, batch-minor arithmetic, vertex packing, and the two measures on any result.

A :class:`Polytope3` is exactly ``{F : normals . F <= offsets}``, with padded vertices and a
mask. Every kernel returns one, and :func:`inradius` / :func:`support` work on all of them.

Degenerate input (every kernel):

- dependent generators give no facet (normal 0, offset ``+inf``, ``facet_mask`` False);
- a slab of zero width (``lo_i = hi_i``) gives a flat set, vertices counted once;
- a row of ``Q`` that is (round-off) zero, or a facet normal with ``Q^T m ~ 0`` (parallel to the
  slice), is the constant constraint it is: the set is ``empty`` if it fails, else it is absent;
- a singular ``Q`` (the held end point at a singular posture) makes the set a prism, unbounded
  along ``null(Q)``: facets keep finite offsets, ``unbounded`` is True, ``lineality`` is the
  projector onto the unbounded directions, the vertices are those of the cross-section
  ``z . F = 0`` (through the origin, orthogonal to the null direction; a segment for rank 1), and
  :func:`support` is ``+inf`` along directions with a null component and exact otherwise;
- an empty set has no vertices, :func:`inradius` 0 and :func:`support` ``-inf``.

Cut-offs are multiples of the dtype's epsilon times the round-off scale of each comparison.
Valid input never gives NaN; NaN input gives NaN vertices, normals, offsets, inradius and
support (and False masks and flags) at that posture. float32 and float64 are preserved.

Internally every array is batch-minor, ``(static axes..., B)``, the flattened batch last (see
:mod:`._batch3`): :func:`dot`, :func:`cross` and :func:`norm` act on a small coordinate axis
``-2``, and :func:`take` gathers whole posture vectors.

Differentiable: ``jax.grad`` of :func:`inradius`, :func:`support` and the offsets with respect to
``Q``, ``b``, ``lo``, ``hi`` (and ``A``, ``Phi``, ``c``) is finite and exact wherever the value is
smooth; vertex enumeration picks are discrete, and the gradient flows through the chosen
vertices and the nearest facet (a subgradient at ties).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import _linalg as la

# Cut-offs, in units of the dtype's machine epsilon (STYLE.md: "Cut-offs scale with dtype").
TOL = 8.0  # feasibility of a candidate vertex, per unit of its round-off scale
TOL_ACT = 1.0  # a plane through a candidate vertex (tighter: a duplicate defers only to its twin)
TOL_DEP = 64.0  # |det| of three unit normals below this many eps: dependent (no vertex)
TOL_SWAP = 1024.0  # |det| above this: a well-conditioned triple that a duplicate may defer to
TOL_ROW = 64.0  # a row shorter than this many eps times the longest is parallel to the set
TOL_LOOSE = 64.0  # other comparisons: zero widths, touching planes, crossings, segment ends


def safe_div0(a, b):
    """``a / b`` where ``b != 0``, else 0, with finite gradients (:func:`~._linalg.safe_div`)."""
    return la.safe_div(a, b, 0)


def dot(a, b, axis=-2):
    """Sum of ``a * b`` over a small coordinate axis (one fused multiply-reduce)."""
    return jnp.sum(a * b, axis)


def cross(a, b):
    """Cross product over axis ``-2`` (coordinates), batch-minor: ``(..., 3, B)``."""
    a0, a1, a2 = a[..., 0, :], a[..., 1, :], a[..., 2, :]
    b0, b1, b2 = b[..., 0, :], b[..., 1, :], b[..., 2, :]
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -2)


def norm(a):
    return la.safe_sqrt(dot(a, a))


class Polytope3(NamedTuple):
    """A convex polytope in R^3 at each posture; leading axes ``...`` are the batch.

    The set is ``{F : normals @ F <= offsets}`` (exactly, for every case of this module), and, when
    ``unbounded`` is False and ``empty`` is False, the convex hull of the masked ``vertices``.

    Attributes:
      vertices: ``(..., K, 3)``. Slots with ``vertex_mask`` False repeat vertex 0 (zeros when there
        is none), so the array always holds points of the set. For an unbounded set (a singular
        map) they are the vertices of its cross-section through the origin perpendicular to the
        directions along which it is unbounded (see ``lineality``).
      vertex_mask: ``(..., K)`` bool, True for the distinct vertices; they come first.
      normals: ``(..., H, 3)`` unit outward normals; zero for a half-space that does not exist.
      offsets: ``(..., H)``; ``+inf`` where the half-space does not exist.
      facet_mask: ``(..., H)`` bool, True where the half-space's plane touches the set (a
        supporting plane). Redundant half-spaces keep finite offsets and are False here.
      empty: ``(...)`` bool, no point satisfies the constraints (vertices, masks all False).
      unbounded: ``(...)`` bool, the set is non-empty and contains a line.
      lineality: ``(..., 3, 3)``, the orthogonal projector onto the directions along which the set
        is unbounded (zero for a bounded set).
    """

    vertices: jnp.ndarray
    vertex_mask: jnp.ndarray
    normals: jnp.ndarray
    offsets: jnp.ndarray
    facet_mask: jnp.ndarray
    empty: jnp.ndarray
    unbounded: jnp.ndarray
    lineality: jnp.ndarray


def finish(vertices, vmask, normals, offsets, fmask, empty, unbounded, lineality, bad):
    """Poison NaN postures and move the batch back in front: the fields of a :class:`Polytope3`."""
    nan = jnp.asarray(jnp.nan, vertices.dtype)
    vertices = jnp.where(bad, nan, vertices)
    normals = jnp.where(bad, nan, normals)
    offsets = jnp.where(bad, nan, offsets)
    lineality = jnp.where(bad, nan, lineality)
    vmask, fmask = vmask & ~bad, fmask & ~bad
    empty, unbounded = empty & ~bad, unbounded & ~bad
    out = [vertices, vmask, normals, offsets, fmask, empty, unbounded, lineality]
    return tuple(jnp.moveaxis(x, -1, 0) for x in out)


def touching(normals, offsets, vertices, vmask):
    """``(H, B)``: which planes ``normals . F = offsets`` some masked vertex lies on."""
    eps = jnp.finfo(vertices.dtype).eps
    nv = dot(normals[:, None], vertices[None])  # (H, K, B)
    best = jnp.max(jnp.where(vmask[None], nv, -jnp.inf), 1)
    size = jnp.max(jnp.where(vmask, jnp.max(jnp.abs(vertices), 1), 0), 0)
    fin = jnp.isfinite(offsets)
    gap = jnp.where(fin, offsets, 0) - best
    return fin & (gap <= TOL_LOOSE * 16 * eps * (jnp.abs(jnp.where(fin, offsets, 0)) + size))


# _NTH_BIT[8 c + r]: the index of the r-th set bit of the byte c (0 where there is none).
_NTH_BIT = np.array(
    [([j for j in range(8) if c >> j & 1] + [0] * 8)[r] for c in range(256) for r in range(8)], np.int32
)


def compact(code, K):
    """Slots for the kept candidates of groups of up to 8, in group order.

    Args:
      code: ``(G, B)`` int32; bit ``c`` set where candidate ``c`` of the group is kept.
      K: the number of slots.

    Returns:
      ``(group (K, B), combo (K, B), valid (K, B), count (B,))``: slot ``k`` holds candidate
      ``combo`` of ``group`` when ``valid``. Cost: ``K G`` comparisons per posture (no sort and
      no scan over the candidates).
    """
    G = code.shape[0]
    # A barrier: the candidates' tests are computed once, not fused into every consumer below.
    code = jax.lax.optimization_barrier(code)
    cnt = jax.lax.population_count(code)
    incl = jnp.cumsum(cnt, 0, dtype=jnp.int32)
    off = incl - cnt  # exclusive prefix sum over the groups
    run = incl[-1]
    ks = jnp.arange(K, dtype=jnp.int32)[:, None, None]
    sel = (off[None] <= ks) & (ks < (off + cnt)[None])  # (K, G, B)
    gid = jnp.arange(G, dtype=jnp.int32)[None, :, None]
    group = jnp.sum(jnp.where(sel, gid, 0), 1, dtype=jnp.int32)
    rank = ks[:, 0] - jnp.sum(jnp.where(sel, off[None], 0), 1, dtype=jnp.int32)
    ck = jnp.sum(jnp.where(sel, code[None], 0), 1, dtype=jnp.int32)
    combo = jnp.asarray(_NTH_BIT)[jnp.clip(ck * 8 + rank, 0, 2047)]  # the rank-th set bit of ck
    return group, combo, ks[:, 0] < run[None], run


def take(x, idx):
    """``x[idx[k, b], ..., b]``: gather along axis 0 of a batch-minor array, ``idx (K, B)``."""
    full = idx.reshape(idx.shape[:1] + (1,) * (x.ndim - 2) + idx.shape[1:])
    return jnp.take_along_axis(x, jnp.broadcast_to(full, idx.shape[:1] + x.shape[1:]), 0)


def zonotope_generators(A, lo, hi):
    """``(G (N, M, B), tc (N, B))`` of ``Z = A box(lo, hi)`` (batch-minor; ``A = None`` is ``I``)."""
    half = 0.5 * (hi - lo)
    mid = 0.5 * (hi + lo)
    if A is None:
        N = lo.shape[0]
        eye = jnp.eye(N, dtype=lo.dtype)[:, :, None]
        return eye * half[None], mid
    return A * half[None], dot(A, mid[None], axis=1)


@jax.jit
def _inradius_jit(normals, offsets, point, empty):
    d = offsets - jnp.sum(jnp.where(normals == 0, 0, normals * point[..., None, :]), -1)
    r = jnp.maximum(jnp.min(d, -1), 0)
    return jnp.where(empty, jnp.zeros_like(r), r)


def inradius(poly, point):
    """Distance from ``point`` to the boundary of the set, 0 if ``point`` is outside or the set empty.

    ``max(0, min_k (offsets_k - normals_k . point))``: exact for any H-representation of a convex
    set (a redundant half-space is never nearer than the boundary). ``+inf`` for the whole space.

    Args:
      poly: a :class:`Polytope3`, batch ``...``.
      point: ``(..., 3)``, broadcast against the batch.

    Returns:
      ``(...)``. Differentiable: the gradient flows through the nearest facet's offset and normal.
    """
    point = jnp.asarray(point, poly.offsets.dtype)
    if point.shape[-1:] != (3,):
        raise ValueError(f"point: expected shape (..., 3), got {tuple(point.shape)}")
    return _inradius_jit(poly.normals, poly.offsets, point, poly.empty)


@jax.jit
def _support_jit(vertices, vmask, lineality, empty, direction):
    dv = jnp.sum(vertices * direction[..., None, :], -1)
    best = jnp.max(jnp.where(vmask, dv, -jnp.inf), -1)
    eps = jnp.finfo(vertices.dtype).eps
    ld = jnp.sum(lineality * direction[..., None, :], -1)
    dn = jnp.sqrt(jnp.sum(direction * direction, -1))
    along = jnp.sqrt(jnp.sum(ld * ld, -1)) > TOL_LOOSE * eps * dn
    inf = jnp.asarray(jnp.inf, vertices.dtype)
    best = jnp.where(along, inf, best)
    best = jnp.where(empty, -inf, best)
    # NaN input: the vertices are NaN and no vertex is masked; say so rather than -inf.
    return jnp.where(jnp.any(jnp.isnan(vertices), (-1, -2)) | jnp.any(jnp.isnan(direction), -1), jnp.nan, best)


def support(poly, direction):
    """Support function ``h(d) = max_{F in set} d . F`` along ``direction``.

    The maximum over the masked vertices; ``+inf`` where the set is unbounded along ``d`` (``d`` has
    a component in ``lineality``'s range), ``-inf`` for an empty set.

    Args:
      poly: a :class:`Polytope3`, batch ``...``.
      direction: ``(..., 3)`` (need not be unit), broadcast against the batch.

    Returns:
      ``(...)``. Differentiable: through the maximising vertex (a subgradient at ties).
    """
    if poly.vertices.shape[-2] == 0:
        raise ValueError(
            "poly: the support needs vertices, and this polytope has none (slice_polytope3(..., vertices=False)); "
            "use slice_vertices_host for N >= 5"
        )
    direction = jnp.asarray(direction, poly.vertices.dtype)
    if direction.shape[-1:] != (3,):
        raise ValueError(f"direction: expected shape (..., 3), got {tuple(direction.shape)}")
    return _support_jit(poly.vertices, poly.vertex_mask, poly.lineality, poly.empty, direction)
