"""Exact 3-D polytopes (``jaxime.core._polytope3``) against an independent float64 reference.

The kernels take bare arrays with leading batch axes and return a ``Polytope3``:

- ``vertices (..., K, 3)`` with ``vertex_mask`` (the distinct vertices first, the other slots
  repeating vertex 0), for an unbounded set those of its cross-section ``z . F = 0``;
- ``normals (..., H, 3)`` unit and ``offsets (..., H)`` (``inf`` for an absent half-space): the
  set is exactly ``{F : normals . F <= offsets}``; ``facet_mask`` marks the planes that touch it;
- ``empty``, ``unbounded``, ``lineality`` (the projector onto the unbounded directions);
- ``inradius(poly, p) = max(0, min_k (offsets_k - normals_k . p))`` and
  ``support(poly, d) = max d . F`` (``+inf`` along an unbounded direction, ``-inf`` if empty).

The cases: (a) ``square_polytope3`` ``{F : Q F + b in A box(lo, hi)}`` with ``N = 3``; (b)
``box_polytope3`` ``lo <= Q F + b <= hi``; (c) ``slice_polytope3`` for ``N > 3`` and a general
alignment; (d) ``image_polytope3`` ``Phi A box(lo, hi) + c`` and ``zonotope3``. The reference
(``tests/reference3.py``) enumerates the set by brute force (plane triples, the actuator cube's
faces, all zonotope corners), takes qhull's hull, and solves LPs for the supports.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference3 as ref

from jaxime.core import _polytope3 as p3

# --------------------------------------------------------------------------- helpers


def masked_vertices(poly, i=()):
    return np.asarray(poly.vertices)[i][np.asarray(poly.vertex_mask)[i]]


def assert_same_points(ours, theirs, tol=1e-9):
    """The two point sets are equal (same count, each point within ``tol`` of one of the other)."""
    ours, theirs = np.asarray(ours, float).reshape(-1, 3), np.asarray(theirs, float).reshape(-1, 3)
    assert len(ours) == len(theirs), (len(ours), len(theirs))
    if len(ours) == 0:
        return
    scale = 1.0 + np.max(np.abs(theirs))
    d = np.linalg.norm(ours[:, None] - theirs[None], axis=-1)
    assert np.max(np.min(d, 1)) <= tol * scale
    assert np.max(np.min(d, 0)) <= tol * scale


def flat_extreme_points(points, tol=1e-9):
    """Extreme points of a flat (coplanar) 3-D point set: a 2-D hull in its plane."""
    from scipy.spatial import ConvexHull

    pts = ref.unique_rows(points, tol)
    c = pts.mean(0)
    _, s, vt = np.linalg.svd(pts - c)
    if len(s) < 2 or s[1] <= 1e-9 * max(s[0], 1e-300):  # a segment or a point
        t = (pts - c) @ vt[0]
        return ref.unique_rows(pts[[np.argmin(t), np.argmax(t)]], tol)
    h = ConvexHull((pts - c) @ vt[:2].T)
    return pts[h.vertices]


def check_hrep(poly, i, ref_vertices, qhull_normals=None, qhull_offsets=None, tol=1e-9):
    """The H-representation is the set: the reference vertices satisfy it, every plane marked in
    ``facet_mask`` touches them, the unmarked ones do not, and every qhull facet is a marked plane."""
    n = np.asarray(poly.normals)[i]
    o = np.asarray(poly.offsets)[i]
    fm = np.asarray(poly.facet_mask)[i]
    scale = 1.0 + np.max(np.abs(ref_vertices))
    assert not np.any(np.isnan(o))
    live = np.isfinite(o)
    assert np.allclose(np.linalg.norm(n[live], axis=1), 1.0)
    assert np.all(n[~live] == 0)
    reach = np.max(n[live] @ ref_vertices.T, 1)
    assert np.all(reach <= o[live] + tol * scale)
    gap = o[live] - reach
    assert np.all(gap[fm[live]] <= tol * scale)
    assert np.all(gap[~fm[live]] > tol * scale)
    if qhull_normals is not None:
        for qn, qo in zip(qhull_normals, qhull_offsets, strict=True):
            close = (np.abs(n[fm] @ qn - 1) <= 1e-8) & (np.abs(o[fm] - qo) <= tol * scale)
            assert np.any(close), (qn, qo)


def random_box(rng, B, N=7):
    Q = rng.normal(size=(B, N, 3))
    b = 0.3 * rng.normal(size=(B, N))
    lo = -rng.uniform(0.5, 2.0, (B, N))
    hi = rng.uniform(0.5, 2.0, (B, N))
    return Q, b, lo, hi


def directional_check(fn, args, extra, rng, check=None, h=1e-6):
    """``jax.grad(fn)`` w.r.t. ``args`` against central differences along one random direction
    per argument (those in ``check``; the others only finite).

    ``fn(*args, *extra)`` is batched over postures; its gradient is jitted once per ``fn``, and the
    ``2 len(args)`` perturbed postures go through ``fn`` in one batched call (the batch size the
    case's other tests compile for).
    """
    args = [np.asarray(a, float) for a in args]
    check = range(len(args)) if check is None else check
    grads = _grad(fn, len(args))(*[jnp.asarray(a) for a in args], *extra)
    dirs = [rng.normal(size=a.shape) for a in args]
    batch = []
    for j, a in enumerate(args):
        x = np.broadcast_to(a, (2 * len(args),) + a.shape).copy()
        x[2 * j] += h * dirs[j]
        x[2 * j + 1] -= h * dirs[j]
        batch.append(jnp.asarray(x))
    vals = np.asarray(fn(*batch, *extra))
    for j, (g, d) in enumerate(zip(grads, dirs, strict=True)):
        g = np.asarray(g)
        assert np.all(np.isfinite(g))
        if j in check:
            numeric = (vals[2 * j] - vals[2 * j + 1]) / (2 * h)
            assert np.sum(g * d) == pytest.approx(numeric, rel=1e-6, abs=1e-7), j


_GRADS = {}


def _grad(fn, n):
    if fn not in _GRADS:
        _GRADS[fn] = jax.jit(jax.grad(fn, argnums=tuple(range(n))))
    return _GRADS[fn]


# --------------------------------------------------------------- (b) box actuation


def box_cases(rng):
    """Eight 7-joint postures: five random, then degenerate ones sharing the compiled shape."""
    Q, b, lo, hi = random_box(rng, 8)
    # 5: four planes through one vertex -- a cube |F_i| <= 1 with the plane x + y + z <= 3 at a
    # corner, and three rows far away.
    Q[5] = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [1, -1, 0.5], [0.2, 1, -1], [-1, 0.3, 1]]
    b[5] = 0
    lo[5] = [-1, -1, -1, -3, -10, -10, -10]
    hi[5] = [1, 1, 1, 3, 10, 10, 10]
    # 6: an actuator of zero range (lo = hi): a flat polygon.
    hi[6, 2] = lo[6, 2] = 0.1
    # 7: two coincident joint axes (equal rows and limits) and a joint whose axis passes through
    # the end point (a zero row, its bias inside its limits).
    Q[7, 4] = Q[7, 1]
    lo[7, 4], hi[7, 4], b[7, 4] = lo[7, 1], hi[7, 1], b[7, 1]
    Q[7, 6] = 0
    return Q, b, lo, hi


def test_box_polytope_vertices_equal_the_hull_of_all_feasible_plane_triples(rng):
    Q, b, lo, hi = box_cases(rng)
    poly = p3.box_polytope3(Q, b, lo, hi)
    assert poly.vertices.shape == (8, 24, 3) and poly.normals.shape == (8, 14, 3)
    assert not np.any(np.asarray(poly.empty)) and not np.any(np.asarray(poly.unbounded))
    for i in range(8):
        pts = ref.box_points(Q[i], b[i], lo[i], hi[i])
        ours = masked_vertices(poly, i)
        if i == 6:
            assert_same_points(ours, flat_extreme_points(pts))
            check_hrep(poly, i, pts)
            continue
        verts, qn, qo, volume = ref.hull(pts)
        assert_same_points(ours, verts)
        check_hrep(poly, i, verts, qn, qo)
        assert ref.hull(ours)[3] == pytest.approx(volume, rel=1e-10)
    # padding repeats vertex 0
    v, m = np.asarray(poly.vertices), np.asarray(poly.vertex_mask)
    assert np.all(v[~m] == np.broadcast_to(v[:, :1], v.shape)[~m])
    assert np.all(m[:, :-1] >= m[:, 1:])


def test_box_inradius_and_support_equal_the_reference(rng):
    Q, b, lo, hi = box_cases(rng)
    poly = p3.box_polytope3(Q, b, lo, hi)
    dirs = rng.normal(size=(4, 8, 3))
    points = np.stack([np.zeros((8, 3)), 0.3 * rng.normal(size=(8, 3)), 3 * rng.normal(size=(8, 3))])
    sup = np.stack([np.asarray(p3.support(poly, d)) for d in dirs])
    rad = np.stack([np.asarray(p3.inradius(poly, p)) for p in points])
    for i in range(8):
        np.testing.assert_allclose(
            sup[:, i], ref.lp_support(Q[i], b[i], lo[i], hi[i], dirs[:, i]), rtol=1e-9, atol=1e-9
        )
        if i == 6:
            assert np.all(rad[:, i] == 0)  # flat
            continue
        _, qn, qo, _ = ref.hull(ref.box_points(Q[i], b[i], lo[i], hi[i]))
        for j in range(len(points)):
            assert rad[j, i] == pytest.approx(ref.inradius(qn, qo, points[j, i]), abs=1e-10)
    assert np.any(rad[0] > 0) and np.any(rad[2] == 0)  # some centres inside, some points outside


def test_box_empty_when_no_command_holds_the_posture(rng):
    Q, b, lo, hi = random_box(rng, 8)
    b[:] = 0
    b[0] = 3 * hi[0]  # far outside: the LP is infeasible
    Q[1, 3] = 0
    b[1, 3] = hi[1, 3] + 0.5  # a zero row (a joint axis through the end point) out of its range
    poly = p3.box_polytope3(Q, b, lo, hi)
    empty = np.asarray(poly.empty)
    assert empty[0] and empty[1] and not np.any(empty[2:])
    assert np.isinf(ref.lp_support(Q[0], b[0], lo[0], hi[0], [[1.0, 0, 0]])[0])
    assert not np.any(np.asarray(poly.vertex_mask)[:2])
    d = np.ones((8, 3))
    np.testing.assert_array_equal(np.asarray(p3.support(poly, d))[:2], -np.inf)
    np.testing.assert_array_equal(np.asarray(p3.inradius(poly, np.zeros(3)))[:2], 0)
    assert not np.any(np.isnan(np.asarray(poly.vertices))) and not np.any(np.isnan(np.asarray(poly.offsets)))


def test_box_singular_map_is_a_prism_with_finite_facets(rng):
    Q, b, lo, hi = random_box(rng, 8)
    Q[0, :, 2] = 0  # rank 2: rows in the xy-plane, unbounded along z
    Q[1] = np.outer(rng.normal(size=7), [0.6, 0.0, 0.8])  # rank 1
    poly = p3.box_polytope3(Q, b, lo, hi)
    unb = np.asarray(poly.unbounded)
    assert unb[0] and unb[1] and not np.any(unb[2:])
    assert np.all(np.isfinite(np.asarray(poly.offsets)[:2]))
    np.testing.assert_allclose(np.asarray(poly.lineality)[0], np.diag([0, 0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(
        np.asarray(poly.lineality)[1], np.eye(3) - np.outer([0.6, 0, 0.8], [0.6, 0, 0.8]), atol=1e-12
    )
    # rank 2: the cross-section z = 0 is the polygon lo <= Q_xy y + b <= hi
    sec = masked_vertices(poly, 0)
    assert np.all(sec[:, 2] == 0)
    Q2 = np.concatenate([Q[0][:, :2], np.zeros((7, 1))], 1)
    Q2 = np.concatenate([Q2, [[0, 0, 1.0]]])  # close the prism at z = 0 for the reference
    pts = ref.box_points(Q2, np.append(b[0], 0), np.append(lo[0], 0), np.append(hi[0], 0))
    assert_same_points(sec, flat_extreme_points(pts))
    # rank 1: a segment along the row direction
    assert masked_vertices(poly, 1).shape == (2, 3)
    # support: +inf along the unbounded directions, the LP's value orthogonal to them
    d = np.tile([[0.3, -1.0, 0.0]], (8, 1))
    s = np.asarray(p3.support(poly, d))
    assert s[0] == pytest.approx(ref.lp_support(Q[0], b[0], lo[0], hi[0], d[:1])[0], rel=1e-10)
    assert s[1] == np.inf
    d[1] = [0.6, 0, 0.8]
    assert np.asarray(p3.support(poly, d))[1] == pytest.approx(
        ref.lp_support(Q[1], b[1], lo[1], hi[1], d[1:2])[0], rel=1e-10
    )
    np.testing.assert_array_equal(np.asarray(p3.support(poly, np.tile([0, 0, 1.0], (8, 1))))[:2], np.inf)


# --------------------------------------------------------------- (a) square map


def square_cases(rng, B=10):
    """Ten 3-joint postures with five actuators: general alignments, then bi-articular ones
    (``g_4 = g_1 + g_2``, ``g_5 = g_2 + g_3``: generators in the facets' planes)."""
    Q = rng.normal(size=(B, 3, 3))
    b = 0.2 * rng.normal(size=(B, 3))
    A = rng.normal(size=(B, 3, 5))
    A[B // 2 :] = [[1, 0, 0, 1, 0], [0, 1, 0, 1, 1], [0, 0, 1, 0, 1]]
    lo = -rng.uniform(0.5, 2.0, (B, 5))
    hi = rng.uniform(0.5, 2.0, (B, 5))
    lo[-1, 3] = -2  # unequal limits on the bi-articular actuator
    return Q, b, lo, hi, A


def test_square_polytope_is_the_preimage_of_the_zonotope(rng):
    Q, b, lo, hi, A = square_cases(rng)
    poly = p3.square_polytope3(Q, b, lo, hi, A)
    assert poly.vertices.shape == (10, 22, 3) and poly.normals.shape == (10, 20, 3)
    dirs = rng.normal(size=(3, 10, 3))
    sup = np.stack([np.asarray(p3.support(poly, d)) for d in dirs])
    p = 0.1 * rng.normal(size=(10, 3))
    rad = np.asarray(p3.inradius(poly, p))
    for i in range(10):
        G, tc = ref.generators(A[i], lo[i], hi[i])
        pts = np.linalg.solve(Q[i], (ref.zonotope_corners(tc, G) - b[i]).T).T
        verts, qn, qo, volume = ref.hull(pts)
        ours = masked_vertices(poly, i)
        assert_same_points(ours, verts)
        check_hrep(poly, i, verts, qn, qo)
        assert ref.hull(ours)[3] == pytest.approx(volume, rel=1e-10)
        np.testing.assert_allclose(sup[:, i], ref.lp_support(Q[i], b[i], lo[i], hi[i], dirs[:, i], A[i]), rtol=1e-9)
        assert rad[i] == pytest.approx(ref.inradius(qn, qo, p[i]), abs=1e-10)
    assert masked_vertices(poly, 7).shape[0] < 22  # bi-articular: hexagonal facets, fewer vertices


def test_square_singular_map_gives_finite_facets_and_an_exact_cross_section(rng):
    Q, b, lo, hi, A = square_cases(rng)
    Q[0, 2] = Q[0, 0] - 0.5 * Q[0, 1]  # rank 2
    poly = p3.square_polytope3(Q, b, lo, hi, A)
    assert np.asarray(poly.unbounded)[0] and not np.any(np.asarray(poly.unbounded)[1:])
    assert np.all(np.isfinite(np.asarray(poly.offsets)[0]))
    z = np.linalg.svd(Q[0])[2][-1]
    np.testing.assert_allclose(np.asarray(poly.lineality)[0], np.outer(z, z), atol=1e-12)
    sec = masked_vertices(poly, 0)
    assert len(sec) >= 3 and np.max(np.abs(sec @ z)) <= 1e-12
    d = np.cross(z, rng.normal(size=(5, 3)))  # directions orthogonal to z
    s = [float(p3.support(jax.tree.map(lambda x: x[0], poly), di)) for di in d]
    np.testing.assert_allclose(s, ref.lp_support(Q[0], b[0], lo[0], hi[0], d, A[0]), rtol=1e-9)
    assert float(p3.support(jax.tree.map(lambda x: x[0], poly), z + d[0])) == np.inf


# --------------------------------------------------------------- (c) general alignment


def slice_cases(rng, N, M, B):
    Q = rng.normal(size=(B, N, 3))
    b = 0.2 * rng.normal(size=(B, N))
    A = rng.normal(size=(B, N, M))
    lo = -rng.uniform(0.5, 2.0, (B, M))
    hi = rng.uniform(0.5, 2.0, (B, M))
    return Q, b, lo, hi, A


def test_slice_n4_vertices_are_the_hyperplane_section_of_the_actuator_cube(rng):
    Q, b, lo, hi, A = slice_cases(rng, 4, 8, 10)
    # postures 5-9: mono- and bi-articular actuators (generators in facets, dependent triples)
    A[5:] = [[1, 0, 0, 0, 1, 0, 0, 1], [0, 1, 0, 0, 1, 1, 0, 0], [0, 0, 1, 0, 0, 1, 1, 0], [0, 0, 0, 1, 0, 0, 1, 1]]
    poly = p3.slice_polytope3(Q, b, lo, hi, A)
    assert poly.vertices.shape == (10, 220, 3) and poly.normals.shape == (10, 112, 3)
    dirs = rng.normal(size=(2, 10, 3))
    sup = np.stack([np.asarray(p3.support(poly, d)) for d in dirs])
    for i in range(10):
        verts, qn, qo, volume = ref.hull(ref.slice_points(Q[i], b[i], lo[i], hi[i], A[i]))
        ours = masked_vertices(poly, i)
        assert_same_points(ours, verts)
        check_hrep(poly, i, verts, qn, qo)
        assert ref.hull(ours)[3] == pytest.approx(volume, rel=1e-9)
        np.testing.assert_allclose(sup[:, i], ref.lp_support(Q[i], b[i], lo[i], hi[i], dirs[:, i], A[i]), rtol=1e-9)


def test_slice_halfspaces_give_the_exact_inradius_for_n5(rng):
    Q, b, lo, hi, A = slice_cases(rng, 5, 7, 2)
    poly = p3.slice_polytope3(Q, b, lo, hi, A, vertices=False)
    assert poly.normals.shape == (2, 2 * math.comb(7, 4), 3) and poly.vertices.shape == (2, 0, 3)
    p = 0.05 * rng.normal(size=(2, 3))
    rad = np.asarray(p3.inradius(poly, p))
    for i in range(2):
        verts, qn, qo, _ = ref.hull(ref.slice_points(Q[i], b[i], lo[i], hi[i], A[i]))
        n, o = np.asarray(poly.normals)[i], np.asarray(poly.offsets)[i]
        live = np.isfinite(o)
        assert np.all(n[live] @ verts.T <= o[live, None] + 1e-9)
        for qn_, qo_ in zip(qn, qo, strict=True):  # every facet of the reference hull is one of the half-spaces
            assert np.any((np.abs(n[live] @ qn_ - 1) <= 1e-8) & (np.abs(o[live] - qo_) <= 1e-9))
        assert rad[i] == pytest.approx(ref.inradius(qn, qo, p[i]), abs=1e-10)


@pytest.mark.slow
def test_slice_halfspaces_n7_m12(rng):
    """The size the issue names: 1848 half-spaces, exact inradius (host reference ~10 s)."""
    Q, b, lo, hi, A = slice_cases(rng, 7, 12, 1)
    poly = p3.slice_polytope3(Q, b, lo, hi, A, vertices=False)
    assert poly.offsets.shape == (1, 1848)
    verts, qn, qo, _ = ref.hull(ref.slice_points(Q[0], b[0], lo[0], hi[0], A[0]))
    live = np.isfinite(np.asarray(poly.offsets)[0])
    assert np.all(np.asarray(poly.normals)[0][live] @ verts.T <= np.asarray(poly.offsets)[0][live, None] + 1e-9)
    assert float(p3.inradius(poly, np.zeros(3))[0]) == pytest.approx(ref.inradius(qn, qo, np.zeros(3)), abs=1e-10)


def test_slice_facet_parallel_to_the_slice_empties_it_or_is_absent(rng):
    """A facet normal m of Z with Q^T m = 0 is the constant constraint |m . (b - tc)| <= h(m)."""
    Q, b, lo, hi, A = slice_cases(rng, 4, 8, 10)
    A[:] = A[0]
    lo[:], hi[:] = lo[0], hi[0]
    G, tc = ref.generators(A[0], lo[0], hi[0])
    m = np.linalg.svd(G[:, :3].T)[2][-1]  # the facet normal of generators 0, 1, 2
    h = np.sum(np.abs(m @ G))
    basis = np.linalg.svd(m[None])[2][1:].T  # (4, 3): range(Q) orthogonal to m
    Q[:] = basis @ rng.normal(size=(3, 3))
    b[0] = tc + 0.5 * h * m  # inside the slab: the facet pair is absent
    b[1] = tc + 1.5 * h * m  # outside: empty
    b[2:] = tc
    poly = p3.slice_polytope3(Q, b, lo, hi, A)
    o = np.asarray(poly.offsets)
    assert np.all(np.isinf(o[:, [0, 56]]))  # the subset (0, 1, 2) is the first triple
    np.testing.assert_array_equal(np.asarray(poly.empty), [False, True] + [False] * 8)
    verts = ref.hull(ref.slice_points(Q[0], b[0], lo[0], hi[0], A[0]))[0]
    assert_same_points(masked_vertices(poly, 0), verts)


# --------------------------------------------------------------- (d) image zonotopes


def image_cases(rng, B=8):
    Phi = rng.normal(size=(B, 3, 7))
    c = rng.normal(size=(B, 3))
    lo = -rng.uniform(0.5, 2.0, (B, 7))
    hi = rng.uniform(0.5, 2.0, (B, 7))
    return Phi, c, lo, hi


def test_image_polytope_is_the_hull_of_the_mapped_corners(rng):
    Phi, c, lo, hi = image_cases(rng)
    poly = p3.image_polytope3(Phi, c, lo, hi)
    assert poly.vertices.shape == (8, 44, 3) and poly.normals.shape == (8, 2 * (21 + 7), 3)
    dirs = rng.normal(size=(8, 3))
    sup = np.asarray(p3.support(poly, dirs))
    for i in range(8):
        G, tc = ref.generators(np.eye(7), lo[i], hi[i])
        verts, qn, qo, _ = ref.hull(ref.zonotope_corners(Phi[i] @ tc + c[i], Phi[i] @ G))
        assert_same_points(masked_vertices(poly, i), verts)
        check_hrep(poly, i, verts, qn, qo)
        assert sup[i] == pytest.approx(np.max(verts @ dirs[i]), rel=1e-12)
    assert not np.any(np.asarray(poly.empty)) and not np.any(np.asarray(poly.unbounded))


def zonotope_cases(rng):
    """Seven zonotopes of six generators: general, a parallel pair, coplanar (bi-articular)
    triples, a zero generator, flat (rank 2), a segment (rank 1) and a point."""
    G = rng.normal(size=(7, 3, 6))
    G[1, :, 3] = -0.7 * G[1, :, 0]
    G[2, :, 2] = G[2, :, 0] + G[2, :, 1]
    G[2, :, 5] = 0.5 * G[2, :, 1] - 2 * G[2, :, 4]
    G[3, :, 4] = 0
    G[4, 2] = 0
    G[5] = np.outer(rng.normal(size=3), rng.normal(size=6))
    G[6] = 0
    return rng.normal(size=(7, 3)), G


def test_zonotope_vertices_and_facets_at_every_rank(rng):
    c, G = zonotope_cases(rng)
    poly = p3.zonotope3(c, G)
    for i in range(7):
        corners = ref.zonotope_corners(c[i], G[i])
        ours = masked_vertices(poly, i)
        if i < 4:
            verts, qn, qo, volume = ref.hull(corners)
            assert_same_points(ours, verts)
            check_hrep(poly, i, verts, qn, qo)
            assert ref.hull(ours)[3] == pytest.approx(volume, rel=1e-10)
        else:
            verts = flat_extreme_points(corners) if i < 6 else c[i][None]
            assert_same_points(ours, verts)
            check_hrep(poly, i, verts)
            # the H-representation of a flat set excludes points off its affine hull
            n, o = np.asarray(poly.normals)[i], np.asarray(poly.offsets)[i]
            off = verts.mean(0) + 1e-3 * rng.normal(size=(20, 3))
            assert np.all(np.any(n @ off.T > o[:, None] + 1e-12, 0))
    assert masked_vertices(poly, 2).shape[0] < 32  # coplanar generators: fewer than 6*5+2


# --------------------------------------------------------------- gradients


def measure(poly, p, d):
    """inradius about ``p`` + support along ``d`` + a weighted sum of the finite offsets."""
    o = poly.offsets
    w = jnp.arange(o.shape[-1], dtype=o.dtype) / o.shape[-1]
    return p3.inradius(poly, p) + p3.support(poly, d) + jnp.sum(jnp.where(jnp.isfinite(o), o, 0) * w, -1)


def box_measure(Q, b, lo, hi, p, d):
    return measure(p3.box_polytope3(Q, b, lo, hi), p, d)


def square_measure(Q, b, lo, hi, A, p, d):
    return measure(p3.square_polytope3(Q, b, lo, hi, A), p, d)


def slice_measure(Q, b, lo, hi, A, p, d):
    return measure(p3.slice_polytope3(Q, b, lo, hi, A), p, d)


def image_measure(Phi, c, lo, hi, p, d):
    return measure(p3.image_polytope3(Phi, c, lo, hi), p, d)


def gradient_case(name, rng):
    """``(fn, args)``: one posture of a case, with the batch size of its other tests."""
    if name == "box":
        return box_measure, [x[0] for x in random_box(rng, 1)]
    if name == "square":
        return square_measure, [x[0] for x in square_cases(rng)]
    if name == "slice4":
        return slice_measure, [x[0] for x in slice_cases(rng, 4, 8, 1)]
    return image_measure, [x[0] for x in image_cases(rng)]


# Each case compiles its gradient once (10-30 s on 2 cores): the robot case runs by default.
_SLOW = pytest.mark.slow


@pytest.mark.parametrize(
    "name",
    [
        "box",
        pytest.param("square", marks=_SLOW),
        pytest.param("slice4", marks=_SLOW),
        pytest.param("image", marks=_SLOW),
    ],
)
def test_gradients_of_inradius_support_and_offsets_match_central_differences(name, rng):
    fn, args = gradient_case(name, rng)
    directional_check(fn, args, (0.05 * rng.normal(size=3), rng.normal(size=3)), rng)


def test_gradients_are_finite_at_a_singular_map_and_exact_along_it(rng):
    """At a singular Q the support is not differentiable in Q (a perturbation closes the prism),
    but the gradient stays finite, and the derivatives in b, lo, hi are exact."""
    fn, args = gradient_case("box", rng)
    args[0][:, 2] = 0  # rank 2: a prism along z
    directional_check(fn, args, (np.zeros(3), np.array([1.0, 0.5, 0.0])), rng, check=(1, 2, 3))


# --------------------------------------------------------------- dtypes, NaN, batches, errors


def test_float32_survives_and_agrees_with_float64(rng):
    """The robot case; ``test_float32_survives_in_every_case`` (slow) covers the others."""
    Q, b, lo, hi = box_cases(rng)
    f32 = [jnp.asarray(x, jnp.float32) for x in (Q, b, lo, hi)]
    poly32 = p3.box_polytope3(*f32)
    poly64 = p3.box_polytope3(Q, b, lo, hi)
    for field in ("vertices", "normals", "offsets", "lineality"):
        assert getattr(poly32, field).dtype == jnp.float32
    d = jnp.asarray(rng.normal(size=(8, 3)), jnp.float32)
    s32 = p3.support(poly32, d)
    assert s32.dtype == jnp.float32 and p3.inradius(poly32, d).dtype == jnp.float32
    np.testing.assert_allclose(
        np.asarray(s32), np.asarray(p3.support(poly64, d.astype(jnp.float64))), rtol=1e-4, atol=1e-4
    )


@pytest.mark.slow
def test_float32_survives_in_every_case(rng):
    f32 = lambda xs: [jnp.asarray(x, jnp.float32) for x in xs]
    c, G = zonotope_cases(rng)
    polys = [
        p3.zonotope3(*f32((c, G))),
        p3.square_polytope3(*f32(square_cases(rng))),
        p3.slice_polytope3(*f32(slice_cases(rng, 4, 8, 10))),
        p3.slice_polytope3(*f32(slice_cases(rng, 5, 7, 2)), vertices=False),
        p3.image_polytope3(*f32(image_cases(rng))),
    ]
    for poly in polys:
        for field in ("vertices", "normals", "offsets", "lineality"):
            assert getattr(poly, field).dtype == jnp.float32
        assert not np.any(np.isnan(np.asarray(poly.offsets)))


def test_nan_input_gives_nan_output_at_that_posture_only(rng):
    Q, b, lo, hi = box_cases(rng)
    Q[3, 2, 1] = np.nan
    poly = p3.box_polytope3(Q, b, lo, hi)
    d = np.ones((8, 3))
    for x in (poly.vertices, poly.offsets, p3.support(poly, d), p3.inradius(poly, np.zeros(3))):
        x = np.asarray(x).reshape(8, -1)
        assert np.all(np.isnan(x[3])) and not np.any(np.isnan(np.delete(x, 3, 0)))
    c, G = zonotope_cases(rng)
    c[0, 0] = np.nan
    z = p3.zonotope3(c, G)
    assert np.all(np.isnan(np.asarray(z.vertices)[0])) and not np.any(np.isnan(np.asarray(z.vertices)[1:]))


def test_batch_axes_broadcast(rng):
    Q, b, lo, hi = random_box(rng, 6)
    poly = p3.box_polytope3(Q.reshape(3, 1, 2, 7, 3), b[0], lo[0], hi[:2].reshape(1, 2, 7))
    assert poly.vertices.shape == (3, 1, 2, 24, 3) and poly.empty.shape == (3, 1, 2)
    one = p3.box_polytope3(Q[5], b[0], lo[0], hi[1])
    assert one.vertices.shape == (24, 3)
    np.testing.assert_allclose(np.asarray(poly.vertices)[2, 0, 1], np.asarray(one.vertices), atol=1e-12)
    # inside jit and vmap
    f = jax.jit(jax.vmap(lambda q: p3.support(p3.box_polytope3(q, b[0], lo[0], hi[1]), jnp.ones(3))))
    np.testing.assert_allclose(np.asarray(f(Q))[5], float(p3.support(one, jnp.ones(3))), rtol=1e-12)


def test_errors_say_what_was_expected_and_what_to_do():
    with pytest.raises(ValueError, match=r"vertices=False.*slice_vertices_host"):
        p3.slice_polytope3(np.ones((5, 3)), np.zeros(5), -np.ones(7), np.ones(7), np.eye(5, 7))
    with pytest.raises(ValueError, match=r"C\(M, N-1\) = .*slice_vertices_host"):
        p3.slice_polytope3(np.ones((7, 3)), np.zeros(7), -np.ones(20), np.ones(20), np.eye(7, 20), vertices=False)
    with pytest.raises(ValueError, match="flat"):
        p3.slice_polytope3(np.ones((4, 3)), np.zeros(4), -np.ones(3), np.ones(3), np.ones((4, 3)))
    with pytest.raises(ValueError, match="rank"):
        p3.slice_polytope3(np.ones((4, 3)), np.zeros(4), -np.ones(5), np.ones(5), np.ones((4, 5)))
    with pytest.raises(ValueError, match=r"b: expected shape \(\.\.\., 7\)"):
        p3.box_polytope3(np.ones((7, 3)), np.zeros(6), -np.ones(7), np.ones(7))
    with pytest.raises(ValueError, match="square"):
        p3.square_polytope3(np.ones((4, 3)), np.zeros(4), -np.ones(4), np.ones(4))
    with pytest.raises(ValueError, match="do not broadcast"):
        p3.box_polytope3(np.ones((2, 7, 3)), np.zeros((3, 7)), -np.ones(7), np.ones(7))


# --------------------------------------------------------------- host side


def test_host_slice_vertices_equal_the_reference_for_n5(rng):
    Q, b, lo, hi, A = (x[0] for x in slice_cases(rng, 5, 7, 1))
    verts, faces = p3.slice_vertices_host(Q, b, lo, hi, A)
    ref_verts, _, _, volume = ref.hull(ref.slice_points(Q, b, lo, hi, A))
    assert_same_points(verts, ref_verts, tol=1e-8)
    tris = np.array([(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)])
    signed = np.sum(np.einsum("ij,ij->i", verts[tris[:, 0]], np.cross(verts[tris[:, 1]], verts[tris[:, 2]]))) / 6
    assert signed == pytest.approx(volume, rel=1e-9)  # closed and outward


def test_triangles_close_the_surface_outward(rng):
    Q, b, lo, hi = box_cases(rng)
    poly = p3.box_polytope3(Q, b, lo, hi)
    for i in (0, 5):
        v, tris = p3.triangles_host(poly, (i,))
        signed = np.sum(np.einsum("ij,ij->i", v[tris[:, 0]], np.cross(v[tris[:, 1]], v[tris[:, 2]]))) / 6
        assert signed == pytest.approx(ref.hull(v)[3], rel=1e-10)
