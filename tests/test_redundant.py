"""Redundant arms keep the whole bias torque (issue 11, item 4; issue 16, item 1).

MATH.md, "Corrected: redundant arms" and "Two readings of a redundant arm". With the
minimum-norm joint acceleration the arm and its load give ``tau = Q F + b``, where ``b``
is the whole bias torque (``M J^+ (gravity - Jd qd) + C + G`` for a finite load,
``C + G - M J^+ Jd qd`` at the held end point). The contract tested:

- ``redundancy="min-norm"`` (the default): the polytope is ``{F : Q F + b in Z}`` and the
  ellipse the exact slice of the torque ellipse by ``tau = Q F + b``: centre ``F0``,
  matrix ``K / (1 - r^2)``, ``holding = r^2``; ``empty`` (ellipse) when ``r^2 >= 1`` with
  ``w_v = w_m = w_r = 0``; ``empty`` (polytope) when no command in ``Z`` holds the posture.
- ``redundancy="dynamic"``: the forces the arm's own dynamics produce for commands in
  ``Z``: the image of ``Z`` (polytope) and of the torque ellipse (ellipse); ``holding = 0``,
  never empty. In acceleration space at ``mass = 0`` it is Yoshikawa's
  ``xdd = J M^-1 (tau - C - G) + Jd qd``.
- Both readings in force and acceleration space; for square arms both equal today's numbers.

Every expectation comes from ``tests/reference.py`` (numpy float64, imports nothing from
jaxime), which builds these sets from their definitions: the polytope by exact vertex
enumeration of ``{(F, u) : A u = Q F + b, lo <= u <= hi}`` (checked against the 2N
half-planes for ``A = I`` and against linear programming), the slice ellipse by least
squares, the dynamic reading by solving the coupled arm + load equations per command.
The ``test_reference_*`` tests check the reference itself against Newton-Euler torques
and brute force, so that the library tests fail for a wrong library and pass for a right one.

Where CONTEXT.md's API leaves a choice open, these tests take the reading below (change
them here if the library decides otherwise):

- the indices and ``sigma`` are those of ``matrix`` in both readings: ``sigma = sqrt(eig(matrix))``
  descending (``sigma(c P Q) / sqrt(1 - r^2)`` in the min-norm reading), ``w_m`` the shortest
  semi-axis; for an empty ellipse only ``w_v = w_m = w_r = 0``, ``holding`` and ``c_omp`` are checked;
- no floating field of either result is NaN, even when empty (``inf`` offsets are allowed);
- ``Polytope.inradius`` is ``max(0, distance from center to the nearest edge)``, 0 only when the
  polytope is empty or ``center`` outside (so also when the ellipse alone is empty);
- ``bias`` is checked only for square arms (``F_bias``), where its meaning is settled.

Fast (unmarked): force space at (3, 3) in both readings and at (3, 4) in the min-norm reading,
acceleration space at (3, 3) in the dynamic reading, the square arm (2, 3) in the dynamic
reading, the issue's cases and pycapacity; each function compiles once per shape and reading.
Slow: N = 4 and 5, more seeds, the other readings and shapes, ``*_from_dynamics`` against the
planar functions. Force space goes through the planar functions, acceleration space through
``*_from_dynamics``.

pycapacity's conventions (read from ``pycapacity/robot.py`` and ``algorithms.py``, 2.1.9):

- ``robot.force_polytope(J, t_max, t_min, t_bias)`` is ``{f : J^T f = tau - t_bias,
  t_min <= tau <= t_max}``, i.e. ``tau = J^T f + t_bias``: ``t_bias`` is our ``b`` with the
  same sign (``+G`` at rest). Its vertex enumeration rounds the torque vertices to 7
  decimals (``np.around(b_vertex, 7)``) before mapping them through ``pinv(J^T)``, so it
  agrees only to about ``0.5e-7 sqrt(N) |J^T+|`` N absolute, which is just above 1e-8
  relative at some postures; the tolerance is 1e-8 relative plus that bound.
- ``robot.acceleration_polytope(J, M, t_max, t_min, t_bias)`` is
  ``{J M^-1 (tau - t_bias)}``: ``t_bias = C + G`` with our sign, and no ``Jd qd`` term: we add
  ``Jd qd`` to its vertices for a moving arm.
"""

import dataclasses
import functools
import importlib

import helpers
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import jaxime

READINGS = ("min-norm", "dynamic")
BATCH = 8
# Held end points (0) and finite loads in one batch, so that each function compiles once per shape.
INV_MASSES = np.array([0.0, 0.0, 0.3, 1.0, 0.0, 3.0, 0.0, 0.5])
MASSES = np.array([0.0, 0.0, 0.5, 2.0, 0.0, 1.0, 0.0, 3.0])
MOVING = np.array([False, True, True, False, True, True, False, True])
DIRECTIONS = ref.unit_directions(64)


@dataclasses.dataclass(frozen=True)
class Case:
    """A random arm under gravity with ``n`` links, ``m`` actuators and a batch of postures."""

    n: int
    m: int
    box: bool  # A = I (m == n), else a random full-rank alignment
    kind: str  # "symmetric", "asymmetric" or "one-sided" bounds
    scale: float  # limits relative to helpers.random_limits: small enough that some postures cannot be held
    seed: int

    @property
    def id(self):
        return f"{self.n}x{self.m}-{'box' if self.box else 'general'}-{self.kind}-{self.seed}"


# Fast cases share two shapes, (3, 3) and (3, 4) (those of the issue's cases), so that each
# jitted function compiles once per shape and reading: compiling the polytope takes seconds
# per shape on 2 cores. A square random alignment is a general alignment of shape (n, n).
# N = 4 and 5 are slow.
FAST = [
    Case(3, 3, True, "symmetric", 3.0, 1),
    Case(3, 3, True, "asymmetric", 3.0, 2),
    Case(3, 3, True, "one-sided", 10.0, 3),
    Case(3, 3, False, "asymmetric", 10.0, 4),
    Case(3, 4, False, "symmetric", 3.0, 5),
    Case(3, 4, False, "one-sided", 10.0, 6),
]
SLOW = [
    Case(5, 5, True, "asymmetric", 10.0, 7),
    Case(5, 5, False, "one-sided", 30.0, 8),
    Case(4, 4, True, "symmetric", 3.0, 11),
    Case(4, 4, True, "one-sided", 30.0, 12),
    Case(4, 5, False, "asymmetric", 10.0, 13),
    Case(4, 6, False, "one-sided", 30.0, 14),
    Case(5, 6, False, "symmetric", 10.0, 15),
    Case(5, 5, True, "symmetric", 10.0, 16),
    Case(3, 5, False, "asymmetric", 3.0, 17),
    Case(3, 4, False, "asymmetric", 10.0, 18),
]


def _params(cases, readings, fast):
    """``pytest.param(case, reading)``, marked slow unless ``fast(case, reading)``."""
    return [
        pytest.param(c, r, id=f"{c.id}-{r}", marks=[] if fast(c, r) else [pytest.mark.slow])
        for c in cases
        for r in readings
    ]


# Compiling is what costs (a few seconds per function, shape and reading on 2 cores, the
# min-norm slice the most), so the fast set is: force space at (3, 3) in both readings and at
# (3, 4) in the min-norm reading (the audit's shape); acceleration space at (3, 3) in the dynamic
# reading (Yoshikawa, pycapacity). The rest is slow; the min-norm acceleration slice shares the
# force slice's construction with ``R`` in place of ``Q``.
FORCE = _params(FAST + SLOW, READINGS, lambda c, r: c in FAST and (c.m == c.n or r == "min-norm"))
BOTH = [pytest.param(c, id=c.id, marks=[] if c in FAST and c.m == c.n else [pytest.mark.slow]) for c in FAST + SLOW]
ACCEL = _params(FAST + SLOW, READINGS, lambda c, r: c in FAST and c.m == c.n and r == "dynamic")
YOSHIKAWA = [
    pytest.param(c, id=c.id, marks=[] if c in FAST and c.m == c.n else [pytest.mark.slow]) for c in FAST + SLOW
]


# ------------------------------------------------------------------ inputs and results


@functools.cache
def inputs(case):
    """``(params, A, lo, hi, q, qd)`` for a case: numpy, float64, fixed seed."""
    rng = np.random.default_rng(case.seed)
    params = helpers.random_arm_params(rng, case.n)
    a = np.eye(case.n) if case.box else helpers.random_alignment(rng, case.n, case.m)
    lo, hi = helpers.random_limits(rng, case.m, case.kind)
    q = np.stack([helpers.random_regular_posture(rng, case.n) for _ in range(BATCH)])
    qd = rng.normal(size=(BATCH, case.n)) * MOVING[:, None]
    return params, a, lo * case.scale, hi * case.scale, q, qd


def _numpy(tree):
    return jax.tree_util.tree_map(np.asarray, tree)


def _library(params, a, lo, hi, q, qd, loads, space, redundancy):
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    args = (arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(loads))
    if space == "force":
        ime = jaxime.extended_ime(*args, redundancy=redundancy)
        poly = jaxime.force_polytope(*args, redundancy=redundancy)
    else:  # through the dynamics seam, so that both entry points meet the reference
        dyn = jaxime.dynamics(arm, jnp.asarray(q), jnp.asarray(qd))
        ime = jaxime.extended_ime_acceleration_from_dynamics(dyn, act, jnp.asarray(loads), redundancy=redundancy)
        poly = jaxime.acceleration_polytope_from_dynamics(dyn, act, jnp.asarray(loads), redundancy=redundancy)
    return _numpy(ime), _numpy(poly)


def _loads(space):
    return INV_MASSES if space == "force" else MASSES


@functools.cache
def library(case, space="force", redundancy="min-norm"):
    """``(ExtendedIME, Polytope)`` of the library for the case's batch, as numpy arrays."""
    return _library(*inputs(case), _loads(space), space, redundancy)


def _reference(params, a, lo, hi, q, qd, loads, space, redundancy):
    arm = ref.Arm(**params)
    out = []
    for k in range(len(q)):
        dyn = ref.dynamics(arm, q[k], qd[k])
        out.append(
            (
                ref.polytope(dyn, a, lo, hi, loads[k], space, redundancy),
                ref.ellipse(dyn, a, lo, hi, loads[k], space, redundancy),
            )
        )
    return out


@functools.cache
def reference(case, space="force", redundancy="min-norm"):
    """``[(Polygon, Ellipse)]`` of the reference, one per posture of the batch."""
    return _reference(*inputs(case), _loads(space), space, redundancy)


def at(tree, k):
    return jax.tree_util.tree_map(lambda x: x[k], tree)


# ------------------------------------------------------------------ comparisons


def ellipse_support(center, shape_matrix, d):
    """``d . c + sqrt(d^T S d)`` for directions ``d`` ``(D, 2)``."""
    return d @ center + np.sqrt(np.einsum("di,ij,dj->d", d, shape_matrix, d))


def assert_ccw_cycle(vertices, atol):
    """The vertices run once counter-clockwise around their centroid (collinear points allowed)."""
    v = helpers.dedupe_consecutive(np.asarray(vertices), atol)
    rel = v - v.mean(0)
    turn = np.diff(np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]), period=2 * np.pi))
    assert np.all(turn > 0), vertices
    total = np.sum(turn) + np.mod(np.arctan2(rel[0, 1], rel[0, 0]) - np.arctan2(rel[-1, 1], rel[-1, 0]), 2 * np.pi)
    np.testing.assert_allclose(total, 2 * np.pi, rtol=1e-9)


def assert_no_nan(tree, label):
    """No floating field of a result holds NaN (empty sets report zeros, never NaN)."""
    for path, x in jax.tree_util.tree_flatten_with_path(tree)[0]:
        x = np.asarray(x)
        if np.issubdtype(x.dtype, np.floating):
            assert not np.any(np.isnan(x)), f"NaN in {jax.tree_util.keystr(path)} ({label})"


def check_polytope(poly, want, label):
    """The library's polytope at one posture equals the reference polygon."""
    assert_no_nan(poly, label)
    assert bool(poly.empty) == want.empty, f"empty: {bool(poly.empty)} != {want.empty} ({label})"
    if want.empty:
        return
    scale = want.scale
    verts, count = np.asarray(poly.vertices), int(poly.count)
    np.testing.assert_array_equal(verts[count:], np.broadcast_to(verts[0], verts[count:].shape))
    own = verts[:count]
    # the same set: supports along many directions, the vertex set and the area
    got_support = np.max(DIRECTIONS @ own.T, 1)
    np.testing.assert_allclose(got_support, want.support(DIRECTIONS), rtol=0, atol=1e-9 * scale, err_msg=label)
    hull = helpers.convex_hull_2d(own, tol=1e-10)
    assert helpers.same_cyclic_polygon(hull, want.vertices, atol=1e-9 * scale), (label, hull, want.vertices)
    np.testing.assert_allclose(helpers.signed_area(hull), want.area, rtol=1e-9, err_msg=label)
    assert_ccw_cycle(own, 1e-12 * scale)
    # the facets: unit normals, every vertex inside, each true edge among them with its offset
    normals, offsets = np.asarray(poly.normals), np.asarray(poly.offsets)
    fin = np.isfinite(offsets)
    np.testing.assert_allclose(np.linalg.norm(normals[fin], axis=-1), 1.0, rtol=1e-12, err_msg=label)
    assert np.all(own @ normals[fin].T <= offsets[fin] + 1e-9 * scale), label
    for n_ref, o_ref in zip(want.normals, want.offsets, strict=False):
        i = int(np.argmax(normals[fin] @ n_ref))
        assert normals[fin][i] @ n_ref > 1 - 1e-9, (label, n_ref)
        np.testing.assert_allclose(offsets[fin][i], o_ref, rtol=0, atol=1e-9 * scale, err_msg=label)


def check_ellipse(ime, want, label):
    """The library's ellipse at one posture equals the reference ellipse."""
    assert_no_nan(ime, label)
    assert bool(ime.empty) == want.empty, f"empty: {bool(ime.empty)} != {want.empty} ({label})"
    helpers.assert_close(ime.holding, want.holding, 1e-9, atol=1e-12, err_msg=f"holding {label}")
    helpers.assert_close(ime.c_omp, want.c_omp, 1e-9, err_msg=f"c_omp {label}")
    if want.empty:
        for name in ("w_v", "w_m", "w_r"):
            assert float(getattr(ime, name)) == 0.0, f"{name} of an empty ellipse ({label})"
        return
    for name in ("matrix", "shape_matrix", "center", "sigma", "w_v", "w_m", "w_r"):
        helpers.assert_close(getattr(ime, name), getattr(want, name), 1e-9, err_msg=f"{name} {label}")


def nonempty_postures(case, space="force"):
    return [k for k, (p, e) in enumerate(reference(case, space)) if not e.empty]


# ------------------------------------------------------------ the reference itself


def test_reference_bias_torque_is_the_newton_euler_torque_of_the_minimum_norm_motion(rng):
    """``Q F + b`` is the torque Newton-Euler needs to apply ``F`` with ``qdd = J^+ (xdd - Jd qd)``."""
    for n in (3, 4, 5):
        arm = ref.Arm(**helpers.random_arm_params(rng, n))
        q, qd = helpers.random_regular_posture(rng, n), rng.normal(size=n)
        dyn = ref.dynamics(arm, q, qd)
        for load in (0.0, 0.4, 3.0):
            force, xdd = rng.normal(size=2) * 5, rng.normal(size=2)
            qm, b = ref.task_map(dyn, load)
            helpers.assert_close(qm @ force + b, ref.min_norm_torque(arm, q, qd, force, load), 1e-12)
            rm, ba = ref.task_map(dyn, load, "acceleration")
            helpers.assert_close(rm @ xdd + ba, ref.min_norm_torque_acceleration(arm, q, qd, xdd, load), 1e-12)


def test_reference_dynamic_response_solves_the_equations_of_motion(rng):
    for n in (3, 5):
        arm = ref.Arm(**helpers.random_arm_params(rng, n))
        q, qd = helpers.random_regular_posture(rng, n), rng.normal(size=n)
        dyn = ref.dynamics(arm, q, qd)
        tau = rng.normal(size=(3, n)) * 3
        for inv_mass in (0.0, 0.5):
            qdd, force = ref.dynamic_response(dyn, tau, inv_mass)
            for k in range(3):
                helpers.assert_close(ref.rnea(arm, q, qd, qdd[k], arm.gravity) + dyn.J.T @ force[k], tau[k], 1e-12)
                xdd = dyn.J @ qdd[k] + dyn.jdqd
                helpers.assert_close(
                    xdd, inv_mass * force[k] + arm.gravity if inv_mass > 0 else np.zeros(2), 1e-12, atol=1e-12
                )
        # acceleration space: F / mass + gravity at a finite mass, Yoshikawa's map at mass 0
        ta, t0 = ref.dynamic_affine_acceleration(dyn, 2.0)
        tf, f0 = ref.dynamic_affine(dyn, 0.5)
        helpers.assert_close(ta, tf / 2.0, 1e-12)
        helpers.assert_close(t0, f0 / 2.0 + arm.gravity, 1e-12)
        ta, t0 = ref.dynamic_affine_acceleration(dyn, 0.0)
        jmi = dyn.J @ np.linalg.inv(dyn.M)
        helpers.assert_close(ta, jmi, 1e-12)
        helpers.assert_close(t0, dyn.jdqd - jmi @ dyn.h, 1e-12)


@pytest.mark.parametrize("n,m,box", [(3, 3, True), (3, 4, False), (5, 6, False)])
def test_reference_polytope_is_the_set_of_forces_some_command_gives(rng, n, m, box):
    """Three algorithms agree (vertex enumeration, half-planes for A = I, LP support), and a force
    is inside iff the Newton-Euler torque of its minimum-norm motion is in Z (LP membership)."""
    from scipy.optimize import linprog

    arm = ref.Arm(**helpers.random_arm_params(rng, n))
    a = np.eye(n) if box else helpers.random_alignment(rng, n, m)
    lo, hi = helpers.random_limits(rng, m, "asymmetric")
    q, qd = helpers.random_regular_posture(rng, n), rng.normal(size=n)
    dyn = ref.dynamics(arm, q, qd)
    # limits a few times the bias torque, so that the posture can be held
    size = 3 * max(np.max(np.abs(ref.bias_torque(dyn, x))) for x in (0.0, 0.7))
    lo, hi = lo * size, hi * size
    for inv_mass in (0.0, 0.7):
        qm, b = ref.task_map(dyn, inv_mass)
        poly = ref.slice_polygon(qm, b, a, lo, hi)
        assert not poly.empty and poly.area > 0
        h_lp, _ = ref.lp_support(qm, b, a, lo, hi, DIRECTIONS[::4])
        np.testing.assert_allclose(h_lp, poly.support(DIRECTIONS[::4]), rtol=0, atol=1e-11 * poly.scale)
        if box:
            assert helpers.same_cyclic_polygon(
                ref.box_slice_polygon(qm, b, lo, hi).vertices, poly.vertices, 1e-11 * poly.scale
            )
        if n == 3:
            hull = ref.force_polytope_slice(dyn, a, lo, hi, inv_mass)[0]
            assert helpers.same_cyclic_polygon(
                helpers.drop_collinear(hull, 1e-12 * poly.scale), poly.vertices, 1e-9 * poly.scale
            )
        low, high = poly.vertices.min(0), poly.vertices.max(0)
        for force in low - 0.1 * (high - low) + rng.random((25, 2)) * 1.2 * (high - low):
            margin = poly.margin(force)
            if abs(margin) < 1e-7 * poly.scale:
                continue
            tau = ref.min_norm_torque(arm, q, qd, force, inv_mass)
            res = linprog(np.zeros(m), A_eq=a, b_eq=tau, bounds=list(zip(lo, hi, strict=False)), method="highs")
            assert (res.status == 0) == (margin > 0)


def test_reference_slice_ellipse_is_the_torque_ellipse_through_the_dynamics(rng):
    """Forces on the slice's boundary need torques on the torque ellipse's boundary; F0 and r^2
    agree with MATH.md's closed form; the slice lies in the polytope, the dynamic reading contains it."""
    arm = ref.Arm(**helpers.random_arm_params(rng, 4))
    a = helpers.random_alignment(rng, 4, 5)
    lo, hi = helpers.random_limits(rng, 5, "asymmetric")
    lo, hi = lo * 10, hi * 10
    q, qd = helpers.random_regular_posture(rng, 4), rng.normal(size=4)
    dyn = ref.dynamics(arm, q, qd)
    e_mat, tc, _ = ref.torque_ellipse_weight(a, lo, hi)
    for inv_mass in (0.0, 0.7):
        qm, b = ref.task_map(dyn, inv_mass)
        ell = ref.ellipse(dyn, a, lo, hi, inv_mass)
        assert 0 < ell.holding < 1
        for force in ell.boundary(12):
            d = ref.min_norm_torque(arm, q, qd, force, inv_mass) - tc
            np.testing.assert_allclose(d @ e_mat @ d, 1.0, rtol=1e-12)
        k, d = qm.T @ e_mat @ qm, b - tc
        f0 = -np.linalg.solve(k, qm.T @ e_mat @ d)
        helpers.assert_close(ell.center, f0, 1e-12)
        np.testing.assert_allclose(
            ell.holding, d @ e_mat @ d - d @ e_mat @ qm @ np.linalg.solve(k, qm.T @ e_mat @ d), rtol=1e-11
        )
        helpers.assert_close(ell.matrix, k / (1 - ell.holding), 1e-12)
        poly = ref.polytope(dyn, a, lo, hi, inv_mass)
        assert np.all(ell.support(poly.normals) <= poly.offsets)
        dyn_ell = ref.ellipse(dyn, a, lo, hi, inv_mass, redundancy="dynamic")
        assert np.all(ell.support(DIRECTIONS) <= dyn_ell.support(DIRECTIONS) + 1e-12 * poly.scale)
        # the dynamics realise the min-norm set for the commands tau = Q F + b
        helpers.assert_close(ref.dynamic_response(dyn, poly.vertices @ qm.T + b, inv_mass)[1], poly.vertices, 1e-12)


def test_reference_cases_cover_holdable_unholdable_and_impossible_postures():
    """The fast cases contain all three regimes, and none sits on a knife edge."""
    counts = {"inside": 0, "r2 >= 1": 0, "empty": 0}
    for case in FAST:
        for poly, ell in reference(case):
            assert abs(ell.holding - 1) > 1e-6
            if poly.empty:
                counts["empty"] += 1
                continue
            assert poly.area > 1e-6 * poly.scale**2
            if ell.empty:
                counts["r2 >= 1"] += 1
            else:
                counts["inside"] += 1
    assert min(counts.values()) >= 3, counts


# ------------------------------------------------------------ force space, both readings


@pytest.mark.parametrize("case,redundancy", FORCE)
def test_polytope_is_the_reference_set(case, redundancy):
    """min-norm: ``{F : Q F + b in Z}``; dynamic: the image of Z through the dynamics."""
    _, poly = library(case, "force", redundancy)
    for k, (want, _) in enumerate(reference(case, "force", redundancy)):
        check_polytope(at(poly, k), want, f"{case.id} {redundancy} posture {k}")


@pytest.mark.parametrize("case,redundancy", FORCE)
def test_ellipse_is_the_reference_slice_or_image(case, redundancy):
    ime, _ = library(case, "force", redundancy)
    for k, (_, want) in enumerate(reference(case, "force", redundancy)):
        check_ellipse(at(ime, k), want, f"{case.id} {redundancy} posture {k}")


@pytest.mark.parametrize("case,redundancy", FORCE)
def test_ellipse_lies_inside_the_polytope(case, redundancy):
    """Every facet's support ``n . c + sqrt(n^T S n)`` is at most its offset (1e-9 relative):
    the true facets from the reference and the library's own."""
    ime, poly = library(case, "force", redundancy)
    for k, (want, _) in enumerate(reference(case, "force", redundancy)):
        if bool(ime.empty[k]):
            continue
        center, shape = ime.center[k], ime.shape_matrix[k]
        tol = 1e-9 * max(want.scale, np.max(np.abs(poly.vertices[k])))
        assert np.all(ellipse_support(center, shape, want.normals) <= want.offsets + tol), (case.id, k)
        fin = np.isfinite(poly.offsets[k])
        own = ellipse_support(center, shape, poly.normals[k][fin])
        assert np.all(own <= poly.offsets[k][fin] + tol), (case.id, k)


@pytest.mark.parametrize("case,redundancy", FORCE)
def test_holding_and_empty_flags(case, redundancy):
    """min-norm: ``holding = r^2``; ``r^2 >= 1`` empties the ellipse with zero indices; no command
    holding the posture empties the polytope. dynamic: ``holding = 0`` and nothing is empty."""
    ime, poly = library(case, "force", redundancy)
    for k, (want_poly, want) in enumerate(reference(case)):
        if redundancy == "dynamic":
            assert float(ime.holding[k]) == 0.0 and not bool(ime.empty[k]) and not bool(poly.empty[k])
            continue
        helpers.assert_close(ime.holding[k], want.holding, 1e-9, atol=1e-12)
        assert bool(ime.empty[k]) == (want.holding >= 1)
        assert bool(poly.empty[k]) == want_poly.empty
        if want.holding >= 1:
            assert (ime.w_v[k], ime.w_m[k], ime.w_r[k]) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("case,redundancy", FORCE)
def test_polytope_center_inradius_and_zero_margin(case, redundancy):
    """``center`` is the ellipse's centre; ``inradius`` its distance to the nearest true edge and
    ``zero_margin`` that of zero force (0 outside or when empty)."""
    ime, poly = library(case, "force", redundancy)
    for k, (want, _) in enumerate(reference(case, "force", redundancy)):
        helpers.assert_close(poly.center[k], ime.center[k], 1e-12)
        inr = 0.0 if want.empty else max(0.0, want.margin(ime.center[k]))
        zero = 0.0 if want.empty else max(0.0, want.margin(np.zeros(2)))
        helpers.assert_close(poly.inradius[k], inr, 1e-9, atol=1e-9 * want.scale)
        helpers.assert_close(poly.zero_margin[k], zero, 1e-9, atol=1e-9 * want.scale)


@pytest.mark.parametrize("case", BOTH)
def test_dynamic_reading_contains_the_min_norm_reading(case):
    """The min-norm polytope's vertices lie in the dynamic polytope, its ellipse in the dynamic ellipse."""
    ime, poly = library(case, "force", "min-norm")
    ime_d, poly_d = library(case, "force", "dynamic")
    for k, (want_d, _) in enumerate(reference(case, "force", "dynamic")):
        tol = 1e-9 * want_d.scale
        if not bool(poly.empty[k]):
            verts = poly.vertices[k][: int(poly.count[k])]
            assert np.all(verts @ want_d.normals.T <= want_d.offsets + tol), (case.id, k)
            fin = np.isfinite(poly_d.offsets[k])
            assert np.all(verts @ poly_d.normals[k][fin].T <= poly_d.offsets[k][fin] + tol), (case.id, k)
        if not bool(ime.empty[k]):
            inner = ellipse_support(ime.center[k], ime.shape_matrix[k], DIRECTIONS)
            outer = ellipse_support(ime_d.center[k], ime_d.shape_matrix[k], DIRECTIONS)
            assert np.all(inner <= outer + tol), (case.id, k)


def test_min_norm_is_the_default_reading():
    case = FAST[4]
    params, a, lo, hi, q, qd = inputs(case)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    args = (arm, act, jnp.asarray(q), jnp.asarray(qd), jnp.asarray(INV_MASSES))
    ime, poly = library(case, "force", "min-norm")
    helpers.assert_close(jaxime.extended_ime(*args).matrix, ime.matrix, 1e-15)
    helpers.assert_close(jaxime.force_polytope(*args).vertices, poly.vertices, 1e-15)


@pytest.mark.slow  # compiles every function a second time; the fast tests reach both entry points
@pytest.mark.parametrize("redundancy", READINGS)
def test_from_dynamics_is_the_arm_function(redundancy):
    """``*_from_dynamics(jaxime.dynamics(arm, q, qd), ...)`` is the planar function."""
    case = FAST[0]
    params, a, lo, hi, q, qd = inputs(case)
    arm = jaxime.PlanarArm.create(**params)
    act = jaxime.Actuation.create(a, lower=lo, upper=hi)
    dyn = jaxime.dynamics(arm, jnp.asarray(q), jnp.asarray(qd))
    args = (arm, act, jnp.asarray(q), jnp.asarray(qd))
    for space, other_ime, other_poly in (
        (
            "force",
            jaxime.extended_ime_from_dynamics(dyn, act, jnp.asarray(INV_MASSES), redundancy=redundancy),
            jaxime.force_polytope_from_dynamics(dyn, act, jnp.asarray(INV_MASSES), redundancy=redundancy),
        ),
        (
            "acceleration",
            jaxime.extended_ime_acceleration(*args, jnp.asarray(MASSES), redundancy=redundancy),
            jaxime.acceleration_polytope(*args, jnp.asarray(MASSES), redundancy=redundancy),
        ),
    ):
        ime, poly = library(case, space, redundancy)
        got_ime, got_poly = _numpy(other_ime), _numpy(other_poly)
        for name in ("matrix", "center", "holding", "w_m"):
            helpers.assert_close(getattr(got_ime, name), getattr(ime, name), 1e-12, err_msg=f"{space} {name}")
        for name in ("vertices", "offsets", "inradius"):
            np.testing.assert_allclose(
                getattr(got_poly, name), getattr(poly, name), rtol=1e-12, atol=1e-12, err_msg=f"{space} {name}"
            )


# ------------------------------------------------------------ acceleration space


@pytest.mark.parametrize("case,redundancy", ACCEL)
def test_acceleration_polytope_and_ellipse_are_the_reference(case, redundancy):
    """``{xdd : R xdd + b in Z}`` and its slice ellipse; the dynamic image; the ellipse inside."""
    ime, poly = library(case, "acceleration", redundancy)
    for k, (want_poly, want) in enumerate(reference(case, "acceleration", redundancy)):
        label = f"{case.id} {redundancy} acceleration posture {k}"
        check_polytope(at(poly, k), want_poly, label)
        check_ellipse(at(ime, k), want, label)
        if not want.empty:
            sup = ellipse_support(ime.center[k], ime.shape_matrix[k], want_poly.normals)
            assert np.all(sup <= want_poly.offsets + 1e-9 * want_poly.scale), label


@pytest.mark.parametrize("case", YOSHIKAWA)
def test_dynamic_acceleration_at_zero_mass_is_yoshikawas_map(case):
    """``xdd = J M^-1 (tau - C - G) + Jd qd``: the image of Z's corners and of the torque ellipse."""
    ime, poly = library(case, "acceleration", "dynamic")
    params, a, lo, hi, q, qd = inputs(case)
    arm = ref.Arm(**params)
    e_mat, tc, _ = ref.torque_ellipse_weight(a, lo, hi)
    for k in np.nonzero(MASSES == 0)[0]:
        dyn = ref.dynamics(arm, q[k], qd[k])
        b = dyn.J @ np.linalg.inv(dyn.M)
        want = ref.polygon_from_points((ref.corners(a, lo, hi) - dyn.h) @ b.T + dyn.jdqd)
        check_polytope(at(poly, k), want, f"{case.id} posture {k}")
        helpers.assert_close(ime.center[k], b @ (tc - dyn.h) + dyn.jdqd, 1e-9)
        helpers.assert_close(ime.shape_matrix[k], b @ np.linalg.inv(e_mat) @ b.T, 1e-9)


# ------------------------------------------------------------ square arms


# The min-norm reading of square arms is the default that test_ime.py and test_polytope.py
# check against the same old reference; here it is slow, the dynamic reading fast.
SQUARE = [
    pytest.param(1, 3, "asymmetric", "dynamic", id="2x3-asymmetric-dynamic"),
    pytest.param(1, 3, "asymmetric", "min-norm", id="2x3-asymmetric-min-norm", marks=pytest.mark.slow),
    pytest.param(2, 2, "symmetric", "dynamic", id="2x2-symmetric-dynamic", marks=pytest.mark.slow),
    pytest.param(2, 2, "symmetric", "min-norm", id="2x2-symmetric-min-norm", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("seed,m,kind,redundancy", SQUARE)
def test_square_arms_read_the_same_both_ways_and_as_before(seed, m, kind, redundancy):
    """N = 2: no holding torque is lost (``r = 0``), and the dynamic image ``Q^-1`` is the slice:
    both readings give the old reference's numbers (``ref.ime``, ``ref.force_polytope``)."""
    case = Case(2, m, m == 2, kind, 1.0, seed)
    params, a, lo, hi, q, qd = inputs(case)
    arm = ref.Arm(**params)
    ime, poly = library(case, "force", redundancy)
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k], qd[k])
        old = ref.ime(dyn, a, lo, hi, INV_MASSES[k])
        label = f"{redundancy} posture {k}"
        for name in ("matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r"):
            helpers.assert_close(getattr(ime, name)[k], getattr(old, name), 1e-9, err_msg=f"{name} {label}")
        helpers.assert_close(ime.shape_matrix[k], np.linalg.inv(old.matrix), 1e-9)
        assert float(ime.holding[k]) == pytest.approx(0.0, abs=1e-12) and not bool(ime.empty[k])
        hull = ref.force_polytope(dyn, a, lo, hi, INV_MASSES[k])[0]
        check_polytope(at(poly, k), ref.polygon_from_points(hull), label)


@pytest.mark.slow
@pytest.mark.parametrize("seed,m,kind", [(3, 3, "one-sided"), (4, 2, "asymmetric")])
def test_square_arms_read_the_same_both_ways_in_acceleration_space(seed, m, kind):
    case = Case(2, m, m == 2, kind, 1.0, seed)
    params, a, lo, hi, q, qd = inputs(case)
    arm = ref.Arm(**params)
    for redundancy in READINGS:
        ime, _ = library(case, "acceleration", redundancy)
        for k in range(BATCH):
            old = ref.ime_acceleration(ref.dynamics(arm, q[k], qd[k]), a, lo, hi, MASSES[k])
            for name in ("matrix", "center", "w_v", "w_m", "w_r"):
                helpers.assert_close(
                    getattr(ime, name)[k], getattr(old, name), 1e-9, err_msg=f"{name} {redundancy} {k}"
                )


# ------------------------------------------------------------ the issue's own cases


VERTICAL = {
    "lengths": np.array([0.4, 0.35, 0.25]),
    "masses": np.array([1.0, 0.8, 0.5]),
    "gravity": np.array([0.0, -9.81]),
}
VERTICAL_POSTURES = np.array([[0.3, 0.9, 0.7], [1.2, -0.5, 1.0], [-0.4, 1.4, -0.8]])
# The reference's areas; the issue quotes pycapacity's 268.2, 378.8, 226.6 (the uncorrected
# library gave 297.6, 394.8, 491.6).
VERTICAL_AREAS = np.array([268.1988433234858, 378.75952187263084, 226.64495502304842])
VERTICAL_LIMITS = np.array([6.0, 4.0, 2.0])


def _vertical_inputs():
    """The issue's 3-link arm (thin rods, vertical plane, A = I, limits 6/4/2) at its three
    postures and five more, held and at rest, in a batch of the fast cases' (3, 3) shape."""
    p = dict(VERTICAL, com=VERTICAL["lengths"] / 2, inertia=VERTICAL["masses"] * VERTICAL["lengths"] ** 2 / 12)
    rng = np.random.default_rng(20)
    q = np.concatenate([VERTICAL_POSTURES, [helpers.random_regular_posture(rng, 3) for _ in range(BATCH - 3)]])
    return p, np.eye(3), -VERTICAL_LIMITS, VERTICAL_LIMITS, q, np.zeros((BATCH, 3))


@functools.cache
def vertical(space, redundancy):
    return _library(*_vertical_inputs(), np.zeros(BATCH), space, redundancy)


def test_issue_vertical_arm_polygons_have_the_areas_that_keep_the_holding_torque():
    params, a, lo, hi, q, _qd = _vertical_inputs()
    arm = ref.Arm(**params)
    ime, poly = vertical("force", "min-norm")
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k])
        want = ref.polytope(dyn, a, lo, hi, 0.0)
        check_polytope(at(poly, k), want, f"posture {q[k]}")
        check_ellipse(at(ime, k), ref.ellipse(dyn, a, lo, hi, 0.0), f"posture {q[k]}")
        if k < 3:
            np.testing.assert_allclose(want.area, VERTICAL_AREAS[k], rtol=1e-12)
            np.testing.assert_allclose(want.area, [268.2, 378.8, 226.6][k], atol=0.05)
            # the uncorrected set {F : Q (F - F_bias) in Z}, F_bias = -Q^+ b, is larger
            qm, b = ref.task_map(dyn, 0.0)
            wrong = ref.box_slice_polygon(qm, qm @ np.linalg.pinv(qm) @ b, lo, hi)
            np.testing.assert_allclose(wrong.area, [297.6, 394.8, 491.6][k], atol=0.05)
        if not bool(ime.empty[k]):
            assert np.all(
                ellipse_support(ime.center[k], ime.shape_matrix[k], want.normals) <= want.offsets + 1e-9 * want.scale
            )


AUDIT = {
    "lengths": np.array([1.0, 0.8, 0.6]),
    "alignment": np.array([[1.0, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]]),
    "q": np.array([0.3, 1.0, 0.8]),
}
# From the reference: the torque ellipse's distance to the torque plane, the polygon's area
# and the guaranteed force, held end point.
AUDIT_HOLDING, AUDIT_AREA, AUDIT_W_M = 0.3005712437362731, 1.6466527176965973, 0.42055908181356033


@pytest.mark.parametrize("redundancy", ["min-norm", pytest.param("dynamic", marks=pytest.mark.slow)])
def test_issue_audit_case_pull_only_bounds_keep_the_ellipse_inside(redundancy):
    """Lengths 1/0.8/0.6 (thin 1 kg rods), ``A = [[1,0,0,1],[0,1,0,1],[0,0,1,1]]``, bounds [0, 1],
    q = (0.3, 1.0, 0.8), no gravity, at rest. The uncorrected ellipse (level 1 about ``F0``)
    pokes out of the polygon by 0.139 N at the held end point; the slice (level ``1 - r^2``) is inside."""
    n_links = 3
    lengths = AUDIT["lengths"]
    params = {
        "lengths": lengths,
        "masses": np.ones(n_links),
        "com": lengths / 2,
        "inertia": lengths**2 / 12,
        "gravity": np.zeros(2),
    }
    a, lo, hi = AUDIT["alignment"], np.zeros(4), np.ones(4)
    arm = ref.Arm(**params)
    # More postures of the same arm, where the polygon is proper: at rest without gravity, zero
    # force is a corner of every polygon, and at some postures the polygon is only that point.
    rng, q = np.random.default_rng(21), [AUDIT["q"]]
    while len(q) < BATCH:
        qk = helpers.random_regular_posture(rng, n_links)
        if ref.polytope(ref.dynamics(arm, qk), a, lo, hi, INV_MASSES[len(q)]).area > 1e-2:
            q.append(qk)
    q, qd = np.array(q), np.zeros((BATCH, n_links))
    ime, poly = _library(params, a, lo, hi, q, qd, INV_MASSES, "force", redundancy)
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k])
        want_poly = ref.polytope(dyn, a, lo, hi, INV_MASSES[k], redundancy=redundancy)
        want = ref.ellipse(dyn, a, lo, hi, INV_MASSES[k], redundancy=redundancy)
        label = f"{redundancy} posture {k}"
        check_polytope(at(poly, k), want_poly, label)
        check_ellipse(at(ime, k), want, label)
        if not want.empty:
            sup = ellipse_support(ime.center[k], ime.shape_matrix[k], want_poly.normals)
            assert np.all(sup <= want_poly.offsets + 1e-9 * want_poly.scale), label
    if redundancy == "dynamic":
        return
    dyn = ref.dynamics(arm, AUDIT["q"])
    want_poly, want = ref.polytope(dyn, a, lo, hi, 0.0), ref.ellipse(dyn, a, lo, hi, 0.0)
    np.testing.assert_allclose(
        [want.holding, want_poly.area, want.w_m], [AUDIT_HOLDING, AUDIT_AREA, AUDIT_W_M], rtol=1e-12
    )
    uncorrected = want.support(want_poly.normals) - want.center @ want_poly.normals.T
    uncorrected = want.center @ want_poly.normals.T + uncorrected / np.sqrt(1 - want.holding)
    np.testing.assert_allclose(np.max(uncorrected - want_poly.offsets), 0.139, atol=5e-4)
    np.testing.assert_allclose([ime.holding[0], ime.w_m[0]], [AUDIT_HOLDING, AUDIT_W_M], rtol=1e-9)


# ------------------------------------------------------------ pycapacity


def _pycapacity_tolerance(jac, scale):
    """1e-8 relative, plus pycapacity's rounding of torque vertices to 1e-7 N m mapped by ``pinv(J^T)``."""
    return 1e-8 * scale + 0.5e-7 * np.sqrt(jac.shape[1]) * np.linalg.norm(np.linalg.pinv(jac.T), 2)


def test_pycapacity_force_polytope_with_the_bias_torque_is_the_min_norm_polytope():
    """Held end point: ``robot.force_polytope(J, hi, lo, t_bias=b)`` with ``b = C + G - M J^+ Jd qd``
    (``G`` at rest, the issue's three postures and five more) is the library's min-norm polytope;
    moving, the same ``b`` as ``t_bias``."""
    robot = importlib.import_module("pycapacity.robot")
    params, a, lo, hi, q, qd = _vertical_inputs()
    moving = MOVING & (np.arange(BATCH) >= 3)  # the issue's postures at rest, some others moving
    qd = qd + np.random.default_rng(22).normal(size=qd.shape) * moving[:, None]
    arm = ref.Arm(**params)
    _, poly = _library(params, a, lo, hi, q, qd, np.zeros(BATCH), "force", "min-norm")
    n_compared = 0
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k], qd[k])
        b = ref.bias_torque(dyn, 0.0)
        if not moving[k]:
            helpers.assert_close(b, ref.gravity_torque(arm, q[k]), 1e-12)
        if bool(poly.empty[k]):
            assert ref.polytope(dyn, a, lo, hi, 0.0).empty
            continue
        theirs = ref.polygon_from_points(robot.force_polytope(dyn.J, hi, lo, b).vertices.T)
        verts = poly.vertices[k][: int(poly.count[k])]
        tol = _pycapacity_tolerance(dyn.J, theirs.scale)
        np.testing.assert_allclose(np.max(DIRECTIONS @ verts.T, 1), theirs.support(DIRECTIONS), rtol=0, atol=tol)
        assert helpers.same_cyclic_polygon(helpers.convex_hull_2d(verts, tol=1e-10), theirs.vertices, atol=tol)
        if k < 3:
            np.testing.assert_allclose(theirs.area, [268.2, 378.8, 226.6][k], atol=0.05)
        n_compared += 1
    assert n_compared >= 5


def test_pycapacity_acceleration_polytope_is_the_dynamic_reading_at_zero_mass():
    """``robot.acceleration_polytope(J, M, hi, lo, t_bias=C + G)`` shifted by ``Jd qd`` (which
    pycapacity leaves out) is the library's dynamic acceleration polytope at ``mass = 0``."""
    robot = importlib.import_module("pycapacity.robot")
    params, a, lo, hi, q, qd = _vertical_inputs()
    qd = qd + np.random.default_rng(23).normal(size=qd.shape) * MOVING[:, None]
    arm = ref.Arm(**params)
    _, poly = _library(params, a, lo, hi, q, qd, np.zeros(BATCH), "acceleration", "dynamic")
    for k in range(BATCH):
        dyn = ref.dynamics(arm, q[k], qd[k])
        theirs = robot.acceleration_polytope(dyn.J, dyn.M, hi, lo, dyn.h)
        want = ref.polygon_from_points(theirs.vertices.T + dyn.jdqd)
        verts = poly.vertices[k][: int(poly.count[k])]
        np.testing.assert_allclose(
            np.max(DIRECTIONS @ verts.T, 1), want.support(DIRECTIONS), rtol=0, atol=1e-8 * want.scale
        )
        assert helpers.same_cyclic_polygon(
            helpers.convex_hull_2d(verts, tol=1e-10), want.vertices, atol=1e-8 * want.scale
        )
        # and its half-planes H xdd <= d (shifted by Jd qd) are supporting lines of ours
        h_rows = np.asarray(theirs.H)
        unit = h_rows / np.linalg.norm(h_rows, axis=1, keepdims=True)
        offsets = (np.ravel(theirs.d) + h_rows @ dyn.jdqd) / np.linalg.norm(h_rows, axis=1)
        np.testing.assert_allclose(np.max(unit @ verts.T, 1), offsets, rtol=0, atol=1e-8 * want.scale)
