"""Argument checks that name the argument and say what was expected.

Checks on values run only on concrete arrays, before tracing; inside ``jit``
the values are abstract and the checks are skipped.
"""

import numpy as np

import jax
import jax.numpy as jnp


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
    return jnp.asarray(arr, dtype)


def check_shape(name, x, expected):
    """``expected`` is a tuple of ints and ``None`` (any size)."""
    shape = jnp.shape(x)
    ok = len(shape) == len(expected) and all(e is None or e == s for s, e in zip(shape, expected))
    if not ok:
        want = "(" + ", ".join("n" if e is None else str(e) for e in expected) + ("," if len(expected) == 1 else "") + ")"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(shape)}")


def check_finite(name, x):
    if is_concrete(x) and not bool(np.all(np.isfinite(np.asarray(x)))):
        raise ValueError(f"{name}: expected finite values, got {np.asarray(x)}")


def check_positive(name, x):
    if is_concrete(x) and not bool(np.all(np.asarray(x) > 0)):
        raise ValueError(f"{name}: expected positive values, got {np.asarray(x)}")


def check_nonnegative(name, x):
    if is_concrete(x):
        a = np.asarray(x)
        if np.any(np.isnan(a)) or np.any(a < 0):
            raise ValueError(f"{name}: expected values >= 0, got {a if a.size <= 8 else 'an array with min ' + str(np.nanmin(a))}")
