"""The 2-link closed form agrees with the generic path and an independent numpy reference."""

import numpy as np
import pytest

import jax
import jax.numpy as jnp

import helpers
import jaxime
import reference as ref

KINDS = ["symmetric", "asymmetric", "one-sided"]
FIELDS = ("w_v", "w_m", "w_r", "sigma", "c_omp")


def _random_case(rng, kind, m):
    p = helpers.random_arm_params(rng, 2)
    arm = jaxime.PlanarArm.create(p["lengths"], p["masses"], p["com"], p["inertia"], gravity=p["gravity"])
    a = helpers.random_alignment(rng, 2, m)
    lo, hi = helpers.random_limits(rng, m, kind)
    return p, arm, a, lo, hi, jaxime.Actuation.create(a, lower=lo, upper=hi)


def _postures(rng, n, min_sin=0.05):
    """Random postures; ``|sin q2| >= min_sin`` keeps the generic path's ``det J`` (a difference of products) accurate."""
    q = rng.uniform(-np.pi, np.pi, (n, 2))
    s = np.sin(q[:, 1])
    q[:, 1] = np.where(np.abs(s) < min_sin, np.pi / 2 - q[:, 1], q[:, 1])
    return q


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("m", [2, 4])
def test_closed_form_matches_generic_path_to_1e12_on_random_inputs(kind, m, rng):
    for weighting in ("min-norm", "paper"):
        _, arm, _, _, _, act = _random_case(rng, kind, m)
        q = _postures(rng, 64)
        beta = np.where(rng.random(64) < 0.25, 0.0, rng.uniform(0.0, 6.0, 64))
        got = jaxime.planar2_indices(arm, act, q, inv_mass=beta, weighting=weighting)
        want = jaxime.extended_ime(arm, act, q, inv_mass=beta, weighting=weighting)
        for f in FIELDS:
            np.testing.assert_allclose(
                getattr(got, f), getattr(want, f), rtol=1e-12, atol=0, err_msg=f"{f}, {weighting}"
            )
        poly = jaxime.force_polytope(arm, act, q, inv_mass=beta)
        np.testing.assert_allclose(
            got.inradius,
            poly.inradius,
            rtol=1e-12,
            atol=1e-13 * float(np.max(poly.inradius)),
            err_msg=f"inradius, M = {m}",
        )


@pytest.mark.parametrize("kind", KINDS)
def test_closed_form_matches_numpy_svd_and_hull_reference(kind, rng):
    p, arm, a, lo, hi, act = _random_case(rng, kind, 3)
    rarm = ref.Arm(**p)
    c = ref.c_omp(a, lo, hi)
    for _ in range(4):
        q = _postures(rng, 1)[0]
        beta = float(rng.choice([0.0, rng.uniform(0.1, 4.0)]))
        got = jaxime.planar2_indices(arm, act, q, inv_mass=beta)
        dyn = ref.dynamics(rarm, q)
        want = ref.ime(dyn, a, lo, hi, beta, c=c)
        for f in ("w_v", "w_m", "w_r", "sigma"):
            helpers.assert_close(getattr(got, f), getattr(want, f), 1e-9, err_msg=f)
        *_, inradius = ref.force_polytope(dyn, a, lo, hi, beta)
        helpers.assert_close(got.inradius, inradius, 1e-9, atol=1e-12)


@pytest.mark.parametrize("q2", [0.0, np.pi, -np.pi, 1e-300, 2 * np.pi])
def test_singular_postures_give_exact_limits_and_finite_gradients(q2):
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    q = jnp.array([0.7, q2])
    sensor = jaxime.planar2_indices(arm, act, q, inv_mass=0.0)
    assert float(sensor.w_v) == np.inf and float(sensor.w_r) == 0.0 and float(sensor.sigma[1]) == 0.0
    assert 0 < float(sensor.w_m) < np.inf and 0 < float(sensor.inradius) < np.inf
    load = jaxime.planar2_indices(arm, act, q, inv_mass=2.0)
    for f in ("w_v", "w_m", "w_r", "inradius"):
        assert float(getattr(load, f)) == 0.0, f
    assert float(load.sigma[0]) == np.inf and 0 < float(load.sigma[1]) < np.inf
    for beta, res in ((0.0, sensor), (2.0, load)):
        generic = jaxime.extended_ime(arm, act, q, inv_mass=beta)
        for f in FIELDS:
            helpers.assert_close(getattr(res, f), getattr(generic, f), 1e-12, err_msg=f)
        for f in ("w_v", "w_m", "w_r", "inradius"):
            g = jax.grad(lambda x, f=f: getattr(jaxime.planar2_indices(arm, act, x, inv_mass=beta), f))(q)
            assert np.all(np.isfinite(np.asarray(g))), (beta, f, g)


def test_near_singular_values_approach_their_limits_without_nan():
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    eps = 10.0 ** -np.arange(1, 16)
    q = np.stack([np.full_like(eps, 0.3), eps], -1)
    load = jaxime.planar2_indices(arm, act, q, inv_mass=2.0)
    sensor = jaxime.planar2_indices(arm, act, q, inv_mass=0.0)
    for res in (load, sensor):
        for f in ("w_v", "w_m", "w_r", "sigma", "inradius"):
            assert not np.any(np.isnan(np.asarray(getattr(res, f)))), f
    assert np.all(np.diff(np.asarray(load.w_m)) <= 0) and float(load.w_m[-1]) == 0.0
    w_v = np.asarray(sensor.w_v)
    assert np.all(np.diff(w_v[np.isfinite(w_v)]) > 0) and w_v[-1] == np.inf


@pytest.mark.parametrize("field", ["w_v", "w_m", "w_r", "inradius"])
@pytest.mark.parametrize("beta", [0.0, 1.5])
def test_gradients_match_central_differences(field, beta, rng):
    p, arm, _, _, _, act = _random_case(rng, "asymmetric", 3)
    for _ in range(3):
        q = helpers.random_regular_posture(rng, 2)
        f = lambda x: float(getattr(jaxime.planar2_indices(arm, act, x, inv_mass=beta), field))  # noqa: E731
        g = jax.grad(lambda x: getattr(jaxime.planar2_indices(arm, act, x, inv_mass=beta), field))(jnp.asarray(q))
        helpers.assert_close(g, helpers.central_difference(f, q, 1e-6), 1e-6, atol=1e-9)
        gb = jax.grad(lambda b: getattr(jaxime.planar2_indices(arm, act, q, inv_mass=b), field))(
            jnp.asarray(beta + 0.5)
        )
        fb = lambda b: float(getattr(jaxime.planar2_indices(arm, act, q, inv_mass=b[0]), field))  # noqa: E731
        helpers.assert_close(gb, helpers.central_difference(fb, np.array([beta + 0.5]), 1e-6)[0], 1e-6, atol=1e-9)


def test_values_depend_on_q2_and_the_load_only():
    arm = jaxime.PlanarArm.create([0.8, 0.6], gravity=(0.0, -9.81))
    act = jaxime.Actuation.biarticular()
    q = np.array([[0.1, 1.2], [2.9, 1.2], [-1.7, 1.2]])
    res = jaxime.planar2_indices(arm, act, q, inv_mass=1.0)
    for f in ("w_v", "w_m", "w_r", "inradius"):
        np.testing.assert_allclose(getattr(res, f), getattr(res, f)[0], rtol=1e-13)
    generic = jaxime.extended_ime(arm, act, q, qd=np.array([0.5, -2.0]), inv_mass=1.0)
    np.testing.assert_allclose(res.w_m, generic.w_m, rtol=1e-12)


def test_batch_shapes_broadcast_and_float32_survives():
    arm = jaxime.PlanarArm.paper_simulation(dtype=jnp.float32)
    act = jaxime.Actuation.biarticular(dtype=jnp.float32)
    q = jnp.asarray(np.random.default_rng(0).uniform(0.3, 2.8, (3, 1, 2)), jnp.float32)
    beta = jnp.asarray([0.0, 0.5, 2.0, 4.0], jnp.float32)
    res = jaxime.planar2_indices(arm, act, q, inv_mass=beta)
    assert res.w_m.shape == (3, 4) and res.sigma.shape == (3, 4, 2) and res.c_omp.shape == (3, 4)
    for f in FIELDS + ("inradius",):
        assert getattr(res, f).dtype == jnp.float32, f
    arm64, act64 = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    want = jaxime.planar2_indices(arm64, act64, np.asarray(q, np.float64), inv_mass=np.asarray(beta, np.float64))
    for f in ("w_m", "w_r", "inradius"):
        np.testing.assert_allclose(getattr(res, f), getattr(want, f), rtol=2e-5, err_msg=f)
    scalar = jaxime.planar2_indices(arm64, act64, jnp.array([0.3, 1.0]))
    assert scalar.w_m.shape == () and scalar.sigma.shape == (2,)


def test_wrong_arguments_raise_with_the_argument_named():
    act = jaxime.Actuation.biarticular()
    with pytest.raises(ValueError, match="arm: the closed form is for 2 links"):
        jaxime.planar2_indices(jaxime.PlanarArm.create([1.0, 1.0, 1.0]), act, np.zeros(3))
    arm = jaxime.PlanarArm.paper_simulation()
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 2\)"):
        jaxime.planar2_indices(arm, act, np.zeros(3))
    with pytest.raises(ValueError, match="inv_mass"):
        jaxime.planar2_indices(arm, act, np.zeros(2), inv_mass=-1.0)
    with pytest.raises(ValueError, match="weighting"):
        jaxime.planar2_indices(arm, act, np.zeros(2), weighting="other")
    with pytest.raises(TypeError, match="actuation"):
        jaxime.planar2_indices(arm, "biarticular", np.zeros(2))


@pytest.mark.parametrize("kind", KINDS)
def test_closed_form_polygon_matches_generic_path_and_hull_reference(kind, rng):
    p, arm, a, lo, hi, act = _random_case(rng, kind, 3)
    q = _postures(rng, 48)
    beta = np.where(rng.random(48) < 0.3, 0.0, rng.uniform(0.0, 5.0, 48))
    got = jaxime.planar2_polytope(arm, act, q, inv_mass=beta)
    want = jaxime.force_polytope(arm, act, q, inv_mass=beta)
    for f in ("vertices", "normals", "offsets", "inradius", "center", "count"):
        helpers.assert_close(getattr(got, f), getattr(want, f), 1e-12, err_msg=f)
    rarm = ref.Arm(**p)
    for i in range(3):
        hull, _, _, inradius = ref.force_polytope(ref.dynamics(rarm, q[i]), a, lo, hi, float(beta[i]))
        verts = helpers.drop_collinear(np.asarray(got.vertices[i]), 1e-9)
        assert helpers.same_cyclic_polygon(verts, hull, atol=1e-9), (verts, hull)
        helpers.assert_close(got.inradius[i], inradius, 1e-9, atol=1e-12)
