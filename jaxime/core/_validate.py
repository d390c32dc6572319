"""Argument checks that name the argument and say what was expected.

Checks on values run only on concrete arrays, before tracing; inside ``jit``
the values are abstract and the checks are skipped.
"""

import numpy as np

import jax
import jax.numpy as jnp


def is_concrete(x):
    return not isinstance(x, jax.core.Tracer)


def as_float_array(name, x, dtype=None):
    """``x`` as a JAX float array (its own float dtype kept unless ``dtype`` is given)."""
    if isinstance(x, jax.Array) or isinstance(x, jax.core.Tracer):
        arr = x
    else:
        try:
            arr = np.asarray(x)
        except Exception as e:  # ragged lists and the like
            raise TypeError(f"{name}: expected an array of numbers, got {type(x).__name__} ({e})") from None
        if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
            raise TypeError(f"{name}: expected an array of numbers, got dtype {arr.dtype}")
    if dtype is None:
        dtype = arr.dtype if jnp.issubdtype(arr.dtype, jnp.floating) else jnp.result_type(float)
        if not jax.config.jax_enable_x64 and dtype == np.float64:
            dtype = jnp.float32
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
