"""The exact set of task forces (or accelerations) in a spatial task space (``m = 3``): a polytope in R^3.

The same sets as the planar :mod:`._polytope`, built on the kernels of :mod:`._polytope3`
(whose modules document each algorithm and its cost). ``Z = A box(lower, upper)`` is the torque
zonotope with ``M`` actuators; the maps are those of :mod:`._maps`. Per case, ``K`` vertex slots
and ``H`` half-spaces (the counts in general position; the padding is described in
:class:`~._polytope_result.Polytope`):

- square arm (``N = 3``; the two readings coincide). Held end point (``inv_mass = 0``):
  ``{F : J^T F + b in Z}``, ``b = h - M J^+ Jd qd`` (case (a), :func:`square_polytope3` on
  ``J^T``): exact at a singular ``J``, where the set is a prism along ``null(J^T)``. Finite loads
  and acceleration space: the preimage ``{x : S x + c in B Z}`` of the dynamic map
  (``S = beta I + alpha J M^-1 J^T``, invertible there), case (a) on ``(S, c, B A)``; at a
  singular posture ``B Z`` and the set are flat (its vertices exact, ``inradius`` 0, and of its
  facets only the plane's pair exists). ``K = M (M - 1) + 2``, ``H = 2 C(M, 2)``; ``M = 3``: 8
  vertices, 6 facets.
- redundant arm (``N > 3``), min-norm reading, ``A = I`` (decided on the host when the
  alignment is concrete): the H-polytope ``lower <= Q F + b <= upper``, case (b)
  (:func:`box_polytope3`). ``K = 4N - 4``, ``H = 2N``; ``N = 7``: 24 and 14.
- redundant arm, min-norm reading, any other (or a traced) alignment: the slice of ``Z``, case
  (c) (:func:`slice_polytope3`). ``H = 2 C(M, N - 1)``; ``K`` for ``N = 4`` is
  ``max(min(4 C(M, 3) - 4, M ((M - 1)(M - 2) + 2)), 2 C(M, 3))`` (220 for ``M = 8``); for
  ``N >= 5`` there are no vertices inside ``jit`` (``K = 0``, ``count`` 0): the facets, the
  inradius and ``zero_margin`` are exact, and the vertices come from
  ``jaxime.core._polytope3.slice_vertices_host`` (numpy, one posture).
- redundant arm, dynamic reading: the preimage ``{x : S x + c in B Z}``, case (a) on
  ``(S, c, B A)``: the image zonotope ``S^-1 (B Z - c)`` where ``S`` is invertible, the prism
  along ``null(S)`` at a singular posture with the end point held. In force space one more
  generator, along ``null(S)`` and zero elsewhere, keeps ``B Z`` solid there (``B`` is as singular
  as ``S``), so ``M + 1`` generators: ``K = (M + 1) M + 2``, ``H = 2 C(M + 1, 2)``; in acceleration
  space ``K = M (M - 1) + 2``, ``H = 2 C(M, 2)`` (``M = 7``: 44 and 42).

The centre is the extended IME's; where the end point is held at a singular posture it is the
nearest point (in the torque ellipse's metric) with no component along the unbounded direction.
The square arm's held sets do not involve ``inv_mass``; their derivative in it at 0 is the
one-sided one of the finite-load sets (:func:`~._maps.with_load_derivative`).
"""

import math

import jax.numpy as jnp
import numpy as np

from . import _actuation as act_lib
from . import _linalg as la
from ._box3 import box_polytope3
from ._ellipse import torque_ellipse
from ._maps import dynamic_map, min_norm_map, square_map, with_load_derivative
from ._polytope3_common import inradius as inradius3
from ._polytope_result import polytope_result
from ._slice3 import MAX_EDGE_CANDIDATES, MAX_HALFSPACE_PAIRS, slice_polytope3
from ._square3 import square_polytope3
from ._validate import is_concrete


def is_box(actuation):
    """True when the alignment is concrete and the identity at every batch entry (a static flag)."""
    A = actuation.alignment
    if not is_concrete(A) or A.shape[-1] != A.shape[-2]:
        return False
    return bool(np.array_equal(np.asarray(A), np.broadcast_to(np.eye(A.shape[-1]), A.shape)))


def check_spatial(dyn, actuation, box):
    """Raises, before tracing, where a spatial polytope would be past the kernels' limits."""
    N = dyn.jacobian.shape[-1]
    M = actuation.alignment.shape[-1]
    if N == 3 or box:
        return
    pairs = math.comb(M, N - 1)
    if pairs > MAX_HALFSPACE_PAIRS:
        raise ValueError(
            f"actuation: N = {N} joints and M = {M} actuators give C(M, N - 1) = {pairs} facet pairs of the torque "
            f"zonotope, more than the {MAX_HALFSPACE_PAIRS} built inside jit; use "
            "jaxime.core._polytope3.slice_vertices_host (numpy, one posture), or group actuators"
        )
    if N == 4 and 24 * math.comb(M, 3) > MAX_EDGE_CANDIDATES:
        raise ValueError(
            f"actuation: N = 4 joints with M = {M} actuators give {24 * math.comb(M, 3)} candidate edges, more than "
            f"the {MAX_EDGE_CANDIDATES} enumerated inside jit (M <= 13); use "
            "jaxime.core._polytope3.slice_vertices_host (numpy, one posture)"
        )


def _finish(poly, center, bias, flat):
    """The :class:`Polytope` of a kernel's ``poly`` with the measures' centre; inradius 0 where ``flat``."""
    rad = jnp.where(flat, 0, inradius3(poly, center))
    count = jnp.sum(poly.vertex_mask, -1, dtype=jnp.int32)
    return polytope_result(
        poly.vertices, count, poly.normals, poly.offsets, center, bias, rad, poly.empty, poly.unbounded
    )


def _square_sets(dyn, actuation, alpha, beta, gamma, finite_only):
    J, A = dyn.jacobian, actuation.alignment
    lo, hi = actuation.lower, actuation.upper
    tau_c = act_lib.torque_center(actuation)
    sm = square_map(dyn, tau_c, alpha, beta, gamma, torque_ellipse(actuation).weight)
    dm = dynamic_map(dyn, alpha, beta, gamma)
    held = jnp.zeros_like(sm.held) if finite_only else sm.held
    h2 = held[..., None, None]
    # Held end point: Q = J^T, exact at a singular J; elsewhere the dynamic map, S >= beta I.
    Q = jnp.where(h2, la.mT(J), dm.S)
    b = jnp.where(held[..., None], sm.held_torque, dm.c)
    gens = jnp.where(h2, A, la.mm(dm.B, A))
    poly = square_polytope3(Q, b, lo, hi, gens)
    # At a singular held posture (a prism) the centre is the extended IME's: the torque plane's
    # nearest point to the zonotope's centre in the ellipse's metric, with no component along it.
    center = jnp.where(held[..., None], sm.center, sm.finite_center)
    bias = jnp.where(held[..., None], sm.bias, sm.finite_bias)
    return _finish(poly, center, bias, jnp.zeros_like(held)), sm


def _square(dyn, actuation, alpha, beta, gamma):
    poly, sm = _square_sets(dyn, actuation, alpha, beta, gamma, False)
    # The held end point's sets do not involve beta: d/d inv_mass at 0 is the one-sided derivative
    # of the finite-load sets (continuous there away from singular postures), as in the plane.
    finite = lambda b, ops: _square_sets(*ops[:3], b, ops[3], True)[0]
    return with_load_derivative(poly, finite, beta, sm.held & ~sm.singular, (dyn, actuation, alpha, gamma))


def _min_norm(dyn, actuation, alpha, beta, gamma, box):
    mn = min_norm_map(dyn, alpha, beta, gamma)
    m, N = dyn.jacobian.shape[-2:]
    lo, hi = actuation.lower, actuation.upper
    if box:
        poly = box_polytope3(mn.Q, mn.b, lo, hi)
    else:
        poly = slice_polytope3(mn.Q, mn.b, lo, hi, actuation.alignment, vertices=N <= 4)
    # The centre and bias as the extended IME's: the plane's nearest points in the ellipse's metric.
    tau_c = act_lib.torque_center(actuation)
    ell = torque_ellipse(actuation)
    tol = 16 * max(m, N) * jnp.finfo(mn.Q.dtype).eps
    (coef_c, _), (coef_b, _) = la.weighted_least_squares_many(mn.span, (tau_c - mn.b, -mn.b), ell.weight, tol)
    center, bias = la.mv(mn.to_task, coef_c), la.mv(mn.to_task, coef_b)
    # A finite load at a singular posture: Q grows without bound and the set is flat.
    return _finish(poly, center, bias, mn.singular & (beta > 0))


def _dynamic(dyn, actuation, alpha, beta, gamma, space):
    dm = dynamic_map(dyn, alpha, beta, gamma)
    S, B = dm.S, dm.B
    unbounded = (beta == 0) & dm.singular
    lo, hi = actuation.lower, actuation.upper
    gens = la.mm(B, actuation.alignment)
    tz = la.mv(B, act_lib.torque_center(actuation))
    pinv, P, z = la.null_pinv3(S)
    u2 = unbounded[..., None, None]
    if space == "force":
        # B Z is flat where S is singular (the end point held): a generator along null(S), wide
        # enough to hold S x + c on any side of that plane, leaves the prism over B Z.
        width = la.sum_last(la.safe_norm(la.mT(gens))) + la.safe_norm(dm.c - tz) + 1
        extra = jnp.where(unbounded[..., None], z * width[..., None], 0)
        batch = jnp.broadcast_shapes(gens.shape[:-2], extra.shape[:-1])
        gens = jnp.concatenate(
            [jnp.broadcast_to(gens, batch + gens.shape[-2:]), jnp.broadcast_to(extra, batch + (3,))[..., None]], -1
        )
        ones = jnp.ones_like(lo[..., :1])
        lo, hi = jnp.concatenate([lo, -ones], -1), jnp.concatenate([hi, ones], -1)
    poly = square_polytope3(S, dm.c, lo, hi, gens)
    inv_s = jnp.where(u2, pinv, la.inv(jnp.where(u2, S + P, S)))
    center, bias = la.mv(inv_s, tz - dm.c), la.mv(inv_s, -dm.c)
    return _finish(poly, center, bias, jnp.zeros_like(unbounded))


def spatial_polytope(dyn, actuation, alpha, beta, gamma, redundancy, box, space):
    """The :class:`Polytope` for ``m = 3``; ``box`` (static) says the alignment is the identity."""
    if dyn.jacobian.shape[-1] == 3:
        return _square(dyn, actuation, alpha, beta, gamma)
    if redundancy == "dynamic":
        return _dynamic(dyn, actuation, alpha, beta, gamma, space)
    return _min_norm(dyn, actuation, alpha, beta, gamma, box)
