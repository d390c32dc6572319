"""Batching of the 3-D polytope kernels: argument checks, broadcasting, padding and chunking.

Every public kernel takes arrays whose last axes are the matrix axes and whose leading axes
``...`` are the batch; the leading axes of all arguments broadcast against each other (``Q (B,
N, 3)`` with one ``lo (N,)``, for example), and every field of the result has the broadcast batch
shape in front. Called eagerly, the flattened batch is padded to a bucket size (8, powers of two
to 1024, then multiples of 1024) so that nearby sizes share one compiled program; inside an outer
``jit``/``vmap``/``grad`` the caller's sizes are used. Inside, the batch is moved last
(``(static axes..., B)``), so that all arithmetic is elementwise over contiguous posture vectors
and every gather with static indices moves whole vectors. On a CPU the batch runs in chunks of
256 postures whose intermediates stay in cache; on other platforms the whole batch at once
(``lax.platform_dependent`` compiles one of the two). Call the kernels on batched arrays rather
than under ``jax.vmap`` for the best speed: the singular-posture work sits under a ``lax.cond``
that is skipped when no posture of a chunk needs it, and ``vmap`` turns it into a select.
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._polytope3_common import Polytope3


def float_dtype(*xs):
    """The floating dtype of the inputs that carry one (arrays); Python numbers do not vote."""
    dt = None
    for x in xs:
        d = getattr(x, "dtype", None)
        if d is not None and jnp.issubdtype(d, jnp.floating):
            dt = d if dt is None else jnp.promote_types(dt, d)
    return jnp.dtype(dt) if dt is not None else jnp.asarray(0.0).dtype


def as_array(name, x, dtype, core_shape):
    """``x`` as an array of ``dtype`` whose trailing axes are ``core_shape`` (``None`` = any)."""
    x = jnp.asarray(x)
    if not (jnp.issubdtype(x.dtype, jnp.floating) or jnp.issubdtype(x.dtype, jnp.integer) or x.dtype == bool):
        raise TypeError(f"{name}: expected a real array, got dtype {x.dtype}")
    k = len(core_shape)
    if x.ndim < k or any(c is not None and s != c for s, c in zip(x.shape[x.ndim - k :], core_shape, strict=True)):
        want = "(..., " + ", ".join("?" if c is None else str(c) for c in core_shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(x.shape)}")
    return x.astype(dtype)


def broadcast_batch(name_arrays, core_ndims):
    shapes = [tuple(x.shape[: x.ndim - c]) for (_, x), c in zip(name_arrays, core_ndims, strict=True)]
    try:
        return tuple(np.broadcast_shapes(*shapes))
    except ValueError:
        desc = ", ".join(f"{n} {tuple(x.shape)}" for n, x in name_arrays)
        raise ValueError(f"batch axes do not broadcast: {desc} (the last axes are the matrix axes)") from None


def any_nan(*xs):
    """``(B,)``: which postures have a NaN among the batch-minor inputs ``(core..., B)``."""
    bad = None
    for x in xs:
        b = jnp.isnan(x).reshape(-1, x.shape[-1]).any(0)
        bad = b if bad is None else bad | b
    return bad


def _bucket(B):
    """Batch sizes rounded up (to 8, then powers of two up to 1024, then multiples of 1024), so
    that calls with nearby sizes share one compiled program at a padding cost of at most 2x for
    small batches and under 5% for large ones."""
    if B <= 1024:
        return max(8, 1 << max(B - 1, 0).bit_length())
    return -(-B // 1024) * 1024


def call_batched(jitted, named, core_ndims, *static):
    """Broadcast the batch axes, flatten them, pad to :func:`_bucket` (unless traced: inside an
    outer ``jit`` or ``vmap`` the sizes are the caller's), run ``jitted`` and reshape back."""
    batch = broadcast_batch(named, core_ndims)
    B = math.prod(batch)
    flat = []
    for (_, x), c in zip(named, core_ndims, strict=True):
        core = x.shape[x.ndim - c :]
        flat.append(jnp.broadcast_to(x, batch + core).reshape((B,) + core))
    traced = any(isinstance(x, jax.core.Tracer) for _, x in named)
    Bp = B if traced else _bucket(B)
    if Bp != B:
        flat = [jnp.concatenate([x, jnp.broadcast_to(x[-1:], (Bp - B,) + x.shape[1:])]) for x in flat]
    out = jitted(*flat, *static)
    return Polytope3(*(y[:B].reshape(batch + y.shape[1:]) for y in out))


def _chunk_size():
    """Postures per step on a CPU: a chunk's intermediates stay in cache (1e4-posture arrays spill
    to memory and run 3-5x slower). Other platforms take the whole batch at once."""
    return 256


def _map_chunks(fn, arrays, chunk):
    """``fn`` over the last (batch) axis in chunks of ``chunk`` postures, sequentially.

    ``arrays`` are batch-minor ``(core..., B)``; ``fn`` returns a tuple of such arrays. The batch is
    padded with copies of its last posture to a multiple of ``chunk``.
    """
    B = arrays[0].shape[-1]
    if chunk is None or B <= chunk:
        return fn(*arrays)
    nc = -(-B // chunk)
    pad = nc * chunk - B

    def split(x):
        if pad:
            x = jnp.concatenate([x, jnp.broadcast_to(x[..., -1:], x.shape[:-1] + (pad,))], -1)
        return jnp.moveaxis(x.reshape(x.shape[:-1] + (nc, chunk)), -2, 0)

    out = jax.lax.map(lambda xs: fn(*xs), tuple(split(x) for x in arrays))
    return tuple(jnp.moveaxis(y, 0, -2).reshape(y.shape[1:-1] + (nc * chunk,))[..., :B] for y in out)


def per_platform(fn, arrays):
    """``fn(*arrays, gpu=...)`` chunked on a CPU, on the whole batch elsewhere, where ``gpu=True``
    selects formulations that fuse into one kernel (``lax.platform_dependent`` compiles only the
    branch of the platform). A batch no larger than a chunk takes the CPU path everywhere (the
    same numbers; half the tracing, which matters for gradients)."""
    if arrays[0].shape[-1] <= _chunk_size():
        return fn(*arrays, gpu=False)
    return jax.lax.platform_dependent(
        *arrays,
        cpu=lambda *xs: _map_chunks(functools.partial(fn, gpu=False), xs, _chunk_size()),
        default=lambda *xs: fn(*xs, gpu=True),
    )
