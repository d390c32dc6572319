"""The exact force polytope ``{F : Q F + b in Z}`` against independent references.

MATH.md, "Exact force polytope" and "Corrected: redundant arms": the actuators reach
the joint torques ``Z = A box(lower, upper)`` and the arm with its load gives
``tau = Q F + b`` (``Q = J^T + inv_mass M J^+``, ``b`` the whole bias torque; the
held end point at ``inv_mass = 0``). The contract tested::

    poly = jaxime.force_polytope(arm, actuation, q, qd=None, inv_mass=0.0)

a :class:`jaxime.Polytope` with the batch ``...`` of :func:`jaxime.extended_ime`:

- ``vertices (..., K, 2)`` counter-clockwise, ``count`` of them, ``vertex_mask`` the
  slots below ``count``; the slots past ``count`` repeat vertex 0;
- ``normals (..., H, 2)`` unit outward and ``offsets (..., H)`` (``inf`` where a facet
  does not exist): the set is ``{F : normals @ F <= offsets}``;
- ``center``: the extended IME's centre, the image of the zonotope's centre
  (``Q^-1 (tc - b)`` for a square arm, ``F_bias`` for symmetric bounds);
- ``bias``: ``F_bias``, the force at zero torque (square arms);
- ``inradius``: the distance from ``center`` to the nearest facet, 0 if ``center`` is
  outside or the set is empty; ``zero_margin``: the same for zero force;
- ``empty``: no command holds the posture; ``unbounded``: a singular held posture.

A square arm's polygon (``N = 2``, one facet pair per actuator) is checked against the
hull of the ``2^M`` mapped corners (``reference.force_polytope``); a redundant arm's
(``N = 3``) against the vertex enumeration of ``{(F, u) : A u = Q F + b, u in box}``
(``reference.polytope``), which ``test_redundant.py`` checks in both readings at large.
The cases put the nearest facet on either side of a facet pair, zero force outside the
polygon (one-sided bounds against gravity), and a redundant arm's centre outside its
polygon (an empty ellipse) or the polygon empty: dropping the ``max(., 0)`` clamp of the
inradius or of the zero margin, or taking one side of each facet pair, fails here
(issue 16, item 6). A square arm's centre is the zonogon's centre of symmetry: inside,
and equally far from both facets of a pair.
"""

import dataclasses
import functools

import helpers
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import jaxime

BATCH = 8
# Held end points and finite loads, at rest and moving, in one batch: one compilation per shape.
INV_MASSES = np.array([0.0, 0.3, 2.0, 10.0, 0.0, 1.0, 0.0, 0.5])
MOVING = np.array([False, True, True, False, True, True, False, True])
DIRECTIONS = ref.unit_directions(48)


@dataclasses.dataclass(frozen=True)
class Case:
    """A random arm under gravity: ``n`` links, ``m`` actuators, bounds of ``kind`` scaled by ``limits``."""

    seed: int
    n: int
    m: int
    kind: str
    limits: float = 1.0

    @property
    def id(self):
        return f"{self.n}x{self.m}-{self.kind}-{self.seed}"


SQUARE = [
    Case(1, 2, 3, "symmetric"),
    Case(2, 2, 3, "asymmetric"),  # zero force inside at some postures, its nearest facet on either side
    Case(3, 2, 4, "symmetric"),
    Case(4, 2, 4, "one-sided"),  # gravity against pull-only bounds: zero force outside everywhere
    Case(5, 2, 2, "asymmetric", 10.0),
]
REDUNDANT = [
    Case(7, 3, 4, "asymmetric", 10.0),
    Case(8, 3, 4, "one-sided", 10.0),  # centre outside (empty ellipse) and empty polygons
]
CASES = SQUARE + REDUNDANT


def _ids(cases):
    return [c.id for c in cases]


@functools.cache
def inputs(case):
    """``(params, A, lo, hi, q, qd)``: numpy float64 from the case's seed."""
    rng = np.random.default_rng(case.seed)
    params = helpers.random_arm_params(rng, case.n)
    a = helpers.random_alignment(rng, case.n, case.m)
    lo, hi = helpers.random_limits(rng, case.m, case.kind)
    q = np.stack([helpers.random_regular_posture(rng, case.n) for _ in range(BATCH)])
    qd = rng.normal(size=(BATCH, case.n)) * MOVING[:, None]
    return params, a, lo * case.limits, hi * case.limits, q, qd


def _numpy(tree):
    return jax.tree_util.tree_map(np.asarray, tree)


def _at(tree, k):
    return jax.tree_util.tree_map(lambda x: x[k], tree)


@functools.cache
def library(case):
    """``(Polytope, ExtendedIME)`` for the case's batch, as numpy arrays."""
    params, a, lo, hi, q, qd = inputs(case)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    args = (arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    return _numpy(jaxime.force_polytope(*args)), _numpy(jaxime.extended_ime(*args))


@dataclasses.dataclass
class Want:
    polygon: ref.Polygon
    center: np.ndarray  # the ellipse's centre
    bias: np.ndarray  # F_bias (square arms)
    ellipse_empty: bool


@functools.cache
def reference(case):
    """One :class:`Want` per posture: the polygon from the mapped corners (square) or the lifted
    vertex enumeration (redundant), the centre and ``F_bias`` by least squares."""
    params, a, lo, hi, q, qd = inputs(case)
    arm = ref.Arm(**params)
    out = []
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k], qd[k])
        ell = ref.ellipse(dyn, a, lo, hi, INV_MASSES[k])
        if case.n == 2:
            hull = ref.force_polytope(dyn, a, lo, hi, INV_MASSES[k])[0]
            want = Want(
                ref.polygon_from_points(hull),
                ref.square_center(dyn, a, lo, hi, INV_MASSES[k]),
                ref.f_bias(dyn, INV_MASSES[k]),
                False,
            )
            helpers.assert_close(want.center, ell.center, 1e-9)  # two routes to the same centre
        else:
            want = Want(ref.polytope(dyn, a, lo, hi, INV_MASSES[k]), ell.center, None, ell.empty)
        out.append(want)
    return out


# ------------------------------------------------------------------ the polygon


@pytest.mark.parametrize("case", SQUARE, ids=_ids(SQUARE))
def test_square_arm_vertices_are_the_hull_of_the_mapped_corners_counter_clockwise(case):
    poly, _ = library(case)
    assert poly.vertices.shape == (BATCH, 2 * case.m, 2)
    np.testing.assert_array_equal(poly.count, 2 * case.m)
    assert np.all(poly.vertex_mask) and not np.any(poly.empty) and not np.any(poly.unbounded)
    for k, want in enumerate(reference(case)):
        scale = want.polygon.scale
        got = helpers.drop_collinear(poly.vertices[k], 1e-12 * scale)
        assert helpers.signed_area(got) > 0
        assert helpers.same_cyclic_polygon(got, want.polygon.vertices, atol=1e-9 * scale), (
            k,
            got,
            want.polygon.vertices,
        )


@pytest.mark.parametrize("case", REDUNDANT, ids=_ids(REDUNDANT))
def test_redundant_arm_polygon_is_the_reference_slice(case):
    """``{F : Q F + b in Z}`` with the whole bias torque; ``count`` vertices, the rest repeat vertex 0."""
    poly, _ = library(case)
    for k, want in enumerate(reference(case)):
        p = want.polygon
        assert bool(poly.empty[k]) == p.empty, k
        count = int(poly.count[k])
        np.testing.assert_array_equal(poly.vertex_mask[k], np.arange(poly.vertices.shape[1]) < count)
        np.testing.assert_array_equal(
            poly.vertices[k][count:], np.broadcast_to(poly.vertices[k][0], poly.vertices[k][count:].shape)
        )
        if p.empty:
            assert count == 0
            continue
        got = helpers.drop_collinear(poly.vertices[k][:count], 1e-12 * p.scale)
        assert helpers.signed_area(got) > 0
        assert helpers.same_cyclic_polygon(got, p.vertices, atol=1e-9 * p.scale), (k, got, p.vertices)


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_facets_are_unit_outward_and_are_the_polygons_edges(case):
    poly, _ = library(case)
    for k, want in enumerate(reference(case)):
        if want.polygon.empty:
            continue
        scale = want.polygon.scale
        verts = poly.vertices[k][: int(poly.count[k])]
        fin = np.isfinite(poly.offsets[k])
        normals, offsets = poly.normals[k][fin], poly.offsets[k][fin]
        np.testing.assert_allclose(np.linalg.norm(normals, axis=-1), 1.0, rtol=1e-12)
        np.testing.assert_array_equal(poly.normals[k][~fin], 0.0)
        slack = offsets[None, :] - verts @ normals.T  # (vertices, facets)
        assert np.all(slack >= -1e-9 * scale)  # every vertex inside every facet
        if case.n == 2:
            assert fin.sum() == 2 * case.m and np.all(
                np.sum(np.abs(slack) <= 1e-9 * scale, 0) >= 2
            )  # each holds an edge
        for n_ref, o_ref in zip(want.polygon.normals, want.polygon.offsets, strict=False):  # each true edge is a facet
            i = int(np.argmax(normals @ n_ref))
            assert normals[i] @ n_ref > 1 - 1e-9, (k, n_ref)
            np.testing.assert_allclose(offsets[i], o_ref, rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_center_is_the_ellipses_and_bias_the_force_at_zero_torque(case):
    poly, ime = library(case)
    for k, want in enumerate(reference(case)):
        helpers.assert_close(poly.center[k], want.center, 1e-9, err_msg=f"center {k}")
        helpers.assert_close(poly.center[k], ime.center[k], 1e-12, err_msg=f"center {k}")
        if case.n == 2:
            helpers.assert_close(poly.bias[k], want.bias, 1e-9, err_msg=f"bias {k}")
            if case.kind == "symmetric":
                helpers.assert_close(poly.center[k], poly.bias[k], 1e-12)


# ------------------------------------------------------------- inradius and zero margin


def _segment_distance(polygon, x):
    """The distance from ``x`` to the polygon's boundary, edge segment by edge segment."""
    v = polygon.vertices
    d = []
    for p0, p1 in zip(v, np.roll(v, -1, 0), strict=False):
        t = np.clip((x - p0) @ (p1 - p0) / ((p1 - p0) @ (p1 - p0)), 0, 1)
        d.append(np.linalg.norm(p0 + t * (p1 - p0) - x))
    return min(d)


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_inradius_is_the_distance_from_the_center_to_the_nearest_facet(case):
    """``max(0, min_i (offset_i - n_i . center))`` of the reference polygon; 0 where empty."""
    poly, _ = library(case)
    for k, want in enumerate(reference(case)):
        p = want.polygon
        expected = 0.0 if p.empty else max(0.0, p.margin(want.center))
        helpers.assert_close(poly.inradius[k], expected, 1e-9, atol=1e-12 * p.scale, err_msg=f"posture {k}")
        if expected > 0:  # another way: the nearest edge segment
            helpers.assert_close(poly.inradius[k], _segment_distance(p, want.center), 1e-9)


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_zero_margin_is_the_distance_from_zero_force_to_the_boundary(case):
    poly, _ = library(case)
    for k, want in enumerate(reference(case)):
        p = want.polygon
        expected = 0.0 if p.empty else max(0.0, p.margin(np.zeros(2)))
        helpers.assert_close(poly.zero_margin[k], expected, 1e-9, atol=1e-12 * p.scale, err_msg=f"posture {k}")
        if expected > 0:
            helpers.assert_close(poly.zero_margin[k], _segment_distance(p, np.zeros(2)), 1e-9)


def _nearest_side(poly, k, x):
    """Which half of the library's facet list (``+`` the first, ``-`` the second) is nearest ``x``."""
    dist = np.where(np.isfinite(poly.offsets[k]), poly.offsets[k] - poly.normals[k] @ x, np.inf)
    return "-" if np.argmin(dist) >= dist.size // 2 else "+"


def test_the_cases_reach_every_regime_of_the_inradius_and_the_zero_margin():
    """The seeds above are chosen so that the tests above see: the nearest facet on each side of
    the facet pairs (for the centre of a redundant arm and for zero force, inside), zero force
    outside, a redundant arm's centre outside a non-empty polygon, and empty polygons."""
    seen = set()
    for case in CASES:
        poly, _ = library(case)
        for k, want in enumerate(reference(case)):
            p = want.polygon
            if p.empty:
                seen.add("empty")
                continue
            assert abs(p.margin(want.center)) > 1e-6 * p.scale and abs(p.margin(np.zeros(2))) > 1e-6 * p.scale
            if p.margin(np.zeros(2)) < 0:
                seen.add("zero outside")
            else:
                seen.add("zero inside, nearest " + _nearest_side(poly, k, np.zeros(2)))
            if case.n == 3:
                if p.margin(want.center) < 0:
                    assert want.ellipse_empty
                    seen.add("center outside")
                else:
                    seen.add("center inside, nearest " + _nearest_side(poly, k, want.center))
    assert seen == {
        "empty",
        "zero outside",
        "zero inside, nearest +",
        "zero inside, nearest -",
        "center outside",
        "center inside, nearest +",
        "center inside, nearest -",
    }, seen


# ------------------------------------------------------------------ and the ellipse


def _support(center, shape, d):
    return d @ center + np.sqrt(np.einsum("di,ij,dj->d", d, shape, d))


@pytest.mark.parametrize("case", CASES, ids=_ids(CASES))
def test_ellipse_lies_inside_the_polytope_and_a_square_arms_touches_it(case):
    """Every true edge's support ``n . c + sqrt(n^T S n)`` is at most its offset (1e-9 relative), so
    ``w_m <= inradius``; a square arm's ellipse, the image of the inscribed torque ellipse, touches."""
    poly, ime = library(case)
    for k, want in enumerate(reference(case)):
        p = want.polygon
        if bool(ime.empty[k]):
            assert want.ellipse_empty and float(ime.w_m[k]) == 0.0
            continue
        support = _support(ime.center[k], ime.shape_matrix[k], p.normals)
        assert np.all(support <= p.offsets + 1e-9 * p.scale), k
        assert float(ime.w_m[k]) <= float(poly.inradius[k]) * (1 + 1e-12), k
        if case.n == 2:
            ratio = (support - p.normals @ ime.center[k]) / (p.offsets - p.normals @ ime.center[k])
            np.testing.assert_allclose(np.max(ratio), 1.0, rtol=0, atol=1e-9)


def test_paper_simulation_polytope_is_the_hexagon_through_Q_inverse():
    """Section III: qd = 0, horizontal plane, Mp = 0.5 kg: F_bias = 0 and the polytope is Q^-1 Z."""
    arm = jaxime.PlanarArm.paper_simulation()
    a, lim = np.array([[1.0, 0, 1], [0, 1, 1]]), np.full(3, 2 / 3)
    act = jaxime.Actuation.create(a, lim)
    q = np.tile([[0.5, 1.5], [1.0, 1.0], [-0.3, 2.2], [0.8, 0.6]], (2, 1))
    poly = _numpy(jaxime.force_polytope(arm, act, jnp.asarray(q), jnp.zeros(q.shape), jnp.full(BATCH, 2.0)))
    rarm = ref.Arm(np.ones(2), np.array([1.0, 0.5]), np.full(2, 0.5), np.array([1.0, 0.5]) / 12, np.zeros(2))
    np.testing.assert_array_equal(poly.bias, 0.0)
    for k in range(4):
        hull = ref.force_polytope(ref.dynamics(rarm, q[k]), a, -lim, lim, 2.0)[0]
        got = helpers.drop_collinear(poly.vertices[k], 1e-12)
        assert len(got) == 6
        assert helpers.same_cyclic_polygon(got, hull, atol=1e-9 * np.max(np.abs(hull)))


# ------------------------------------------------------------------ support


@pytest.mark.parametrize("case", [SQUARE[1], REDUNDANT[1]], ids=_ids([SQUARE[1], REDUNDANT[1]]))
def test_polytope_support_is_the_largest_vertex_along_the_direction(case):
    """``polytope_support(poly, d) = max_k d . vertex_k`` over the ``count`` vertices, ``-inf`` where
    empty; directions ``(D, 1, 2)`` broadcast against the batch ``(8,)``."""
    poly, _ = library(case)
    got = np.asarray(
        jax.jit(jaxime.polytope_support)(jax.tree_util.tree_map(jnp.asarray, poly), jnp.asarray(DIRECTIONS[:, None, :]))
    )
    assert got.shape == (len(DIRECTIONS), BATCH)
    for k, want in enumerate(reference(case)):
        if want.polygon.empty:
            np.testing.assert_array_equal(got[:, k], -np.inf)
        else:
            np.testing.assert_allclose(
                got[:, k], want.polygon.support(DIRECTIONS), rtol=0, atol=1e-9 * want.polygon.scale
            )


# ------------------------------------------------------------------ singular postures


def _singular_case(gravity):
    rng = np.random.default_rng(31)
    params = helpers.random_arm_params(rng, 2, gravity)
    a = helpers.random_alignment(rng, 2, 3)
    lo, hi = helpers.random_limits(rng, 3, "asymmetric")
    lo, hi = 10 * lo, 10 * hi
    return params, a, lo, hi


SINGULAR_Q = np.array([[0.7, 0.0], [-1.1, np.pi], [2.0, 2 * np.pi], [0.3, -np.pi]] * 2)
SINGULAR_INV = np.array([0.0] * 4 + [2.0, 0.5, 1e-3, 7.0])


def _singular(gravity):
    params, a, lo, hi = _singular_case(gravity)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    return _numpy(
        jaxime.force_polytope(arm, act, jnp.asarray(SINGULAR_Q), jnp.zeros(SINGULAR_Q.shape), jnp.asarray(SINGULAR_INV))
    )


def _check_exact_strip(gravity):
    """At a singular held posture the set is exactly ``{F : J^T F + b in Z}``, a strip along the arm:
    its offsets along the strip's normal against linear programming, its zero margin the distance from
    zero force, its inradius measured from the ellipse's centre (the slice of the torque ellipse by the
    torque line ``J^T F + b``), which the IME reports too; no NaN anywhere."""
    params, a, lo, hi = _singular_case(gravity)
    poly = _singular(gravity)
    for f in ("vertices", "normals", "offsets", "center", "bias", "inradius", "zero_margin"):
        assert not np.any(np.isnan(getattr(poly, f))), f
    np.testing.assert_array_equal(poly.unbounded, SINGULAR_INV == 0)
    arm, rarm = jaxime.PlanarArm.create(**params), ref.Arm(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    ime = _numpy(jaxime.extended_ime(arm, act, jnp.asarray(SINGULAR_Q[:4]), jnp.zeros((4, 2)), 0.0))
    for k in range(4):
        dyn = ref.dynamics(rarm, SINGULAR_Q[k])
        b = ref.bias_torque(dyn, 0.0)
        along = ref.e(SINGULAR_Q[k].sum())  # the unbounded direction
        p = ref.perp(along)
        h, _ = ref.lp_support(dyn.J.T, b, a, lo, hi, np.array([p, -p]))
        assert poly.empty[k] == (not np.all(np.isfinite(h)))
        # The strip's two offsets along +-p, and the support along the arm: infinite.
        rows = np.abs(poly.normals[k] @ p) > 1 - 1e-9
        sign = np.sign(poly.normals[k][rows] @ p)
        helpers.assert_close(np.min(poly.offsets[k][rows][sign > 0]), h[0], 1e-9, atol=1e-12)
        helpers.assert_close(np.min(poly.offsets[k][rows][sign < 0]), h[1], 1e-9, atol=1e-12)
        assert jaxime.polytope_support(jax.tree_util.tree_map(jnp.asarray, _at(poly, k)), jnp.asarray(along)) == np.inf
        helpers.assert_close(poly.zero_margin[k], max(0.0, min(h[0], h[1])), 1e-9, atol=1e-12)
        want = ref.slice_ellipse(dyn.J.T, b, a, lo, hi)
        helpers.assert_close(p @ poly.center[k], p @ want.center, 1e-9, atol=1e-12)
        helpers.assert_close(p @ ime.center[k], p @ want.center, 1e-9, atol=1e-12)
        helpers.assert_close(ime.holding[k], want.holding, 1e-9, atol=1e-12)
        assert ime.empty[k] == want.empty and ime.w_v[k] == (0.0 if want.empty else np.inf)
        c = p @ want.center
        helpers.assert_close(poly.inradius[k], max(0.0, min(h[0] - c, h[1] + c)), 1e-9, atol=1e-12)


def test_singular_held_posture_is_the_exact_strip():
    _check_exact_strip(False)


def test_singular_held_strip_is_exact_under_gravity_and_asymmetric_bounds():
    _check_exact_strip(True)


def test_singular_posture_with_a_finite_load_is_flat():
    """A finite load at a singular posture: ``Q`` grows without bound along one direction, the
    polygon collapses to a segment, the inradius and the zero margin are 0."""
    poly = _singular(True)
    for k in range(4, 8):
        assert np.all(np.isfinite(poly.vertices[k])) and not bool(poly.unbounded[k])
        assert poly.inradius[k] == 0.0 and poly.zero_margin[k] == 0.0
        assert abs(helpers.signed_area(poly.vertices[k])) <= 1e-12 * np.max(np.abs(poly.vertices[k])) ** 2


# ------------------------------------------------------------------ batching


def test_batch_shapes_broadcast_like_extended_ime():
    """A posture ``()`` against loads ``(3, 1)`` and postures ``(1, 2)``: the batch ``(3, 2)``."""
    case = SQUARE[1]
    params, a, lo, hi, q, qd = inputs(case)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    loads = np.array([0.0, 0.5, 3.0])[:, None]
    poly = _numpy(
        jaxime.force_polytope(arm, act, jnp.asarray(q[None, :2]), jnp.asarray(qd[None, :2]), jnp.asarray(loads))
    )
    assert (
        poly.vertices.shape == (3, 2, 2 * case.m, 2)
        and poly.inradius.shape == (3, 2)
        and poly.center.shape == (3, 2, 2)
    )
    rarm = ref.Arm(**params)
    for i in range(3):
        for k in range(2):
            dyn = ref.dynamics(rarm, q[k], qd[k])
            hull, *_, inradius = ref.force_polytope(dyn, a, lo, hi, loads[i, 0])
            got = helpers.drop_collinear(poly.vertices[i, k], 1e-12 * np.max(np.abs(hull)))
            assert helpers.same_cyclic_polygon(got, hull, atol=1e-9 * np.max(np.abs(hull)))
            helpers.assert_close(poly.inradius[i, k], inradius, 1e-9)
