"""The 2-link closed form agrees with the generic path and an independent numpy reference.

``jaxime.planar2_indices`` gives ``w_v, w_m, w_r, sigma, c_omp`` of :func:`jaxime.extended_ime`
and the ``inradius`` of :func:`jaxime.force_polytope` (about the ellipse's centre) as
elementwise expressions of ``q2`` and ``inv_mass``. Its float32 results near singular
postures are checked against float64 here too (issue 14, item 1), beside the generic path's.
"""

import functools

import helpers
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import reference as ref

import jaxime

KINDS = ["symmetric", "asymmetric", "one-sided"]
FIELDS = ("w_v", "w_m", "w_r", "sigma", "c_omp")
N = 64  # postures in every batch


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


def _loads(rng, n):
    return np.where(rng.random(n) < 0.25, 0.0, rng.uniform(0.0, 6.0, n))


def _case(seed, kind, m=3):
    return _random_case(np.random.default_rng(seed), kind, m)


# Every batch below is N (postures) long, with one load per posture, so that each function
# compiles once per actuator count (compiling is what costs here).
CASES = [(1, "symmetric"), (2, "asymmetric"), (3, "one-sided")]


@pytest.mark.parametrize("seed,kind", CASES, ids=[k for _, k in CASES])
@pytest.mark.parametrize("weighting", ["min-norm", "paper"])
def test_closed_form_matches_generic_path_to_1e12_on_random_inputs(seed, kind, weighting):
    """Random arms under gravity, moving (the closed form needs neither), held and finite loads."""
    _, arm, _, _, _, act = _case(seed, kind)
    rng = np.random.default_rng(seed + 10)
    q, qd, beta = _postures(rng, N), rng.normal(size=(N, 2)), _loads(rng, N)
    got = jaxime.planar2_indices(arm, act, q, inv_mass=beta, weighting=weighting)
    want = jaxime.extended_ime(arm, act, q, qd, inv_mass=beta, weighting=weighting)
    for f in FIELDS:
        np.testing.assert_allclose(getattr(got, f), getattr(want, f), rtol=1e-12, atol=0, err_msg=f)
    if weighting == "min-norm":
        poly = jaxime.force_polytope(arm, act, q, qd, inv_mass=beta)
        np.testing.assert_allclose(got.inradius, poly.inradius, rtol=1e-12, atol=1e-13 * float(np.max(poly.inradius)))


@pytest.mark.parametrize("m,kind", [(2, "asymmetric"), (3, "symmetric"), (4, "one-sided")])
def test_closed_form_matches_numpy_svd_and_hull_reference(m, kind, rng):
    """The numpy reference: SVD of ``c P Q``, and the hull of the mapped corners with its inradius
    about the ellipse's centre (the image of the zonotope's centre)."""
    p, arm, a, lo, hi, act = _random_case(rng, kind, m)
    rarm = ref.Arm(**p)
    c = ref.c_omp(a, lo, hi)
    q, beta = _postures(rng, N), _loads(rng, N)
    got = jaxime.planar2_indices(arm, act, q, inv_mass=beta)
    for k in range(6):
        dyn = ref.dynamics(rarm, q[k])
        want = ref.ime(dyn, a, lo, hi, beta[k], c=c)
        for f in ("w_v", "w_m", "w_r", "sigma"):
            helpers.assert_close(np.asarray(getattr(got, f))[k], getattr(want, f), 1e-9, err_msg=f)
        *_, inradius = ref.force_polytope(dyn, a, lo, hi, beta[k])
        helpers.assert_close(got.inradius[k], inradius, 1e-9)
        helpers.assert_close(got.c_omp[k], c, 1e-9)


PAPER_ACT = ([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], 2 / 3)  # the bi-articular arm, built like the random ones
SINGULAR_Q2 = np.array([0.0, np.pi, -np.pi, 1e-300, 2 * np.pi])


def _singular_batch():
    """Each singular q2 held and with a load of 2, the batch padded to N."""
    q2 = np.repeat(SINGULAR_Q2, 2)
    beta = np.tile([0.0, 2.0], len(SINGULAR_Q2))
    pad = N - len(q2)
    q = np.stack([np.full(N, 0.7), np.concatenate([q2, np.full(pad, 1.0)])], -1)
    return q, np.concatenate([beta, np.full(pad, 1.0)]), len(q2)


def test_singular_postures_give_exact_limits_and_finite_gradients():
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.create(*PAPER_ACT)
    q, beta, n = _singular_batch()
    res = jax.tree_util.tree_map(np.asarray, jaxime.planar2_indices(arm, act, q, inv_mass=beta))
    sensor, load = slice(0, n, 2), slice(1, n, 2)
    assert np.all(res.w_v[sensor] == np.inf) and np.all(res.w_r[sensor] == 0) and np.all(res.sigma[sensor, 1] == 0)
    assert np.all((0 < res.w_m[sensor]) & (res.w_m[sensor] < np.inf))
    assert np.all((0 < res.inradius[sensor]) & (res.inradius[sensor] < np.inf))
    for f in ("w_v", "w_m", "w_r", "inradius"):
        np.testing.assert_array_equal(getattr(res, f)[load], 0.0, err_msg=f)
    assert np.all(res.sigma[load, 0] == np.inf) and np.all((0 < res.sigma[load, 1]) & (res.sigma[load, 1] < np.inf))
    rest = np.zeros_like(q)  # the same compiled programs as the moving arms' above
    generic = jaxime.extended_ime(arm, act, q, rest, inv_mass=beta)
    for f in FIELDS:
        helpers.assert_close(getattr(res, f), getattr(generic, f), 1e-12, err_msg=f)
    helpers.assert_close(res.inradius, jaxime.force_polytope(arm, act, q, rest, inv_mass=beta).inradius, 1e-12)
    gq, _ = (np.asarray(g) for g in _gradients()(arm, act, jnp.asarray(q), jnp.asarray(beta)))
    for i, f in enumerate(("w_v", "w_m", "w_r", "inradius")):
        fin = np.isfinite(getattr(res, f))
        assert np.all(np.isfinite(gq[:, i][fin])), f


def test_load_gradient_at_a_singular_held_posture_is_finite():
    """Reverse mode (``jax.grad``) in ``inv_mass`` at ``inv_mass = 0`` and ``q2 = 0`` or ``pi``: finite,
    as the generic path's (0) and forward mode's are."""
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.create(*PAPER_ACT)
    q = jnp.asarray([[0.3, 0.0], [0.3, np.pi]])
    for f in ("w_m", "w_r", "inradius"):
        g = jax.grad(lambda b, f=f: jnp.sum(getattr(jaxime.planar2_indices(arm, act, q, inv_mass=b), f)))(jnp.zeros(2))
        assert np.all(np.isfinite(np.asarray(g))), (f, g)


def test_tiny_loads_at_singular_postures_give_the_exact_limits_in_float32():
    arm = jaxime.PlanarArm.paper_simulation(dtype=jnp.float32)
    act = jaxime.Actuation.create(*PAPER_ACT, dtype=jnp.float32)
    q = jnp.asarray([[0.3, 0.0], [0.3, np.pi]], jnp.float32)
    res = jaxime.planar2_indices(arm, act, q, inv_mass=jnp.asarray(1e-30, jnp.float32))
    for f in ("w_v", "w_m", "w_r", "inradius"):
        np.testing.assert_array_equal(np.asarray(getattr(res, f)), 0.0, err_msg=f)


def test_near_singular_values_approach_their_limits_without_nan():
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.create(*PAPER_ACT)
    eps = 10.0 ** -np.arange(1, 17)
    q = np.stack([np.full(N, 0.3), np.concatenate([eps, eps, np.ones(N - 32)])], -1)
    beta = np.concatenate([np.full(16, 2.0), np.zeros(16), np.ones(N - 32)])
    res = jax.tree_util.tree_map(np.asarray, jaxime.planar2_indices(arm, act, q, inv_mass=beta))
    for f in ("w_v", "w_m", "w_r", "sigma", "inradius"):
        assert not np.any(np.isnan(getattr(res, f))), f
    load, w_v = res.w_m[:16], res.w_v[16:32]
    assert np.all(np.diff(load) <= 0) and load[-1] == 0.0
    assert np.all(np.diff(w_v[np.isfinite(w_v)]) > 0) and w_v[-1] == np.inf


@functools.cache
def _gradients():
    """``(d/dq, d/dinv_mass)`` of ``[w_v, w_m, w_r, inradius]`` per posture, one jitted function."""

    def values(arm, act, q, beta):
        r = jaxime.planar2_indices(arm, act, q, inv_mass=beta)
        return jnp.stack([r.w_v, r.w_m, r.w_r, r.inradius])

    jac = jax.jacfwd(values, argnums=(2, 3))
    return jax.jit(jax.vmap(jac, in_axes=(None, None, 0, 0)))


def test_gradients_match_central_differences(rng):
    """d/dq and d/dinv_mass of every index and the inradius, held and finite loads, against the
    reference's central differences (the closed form's own differences would test nothing)."""
    p, arm, a, lo, hi, act = _random_case(rng, "asymmetric", 3)
    rarm, c = ref.Arm(**p), ref.c_omp(a, lo, hi)
    q = np.stack([helpers.random_regular_posture(rng, 2) for _ in range(N)])
    beta = np.resize([0.0, 1.5, 0.0, 0.4], N)
    gq, gb = (np.asarray(x) for x in _gradients()(arm, act, jnp.asarray(q), jnp.asarray(beta)))

    def values(x, b):
        dyn = ref.dynamics(rarm, x)
        e = ref.ime(dyn, a, lo, hi, b, c=c)
        return np.array([e.w_v, e.w_m, e.w_r, ref.force_polytope(dyn, a, lo, hi, b)[3]])

    for k in range(4):
        fd_q = np.stack(
            [helpers.central_difference(lambda x, i=i: values(x, beta[k])[i], q[k], 1e-6) for i in range(4)]
        )
        helpers.assert_close(gq[k], fd_q, 1e-6, atol=1e-9, err_msg=f"d/dq at posture {k}")
        if beta[k] > 0:
            fd_b = [
                helpers.central_difference(lambda b, i=i: values(q[k], b[0])[i], np.array([beta[k]]), 1e-6)[0]
                for i in range(4)
            ]
            helpers.assert_close(gb[k], np.array(fd_b), 1e-6, atol=1e-9, err_msg=f"d/dinv_mass at posture {k}")


def test_values_depend_on_q2_and_the_load_only():
    """q1, the joint velocities and gravity turn and move the ellipse and the polygon, not their shape."""
    arm = jaxime.PlanarArm.create([0.8, 0.6], gravity=(0.0, -9.81))
    act = jaxime.Actuation.create(*PAPER_ACT)
    rng = np.random.default_rng(7)
    q = np.stack([rng.uniform(-np.pi, np.pi, N), np.full(N, 1.2)], -1)
    res = jaxime.planar2_indices(arm, act, q, inv_mass=np.ones(N))
    for f in ("w_v", "w_m", "w_r", "inradius"):
        np.testing.assert_allclose(getattr(res, f), getattr(res, f)[0], rtol=1e-13)
    generic = jaxime.extended_ime(arm, act, q, qd=rng.normal(size=(N, 2)) * 2, inv_mass=np.ones(N))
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
    for f in ("w_v", "w_m", "w_r", "inradius"):
        np.testing.assert_allclose(getattr(res, f), getattr(want, f), rtol=2e-6, err_msg=f)
    scalar = jaxime.planar2_indices(arm64, act64, jnp.array([0.3, 1.0]))
    assert scalar.w_m.shape == () and scalar.sigma.shape == (2,)


def test_wrong_arguments_raise_with_the_argument_named():
    act = jaxime.Actuation.biarticular()
    with pytest.raises(ValueError, match="arm: the closed form is for 2 links"):
        jaxime.planar2_indices(
            jaxime.PlanarArm.create([1.0, 1.0, 1.0]), jaxime.Actuation.conventional((1.0,) * 3), np.zeros(3)
        )
    arm = jaxime.PlanarArm.paper_simulation()
    with pytest.raises(ValueError, match=r"q: expected shape \(\.\.\., 2\)"):
        jaxime.planar2_indices(arm, act, np.zeros(3))
    with pytest.raises(ValueError, match="inv_mass"):
        jaxime.planar2_indices(arm, act, np.zeros(2), inv_mass=-1.0)
    with pytest.raises(ValueError, match="weighting"):
        jaxime.planar2_indices(arm, act, np.zeros(2), weighting="other")
    with pytest.raises(TypeError, match="actuation"):
        jaxime.planar2_indices(arm, "biarticular", np.zeros(2))


# ------------------------------------------------------- float32 near singular postures

# Issue 14, item 1: random postures near q2 in {0, pi, 2 pi} (angles that differ by 2 pi
# too) against loads from 1e-12 to 1e3 on a log scale and the held end point. Float32 is
# compared with float64 evaluated on the same (float32-rounded) inputs (the closed form's
# float64, which is every path's: see ``_f32_function``). Outside the
# singular cut-off (``|det J| <= 16 max(m, N) eps (|J|_F^2 / m)^(m/2)``, the library's one
# cut-off, with a factor-2 band on either side left out, where round-off decides the side):
# every index and the inradius within 1e-3 relative, and the gradients' signs wherever
# float32 can resolve them (the value changes by 1e-4 of itself over the distance to the
# singularity, or over an e-fold of the load; at the held end point, 1e-3 of itself per
# 1/kg). Inside the cut-off: the exact limits (0 with a load; w_v = inf, w_r = 0 held,
# w_m and the inradius the float64 values).

F32_LOADS = np.concatenate([[0.0], 10.0 ** np.arange(-12.0, 4.0)])  # (17,)
F32_POSTURES = 24  # per regime
REGIMES = {"far": (1e-3, 0.3), "close": (None, 1e-3), "inside": (None, None)}
PATHS = ("extended_ime", "planar2_indices", "force_polytope")
GENERIC_PATH_REGRESSION = (
    "the generic path (extended_ime, force_polytope) builds det J from float32 Jacobian entries "
    "(cancellation to eps |J|^2 absolute), so between the cut-off and |sin q2| ~ 5e-4 w_v, w_r, w_m "
    "(with a load), the inradius and the held d/dinv_mass err by up to 2% (see the report); the "
    "closed form, which has q2, passes"
)


def _cutoff32(q2):
    """The library's cut-off on ``|det J|`` for the paper arm (``|J|_F^2 = 3 + 2 cos q2``) in float32."""
    return 16 * 2 * np.finfo(np.float32).eps * (3 + 2 * np.cos(q2)) / 2


@functools.cache
def _f32_postures(regime):
    """``(24, 2)`` float32 postures whose ``|sin q2|`` (of the rounded angle) lies in the regime."""
    rng = np.random.default_rng({"far": 141, "close": 142, "inside": 143}[regime])
    out = []
    while len(out) < F32_POSTURES:
        center = rng.choice([0.0, np.pi, 2 * np.pi])
        delta = rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-8.5, -0.5)
        q = np.array([rng.uniform(-np.pi, np.pi), center + delta], np.float32)
        s, cut = abs(np.sin(float(q[1]))), _cutoff32(float(q[1]))
        lo, hi = REGIMES[regime]
        if regime == "inside":
            ok = s < cut / 2
        else:
            ok = s > 2 * cut and (lo is None or s >= lo) and (hi is None or s < hi)
        if ok:
            out.append(q)
    return np.stack(out)


@functools.cache
def _f32_evaluate(regime, dtype):
    """``{path: (values (K, L, F), d/dq2, d/dinv_mass)}`` for the paper arm in ``dtype``: every path
    in one compiled function per dtype, shared by the regimes."""
    q = _f32_postures(regime)
    loads = F32_LOADS.astype(np.float32)
    return jax.tree_util.tree_map(np.asarray, _f32_function(dtype)(jnp.asarray(q, dtype), jnp.asarray(loads, dtype)))


@functools.cache
def _f32_function(dtype):
    """In float64 every path's numbers are the closed form's (equal to 1e-12, tested above; near the
    singularity the generic path's float64 is good to eps64 / |sin q2| < 1e-7 on these grids), so
    the float64 side evaluates the closed form alone: it compiles in a tenth of the time."""
    arm = jaxime.PlanarArm.paper_simulation(dtype=dtype)
    act = jaxime.Actuation.biarticular(dtype=dtype)

    def values(q, load):
        p2 = jaxime.planar2_indices(arm, act, q, load)
        out = {"planar2_indices": jnp.stack([p2.w_v, p2.w_m, p2.w_r, p2.inradius])}
        if dtype == jnp.float32:
            ime = jaxime.extended_ime(arm, act, q, None, load)
            out["extended_ime"] = jnp.stack([ime.w_v, ime.w_m, ime.w_r])
            out["force_polytope"] = jaxime.force_polytope(arm, act, q, None, load).inradius[None]
        else:
            out["extended_ime"], out["force_polytope"] = out["planar2_indices"][:3], out["planar2_indices"][3:]
        return out

    def one(q, load):
        jac, v = jax.jacfwd(lambda *a: (values(*a),) * 2, argnums=(0, 1), has_aux=True)(q, load)
        return {k: (v[k], jac[k][0][:, 1], jac[k][1]) for k in v}

    per_load = jax.vmap(one, in_axes=(None, 0))
    return jax.jit(jax.vmap(per_load, in_axes=(0, None)))


def _f32_names(path):
    return {
        "extended_ime": ("w_v", "w_m", "w_r"),
        "planar2_indices": ("w_v", "w_m", "w_r", "inradius"),
        "force_polytope": ("inradius",),
    }[path]


def _f32_params(xfails):
    out = []
    for path in PATHS:
        for regime in REGIMES:
            reason = xfails.get((path, regime))
            marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
            out.append(pytest.param(path, regime, id=f"{path}-{regime}", marks=marks))
    return out


VALUE_XFAILS = {
    ("extended_ime", "close"): GENERIC_PATH_REGRESSION,
    ("force_polytope", "close"): GENERIC_PATH_REGRESSION,
}
GRADIENT_XFAILS = {}


@pytest.mark.parametrize("path,regime", _f32_params(VALUE_XFAILS))
def test_float32_agrees_with_float64_near_singular_postures(path, regime):
    """Values within 1e-3 relative outside the cut-off and the exact limits inside; gradient signs."""
    q = _f32_postures(regime)
    loads = F32_LOADS.astype(np.float32)
    v32, dq32, dl32 = (x.astype(float) for x in _f32_evaluate(regime, jnp.float32)[path])
    v64, dq64, dl64 = _f32_evaluate(regime, jnp.float64)[path]
    s = np.abs(np.sin(q[:, 1].astype(float)))[:, None]  # (K, 1)
    load = loads.astype(float)[None, :]  # (1, L)
    held = load == 0
    failures = []
    for i, name in enumerate(_f32_names(path)):
        x, y = v32[..., i], v64[..., i]
        assert not np.any(np.isnan(x)), f"NaN in float32 {name}"
        if regime == "inside":
            if name == "w_v":
                exact = x == np.where(held, np.inf, 0.0)
            elif name == "w_r":
                exact = x == 0.0
            else:  # w_m and the inradius: finite and continuous at the held end point, 0 with a load
                exact = np.where(held, np.abs(x - y) <= 1e-3 * np.abs(y), x == 0.0)
        else:
            exact = (np.abs(x - y) <= 1e-3 * np.abs(y)) | ((x == y) & np.isinf(y))
            # the gradients' signs where float32 resolves them
            resolved_q = np.abs(dq64[..., i]) * s >= 1e-4 * np.abs(y)
            resolved_l = np.where(
                held, np.abs(dl64[..., i]) >= 1e-3 * np.abs(y), np.abs(dl64[..., i]) * load >= 1e-4 * np.abs(y)
            )
            for label, g32, g64, resolved in (
                ("d/dq2", dq32, dq64, resolved_q),
                ("d/dinv_mass", dl32, dl64, resolved_l),
            ):
                wrong = resolved & np.isfinite(y) & (np.sign(g32[..., i]) != np.sign(g64[..., i]))
                failures += [
                    f"{label} {name} q={q[k]} inv_mass={loads[j]:.0e}: {g32[k, j, i]:.6g} vs {g64[k, j, i]:.6g}"
                    for k, j in zip(*np.nonzero(wrong), strict=False)
                ]
        failures += [
            f"{name} q={q[k]} inv_mass={loads[j]:.0e}: {x[k, j]:.7g} vs {y[k, j]:.7g}"
            for k, j in zip(*np.nonzero(~exact), strict=False)
        ]
    assert not failures, f"{len(failures)} failures, e.g.\n" + "\n".join(failures[:12])


@pytest.mark.parametrize("path,regime", _f32_params(GRADIENT_XFAILS))
def test_float32_gradients_are_finite_wherever_the_value_is(path, regime):
    v32, dq32, dl32 = _f32_evaluate(regime, jnp.float32)[path]
    for i, name in enumerate(_f32_names(path)):
        fin = np.isfinite(v32[..., i])
        for label, g in (("d/dq2", dq32), ("d/dinv_mass", dl32)):
            bad = fin & ~np.isfinite(g[..., i])
            assert not np.any(bad), (
                f"{label} {name}: {bad.sum()} non-finite, at loads {np.unique(F32_LOADS[np.nonzero(bad)[1]])}"
            )
