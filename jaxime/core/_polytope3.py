"""Exact 3-D polytopes on bare arrays: batched, jit-compiled, differentiable kernels (the index).

The force set of an arm in a 3-D task space is ``{F : Q F + b in Z}`` (MATH.md, "Corrected:
redundant arms"), with ``Z = A box(lo, hi)`` the joint-torque zonotope (``Q: (N, 3)``,
``A: (N, M)``; centre ``tc = A (lo + hi)/2``, generators ``G = A diag((hi - lo)/2)``); the
dynamic reading is the image ``Phi Z + c`` (MATH.md, "Two readings"). These kernels compute both
exactly, as a :class:`Polytope3`: padded vertices with a mask, unit facet normals and offsets
(``{F : normals . F <= offsets}``), flags, and :func:`inradius` / :func:`support` on top. The
public measures (:func:`~jaxime.force_polytope_from_dynamics` with ``m = 3``) are built on them.

Cases (``K`` vertex slots, ``H`` half-spaces; the counts are for general position), one module
each, whose docstring gives the algorithm and its cost:

- (a) :func:`square_polytope3` (:mod:`._square3`), ``N = 3``, any ``A``: ``Q^-1 (Z - b)``.
  ``K = M (M - 1) + 2``, ``H = 2 C(M, 2)``; ``M = 3``: 8 vertices, 6 facets.
- (b) :func:`box_polytope3` (:mod:`._box3`), ``A = I``, any ``N``: ``lo <= Q F + b <= hi``.
  ``K = 4N - 4``, ``H = 2N``; ``N = 7``: 280 candidate corners, at most 24 vertices, 14 half-spaces.
- (c) :func:`slice_polytope3` (:mod:`._slice3`), general ``A``: the slice of Z by
  ``range(Q) + b``. ``H = 2 C(M, N - 1)``; vertices inside jit for ``N = 4``
  (``M = 8``: 112 half-spaces, ``K = 220``), on the host beyond.
- (d) :func:`image_polytope3` and :func:`zonotope3` (:mod:`._zonotope3`): the zonotope
  ``c + Phi Z``. ``K = M (M - 1) + 2``, ``H = 2 (C(M, 2) + max(M, 3))``.

Shared machinery: :mod:`._polytope3_common` (the result, cut-offs, degenerate input, the
measures), :mod:`._batch3` (broadcasting, padding, chunking), :mod:`._slab3` (slab rows, rank,
cross-sections of prisms), :mod:`._facets3` (Z's facets pulled back through ``Q``). Host side
(numpy, one posture, for figures): :mod:`._polytope3_host`.
"""

from ._box3 import box_polytope3
from ._polytope3_common import Polytope3, inradius, support
from ._polytope3_host import halfspace_vertices_host, slice_vertices_host, triangles_host
from ._slice3 import slice_polytope3
from ._square3 import square_polytope3
from ._zonotope3 import image_polytope3, zonotope3

__all__ = [
    "Polytope3",
    "box_polytope3",
    "halfspace_vertices_host",
    "image_polytope3",
    "inradius",
    "slice_polytope3",
    "slice_vertices_host",
    "square_polytope3",
    "support",
    "triangles_host",
    "zonotope3",
]
