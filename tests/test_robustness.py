"""What the measures do with inputs at the edges: units of any size, NaN, and dtypes they refuse.

- Units: scaling every length by ``k`` and every limit by ``t`` scales forces by
  ``t / k`` (``w_m``, the inradius), areas by ``(t / k)^2`` (``w_v``) and leaves
  ``w_r`` and ``c_omp`` alone; float32 keeps that for ``k, t`` in ``1e-8 .. 1e8``.
- NaN: a NaN anywhere in one batch entry's input makes every float field of that
  entry NaN, under ``jit`` too, and leaves the other entries untouched.
- Dtypes: complex numbers, integer dtypes and float16/bfloat16 are refused by name.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

SCALES = [(1.0, 1.0), (1e8, 1.0), (1e-8, 1.0), (1.0, 1e8), (1.0, 1e-8), (1e8, 1e8), (1e-8, 1e-8)]


def _arms(dtype, k, t):
    two = jaxime.PlanarArm.create(np.array([1.0, 0.8]) * k, [1.0, 0.5], gravity=(0.0, -9.81), dtype=dtype)
    bi = jaxime.Actuation.biarticular(np.array([0.6, 0.5, 0.4]) * t, dtype=dtype)
    three = jaxime.PlanarArm.create(np.array([0.5, 0.4, 0.3]) * k, dtype=dtype)
    six = jaxime.planar.animal_actuation(0.5 * t)
    six = jaxime.Actuation.create(
        np.asarray(six.alignment), lower=np.asarray(six.lower), upper=np.asarray(six.upper), dtype=dtype
    )
    return two, bi, three, six


def _measures(dtype, k, t):
    two, bi, three, six = _arms(dtype, k, t)
    q2, q3 = jnp.asarray([0.3, 1.2], dtype), jnp.asarray([0.3, 0.8, 0.5], dtype)
    # Without gravity the load's weight does not enter: a pure change of units.
    two = two.replace(gravity=jnp.zeros(2, dtype))
    out = {}
    for name, arm, act, q in (("2-link", two, bi, q2), ("3-link", three, six, q3)):
        for red in ("min-norm", "dynamic"):
            ime = jaxime.extended_ime(arm, act, q, inv_mass=2.0, redundancy=red)
            poly = jaxime.force_polytope(arm, act, q, inv_mass=2.0, redundancy=red)
            out[name, red] = {
                "w_m": ime.w_m,
                "w_v": ime.w_v,
                "w_r": ime.w_r,
                "c_omp": ime.c_omp,
                "inradius": poly.inradius,
            }
    c = jaxime.planar2_indices(two, bi, q2, inv_mass=2.0)
    out["closed form", "-"] = {"w_m": c.w_m, "w_v": c.w_v, "w_r": c.w_r, "c_omp": c.c_omp, "inradius": c.inradius}
    return out


@pytest.mark.parametrize("k, t", SCALES)
def test_results_follow_the_units_of_lengths_and_limits_in_float32(k, t):
    base = _measures(jnp.float64, 1.0, 1.0)
    got = _measures(jnp.float32, k, t)
    power = {"w_m": 1, "inradius": 1, "w_v": 2, "w_r": 0, "c_omp": 0}
    f = t / k
    for case, values in got.items():
        for name, v in values.items():
            assert v.dtype == jnp.float32, (case, name)
            want = float(base[case][name]) * f ** power[name]
            np.testing.assert_allclose(
                float(v), want, rtol=1e-3, err_msg=f"{case} {name} at lengths x{k:g}, limits x{t:g}"
            )


def _nan_free_and_nan(result, bad_row):
    for field, v in vars(result).items():
        v = np.asarray(v)
        if not np.issubdtype(v.dtype, np.inexact):
            continue
        assert np.all(np.isnan(v[bad_row])), f"{field} is not NaN where the input is"
        others = np.delete(v, bad_row, axis=0)
        assert not np.any(np.isnan(others)), f"{field} is NaN where the input is not"


def _poisoned_inputs(n):
    rng = np.random.default_rng(n)
    q = rng.uniform(-2.0, 2.0, (6, n))
    q[:, 1:] = np.sign(q[:, 1:]) * np.clip(np.abs(q[:, 1:]), 0.3, None)
    return q


@pytest.mark.parametrize("n", [2, 3])
def test_a_nan_posture_gives_nan_in_every_field_of_its_entry_under_jit(n):
    arm = jaxime.PlanarArm.create(np.linspace(0.6, 0.4, n), gravity=(0.0, -9.81))
    act = jaxime.Actuation.conventional(np.full(n, 20.0))
    q = _poisoned_inputs(n)
    q[2, 1] = np.nan
    q = jnp.asarray(q)
    loads = jnp.asarray([0.0, 2.0, 2.0, 0.5, 0.0, 10.0])
    funcs = [
        lambda q, m: jaxime.extended_ime(arm, act, q, inv_mass=m),
        lambda q, m: jaxime.extended_ime(arm, act, q, inv_mass=m, redundancy="dynamic"),
        lambda q, m: jaxime.extended_ime_acceleration(arm, act, q, mass=m),
        lambda q, m: jaxime.force_polytope(arm, act, q, inv_mass=m),
        lambda q, m: jaxime.force_polytope(arm, act, q, inv_mass=m, redundancy="dynamic"),
        lambda q, m: jaxime.acceleration_polytope(arm, act, q, mass=m),
    ]
    if n == 2:
        funcs.append(lambda q, m: jaxime.planar2_indices(arm, act, q, inv_mass=m))
    for f in funcs:
        _nan_free_and_nan(jax.jit(f)(q, loads), 2)


def test_a_nan_load_or_bound_gives_nan_under_jit():
    arm = jaxime.PlanarArm.paper_simulation()
    act = jaxime.Actuation.biarticular()
    q = jnp.asarray(_poisoned_inputs(2))
    loads = jnp.asarray([0.0, 2.0, jnp.nan, 0.5, 0.0, 10.0])
    _nan_free_and_nan(jax.jit(lambda q, m: jaxime.extended_ime(arm, act, q, inv_mass=m))(q, loads), 2)
    _nan_free_and_nan(jax.jit(lambda q, m: jaxime.force_polytope(arm, act, q, inv_mass=m))(q, loads), 2)
    _nan_free_and_nan(jax.jit(lambda q, m: jaxime.planar2_indices(arm, act, q, inv_mass=m))(q, loads), 2)
    bad = act.replace(lower=act.lower.at[0].set(jnp.nan))
    for f in (jaxime.extended_ime, jaxime.force_polytope, jaxime.planar2_indices):
        res = jax.jit(lambda a, f=f: f(arm, a, q[0], inv_mass=2.0))(bad)
        for field, v in vars(res).items():
            if np.issubdtype(np.asarray(v).dtype, np.inexact):
                assert np.all(np.isnan(np.asarray(v))), (f.__name__, field)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: jaxime.PlanarArm.create([1.0, 1.0], dtype=jnp.int32), "dtype: expected a float dtype"),
        (lambda: jaxime.PlanarArm.create([1.0, 1.0], dtype=jnp.float16), "dtype: float16 is too coarse"),
        (lambda: jaxime.Actuation.conventional((1.0, 1.0), dtype=jnp.bfloat16), "dtype: bfloat16 is too coarse"),
        (lambda: jaxime.PlanarArm.create(np.array([1.0, 1.0], np.float16)), "lengths: float16 is too coarse"),
        (
            lambda: jaxime.extended_ime(
                jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular(), [0.3 + 1j, 1.0]
            ),
            "q: expected real numbers",
        ),
        (lambda: jaxime.Actuation.create(np.eye(2) + 0j, 1.0), "alignment: expected real numbers"),
    ],
)
def test_dtypes_that_would_lose_the_answer_are_refused_by_name(make, message):
    with pytest.raises(TypeError, match=message):
        make()


def test_velocities_whose_torques_overflow_are_refused_by_name():
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    with pytest.raises(ValueError, match="qd: the arm's velocity torques overflow"):
        jaxime.extended_ime(arm, act, jnp.array([0.3, 1.0]), jnp.array([1e300, 0.0]))
