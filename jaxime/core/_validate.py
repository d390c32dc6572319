"""Argument checks that name the argument and say what was expected.

Checks on values run on concrete arrays, before tracing. Inside ``jit`` the
values are abstract: the checks are skipped, unless the caller asked for them
with ``check=True``, which turns each into a :func:`jax.experimental.checkify.check`
(wrap the jitted function in ``checkify.checkify`` and call ``err.throw()``).
Without it, traced bad values give NaN-free but meaningless numbers: check
them at the edge of your own pipeline.
"""

import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(x):
    return not isinstance(x, jax.core.Tracer)


#: Floating dtypes too coarse for the measures: their singular cut-off spans whole tenths of a radian.
_TOO_COARSE = (jnp.float16, jnp.bfloat16)


def check_float_dtype(name, dtype):
    """Raises unless ``dtype`` is float32 or float64."""
    dtype = jnp.dtype(dtype)
    if not jnp.issubdtype(dtype, jnp.floating):
        raise TypeError(f"{name}: expected a float dtype (float32 or float64), got {dtype}")
    if dtype in tuple(jnp.dtype(d) for d in _TOO_COARSE):
        raise TypeError(
            f"{name}: {dtype} is too coarse for these measures (its singular cut-off covers |q| < 0.1 rad); "
            "use float32 or float64"
        )
    return dtype


def as_float_array(name, x, dtype=None):
    """``x`` as a real JAX float array (its own float32/float64 dtype kept unless ``dtype`` is given).

    Integers and booleans become JAX's default float; complex numbers and
    float16/bfloat16 are refused with a message that names ``name``.
    """
    if isinstance(x, jax.Array) or isinstance(x, jax.core.Tracer):
        arr = x
    else:
        try:
            arr = np.asarray(x)
        except Exception as e:  # ragged lists and the like
            raise TypeError(f"{name}: expected an array of numbers, got {type(x).__name__} ({e})") from None
        if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise TypeError(f"{name}: expected an array of numbers, got dtype {arr.dtype}")
    if jnp.issubdtype(arr.dtype, jnp.complexfloating):
        raise TypeError(f"{name}: expected real numbers, got complex values (dtype {arr.dtype})")
    if dtype is None:
        dtype = arr.dtype if jnp.issubdtype(arr.dtype, jnp.floating) else jnp.result_type(float)
        if not jax.config.jax_enable_x64 and dtype == np.float64:
            dtype = jnp.float32
        check_float_dtype(name, dtype)
    else:
        check_float_dtype("dtype", dtype)
    if isinstance(arr, np.ndarray) and arr.size and np.issubdtype(arr.dtype, np.number):
        big = float(np.max(np.abs(arr[np.isfinite(arr)]), initial=0.0))
        if big > float(jnp.finfo(dtype).max):
            raise ValueError(
                f"{name}: values up to {big:.3g} overflow {jnp.dtype(dtype)} (largest {float(jnp.finfo(dtype).max):.3g}); "
                "switch JAX's x64 on for float64, or use other units"
            )
    return jnp.asarray(arr, dtype)


def check_shape(name, x, expected):
    """``expected`` is a tuple of ints and ``None`` (any size)."""
    shape = jnp.shape(x)
    ok = len(shape) == len(expected) and all(e is None or e == s for s, e in zip(shape, expected, strict=False))
    if not ok:
        want = (
            "(" + ", ".join("n" if e is None else str(e) for e in expected) + ("," if len(expected) == 1 else "") + ")"
        )
        raise ValueError(f"{name}: expected shape {want}, got {tuple(shape)}")


def _check_values(name, x, ok, message, check):
    """Raises ``ValueError(f"{name}: {message}")`` where ``ok`` fails: now if concrete, through checkify if ``check``."""
    if is_concrete(x):
        a = np.asarray(x)
        if not bool(np.all(np.asarray(ok(a)))):
            shown = a if a.size <= 8 else f"an array of {a.size} values, min {np.nanmin(a):.6g}, max {np.nanmax(a):.6g}"
            raise ValueError(f"{name}: {message}, got {shown}")
    elif check:
        from jax.experimental import checkify

        checkify.check(jnp.all(ok(x)), f"{name}: {message}")


def check_finite(name, x, check=False):
    _check_values(
        name,
        x,
        lambda a: np.isfinite(a) if isinstance(a, np.ndarray) else jnp.isfinite(a),
        "expected finite values",
        check,
    )


def check_positive(name, x, check=False):
    _check_values(name, x, lambda a: a > 0, "expected positive values", check)


def check_nonnegative(name, x, check=False):
    _check_values(name, x, lambda a: a >= 0, "expected values >= 0", check)
