"""The torque zonotope, the normalised-torque ellipse and the compensation factor c_omp.

The library's functions are called through ``jax.jit`` (one compilation per shape; called
eagerly, each of their primitives compiles on its own for every new shape, ten times slower).
"""

import helpers
import jax
import numpy as np
import pytest
import reference as ref

import jaxime

KINDS = ["symmetric", "asymmetric", "one-sided"]
WEIGHTINGS = ["min-norm", "paper"]

core = jaxime.core
compensation_factor = jax.jit(jaxime.compensation_factor, static_argnames="weighting")
torque_ellipse = jax.jit(jaxime.torque_ellipse, static_argnames="weighting")
torque_shape = jax.jit(core.torque_shape, static_argnames="weighting")
facet_normals = jax.jit(core.facet_normals)
generators = jax.jit(core.generators)
torque_center = jax.jit(core.torque_center)
zonogon_vertex_signs = jax.jit(core.zonogon_vertex_signs)
zonotope_corners = jax.jit(core.zonotope_corners)
zonotope_vertex_signs = jax.jit(core.zonotope_vertex_signs)
zonotope_vertices = jax.jit(core.zonotope_vertices)


def _actuation(rng, n, m, kind):
    a = helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, kind)
    return a, lo, hi, jaxime.Actuation.create(a, lower=lo, upper=hi)


# ----------------------------------------------------------------- zonotope


@pytest.mark.parametrize("m", [2, 3, 4, 6])
@pytest.mark.parametrize("kind", KINDS)
def test_zonotope_vertices_are_the_hull_of_all_corners_counter_clockwise(m, kind, rng):
    for _ in range(3):
        a, lo, hi, act = _actuation(rng, 2, m, kind)
        got = np.asarray(zonotope_vertices(act))
        assert got.shape == (2 * m, 2)
        hull = helpers.convex_hull_2d(ref.corners(a, lo, hi))
        assert len(hull) == 2 * m  # generators in general position
        assert helpers.same_cyclic_polygon(got, hull, atol=1e-12), (got, hull)
        assert helpers.signed_area(got) > 0


def test_zonotope_vertices_with_parallel_generators_walk_the_hull_boundary():
    """Parallel generators add points on an edge (collinear), not new corners."""
    a = np.array([[1.0, 0.0, 2.0], [0.0, 1.0, 0.0]])  # generators 1 and 3 parallel
    lim = np.array([1.0, 0.5, 0.25])
    act = jaxime.Actuation.create(a, lim)
    got = np.asarray(zonotope_vertices(act))
    assert got.shape == (6, 2)
    hull = helpers.convex_hull_2d(ref.corners(a, -lim, lim))
    assert helpers.same_cyclic_polygon(helpers.drop_collinear(got, 1e-12), hull, atol=1e-12)


@pytest.mark.parametrize("n,m", [(2, 3), (3, 4)])
def test_zonotope_corners_are_every_box_corner_mapped_by_A(n, m, rng):
    a, lo, hi, act = _actuation(rng, n, m, "asymmetric")
    got = np.asarray(zonotope_corners(act))
    want = ref.corners(a, lo, hi)
    assert got.shape == want.shape == (2**m, n)
    got_sorted = got[np.lexsort(got.T[::-1])]
    want_sorted = want[np.lexsort(want.T[::-1])]
    helpers.assert_close(got_sorted, want_sorted, 1e-13)


@pytest.mark.parametrize("kind", KINDS)
def test_torque_center_and_generators(kind, rng):
    a, lo, hi, act = _actuation(rng, 3, 5, kind)
    helpers.assert_close(torque_center(act), a @ ((lo + hi) / 2), 1e-14, atol=1e-15)
    helpers.assert_close(generators(act), a @ np.diag((hi - lo) / 2), 1e-14)


@pytest.mark.parametrize("m", [2, 3, 5])
def test_zonogon_vertex_signs_walk_the_boundary_one_generator_at_a_time(m, rng):
    """``zonogon_vertex_signs(gens)``: ``2M`` sign vectors in ``{-1, 1}^M``; consecutive ones (cyclically)
    differ in exactly one generator, each generator twice (the edge pair it spans); ``gens @ s_k`` are the
    hull's vertices counter-clockwise. Batched generators give batched signs."""
    gens = rng.normal(size=(3, 2, m))
    signs = np.asarray(zonogon_vertex_signs(gens))
    assert signs.shape == (3, 2 * m, m)
    for b in range(3):
        s = signs[b]
        assert set(np.unique(s)) <= {-1.0, 1.0}
        flips = np.roll(s, -1, 0) != s  # (2M, M): which generator each edge switches
        np.testing.assert_array_equal(flips.sum(1), 1)
        np.testing.assert_array_equal(flips.sum(0), 2)
        verts = s @ gens[b].T
        hull = helpers.convex_hull_2d(
            np.array([gens[b] @ np.array(c) for c in np.ndindex(*(2,) * m)]) * 2 - gens[b].sum(1)
        )
        assert helpers.same_cyclic_polygon(verts, hull, atol=1e-12), (verts, hull)
        assert helpers.signed_area(verts) > 0


@pytest.mark.parametrize("kind", KINDS)
def test_zonotope_vertex_signs_are_the_commands_that_reach_the_vertices(kind, rng):
    """Vertex ``k`` of the torque zonotope is ``A u_k`` with ``u_k = upper`` where ``s_k > 0``, ``lower``
    elsewhere: the hull of all corners, counter-clockwise; for ``N != 2`` it raises naming the alignment."""
    a, lo, hi, act = _actuation(rng, 2, 4, kind)
    s = np.asarray(zonotope_vertex_signs(act))
    commands = np.where(s > 0, hi, lo)
    hull = helpers.convex_hull_2d(ref.corners(a, lo, hi))
    assert helpers.same_cyclic_polygon(commands @ a.T, hull, atol=1e-12)
    helpers.assert_close(commands @ a.T, zonotope_vertices(act), 1e-13)
    with pytest.raises(ValueError, match="alignment"):
        zonotope_vertex_signs(jaxime.Actuation.conventional((1.0, 1.0, 1.0)))


@pytest.mark.parametrize("n,m", [(2, 4), (3, 5), (4, 6)])
def test_facet_normals_are_orthogonal_to_their_generators_and_are_the_hulls(n, m, rng):
    """``facet_normals``: one normal per set of ``N - 1`` generators (``C(M, N - 1)`` of them), each
    orthogonal to exactly those ``N - 1`` generators (in general position); up to sign and scale, the
    zonotope's true facet normals are among them."""
    import itertools

    a, lo, hi, act = _actuation(rng, n, m, "asymmetric")
    normals = np.asarray(facet_normals(act))
    g = a * ref.half_range(lo, hi)[None, :]
    subsets = set(itertools.combinations(range(m), n - 1))
    assert normals.shape == (len(subsets), n)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    dots = np.abs(unit @ (g / np.linalg.norm(g, axis=0)))  # (F, M)
    found = {tuple(np.nonzero(row < 1e-12)[0]) for row in dots}
    assert found == subsets
    hull_normals, _ = ref.zonotope_hrep(a, lo, hi)
    for h in hull_normals:
        assert np.max(np.abs(unit @ h)) > 1 - 1e-9, h


def test_facet_normals_of_dependent_generators_are_zero():
    """Two parallel generators in 3-D span no facet: their cross product is the zero normal."""
    a = np.array([[1.0, 2.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])  # columns 0 and 1 parallel
    normals = np.asarray(facet_normals(jaxime.Actuation.create(a, 1.0)))
    norms = np.linalg.norm(normals, axis=1)
    assert normals.shape == (6, 3) and np.sum(norms == 0) == 1 and np.all(norms[norms > 0] > 1e-3 * np.max(norms))


# -------------------------------------------------------- normalised ellipse


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("n,m", [(2, 3), (2, 4), (3, 6)])
def test_torque_shape_is_inverse_of_PtP(weighting, n, m, rng):
    a, lo, hi, act = _actuation(rng, n, m, "asymmetric")
    p = ref.p_matrix(a, lo, hi, weighting)
    helpers.assert_close(torque_shape(act, weighting), np.linalg.inv(p.T @ p), 1e-11)


def test_weightings_agree_for_equal_limits_and_differ_otherwise(rng):
    a = helpers.random_alignment(rng, 2, 4)
    equal = jaxime.Actuation.create(a, 0.7)
    helpers.assert_close(torque_shape(equal, "paper"), torque_shape(equal, "min-norm"), 1e-12)
    unequal = jaxime.Actuation.create(a, [0.3, 1.0, 2.0, 0.5])
    diff = np.asarray(torque_shape(unequal, "paper")) - np.asarray(torque_shape(unequal, "min-norm"))
    assert np.max(np.abs(diff)) > 1e-3


@pytest.mark.parametrize("weighting", WEIGHTINGS)
def test_torque_ellipse_is_the_scaled_normalised_ellipse(weighting, rng):
    a, lo, hi, act = _actuation(rng, 2, 3, "asymmetric")
    ell = torque_ellipse(act, weighting)
    p = ref.p_matrix(a, lo, hi, weighting)
    c = ref.c_omp(a, lo, hi, weighting)
    helpers.assert_close(ell.c_omp, c, 1e-12)
    helpers.assert_close(ell.weight, c**2 * p.T @ p, 1e-11)
    helpers.assert_close(ell.shape_matrix, np.linalg.inv(c**2 * p.T @ p), 1e-11)
    helpers.assert_close(ell.center, ref.torque_center(a, lo, hi), 1e-14)


# ------------------------------------------------------------------- c_omp

C_OMP_CASES = [(2, 3), (2, 4), (3, 6)]


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n,m", C_OMP_CASES)
def test_c_omp_equals_max_ratio_over_hull_facets(n, m, kind, weighting, rng):
    """The smallest c whose ellipse lies in Z, with Z's facets taken from the hull of its corners."""
    for _ in range(2 if n == 3 else 4):
        a, lo, hi, act = _actuation(rng, n, m, kind)
        got = float(compensation_factor(act, weighting))
        helpers.assert_close(got, ref.c_omp_hull(a, lo, hi, weighting), 1e-12)  # both exact


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("m", [3, 4])
def test_c_omp_agrees_with_bisection_on_sampled_ellipse_containment(m, kind, weighting, rng):
    a, lo, hi, act = _actuation(rng, 2, m, kind)
    got = float(compensation_factor(act, weighting))
    bis = ref.c_omp_bisection(a, lo, hi, weighting)
    # Boundary sampling makes the bisection a lower bound within ~(2 pi / 20000)^2 (a smooth
    # ellipse against a flat facet: second order).
    assert bis <= got * (1 + 1e-12)
    np.testing.assert_allclose(bis, got, rtol=(2 * np.pi / 20000) ** 2)


def _sampling_error_bound(a, lo, hi, n_dirs=200000):
    """A bound on the relative error of ``max h_e / h_Z`` over ``n_dirs`` sampled directions.

    The maximum sits at a facet normal, where ``h_Z = sum_i |n . g_i|`` has a kink: the error is
    first order in the angle to the nearest sample (``pi / n_dirs``), at most that angle times
    the Lipschitz constants of ``log h_e`` and ``log h_Z`` in the angle.
    """
    p = ref.p_matrix(a, lo, hi)
    k = np.linalg.inv(p.T @ p)
    g = a * ref.half_range(lo, hi)[None, :]
    lam = np.linalg.eigvalsh(k)
    t = np.linspace(0, 2 * np.pi, 4096, endpoint=False)
    h_z = np.sum(np.abs(np.stack([np.cos(t), np.sin(t)], 1) @ g), 1)
    return np.pi / n_dirs * (np.sqrt(lam[-1] / lam[0]) + np.sum(np.linalg.norm(g, axis=0)) / np.min(h_z))


@pytest.mark.parametrize("m", [3, 4])
def test_c_omp_agrees_with_sampled_support_functions(m, rng):
    """A lower bound, short by no more than the sampling error (first order: the ratio peaks at a kink)."""
    a, lo, hi, act = _actuation(rng, 2, m, "symmetric")
    got = float(compensation_factor(act))
    sampled = ref.c_omp_support_sampling(a, lo, hi)
    assert sampled <= got * (1 + 1e-12)
    assert got - sampled <= _sampling_error_bound(a, lo, hi) * got, (got - sampled) / got


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n,m", C_OMP_CASES)
def test_scaled_ellipse_is_inscribed_in_the_zonotope(n, m, kind, weighting, rng):
    """Inside (every facet's support ratio <= 1), touching (max ratio == 1), and 1.001x larger is outside."""
    a, lo, hi, act = _actuation(rng, n, m, kind)
    ell = torque_ellipse(act, weighting)
    shape, center = np.asarray(ell.shape_matrix), np.asarray(ell.center)
    normals, offsets = ref.zonotope_hrep(a, lo, hi)
    support = np.sqrt(np.einsum("fi,ij,fj->f", normals, shape, normals))
    ratio = support / (offsets - normals @ center)
    assert np.all(ratio <= 1 + 1e-12)
    np.testing.assert_allclose(np.max(ratio), 1.0, rtol=0, atol=1e-12)
    assert np.max(ratio * 1.001) > 1  # the 1.001x ellipse crosses a facet
    if n == 2:
        w, v = np.linalg.eigh(shape)
        root = v @ np.diag(np.sqrt(w)) @ v.T
        t = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
        pts = center + np.stack([np.cos(t), np.sin(t)], 1) @ root.T
        assert np.all(helpers.polygon_contains(normals, offsets, pts, tol=1e-9))
        big = center + 1.001 * (pts - center)
        assert not np.all(helpers.polygon_contains(normals, offsets, big))


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_c_omp_is_one_for_one_motor_per_joint(n, kind, weighting, rng):
    lo, hi = helpers.random_limits(rng, n, kind)
    act = jaxime.Actuation.create(np.eye(n), lower=lo, upper=hi)
    np.testing.assert_allclose(float(compensation_factor(act, weighting)), 1.0, rtol=1e-12)


def test_c_omp_is_one_for_any_square_alignment_min_norm(rng):
    """A square A maps the unit ball inscribed in the box onto the ellipse inscribed in Z."""
    for n in (2, 3):
        a, lo, hi, act = _actuation(rng, n, n, "asymmetric")
        np.testing.assert_allclose(float(compensation_factor(act)), 1.0, rtol=1e-12)


def test_c_omp_is_at_most_one_for_min_norm(rng):
    """The min-norm ellipse is the image of the unit ball, which lies in the box: c_omp <= 1."""
    for n, m in ((2, 3), (2, 5), (3, 6)):
        a, lo, hi, act = _actuation(rng, n, m, "asymmetric")
        c = float(compensation_factor(act))
        assert 0 < c <= 1 + 1e-12


def test_c_omp_is_invariant_to_scaling_every_limit(rng):
    a, lo, hi, act = _actuation(rng, 2, 4, "asymmetric")
    scaled = jaxime.Actuation.create(a, lower=3.7 * lo, upper=3.7 * hi)
    for w in WEIGHTINGS:
        c_scaled, c = float(compensation_factor(scaled, w)), float(compensation_factor(act, w))
        np.testing.assert_allclose(c_scaled, c, rtol=1e-12)


def test_c_omp_of_the_paper_biarticular_arm_is_one_over_sqrt_two():
    act = jaxime.Actuation.biarticular()
    for w in WEIGHTINGS:
        np.testing.assert_allclose(float(compensation_factor(act, w)), 1 / np.sqrt(2), rtol=1e-12)


# ----------------------------------------------- the paper's eqs. (20)-(23)

PAPER_LIMITS = [
    (2 / 3, 2 / 3, 2 / 3),  # Section III
    (0.2, 0.2, 0.2),  # Table IV's bi-articular arm
    (0.15, 0.15, 0.3),  # Table IV's big bi-articular arm
    (1.0, 0.4, 0.7),
    (0.3, 1.2, 0.5),
    (1.0, 0.1, 0.5),  # edge C-C' decides
]


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("lims", PAPER_LIMITS)
def test_paper_eqs_21_22_are_the_touching_conditions_of_edges_A_and_B(lims, weighting):
    ca, cb, _, _ = ref.c_omp_paper_2x3(lims, weighting)
    da, db, _, _ = ref.c_omp_paper_2x3_derived(lims, weighting)
    np.testing.assert_allclose([ca, cb], [da, db], rtol=1e-12)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("lims", PAPER_LIMITS)
def test_paper_eq_20_with_derived_edge_factors_equals_c_omp(lims, weighting):
    """``c_omp = max(c_A, c_B, c_C)`` holds once (23) has its square root."""
    act = jaxime.Actuation.biarticular(lims)
    _, _, _, c = ref.c_omp_paper_2x3_derived(lims, weighting)
    np.testing.assert_allclose(float(compensation_factor(act, weighting)), c, rtol=1e-12)
    a = np.array([[1.0, 0, 1], [0, 1, 1]])
    np.testing.assert_allclose(ref.c_omp_hull(a, -np.array(lims), np.array(lims), weighting), c, rtol=1e-12)


@pytest.mark.parametrize("weighting", WEIGHTINGS)
@pytest.mark.parametrize("lims", PAPER_LIMITS)
def test_paper_eq_23_as_printed_is_the_square_of_c_C(lims, weighting):
    """Documents a typo: (23) lacks a square root, ``c_C(printed) = c_C^2``, so it is wrong unless c_C = 1."""
    _, _, cc_printed, _ = ref.c_omp_paper_2x3(lims, weighting)
    _, _, cc, _ = ref.c_omp_paper_2x3_derived(lims, weighting)
    np.testing.assert_allclose(cc_printed, cc**2, rtol=1e-12)
    assert abs(cc_printed - cc) > 1e-3


def test_paper_eq_20_as_printed_gives_a_wrong_c_omp_when_edge_C_decides():
    """With unequal mono-articular limits edge C-C' decides, and the printed (23) underestimates c_omp.

    (With the paper's own equal limits edges A and B decide, so the typo does not show there.)
    """
    lims = (1.0, 0.1, 0.5)
    act = jaxime.Actuation.biarticular(lims)
    ca, cb, cc_printed, c_printed = ref.c_omp_paper_2x3(lims)
    _, _, cc, c = ref.c_omp_paper_2x3_derived(lims)
    assert cc > max(ca, cb)  # edge C decides
    np.testing.assert_allclose(float(compensation_factor(act)), c, rtol=1e-12)
    assert c_printed < c * (1 - 1e-3)
    # At the paper's limits the printed formula happens to give the right value.
    _, _, _, c_paper = ref.c_omp_paper_2x3((2 / 3, 2 / 3, 2 / 3))
    np.testing.assert_allclose(c_paper, 1 / np.sqrt(2), rtol=1e-12)
