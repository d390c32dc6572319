"""The public exact polytopes in a spatial task space (``m = 3``) against an independent float64 reference.

``force_polytope_from_dynamics`` and ``acceleration_polytope_from_dynamics`` on random 3-D
``Dynamics``: the maps are rebuilt here in numpy from MATH.md (``Q = J^T + inv_mass M J^+``,
``b = h + M J^+ (gravity - Jd qd)``, the held end point dropping gravity; the dynamic reading
``S F + c = J M^-1 tau`` with ``S = inv_mass I + J M^-1 J^T``, ``c = J M^-1 h - Jd qd + gravity``), and
the sets enumerated by ``tests/reference3.py`` (plane triples, faces of the actuator cube, all
zonotope corners) and hulled by qhull.

Each case compiles once: the arms are module fixtures of one batch size (postures and loads in
one batch), shared by the tests of that case, so that each (shape, reading, space) is one compiled
program; the square arm's two readings are one program. A larger case runs under ``-m slow``.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference3 as ref
from scipy.spatial import QhullError

import jaxime

B = 4
LOADS = np.array([0.0, 0.5, 0.0, 2.0])  # inv_mass per posture: held end points and finite loads
GRAVITY = np.array([0.0, 0.0, -0.981])


def random_arm(rng, N, M=None, singular=False):
    """``(dyn, act)``: ``B`` random postures of an ``N``-joint arm, ``A = I`` or a random ``N x M``."""
    J = rng.normal(size=(B, 3, N))
    if singular:
        J[0, 2] = J[0, 0] - 0.5 * J[0, 1]  # rank 2 at posture 0
    L = rng.normal(size=(B, N, N))
    mass = L @ L.transpose(0, 2, 1) + N * np.eye(N)
    dyn = jaxime.Dynamics.create(
        J, mass, 0.3 * rng.normal(size=(B, N)), jdot_qd=0.1 * rng.normal(size=(B, 3)), gravity=GRAVITY
    )
    A = np.eye(N) if M is None else rng.normal(size=(N, M))
    M = A.shape[1]
    act = jaxime.Actuation.create(A, lower=-rng.uniform(1.0, 3.0, M), upper=rng.uniform(1.0, 3.0, M))
    return dyn, act


def arrays(dyn, act, i):
    J, M, h, jd = (np.asarray(x)[i] for x in (dyn.jacobian, dyn.mass_matrix, dyn.bias, dyn.jdot_qd))
    A, lo, hi = (np.asarray(x) for x in (act.alignment, act.lower, act.upper))
    return J, M, h, jd, A, lo, hi


def reference_points(dyn, act, i, inv_mass, reading, space="force"):
    """Points whose hull is the exact set at posture ``i`` (numpy float64)."""
    J, M, h, jd, A, lo, hi = arrays(dyn, act, i)
    g = GRAVITY if (space == "acceleration" or inv_mass > 0) else np.zeros(3)
    G, tc = ref.generators(A, lo, hi)
    if reading == "dynamic" or J.shape[1] == 3:
        B_ = J @ np.linalg.inv(M)
        if space == "acceleration":  # mass 0: xdd = J M^-1 (tau - h) + Jd qd
            return (B_ @ (ref.zonotope_corners(tc, G) - h).T).T + jd
        S = inv_mass * np.eye(3) + B_ @ J.T
        c = B_ @ h - jd + g
        return np.linalg.solve(S, (ref.zonotope_corners(tc, G) @ B_.T - c).T).T
    pinv = np.linalg.pinv(J)
    if space == "acceleration":  # mass 0: R = M J^+, b = h - M J^+ Jd qd
        Q, b = M @ pinv, h - M @ pinv @ jd
    else:
        Q, b = J.T + inv_mass * M @ pinv, h + M @ pinv @ (g - jd)
    if A.shape[0] == A.shape[1] and np.allclose(A, np.eye(len(A))):
        return ref.box_points(Q, b, lo, hi)
    return ref.slice_points(Q, b, lo, hi, A)


def check_against_reference(poly, points, i, tol=1e-9):
    """Same vertex set as the hull of ``points``; every hull facet is one of ours, all ours hold."""
    verts, qn, qo, volume = ref.hull(points)
    ours = np.asarray(poly.vertices[i])[np.asarray(poly.vertex_mask[i])]
    assert int(poly.count[i]) == len(ours) == len(verts)
    scale = 1.0 + np.max(np.abs(verts))
    dist = np.linalg.norm(ours[:, None] - verts[None], axis=-1)
    assert dist.min(1).max() <= tol * scale and dist.min(0).max() <= tol * scale
    n, o = np.asarray(poly.normals[i]), np.asarray(poly.offsets[i])
    live = np.isfinite(o)
    assert not np.any(np.isnan(o)) and np.all(n[~live] == 0)
    assert np.all(n[live] @ verts.T <= o[live, None] + tol * scale)
    for qn_, qo_ in zip(qn, qo, strict=True):
        assert np.any((np.abs(n[live] @ qn_ - 1) <= 1e-8) & (np.abs(o[live] - qo_) <= tol * scale)), (qn_, qo_)
    assert ref.hull(ours)[3] == pytest.approx(volume, rel=tol)


# (name, N, M or None for A = I): (a) square, (b) box, (c) general alignment.
ARMS = {"square": (3, None), "box": (7, None), "slice": (4, 8), "square-alignment": (3, 5)}


@pytest.fixture(scope="module")
def arms():
    """One random arm per case, built once for the module (fixed seed)."""
    rng = np.random.default_rng(13)
    out = {name: random_arm(rng, N, M) for name, (N, M) in ARMS.items()}
    out["box-singular"] = random_arm(rng, 7, singular=True)
    out["square-singular"] = random_arm(rng, 3, singular=True)
    return out


# (arm, reading, K vertex slots, H half-spaces) as the docstring gives them.
CASES = [
    ("square", "min-norm", 8, 6),
    ("square", "dynamic", 8, 6),  # the same set and the same compiled program
    ("box", "min-norm", 24, 14),
    ("box", "dynamic", 58, 56),
    ("slice", "min-norm", 220, 112),
    ("slice", "dynamic", 74, 72),
    pytest.param("square-alignment", "min-norm", 22, 20, marks=pytest.mark.slow),
]


@pytest.mark.parametrize("name, reading, K, H", CASES, ids=lambda v: str(v))
def test_force_polytope_equals_the_reference_set(name, reading, K, H, arms):
    dyn, act = arms[name]
    poly = jaxime.force_polytope_from_dynamics(dyn, act, LOADS, redundancy=reading)
    assert poly.vertices.shape == (B, K, 3) and poly.normals.shape == (B, H, 3)
    empty = np.asarray(poly.empty)
    assert not np.any(np.asarray(poly.unbounded))
    for i in range(B):
        if empty[i]:
            with pytest.raises(QhullError):  # the reference finds no point either
                ref.hull(reference_points(dyn, act, i, LOADS[i], reading))
            continue
        check_against_reference(poly, reference_points(dyn, act, i, LOADS[i], reading), i)
    assert not np.all(empty)


@pytest.mark.parametrize("name", ["box", pytest.param("square", marks=pytest.mark.slow)])
def test_acceleration_polytope_is_pycapacitys_in_the_dynamic_reading(name, arms):
    dyn, act = arms[name]
    poly = jaxime.acceleration_polytope_from_dynamics(dyn, act, 0.0, redundancy="dynamic")
    for i in range(B):
        check_against_reference(poly, reference_points(dyn, act, i, 0.0, "dynamic", "acceleration"), i)


def _supports_inside(ime, poly, rng, n=16):
    """The ellipse's support is at most the polytope's along ``n`` random directions per posture."""
    live = ~np.asarray(poly.empty) & ~np.asarray(ime.empty)
    assert not np.any(np.isnan(np.asarray(ime.w_m))) and not np.any(np.isnan(np.asarray(ime.center)))
    assert np.all(np.asarray(ime.w_m)[live] <= np.asarray(poly.inradius)[live] + 1e-12)
    for d in rng.normal(size=(n, B, 3)):
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        e, p = np.asarray(jaxime.ellipse_support(ime, d)), np.asarray(jaxime.polytope_support(poly, d))
        assert not np.any(np.isnan(e[live]))
        assert np.all((e[live] <= p[live] + 1e-10) | (p[live] == np.inf))
    return live


@pytest.mark.parametrize("reading", ["min-norm", "dynamic"])
@pytest.mark.parametrize("name", ["square", "box", "slice", "box-singular", "square-singular"])
def test_the_extended_ime_lies_inside_the_polytope(name, reading, arms, rng):
    """Both readings, regular and singular postures (posture 0 of the singular arms is held)."""
    dyn, act = arms[name]
    poly = jaxime.force_polytope_from_dynamics(dyn, act, LOADS, redundancy=reading)
    ime = jaxime.extended_ime_from_dynamics(dyn, act, LOADS, redundancy=reading)
    np.testing.assert_allclose(np.asarray(poly.center), np.asarray(ime.center), atol=1e-10)
    live = _supports_inside(ime, poly, rng)
    assert live.any()
    if name.endswith("singular"):
        # The held singular posture: the exact limits, w_v = inf, w_r = 0, w_m finite.
        assert float(ime.w_v[0]) == np.inf and float(ime.w_r[0]) == 0 and np.isfinite(float(ime.w_m[0]))
        assert bool(poly.unbounded[0])


# A concrete identity alignment (closed over, not traced) keeps the box kernel of the robot case.
BOX7 = jaxime.Actuation.create(np.eye(7), lower=-np.ones(7), upper=np.ones(7))


def _inradius_sum(J, lower, upper, dyn):
    poly = jaxime.force_polytope_from_dynamics(dyn.replace(jacobian=J), BOX7.replace(lower=lower, upper=upper), LOADS)
    return jnp.sum(poly.inradius + poly.zero_margin)


# One compiled program for the gradients of the box case (jit(grad) was NaN in the limits'
# gradient at one posture until generator_scale stopped its gradient: issue 13).
_GRAD = jax.jit(jax.grad(_inradius_sum, argnums=(0, 1, 2)))


def _directional_check(dyn, act, rng, check=True, h=1e-6):
    args = [np.asarray(dyn.jacobian), np.asarray(act.lower), np.asarray(act.upper)]
    grads = _GRAD(*args, dyn)
    for g, x in zip(grads, args, strict=True):
        g = np.asarray(g)
        assert np.all(np.isfinite(g))
        if check:
            d = rng.normal(size=x.shape)
            plus = [a + h * d if a is x else a for a in args]
            minus = [a - h * d if a is x else a for a in args]
            numeric = (float(_inradius_sum(*plus, dyn)) - float(_inradius_sum(*minus, dyn))) / (2 * h)
            assert np.sum(g * d) == pytest.approx(numeric, rel=1e-6, abs=1e-7)


def test_gradients_of_the_inradius_match_central_differences(arms, rng):
    """Under jit(grad), at the postures where it was NaN (this fixture's box arm included)."""
    dyn, act = arms["box"]
    _directional_check(dyn, act, rng)
    name = "test_gradients_of_the_inradius_match_central_differences"  # the old test's seed
    dyn0, act0 = random_arm(np.random.default_rng(sum(ord(c) * (i + 1) for i, c in enumerate(name)) % 2**32), 7)
    _directional_check(dyn0, act0, rng)


def test_a_singular_held_posture_gives_a_prism_with_finite_inradius_and_gradients(arms, rng):
    dyn, act = arms["box-singular"]
    for reading in ("min-norm", "dynamic"):
        poly = jaxime.force_polytope_from_dynamics(dyn, act, LOADS, redundancy=reading)
        assert np.asarray(poly.unbounded).tolist() == [True, False, False, False]
        assert np.all(np.isfinite(np.asarray(poly.inradius))) and float(poly.inradius[0]) > 0
        assert not np.any(np.isnan(np.asarray(poly.vertices))) and not np.any(np.isnan(np.asarray(poly.offsets)))
        # Along the null direction of J^T the support is infinite; across it, finite.
        z = np.linalg.svd(np.asarray(dyn.jacobian[0]).T)[2][-1]
        d = np.broadcast_to(z, (B, 3))
        assert float(jaxime.polytope_support(poly, d)[0]) == np.inf
        across = np.cross(z, [1.0, 0.0, 0.0])
        across = across / np.linalg.norm(across)
        assert np.isfinite(float(jaxime.polytope_support(poly, np.broadcast_to(across, (B, 3)))[0]))
    _directional_check(dyn, act, rng, check=False)
    sq_dyn, sq_act = arms["square-singular"]
    sq = jaxime.force_polytope_from_dynamics(sq_dyn, sq_act, LOADS)
    assert np.asarray(sq.unbounded).tolist() == [True, False, False, False]
    assert np.all(np.isfinite(np.asarray(sq.inradius)))


def _load_values(dyn, act, loads, dirs):
    """Per posture: inradius, zero margin, the support along ``dirs`` and the sum of the offsets."""
    poly = jaxime.force_polytope_from_dynamics(dyn, act, loads)
    offsets = jnp.where(jnp.isfinite(poly.offsets), poly.offsets, 0)
    return jnp.stack([poly.inradius, poly.zero_margin, jaxime.polytope_support(poly, dirs), jnp.sum(offsets, -1)])


def test_square_held_end_point_derivative_in_inv_mass_is_the_one_sided_one(arms, rng):
    """``d/d inv_mass`` at the held end point (``inv_mass = 0``) of a square arm: the held sets do
    not involve it, and the derivative is the finite-load sets' one-sided one (no gravity: the
    measures are continuous in ``inv_mass``), against ``(-3 f(0) + 4 f(h) - f(2h)) / 2h``."""
    dyn, act = arms["square"]
    dyn = dyn.replace(gravity=jnp.zeros_like(dyn.gravity))
    dirs = rng.normal(size=(B, 3))
    # Each posture's values depend on its own load only: one jvp along ones gives every derivative.
    values = lambda l: _load_values(dyn, act, l, dirs)
    got = np.asarray(jax.jit(lambda l: jax.jvp(values, (l,), (jnp.ones_like(l),))[1])(jnp.zeros(B)))
    h = 1e-5
    for i in range(2):  # postures 0 and 1, each repeated at loads 0, h, 2h
        rep = jax.tree.map(lambda x, i=i: jnp.broadcast_to(x[i], x.shape) if x.ndim and x.shape[0] == B else x, dyn)
        vals = np.asarray(_load_values(rep, act, np.array([0.0, h, 2 * h, 0.0]), np.broadcast_to(dirs[i], (B, 3))))
        want = (-3 * vals[:, 0] + 4 * vals[:, 1] - vals[:, 2]) / (2 * h)
        np.testing.assert_allclose(got[:, i], want, rtol=1e-4, atol=1e-6)
        assert np.any(np.abs(want) > 1e-3)


def test_float32_survives(arms):
    """On the square arm (the kernels' float32 in every case: ``tests/test_polytope3.py``)."""
    dyn, act = arms["square"]
    f32 = lambda tree: jax.tree.map(lambda x: jnp.asarray(x, jnp.float32) if x.dtype == jnp.float64 else x, tree)
    poly32 = jaxime.force_polytope_from_dynamics(f32(dyn), f32(act), LOADS.astype(np.float32))
    poly64 = jaxime.force_polytope_from_dynamics(dyn, act, LOADS)
    for field in ("vertices", "normals", "offsets", "center", "inradius", "zero_margin"):
        assert getattr(poly32, field).dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(poly32.inradius), np.asarray(poly64.inradius), rtol=1e-4, atol=1e-4)


def test_other_task_dimensions_are_refused_with_a_named_error(rng):
    dyn = jaxime.Dynamics.create(rng.normal(size=(6, 7)))
    act = jaxime.Actuation.create(np.eye(7), lower=-np.ones(7), upper=np.ones(7))
    with pytest.raises(ValueError, match=r"dynamics\.jacobian: .*m = 2.*m = 3.*got m = 6"):
        jaxime.force_polytope_from_dynamics(dyn, act)
    with pytest.raises(ValueError, match=r"dynamics\.jacobian: .*got m = 6"):
        jaxime.acceleration_polytope_from_dynamics(dyn, act)
    dyn4 = jaxime.Dynamics.create(rng.normal(size=(3, 4)))
    act14 = jaxime.Actuation.create(rng.normal(size=(4, 14)), lower=-np.ones(14), upper=np.ones(14))
    with pytest.raises(ValueError, match="candidate edges.*slice_vertices_host"):
        jaxime.force_polytope_from_dynamics(dyn4, act14)
