"""Reductions of any posture function over grids larger than memory, on one device or many.

The grid is the Cartesian product of 1-D axes, walked in row-major order in
blocks of ``chunk`` points per device inside one compiled loop; only running
reductions (min, max, mean, argmin, argmax) are kept. Each block is split over
the devices with a :class:`jax.sharding.NamedSharding`, so the same call runs
on one CPU, every GPU of a host, or every device of a ``jax.distributed``
cluster. Grid positions are carried as mixed-radix digits (one int32 per axis),
so grids may hold more than ``2^31`` points without 64-bit integers.
"""

import functools
import math

import numpy as np

import jax
import jax.numpy as jnp
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._pytree import pytree_dataclass, static_field

REDUCTIONS = ("min", "max", "mean", "argmin", "argmax")


@pytree_dataclass
class SweepResult:
    """Reductions of one quantity over a grid; fields not asked for are ``None``.

    Attributes:
      min, max, mean: ``()`` arrays.
      argmin, argmax: ``(D,)`` int32 grid indices (one per axis) of the first
        point, in row-major order, where the minimum (maximum) is reached.
      argmin_point, argmax_point: ``(D,)`` the coordinates of that point.
      count: number of grid points (a Python int).
    """

    min: jnp.ndarray = None
    max: jnp.ndarray = None
    mean: jnp.ndarray = None
    argmin: jnp.ndarray = None
    argmax: jnp.ndarray = None
    argmin_point: jnp.ndarray = None
    argmax_point: jnp.ndarray = None
    count: int = static_field(default=0)


def _digits(x, strides, shape, block):
    """Mixed-radix digits of int32 offsets ``x < block``; static zeros where the stride exceeds the block.

    The leading digit is not reduced, so an offset past the grid stays past it.
    """
    out = []
    for d, (s, n) in enumerate(zip(strides, shape)):
        if s >= block:
            out.append(jnp.zeros_like(x))
        else:
            out.append(x // s if d == 0 else (x // s) % n)
    return out


def _add_digits(a, b, shape):
    """Digit-wise ``a + b`` with carries; ``(digits, overflow)``, overflow where the sum is past the grid."""
    carry = 0
    out = [None] * len(shape)
    for d in reversed(range(1, len(shape))):
        t = a[d] + b[d] + carry
        carry = (t >= shape[d]).astype(jnp.int32)
        out[d] = t - carry * shape[d]
    t = a[0] + b[0] + carry
    out[0] = jnp.minimum(t, shape[0] - 1)
    return out, t >= shape[0]


def _reduce_all(values, valid, reductions, chunk):
    """Every reduction of every value over one block, in one pass (a single variadic reduce).

    The block is cut into rows of ``gcd(chunk, 1024)`` points: the rows are reduced
    first, then the row results, so a float32 sum's error grows with the row
    length and the number of rows, not with the chunk.
    """
    inner = math.gcd(chunk, 1024)
    want_lo = "min" in reductions or "argmin" in reductions
    want_hi = "max" in reductions or "argmax" in reductions
    mask = valid.reshape(-1, inner)
    col = jax.lax.broadcasted_iota(jnp.int32, mask.shape, 1)
    big = jnp.iinfo(jnp.int32).max
    ops, inits, kinds = [], [], []
    for name, v in values.items():
        v = v.reshape(-1, inner)
        if want_lo:
            ops.append(jnp.where(mask, v, jnp.inf))
            inits.append(jnp.array(jnp.inf, v.dtype))
            kinds.append(("min", name))
            if "argmin" in reductions:
                ops.append(col)
                inits.append(jnp.array(big, jnp.int32))
                kinds.append(("argmin", name))
        if want_hi:
            ops.append(jnp.where(mask, v, -jnp.inf))
            inits.append(jnp.array(-jnp.inf, v.dtype))
            kinds.append(("max", name))
            if "argmax" in reductions:
                ops.append(col)
                inits.append(jnp.array(big, jnp.int32))
                kinds.append(("argmax", name))
        if "mean" in reductions:
            ops.append(jnp.where(mask, v, 0))
            inits.append(jnp.zeros((), v.dtype))
            kinds.append(("sum", name))

    def combine(a, b):
        out = list(a)
        for i, (kind, _) in enumerate(kinds):
            if kind == "sum":
                out[i] = a[i] + b[i]
            elif kind in ("min", "max"):
                pick = jnp.minimum if kind == "min" else jnp.maximum
                out[i] = pick(a[i], b[i])
                if i + 1 < len(kinds) and kinds[i + 1][0] == "arg" + kind:
                    # (value, index) pairs: the better value wins, ties go to the first index.
                    b_wins = b[i] < a[i] if kind == "min" else b[i] > a[i]
                    tie = a[i] == b[i]
                    out[i + 1] = jnp.where(b_wins, b[i + 1], jnp.where(tie, jnp.minimum(a[i + 1], b[i + 1]), a[i + 1]))
        return tuple(out)

    rows = jax.lax.reduce(tuple(ops), tuple(inits), combine, (1,))
    row_start = jax.lax.iota(jnp.int32, mask.shape[0]) * inner
    out = {name: {} for name in values}
    for i, (kind, name) in enumerate(kinds):
        r = rows[i]
        if kind == "sum":
            out[name]["sum"] = jnp.sum(r)
        elif kind in ("min", "max"):
            best = jnp.min(r) if kind == "min" else jnp.max(r)
            out[name][kind] = best
            if i + 1 < len(kinds) and kinds[i + 1][0] == "arg" + kind:
                # The first row holding the best value: a reduce, not a gather from the sharded rows.
                out[name]["arg" + kind] = jnp.min(jnp.where(r == best, row_start + rows[i + 1], big))
    return out


def _init_state(dtype, ndim, reductions):
    s = {}
    if "min" in reductions or "argmin" in reductions:
        s["min"] = jnp.array(jnp.inf, dtype)
        s["argmin"] = jnp.zeros(ndim, jnp.int32)
    if "max" in reductions or "argmax" in reductions:
        s["max"] = jnp.array(-jnp.inf, dtype)
        s["argmax"] = jnp.zeros(ndim, jnp.int32)
    if "mean" in reductions:
        s["sum"] = jnp.zeros((), dtype)
        s["comp"] = jnp.zeros((), dtype)  # Neumaier compensation across blocks
    return s


def _as_dict(values):
    if isinstance(values, dict):
        return values
    return {"value": values}


@functools.partial(jax.jit, static_argnames=("fn", "shape", "chunk", "steps", "reductions", "mesh"))
def _sweep_jit(axes, *, fn, shape, chunk, steps, reductions, mesh):
    ndim = len(shape)
    block = chunk * mesh.size
    strides = [math.prod(shape[d + 1 :]) for d in range(ndim)]
    offsets = jax.lax.iota(jnp.int32, block)
    offsets = jax.lax.with_sharding_constraint(offsets, NamedSharding(mesh, PartitionSpec(mesh.axis_names[0])))
    off_digits = _digits(offsets, strides, shape, block)
    step_digits = [jnp.int32(0 if s > block else (block // s) % n) for s, n in zip(strides, shape)]
    dtype = jnp.result_type(*axes)

    probe = jax.eval_shape(lambda q: _as_dict(fn(q)), jax.ShapeDtypeStruct((block, ndim), dtype))
    for name, leaf in probe.items():
        if leaf.shape != (block,):
            raise ValueError(
                f"fn: expected each value to have shape (points,) = ({block},) for points (points, {ndim}), got {name!r} of shape {leaf.shape}"
            )

    def body(_, carry):
        start, state = carry
        digits, past_end = _add_digits(start, off_digits, shape)
        q = jnp.stack([ax.astype(dtype)[i] for ax, i in zip(axes, digits)], -1)
        values = _as_dict(fn(q))
        reduced = _reduce_all(values, ~past_end, reductions, chunk)
        new = {}
        for name in values:
            st, r = dict(state[name]), reduced[name]
            # The winner's digits from its scalar offset: no gather from the sharded block.
            at = lambda j: jnp.stack(_add_digits(start, _digits(j, strides, shape, block), shape)[0])  # noqa: E731
            if "min" in st:
                better = r["min"] < st["min"]
                if "argmin" in r:
                    st["argmin"] = jnp.where(better, at(r["argmin"]), st["argmin"])
                st["min"] = jnp.minimum(st["min"], r["min"])
            if "max" in st:
                better = r["max"] > st["max"]
                if "argmax" in r:
                    st["argmax"] = jnp.where(better, at(r["argmax"]), st["argmax"])
                st["max"] = jnp.maximum(st["max"], r["max"])
            if "sum" in st:
                x, total = r["sum"].astype(st["sum"].dtype), st["sum"]
                t = total + x
                st["comp"] = st["comp"] + jnp.where(jnp.abs(total) >= jnp.abs(x), (total - t) + x, (x - t) + total)
                st["sum"] = t
            new[name] = st
        start, _ = _add_digits(start, step_digits, shape)
        return start, new

    state = {name: _init_state(leaf.dtype, ndim, reductions) for name, leaf in probe.items()}
    start = [jnp.int32(0)] * ndim
    _, state = jax.lax.fori_loop(0, steps, body, (start, state))

    count = math.prod(shape)
    out = {}
    for name, st in state.items():
        res = {}
        if "min" in reductions:
            res["min"] = st["min"]
        if "max" in reductions:
            res["max"] = st["max"]
        if "mean" in reductions:
            res["mean"] = (st["sum"] + st["comp"]) / count
        for key in ("argmin", "argmax"):
            if key in reductions:
                idx = st[key]
                res[key] = idx
                res[key + "_point"] = jnp.stack([ax.astype(dtype)[idx[d]] for d, ax in enumerate(axes)])
        out[name] = SweepResult(**res, count=count)
    return out


def sweep(fn, axes, *, chunk=1 << 18, reductions=("min", "max", "mean", "argmax"), devices=None):
    """Reduces ``fn`` over the grid ``axes[0] x axes[1] x ...`` without holding the grid in memory.

    Points are visited in row-major order (the last axis fastest), ``chunk``
    points per device per step, all steps inside one compiled loop; a block's
    points are spread over ``devices`` with a ``NamedSharding`` and the
    reductions are combined across them by XLA. The result does not depend on
    ``chunk`` or on the number of devices, up to the rounding of the mean.

    Args:
      fn: pure function ``q (P, D) -> {name: (P,)}`` (or a single ``(P,)`` array,
        named ``"value"``), vectorised over points. Values should be NaN-free
        (jaxime's indices are): a NaN propagates into min, max and mean.
      axes: sequence of ``D`` 1-D arrays, the grid's coordinates per axis
        (e.g. ``(q1_axis, q2_axis, inv_mass_axis)``).
      chunk: points per device per step; bounds the memory in use.
      reductions: any of ``"min"``, ``"max"``, ``"mean"``, ``"argmin"``, ``"argmax"``.
      devices: devices to spread each block over (default: all of ``jax.devices()``).

    Returns:
      ``{name: SweepResult}``.

    Example:
      >>> fn = lambda q: {"w_m": jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2]).w_m}
      >>> out = jaxime.sweep(fn, (th, th, jnp.array([0.0, 2.0])), chunk=1 << 20)
      >>> out["w_m"].max, out["w_m"].argmax_point   # best value and its (q1, q2, inv_mass)
    """
    axes = tuple(jnp.asarray(a) for a in axes)
    if not axes:
        raise ValueError("axes: expected at least one 1-D axis, got none")
    for d, a in enumerate(axes):
        if a.ndim != 1 or a.shape[0] == 0:
            raise ValueError(f"axes[{d}]: expected a non-empty 1-D array, got shape {tuple(a.shape)}")
    bad = [r for r in reductions if r not in REDUCTIONS]
    if bad or not reductions:
        raise ValueError(f"reductions: expected a non-empty subset of {REDUCTIONS}, got {tuple(reductions)}")
    devices = list(jax.devices() if devices is None else devices)
    chunk = int(chunk)
    if chunk < 1 or chunk * len(devices) >= 2**31:
        raise ValueError(f"chunk: expected 1 <= chunk and chunk * {len(devices)} devices < 2^31, got {chunk}")
    shape = tuple(int(a.shape[0]) for a in axes)
    steps = -(-math.prod(shape) // (chunk * len(devices)))
    mesh = Mesh(np.array(devices), ("points",))
    return _sweep_jit(
        axes, fn=fn, shape=shape, chunk=chunk, steps=steps, reductions=tuple(sorted(set(reductions))), mesh=mesh
    )
