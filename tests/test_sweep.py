"""Chunked, sharded grid reductions equal the same reductions of the whole grid in memory."""

import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime
from jaxime.core import _sweep

ALL = ("min", "max", "mean", "argmin", "argmax")


def _fn(q):
    """Two quantities with a unique max and min on the grids below, and ties elsewhere."""
    x = q[:, 0]
    y = q[:, 1:].sum(-1) if q.shape[1] > 1 else 0 * x
    return {"smooth": jnp.sin(3 * x) * jnp.cos(2 * y) + 0.1 * x, "ties": jnp.floor(2 * x) + 0 * y}


def _in_memory(axes):
    grid = np.stack(np.meshgrid(*[np.asarray(a) for a in axes], indexing="ij"), -1)
    flat = jnp.asarray(grid.reshape(-1, len(axes)))
    return grid.shape[:-1], {k: np.asarray(v) for k, v in _fn(flat).items()}, grid


@pytest.mark.parametrize("sizes", [(97,), (13, 29), (7, 5, 11)])
@pytest.mark.parametrize("chunk", [1, 64, 5000])  # one point per block, blocks that do not divide the grid, one block
def test_chunked_reductions_equal_the_in_memory_result(sizes, chunk, rng):
    axes = [jnp.asarray(np.sort(rng.uniform(-2, 2, n))) for n in sizes]
    shape, want, grid = _in_memory(axes)
    got = jaxime.sweep(_fn, axes, chunk=chunk, reductions=ALL, devices=jax.devices()[:1])
    for name, v in want.items():
        r = got[name]
        assert r.count == v.size
        # Compiled in another context, fn may round differently in the last bit (fused multiply-adds).
        np.testing.assert_allclose(r.min, v.min(), rtol=1e-14)
        np.testing.assert_allclose(r.max, v.max(), rtol=1e-14)
        np.testing.assert_allclose(r.mean, v.mean(), rtol=1e-13)
        for key, flat in (("argmin", v.argmin()), ("argmax", v.argmax())):
            idx = np.unravel_index(flat, shape)  # first occurrence in row-major order
            np.testing.assert_array_equal(getattr(r, key), idx, err_msg=f"{name} {key}")
            np.testing.assert_array_equal(getattr(r, key + "_point"), grid[idx], err_msg=f"{name} {key}_point")


def test_float32_mean_of_a_million_points_stays_accurate():
    axes = (jnp.linspace(0, 1, 1000, dtype=jnp.float32), jnp.linspace(0, 1, 1000, dtype=jnp.float32))
    out = jaxime.sweep(lambda q: q[:, 0] * q[:, 1] + 1.0, axes, chunk=1 << 14, reductions=("mean",))
    assert out["value"].mean.dtype == jnp.float32
    np.testing.assert_allclose(float(out["value"].mean), 1.25, rtol=2e-6)
    assert out["value"].min is None and out["value"].argmax is None


def test_planar2_indices_over_posture_and_load_axes():
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    th = jnp.linspace(-3.0, 3.0, 41)
    masses = jnp.array([0.0, 0.5, 2.0])

    def fn(q):
        r = jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2])
        return {"w_m": r.w_m, "w_r": r.w_r}

    out = jaxime.sweep(fn, (th, th, masses), chunk=500)
    # the whole grid in memory (test_planar2.py checks the closed form against extended_ime)
    grid = jnp.stack(jnp.meshgrid(th, th, masses, indexing="ij"), -1)  # (q1, q2, inv_mass, 3)
    full = jaxime.planar2_indices(arm, act, grid[..., :2], grid[..., 2])
    for name in ("w_m", "w_r"):
        v = np.asarray(getattr(full, name))
        np.testing.assert_allclose(out[name].max, v.max(), rtol=1e-12)
        np.testing.assert_allclose(out[name].mean, v.mean(), rtol=1e-12)
        np.testing.assert_allclose(v[tuple(np.asarray(out[name].argmax))], v.max(), rtol=1e-12)


def test_grid_digits_carry_past_int32_flat_indices():
    shape = (70000, 40000, 3)  # 8.4e9 points: flat indices overflow int32, digits do not
    block = 1 << 20
    strides = [40000 * 3, 3, 1]
    start = [jnp.int32(d) for d in (53687, 39999, 2)]
    offsets = jnp.asarray([0, 1, 5, 119_999, block - 1], jnp.int32)
    digits, past = _sweep._add_digits(start, _sweep._digits(offsets, strides, shape, block), shape)
    flat0 = (53687 * 40000 + 39999) * 3 + 2
    for k, off in enumerate(np.asarray(offsets)):
        want = np.unravel_index(flat0 + int(off), shape)
        assert [int(d[k]) for d in digits] == list(want)
    assert not bool(np.any(past))
    _, past = _sweep._add_digits(
        [jnp.int32(69999), jnp.int32(39999), jnp.int32(2)], _sweep._digits(offsets, strides, shape, block), shape
    )
    np.testing.assert_array_equal(past, [False, True, True, True, True])


def test_bad_arguments_raise_with_the_argument_named():
    ax = jnp.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="reductions"):
        jaxime.sweep(lambda q: q[:, 0], (ax,), reductions=("median",))
    with pytest.raises(ValueError, match=r"axes\[1\]"):
        jaxime.sweep(lambda q: q[:, 0], (ax, jnp.zeros((2, 2))))
    with pytest.raises(ValueError, match="chunk"):
        jaxime.sweep(lambda q: q[:, 0], (ax,), chunk=0)
    with pytest.raises(ValueError, match="fn: expected each value to have shape"):
        jaxime.sweep(lambda q: {"bad": q}, (ax, ax), chunk=4)
    with pytest.raises(ValueError, match="devices: expected a non-empty list of distinct devices"):
        jaxime.sweep(lambda q: q[:, 0], (ax,), devices=jax.devices()[:1] * 2)
    with pytest.raises(ValueError, match="devices: expected a non-empty list"):
        jaxime.sweep(lambda q: q[:, 0], (ax,), devices=[])


_SHARDED = textwrap.dedent(
    """
    import os
    os.environ["XLA_FLAGS"] = "--xla_force_host_platform_device_count=4"
    import re
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    import jaxime
    from jaxime.core import _sweep

    assert len(jax.devices()) == 4, jax.devices()
    arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    axes = (jnp.linspace(-3.0, 3.0, 37), jnp.linspace(-3.0, 3.0, 53), jnp.array([0.0, 0.5, 2.0]))

    def fn(q):
        r = jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2])
        return {"w_m": r.w_m, "w_r": r.w_r, "neg": -r.inradius, "ties": jnp.round(4 * jnp.sin(q[:, 0]) * jnp.sin(q[:, 1]))}

    red = ("min", "max", "mean", "argmin", "argmax")
    one = jaxime.sweep(fn, axes, chunk=175, reductions=red, devices=jax.devices()[:1])
    for n in (2, 3, 4):  # 175 n points a step: the last step is partial, with empty tiles
        many = jaxime.sweep(fn, axes, chunk=175, reductions=red, devices=jax.devices()[:n])
        for name in one:
            for key in red + ("argmin_point", "argmax_point"):
                a = np.asarray(getattr(one[name], key))
                np.testing.assert_array_equal(np.asarray(getattr(many[name], key)), a, err_msg=f"{n} {name} {key}")
    mesh = jax.sharding.Mesh(np.array(jax.devices()), ("points",))
    txt = _sweep._sweep_jit.lower(axes, fn=fn, shape=(37, 53, 3), chunk=175, steps=9, reductions=tuple(sorted(red)), mesh=mesh).compile().as_text()
    collectives = set(re.findall(r"= (\\S+) (all-\\w+|collective-\\w+|reduce-scatter)\\(", txt))
    # the tiles are spread over the devices, and only one scalar per tile and reduction crosses between them
    assert collectives and all(op == "all-gather" and shape.split("{")[0] in ("f64[4]", "s32[4]") for shape, op in collectives), collectives
    print("OK")
    """
)


def test_sharded_over_two_to_four_devices_equals_one_device_bit_for_bit():
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env["JAX_PLATFORMS"] = "cpu"
    out = subprocess.run([sys.executable, "-c", _SHARDED], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0 and out.stdout.strip().endswith("OK"), out.stdout + out.stderr
