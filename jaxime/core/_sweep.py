"""Reductions of any posture function over grids larger than memory, on one device or many.

The grid is the Cartesian product of 1-D axes, walked in row-major order in
tiles of ``chunk`` points, one tile per device per step of one compiled loop;
only running reductions (min, max, mean, argmin, argmax) are kept. The devices
form a :class:`jax.sharding.Mesh` and each reduces its own tile
(:func:`jax.shard_map`), so the same call runs on one CPU, every GPU of a host,
or every device of a ``jax.distributed`` cluster, and gives the same bits on
each: the per-tile results are folded in tile order, not in the order of a
device-count-dependent all-reduce. Grid positions are carried as mixed-radix
digits (one int32 per axis), so grids may hold more than ``2^31`` points
without 64-bit integers."""

import functools
import math
import zlib

import jax
import jax.numpy as jnp
import numpy as np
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
    for d, (s, n) in enumerate(zip(strides, shape, strict=False)):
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
    """Every reduction of every value over one tile, in one pass (a single variadic reduce).

    The tile is cut into rows of ``gcd(chunk, 1024)`` points: the rows are reduced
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
        s["comp"] = jnp.zeros((), dtype)  # Neumaier compensation across tiles
    return s


def _as_dict(values):
    if isinstance(values, dict):
        return values
    return {"value": values}


def _add_tiles(state, tiles, at, chunk):
    """Folds one block's per-tile reductions (each ``(T,)``, in tile order) into the running state.

    Min and max are exact in any order; their arguments go to the first tile,
    then the first point, holding the best value. The sums are added one tile
    at a time, in tile order, so the rounding is that of the sequence of tiles
    whatever the number of devices that computed them.
    """
    st = dict(state)
    big = jnp.iinfo(jnp.int32).max
    tile_start = jax.lax.iota(jnp.int32, next(iter(tiles.values())).shape[0]) * chunk
    for kind, better in (("min", jnp.less), ("max", jnp.greater)):
        if kind not in st:
            continue
        v = tiles[kind]
        best = jnp.min(v) if kind == "min" else jnp.max(v)
        if "arg" + kind in tiles:
            first = jnp.min(jnp.where(v == best, tile_start + tiles["arg" + kind], big))
            st["arg" + kind] = jnp.where(better(best, st[kind]), at(first), st["arg" + kind])
        st[kind] = jnp.minimum(st[kind], best) if kind == "min" else jnp.maximum(st[kind], best)
    if "sum" in st:
        total, comp = st["sum"], st["comp"]
        for x in tiles["sum"].astype(total.dtype):
            t = total + x
            comp = comp + jnp.where(jnp.abs(total) >= jnp.abs(x), (total - t) + x, (x - t) + total)
            total = t
        st["sum"], st["comp"] = total, comp
    return st


@functools.partial(jax.jit, static_argnames=("fn", "shape", "chunk", "steps", "reductions", "mesh"))
def _sweep_jit(axes, *, fn, shape, chunk, steps, reductions, mesh):
    ndim = len(shape)
    axis = mesh.axis_names[0]
    block = chunk * mesh.size
    strides = [math.prod(shape[d + 1 :]) for d in range(ndim)]
    step_digits = [jnp.int32(0 if s > block else (block // s) % n) for s, n in zip(strides, shape, strict=False)]
    dtype = jnp.result_type(*axes)

    probe = jax.eval_shape(lambda q: _as_dict(fn(q)), jax.ShapeDtypeStruct((chunk, ndim), dtype))
    for name, leaf in probe.items():
        if leaf.shape != (chunk,):
            raise ValueError(
                f"fn: expected each value to have shape (points,) = ({chunk},) for points (points, {ndim}), got {name!r} of shape {leaf.shape}"
            )

    def per_device(axes):
        # Device k of the mesh owns tile k of every block: grid points [k chunk, (k + 1) chunk) past the block's start.
        offsets = jax.lax.axis_index(axis) * chunk + jax.lax.iota(jnp.int32, chunk)
        off_digits = _digits(offsets, strides, shape, block)

        def body(_, carry):
            start, state = carry
            digits, past_end = _add_digits(start, off_digits, shape)
            q = jnp.stack([ax.astype(dtype)[i] for ax, i in zip(axes, digits, strict=False)], -1)
            values = _as_dict(fn(q))
            # Scalars per tile, gathered so that every device folds the same (T,) values in the same order.
            tiles = jax.lax.all_gather(_reduce_all(values, ~past_end, reductions, chunk), axis)
            # The winner's digits from its scalar offset in the block: no gather of grid points.
            at = lambda j: jnp.stack(_add_digits(start, _digits(j, strides, shape, block), shape)[0])  # noqa: E731
            new = {name: _add_tiles(state[name], tiles[name], at, chunk) for name in values}
            start, _ = _add_digits(start, step_digits, shape)
            return start, new

        state = {name: _init_state(leaf.dtype, ndim, reductions) for name, leaf in probe.items()}
        start = [jnp.int32(0)] * ndim
        return jax.lax.fori_loop(0, steps, body, (start, state))[1]

    # Every device folds the same gathered tiles in the same order, so the state is replicated; the
    # varying-value check cannot see that through all_gather, hence check_vma=False.
    replicated = PartitionSpec()
    state = jax.shard_map(per_device, mesh=mesh, in_specs=(replicated,), out_specs=replicated, check_vma=False)(axes)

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


def _check_same_call_everywhere(axes, shape, chunk, reductions, devices):
    """Raises where the processes of a ``jax.distributed`` run did not all call ``sweep`` alike.

    Each process would otherwise compile its own program for the shared mesh and
    wait on collectives that never match, or combine tiles of different grids.
    """
    from jax.experimental import multihost_utils

    digest = [zlib.crc32(np.ascontiguousarray(np.asarray(a)).tobytes()) & 0x7FFFFFFF for a in axes]
    ids = [d.id for d in devices]
    mine = np.array(
        [len(shape), *shape, chunk, len(devices), zlib.crc32(np.array(ids, np.int64).tobytes()) & 0x7FFFFFFF]
        + [REDUCTIONS.index(r) for r in reductions]
        + [-1] * (len(REDUCTIONS) - len(reductions))
        + digest,
        np.int64,
    )
    # Lengths must agree before the values can be compared.
    multihost_utils.assert_equal(np.array([mine.size], np.int64), "sweep: processes passed grids of different ranks")
    try:
        multihost_utils.assert_equal(mine, "mismatch")
    except AssertionError:
        raise ValueError(
            f"sweep: process {jax.process_index()} of {jax.process_count()} was called with other axes, chunk, "
            f"reductions or devices than another process (here: shape {shape}, chunk {chunk}, reductions "
            f"{reductions}, {len(devices)} devices). In a jax.distributed run every process calls sweep with the "
            "same fn, axes, chunk, reductions and devices."
        ) from None


def sweep(fn, axes, *, chunk=1 << 18, reductions=("min", "max", "mean", "argmax"), devices=None):
    """Reduces ``fn`` over the grid ``axes[0] x axes[1] x ...`` without holding the grid in memory.

    Points are visited in row-major order (the last axis fastest) in tiles of
    ``chunk`` consecutive points; each step of one compiled loop hands one tile
    to each device of ``devices`` (a :class:`~jax.sharding.Mesh` over them, so
    the devices of every process of a ``jax.distributed`` cluster by default).
    Each device reduces its tile; the per-tile scalars are gathered and folded
    into the running reductions in tile order, the sums one tile at a time
    (compensated). So the result is the same, bit for bit, on one device or on
    many, in one process or several (devices of one kind): it depends on
    ``chunk`` (through the rounding of the mean), never on the number of devices.

    In a multi-process run (after :func:`jax.distributed.initialize`), every
    process calls ``sweep`` with the same arguments; the reductions come back
    replicated, readable on every process. See ``docs/CLUSTER.md``.

    Args:
      fn: pure function ``q (P, D) -> {name: (P,)}`` (or a single ``(P,)`` array,
        named ``"value"``), vectorised over points; it is called with ``P = chunk``.
        Values should be NaN-free (jaxime's indices are): a NaN propagates into
        min, max and mean.
      axes: sequence of ``D`` 1-D arrays, the grid's coordinates per axis
        (e.g. ``(q1_axis, q2_axis, inv_mass_axis)``). Neither the grid nor any
        axis needs to divide by ``chunk`` or by the number of devices.
      chunk: points per device per step; bounds the memory in use.
      reductions: any of ``"min"``, ``"max"``, ``"mean"``, ``"argmin"``, ``"argmax"``.
      devices: distinct devices to spread the work over, in tile order (default:
        ``jax.devices()``, all devices of all processes). In a multi-process run
        the list must hold at least one device of every calling process.

    Returns:
      ``{name: SweepResult}``, every array replicated over ``devices``.

    Raises:
      ValueError: for bad arguments, and in a multi-process run where the
        processes passed different axes, chunk, reductions or devices.

    Example:
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> fn = lambda q: {"w_m": jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2]).w_m}
      >>> th = jnp.linspace(-jnp.pi, jnp.pi, 33)
      >>> out = jaxime.sweep(fn, (th, th, jnp.array([0.0, 2.0])), chunk=1 << 10)
      >>> out["w_m"].argmax_point.shape   # the best point's (q1, q2, inv_mass)
      (3,)
      >>> round(float(out["w_m"].max), 3)   # the best w_m [N] over the 33 x 33 x 2 grid
      1.309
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
    reductions = tuple(sorted(set(reductions)))
    devices = list(jax.devices() if devices is None else devices)
    if not devices or len({d.id for d in devices}) != len(devices):
        raise ValueError(f"devices: expected a non-empty list of distinct devices, got {devices}")
    here = jax.process_index()
    if not any(d.process_index == here for d in devices):
        raise ValueError(
            f"devices: none of the {len(devices)} devices belongs to this process (process {here} of "
            f"{jax.process_count()}); pass devices that include jax.local_devices(), or leave devices=None "
            "for jax.devices(), every device of every process"
        )
    chunk = int(chunk)
    if chunk < 1 or chunk * len(devices) >= 2**31:
        raise ValueError(f"chunk: expected 1 <= chunk and chunk * {len(devices)} devices < 2^31, got {chunk}")
    shape = tuple(int(a.shape[0]) for a in axes)
    steps = -(-math.prod(shape) // (chunk * len(devices)))
    mesh = Mesh(np.array(devices), ("points",))
    if len({d.process_index for d in devices}) > 1:
        if {d.process_index for d in devices} == set(range(jax.process_count())):
            _check_same_call_everywhere(axes, shape, chunk, reductions, devices)
        # Inputs of a program over several processes are global arrays; the axes are the same everywhere.
        replicated = NamedSharding(mesh, PartitionSpec())
        axes = tuple(jax.device_put(np.asarray(a), replicated) for a in axes)
    return _sweep_jit(axes, fn=fn, shape=shape, chunk=chunk, steps=steps, reductions=reductions, mesh=mesh)
