"""The exact force polytope ``{F : Q (F - F_bias) in Z}`` against a brute-force hull.

The contract tested (``jaxime.force_polytope``; the module skips if it is absent):

    poly = jaxime.force_polytope(arm, actuation, q, qd=None, inv_mass=0.0)

with leading batch axes as :func:`jaxime.extended_ime`, and fields

- ``vertices``: ``(..., K, 2)``, counter-clockwise (``K = 2M`` for a 2-link arm; repeated
  or collinear points allowed where generators are parallel; slots past ``count`` repeat
  the first vertex),
- ``normals``: ``(..., F, 2)`` unit outward facet normals (zero where a facet does not
  exist) and ``offsets``: ``(..., F)``, the polytope being ``{F : normals @ F <= offsets}``,
- ``inradius``: ``(...)``, the distance from ``F_bias`` to the boundary, 0 if outside (the
  force guaranteed in every direction),
- ``center``: ``F_bias``; ``count``: the number of distinct vertices.

For a redundant arm the polygon is the slice ``{F : Q F - b in Z}`` (``b`` the
torque bias of the minimum-norm dynamics), checked against a brute-force slice.
"""

import numpy as np
import pytest

import jax
import jax.numpy as jnp

import helpers
import jaxime
import reference as ref

force_polytope = getattr(jaxime, "force_polytope", None)
pytestmark = pytest.mark.skipif(force_polytope is None, reason="jaxime.force_polytope does not exist yet")

FIELDS = {
    "vertices": ("vertices",),
    "normals": ("normals", "facet_normals"),
    "offsets": ("offsets", "facet_offsets"),
    "inradius": ("inradius", "w_exact", "guaranteed_force"),
}

INV_MASSES = np.array([0.0, 0.3, 2.0, 10.0])


def _get(poly, name):
    for attr in FIELDS[name]:
        if hasattr(poly, attr):
            return np.asarray(getattr(poly, attr))
    raise AttributeError(f"force polytope has none of {FIELDS[name]}")


def _case(seed, m, kind):
    rng = np.random.default_rng(seed)
    params = helpers.random_arm_params(rng, 2)
    a = helpers.random_alignment(rng, 2, m)
    lo, hi = helpers.random_limits(rng, m, kind)
    q = np.stack([helpers.random_regular_posture(rng, 2) for _ in range(4)])
    qd = rng.normal(size=(4, 2))
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    return ref.Arm(**params), arm, a, lo, hi, act, q, qd


CASES = [(1, 3, "symmetric"), (2, 3, "asymmetric"), (3, 4, "symmetric"), (4, 4, "one-sided"), (5, 2, "asymmetric")]
IDS = [f"2x{m}-{kind}" for _, m, kind in CASES]


def _evaluate(seed, m, kind):
    rarm, arm, a, lo, hi, act, q, qd = _case(seed, m, kind)
    poly = force_polytope(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    ime = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    refs = [ref.force_polytope(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, INV_MASSES[k]) for k in range(4)]
    return poly, ime, refs, m


@pytest.mark.parametrize("seed,m,kind", CASES, ids=IDS)
def test_polytope_vertices_are_the_brute_force_hull_counter_clockwise(seed, m, kind):
    poly, _, refs, m = _evaluate(seed, m, kind)
    verts = _get(poly, "vertices")
    assert verts.shape == (4, 2 * m, 2)
    for k in range(4):
        hull = refs[k][0]
        scale = np.max(np.abs(hull))
        got = helpers.drop_collinear(verts[k], 1e-12 * scale)
        assert helpers.signed_area(got) > 0  # counter-clockwise
        assert helpers.same_cyclic_polygon(got, hull, atol=1e-9 * scale), (got, hull)


@pytest.mark.parametrize("seed,m,kind", CASES, ids=IDS)
def test_polytope_facets_are_consistent_with_its_vertices(seed, m, kind):
    poly, _, refs, _ = _evaluate(seed, m, kind)
    verts, normals, offsets = _get(poly, "vertices"), _get(poly, "normals"), _get(poly, "offsets")
    for k in range(4):
        scale = np.max(np.abs(verts[k]))
        np.testing.assert_allclose(np.linalg.norm(normals[k], axis=-1), 1.0, rtol=1e-12)
        slack = offsets[k][None, :] - verts[k] @ normals[k].T  # (vertices, facets)
        assert np.all(slack >= -1e-9 * scale)  # every vertex inside every facet
        assert np.all(np.sum(np.abs(slack) <= 1e-9 * scale, 0) >= 2)  # each facet holds an edge
        # the same half-planes as the brute-force hull (each reference edge is one of them)
        rn, ro = refs[k][1], refs[k][2]
        for n_ref, o_ref in zip(rn, ro):
            match = np.max(normals[k] @ n_ref)
            i = int(np.argmax(normals[k] @ n_ref))
            assert match > 1 - 1e-9
            np.testing.assert_allclose(offsets[k][i], o_ref, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("seed,m,kind", CASES, ids=IDS)
def test_polytope_inradius_is_the_distance_from_the_bias_to_the_boundary(seed, m, kind):
    poly, ime, refs, _ = _evaluate(seed, m, kind)
    inradius = _get(poly, "inradius")
    assert inradius.shape == (4,)
    for k in range(4):
        helpers.assert_close(inradius[k], refs[k][3], 1e-9)
        # brute force another way: distance from F_bias to every hull edge segment
        hull, fb = refs[k][0], np.asarray(ime.bias[k])
        d = []
        for p0, p1 in zip(hull, np.roll(hull, -1, 0)):
            t = np.clip((fb - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0)), 0, 1)
            d.append(np.linalg.norm(p0 + t * (p1 - p0) - fb))
        if refs[k][3] > 0:  # F_bias inside
            helpers.assert_close(inradius[k], min(d), 1e-9)


@pytest.mark.parametrize("seed,m,kind", CASES, ids=IDS)
def test_ellipse_lies_inside_the_polytope_and_touches_it(seed, m, kind):
    poly, ime, refs, _ = _evaluate(seed, m, kind)
    for k in range(4):
        hull, normals, offsets, _ = refs[k]
        center, shape = np.asarray(ime.center[k]), np.asarray(ime.shape_matrix[k])
        w, v = np.linalg.eigh(shape)
        root = v @ np.diag(np.sqrt(w)) @ v.T
        t = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
        pts = center + np.stack([np.cos(t), np.sin(t)], 1) @ root.T
        scale = np.max(np.abs(hull))
        assert np.all(helpers.polygon_contains(normals, offsets, pts, tol=1e-9 * scale))
        # touching: the largest support ratio over facets is exactly 1 (c_omp makes it inscribed)
        ratio = np.sqrt(np.einsum("fi,ij,fj->f", normals, shape, normals)) / (offsets - normals @ center)
        np.testing.assert_allclose(np.max(ratio), 1.0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("seed,m", [(1, 3), (3, 4), (6, 5)])
def test_w_m_is_at_most_the_inradius_for_symmetric_limits(seed, m):
    rarm, arm, a, lo, hi, act, q, qd = _case(seed, m, "symmetric")
    poly = force_polytope(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    ime = jaxime.extended_ime(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    assert np.all(np.asarray(ime.w_m) <= _get(poly, "inradius") * (1 + 1e-12))


def test_paper_simulation_polytope_is_the_hexagon_through_Q_inverse():
    """Section III: qd = 0, horizontal plane, Mp = 0.5 kg: F_bias = 0 and the polytope is Q^-1 Z."""
    arm = jaxime.PlanarArm.paper_simulation()
    act = jaxime.Actuation.biarticular()
    q = jnp.asarray([[0.5, 1.5], [1.0, 1.0], [-0.3, 2.2], [0.8, 0.6]])
    poly = force_polytope(arm, act, q, None, jnp.full(4, 2.0))
    rarm = ref.Arm(np.ones(2), np.array([1.0, 0.5]), np.full(2, 0.5), np.array([1.0, 0.5]) / 12, np.zeros(2))
    a = np.array([[1.0, 0, 1], [0, 1, 1]])
    lim = np.full(3, 2 / 3)
    for k in range(4):
        hull = ref.force_polytope(ref.dynamics(rarm, np.asarray(q[k])), a, -lim, lim, 2.0)[0]
        got = helpers.drop_collinear(_get(poly, "vertices")[k], 1e-12)
        assert len(got) == 6
        assert helpers.same_cyclic_polygon(got, hull, atol=1e-9 * np.max(np.abs(hull)))


# ------------------------------------------------------------- redundant arm


def _redundant_inputs(seed, kind, bias_scale=0.1):
    """A 3-link arm with a 3x4 alignment; ``bias_scale`` shrinks gravity and speeds so that
    F_bias is a feasible force (inside the slice)."""
    rng = np.random.default_rng(seed)
    params = helpers.random_arm_params(rng, 3)
    params["gravity"] = params["gravity"] * bias_scale
    a = helpers.random_alignment(rng, 3, 4)
    lo, hi = helpers.random_limits(rng, 4, kind)
    lo, hi = lo / bias_scale**0.5, hi / bias_scale**0.5
    q = np.stack([helpers.random_regular_posture(rng, 3) for _ in range(4)])
    qd = rng.normal(size=(4, 3)) * bias_scale
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    rarm = ref.Arm(**params)
    refs = [ref.force_polytope_slice(ref.dynamics(rarm, q[k], qd[k]), a, lo, hi, INV_MASSES[k]) for k in range(4)]
    return params, a, lo, hi, q, qd, arm, act, refs


def _check_slice(poly, ref_poly):
    verts, count = np.asarray(poly.vertices), int(poly.count)
    normals, offsets = np.asarray(poly.normals), np.asarray(poly.offsets)
    hull, rn, ro, rr = ref_poly
    scale = np.max(np.abs(hull))
    got = helpers.drop_collinear(verts[:count], 1e-12 * scale)
    assert helpers.signed_area(got) > 0
    assert helpers.same_cyclic_polygon(got, hull, atol=1e-9 * scale), (got, hull)
    np.testing.assert_array_equal(verts[count:], np.broadcast_to(verts[0], verts[count:].shape))
    ok = np.linalg.norm(normals, axis=-1) > 0
    assert np.all(verts[:count] @ normals[ok].T <= offsets[ok] + 1e-9 * scale)
    helpers.assert_close(float(poly.inradius), rr, 1e-9, atol=1e-12 * scale)


@pytest.mark.parametrize("seed,kind", [(7, "symmetric"), (8, "asymmetric"), (9, "one-sided")])
def test_redundant_polytope_is_the_brute_force_slice(seed, kind):
    params, a, lo, hi, q, qd, arm, act, refs = _redundant_inputs(seed, kind)
    for k in range(4):
        poly = force_polytope(arm, act, jnp.asarray(q[k]), jnp.asarray(qd[k]), float(INV_MASSES[k]))
        _check_slice(poly, refs[k])


def test_redundant_polytope_batches_like_single_postures():
    params, a, lo, hi, q, qd, arm, act, refs = _redundant_inputs(7, "symmetric")
    poly = force_polytope(arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    assert poly.vertices.shape[:1] == (4,) and poly.inradius.shape == (4,)
    for k in range(4):
        _check_slice(jax_tree_index(poly, k), refs[k])


def jax_tree_index(tree, k):
    return jax.tree_util.tree_map(lambda x: x[k], tree)


def test_redundant_polytope_vertices_are_in_cyclic_order_when_the_bias_is_infeasible():
    """One-sided (pull-only) bounds put F_bias on or outside the polygon; the vertices must still run ccw."""
    rng = np.random.default_rng(7)
    params = helpers.random_arm_params(rng, 3)
    a = helpers.random_alignment(rng, 3, 4)
    lo, hi = np.zeros(4), np.full(4, 1.0)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    helpers.random_regular_posture(rng, 3), rng.normal(size=3)  # skip one draw: the second posture is the case
    q, qd = helpers.random_regular_posture(rng, 3), rng.normal(size=3)
    poly = force_polytope(arm, act, jnp.asarray(q), jnp.asarray(qd), 2.0)
    want = ref.force_polytope_slice(ref.dynamics(ref.Arm(**params), q, qd), a, lo, hi, 2.0)
    assert want[3] == 0.0  # F_bias is a vertex: zero torque is a corner of Z
    _check_slice(poly, want)


def test_redundant_ellipse_at_rest_without_gravity_lies_inside_the_slice():
    """b = 0 and symmetric bounds: every force of the ellipse needs a torque inside the torque ellipse, so inside Z."""
    rng = np.random.default_rng(10)
    params = helpers.random_arm_params(rng, 3, gravity=False)
    a = helpers.random_alignment(rng, 3, 4)
    lo, hi = helpers.random_limits(rng, 4, "symmetric")
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    for k in range(4):
        q = helpers.random_regular_posture(rng, 3)
        d = ref.dynamics(ref.Arm(**params), q)
        hull, normals, offsets, rr = ref.force_polytope_slice(d, a, lo, hi, INV_MASSES[k])
        ime = jaxime.extended_ime(arm, act, jnp.asarray(q), None, float(INV_MASSES[k]))
        poly = force_polytope(arm, act, jnp.asarray(q), None, float(INV_MASSES[k]))
        center, shape = np.asarray(ime.center), np.asarray(ime.shape_matrix)
        support = np.sqrt(np.einsum("fi,ij,fj->f", normals, shape, normals))
        assert np.all(support + normals @ center <= offsets + 1e-9 * np.max(np.abs(hull)))
        assert float(ime.w_m) <= float(poly.inradius) * (1 + 1e-12)
        helpers.assert_close(float(poly.inradius), rr, 1e-9)
