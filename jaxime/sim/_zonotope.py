"""One command in the actuator bounds for any joint torque in the zonotope: exact, with no linear program."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation
from ..core.internal import linalg as la
from ._compile import _CACHE_SIZE, _alignment, _key, _run

# ---------------------------------------------------------------- commands for a torque


class _ZonotopeSolver:
    """``v`` in ``[-1, 1]^M`` with ``A diag(half) v = p`` for any ``p`` in that zonotope, exactly.

    The facet structure depends on the alignment ``A`` (``(d, M)`` of rank ``d``,
    numpy) alone, not on the positive half-ranges, which :meth:`__call__` takes
    as (possibly traced) arrays. It is built once, recursively: each facet is a
    zonotope of dimension ``d - 1`` spanned by the generators in it.
    """

    def __init__(self, A, tol):
        A = np.asarray(A, float)
        self.d, self.m = A.shape
        self.A = A
        norms = np.linalg.norm(A, axis=0)
        self.live = norms > tol * max(float(norms.max()), 1e-300)
        units = A / np.where(self.live, norms, 1)
        self.sign = np.where(self.live, np.sign(A[0]), 0.0) if self.d == 1 else None
        self.facets = []
        if self.d == 1:
            return
        for sub in itertools.combinations(np.nonzero(self.live)[0], self.d - 1):
            _, sv, vt = np.linalg.svd(units[:, list(sub)].T)
            if sv.min() <= 1e3 * tol:
                continue  # dependent generators: no facet
            n = vt[-1]
            if any(abs(n @ f[0]) >= 1 - tol for f in self.facets):
                continue  # the same facet from another subset (more than d - 1 generators in it)
            on = self.live & (np.abs(n @ units) <= 1e3 * tol)
            s_off = np.where(self.live & ~on, np.sign(n @ A), 0.0)
            basis = np.linalg.svd(n[None, :])[2][1:].T  # (d, d - 1), orthonormal, spans n^perp
            self.facets.append((n, on, s_off, basis, _ZonotopeSolver(basis.T @ A[:, on], tol)))

    def __call__(self, p, half):
        dtype = p.dtype
        if self.d == 1:
            h = jnp.sum(jnp.abs(jnp.asarray(self.A[0], dtype)) * half)
            frac = p[..., 0] / jnp.where(h > 0, h, 1)
            return frac[..., None] * jnp.asarray(self.sign, dtype)
        normals = jnp.asarray(np.stack([f[0] for f in self.facets]), dtype)  # (F, d)
        h = jnp.abs(normals @ jnp.asarray(self.A, dtype)) @ half  # (F,) support offsets
        s = p @ normals.T  # (..., F)
        ratio = jnp.abs(s) / h
        best = jnp.argmax(ratio, -1)
        gauge = jnp.max(ratio, -1)
        pb = p / jnp.where(gauge > 0, gauge, 1)[..., None]  # on the boundary, on facet ``best``
        cands = []
        for i, (_, on, s_off, basis, sub_solver) in enumerate(self.facets):
            sign = jnp.where(s[..., i] < 0, -1, 1).astype(dtype)[..., None]
            off = jnp.asarray(s_off, dtype)
            r = sign * pb - (off * half) @ jnp.asarray(self.A.T, dtype)  # in the facet's plane
            idx = np.nonzero(on)[0]
            t = sub_solver(r @ jnp.asarray(basis, dtype), half[idx])  # (..., |on|)
            v = jnp.zeros(p.shape[:-1] + (self.m,), dtype).at[..., idx].set(t)
            cands.append(sign * (v + off))
        v = jnp.take_along_axis(jnp.stack(cands, -2), best[..., None, None], -2)[..., 0, :]
        return jnp.clip(v * jnp.minimum(gauge, 1)[..., None], -1, 1)


def torque_commands(actuation: Actuation, tau: jax.Array) -> jax.Array:
    """A command in the bounds whose joint torque is ``tau``, for any ``tau`` in the zonotope ``Z``.

    Exact, with no linear program. In normalised commands ``tau_act = mid + L v``
    (``|v_i| <= 1``) the torque is ``tau_c + G v`` (``G = A L``, the generators).
    Let ``g = max_f |n_f . (tau - tau_c)| / h_f`` over ``Z``'s facets (its gauge,
    ``<= 1`` inside ``Z``) and ``f`` the facet that attains it, with sign ``s``. The
    boundary point ``p = (tau - tau_c) / g`` lies on that facet, where every
    generator off the facet sits at its bound, ``v_j = s sign(n_f . g_j)``; the
    generators in the facet (``N - 1``, or more where they are dependent, as
    for two mono-articular motors and a bi-articular one on the same joints)
    span a zonotope of one dimension less, which holds the rest of ``p`` and is
    solved the same way, down to segments. Then ``v`` is scaled by ``g``. For
    ``A = I`` the command is ``tau`` itself. A torque just outside ``Z``
    (round-off) is taken to its boundary; generators count as dependent within
    ``1e3 eps``.

    Args:
      actuation: an :class:`~jaxime.Actuation` (no batch axes, concrete: its
        facet structure is built in numpy), with ``A L`` of rank ``N``.
      tau: ``(..., N)`` joint torques [N m] inside the zonotope.

    Returns:
      ``(..., M)`` commands [N m], within the bounds, with ``A tau_act = tau``.

    Example:
      >>> act = jaxime.Actuation.biarticular()
      >>> u = jaxime.sim.torque_commands(act, jnp.array([0.5, -0.2]))
      >>> u.shape   # one command per actuator
      (3,)
      >>> [round(float(t), 4) for t in act.alignment @ u]   # the joint torques asked for
      [0.5, -0.2]
    """
    if not isinstance(actuation, Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if actuation.alignment.ndim != 2:
        raise ValueError(
            f"actuation: expected one actuation (alignment (N, M)), got {tuple(actuation.alignment.shape)}"
        )
    n = actuation.n_joints
    dtype = actuation.alignment.dtype
    tau = jnp.asarray(tau, dtype)
    if tau.ndim < 1 or tau.shape[-1] != n:
        raise ValueError(f"tau: expected shape (..., {n}), got {tuple(tau.shape)}")
    traced = any(isinstance(x, jax.core.Tracer) for x in (tau, actuation.lower, actuation.upper))
    return _torque_commands(None, actuation, tau) if traced else _run(_torque_commands, actuation, None, tau)


def _torque_commands(_, actuation, tau):
    solver = _solver(actuation)
    mid = (actuation.lower + actuation.upper) / 2
    half = (actuation.upper - actuation.lower) / 2
    v = solver(tau - la.mv(actuation.alignment, mid), half)
    return mid + half * v


_SOLVERS = {}


def _solver(actuation):
    """The :class:`_ZonotopeSolver` of a concrete alignment, cached."""
    key = _key(actuation)
    hit = _SOLVERS.get(key)
    if hit is None:
        a = _alignment(actuation).astype(float)
        n = a.shape[0]
        rank = np.linalg.matrix_rank(a)
        if rank < n:
            raise ValueError(f"actuation: the alignment has rank {rank} < N = {n}; the torque set is flat")
        if len(_SOLVERS) >= _CACHE_SIZE:
            _SOLVERS.pop(next(iter(_SOLVERS)))
        hit = _SOLVERS[key] = _ZonotopeSolver(a, float(np.finfo(np.dtype(key[1])).eps))
    return hit
