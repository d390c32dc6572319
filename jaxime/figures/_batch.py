"""One way to run a compiled function over a large flat batch: padded to a few sizes, in chunks.

The figures evaluate grids of many sizes. Compiling once per size would dominate their
time, so a batch is padded (with copies of its first entry, a valid input) up to a power
of two of at least ``minimum`` entries, and batches larger than ``chunk`` run in chunks of
``chunk`` (one compilation, bounded memory). Results are trimmed back and returned as numpy.
"""

import jax
import jax.numpy as jnp
import numpy as np

from .._cache import stored_jit
from ..core import (
    ExtendedIME,
    Polytope,
    extended_ime_acceleration_from_dynamics,
    extended_ime_from_dynamics,
    force_polytope_from_dynamics,
)
from ..core.internal import pytree_dataclass, static_field
from ..planar import dynamics


def bucket(count, minimum):
    """The padded size of a batch of ``count``: the next power of two, at least ``minimum``."""
    return max(int(minimum), 1 << max(int(count) - 1, 0).bit_length())


def padded_map(fn, batched, fixed=(), *, minimum=2**12, chunk=2**17):
    """``fn(*fixed, *batched)`` over the leading axis of ``batched``, padded and chunked; numpy out.

    Args:
      fn: a jitted function of ``fixed`` (passed as they are: arms, actuations, scalars) and
        arrays with a leading batch axis; it returns a pytree of arrays with that leading axis.
      batched: arrays ``(K, ...)``, all with the same ``K >= 1``.
      fixed: leading arguments that are not batched.
      minimum: the smallest padded size (a power of two).
      chunk: the largest size run at once (a power of two, at least ``minimum``).

    Returns:
      ``fn``'s pytree with numpy leaves ``(K, ...)``.
    """
    batched = [np.asarray(a) for a in batched]
    k = batched[0].shape[0]
    if any(a.shape[0] != k for a in batched) or k == 0:
        raise ValueError(
            f"batched: expected arrays with one non-empty leading length, got {[a.shape for a in batched]}"
        )
    size = bucket(k, minimum)
    step = min(size, max(int(chunk), int(minimum)))
    total = -(-size // step) * step
    padded = [np.concatenate([a, np.repeat(a[:1], total - k, 0)]) if total > k else a for a in batched]
    parts = [
        jax.tree_util.tree_map(np.asarray, fn(*fixed, *(jnp.asarray(a[s : s + step]) for a in padded)))
        for s in range(0, total, step)
    ]
    return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[:k], *parts)


@pytree_dataclass
class Evaluation:
    """The measures of a planar arm at rest over a batch (numpy leaves, batch shape ``...``).

    Attributes:
      force: :class:`~jaxime.ExtendedIME` in force space, at the batch's ``inv_mass`` [N].
      acceleration: :class:`~jaxime.ExtendedIME` in acceleration space, at its ``mass`` [m/s^2]
        (``None`` unless asked for).
      polytope: the exact :class:`~jaxime.Polytope` in force space, at ``inv_mass`` [N].
      redundancy: the reading of a redundant arm (``"min-norm"`` or ``"dynamic"``).
    """

    force: ExtendedIME
    acceleration: ExtendedIME | None
    polytope: Polytope
    redundancy: str = static_field(default="min-norm")

    def take(self, index):
        """The entries at ``index`` of the leading batch axis, as an :class:`Evaluation`."""
        return jax.tree_util.tree_map(lambda x: x[index], self)


def _measures(arm, actuation, q, inv_mass, mass, redundancy, acceleration):
    dyn = dynamics(arm, q)
    acc = extended_ime_acceleration_from_dynamics(dyn, actuation, mass, redundancy=redundancy) if acceleration else None
    return Evaluation(
        extended_ime_from_dynamics(dyn, actuation, inv_mass, redundancy=redundancy),
        acc,
        force_polytope_from_dynamics(dyn, actuation, inv_mass, redundancy=redundancy),
        redundancy,
    )


_measures_jit = stored_jit(_measures, static_argnames=("redundancy", "acceleration"))


def evaluate(arm, actuation, q, inv_mass=0.0, mass=None, *, redundancy="min-norm"):
    """The force-space IME, the acceleration-space IME and the exact polygon over a batch, as numpy.

    One compiled call per padded size (:func:`padded_map`), so maps of different
    resolutions, and arms that differ only in their parameters, share compilations.
    ``inv_mass = 0`` is the held end point (a force sensor, an immovable object): under
    gravity the load's weight drops out and the arm's own weight stays in the bias.

    Args:
      arm, actuation: as :func:`~jaxime.extended_ime` (the arm at rest).
      q: ``(..., N)`` postures [rad].
      inv_mass: ``1 / Mp`` [1/kg] for the force-space IME and the polygon, broadcasting with ``q``.
      mass: ``Mp`` [kg] for the acceleration-space IME, broadcasting with ``q`` (``None``: not wanted).
      redundancy: ``"min-norm"`` or ``"dynamic"`` (a redundant arm's reading).

    Returns:
      An :class:`Evaluation` with numpy leaves and the broadcast batch shape.
    """
    dtype = arm.lengths.dtype
    q = np.asarray(q, dtype)
    acceleration = mass is not None
    inv_mass, mass = np.asarray(inv_mass, dtype), np.asarray(0.0 if mass is None else mass, dtype)
    batch = np.broadcast_shapes(q.shape[:-1], inv_mass.shape, mass.shape)
    k = int(np.prod(batch))
    flat = [
        np.broadcast_to(a, batch + tail).reshape((k,) + tail)
        for a, tail in ((q, q.shape[-1:]), (inv_mass, ()), (mass, ()))
    ]

    def fn(arm, act, *xs):
        return _measures_jit(arm, act, *xs, redundancy=redundancy, acceleration=acceleration)

    res = padded_map(fn, flat, (arm, actuation), minimum=2**15, chunk=2**17)
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), res)
