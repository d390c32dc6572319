"""Best posture of a spatial arm with its end point held at a target: null-space gradient ascent.

For an arm of ``N`` joints whose end point must stay at a target ``p*`` in space (3 equations),
the postures form a self-motion manifold of dimension ``N - 3`` (4 for a 7-joint arm). The search
moves along it by projected Adam, for every target and restart at once in one compiled
``lax.scan``:

- each step takes the gradient ``g`` of the objective, removes its row-space part,
  ``g_n = g - J^T (J J^T + e I)^-1 J g`` (``J = dp/dq``, ``3 x N``), lets Adam (optax) turn
  ``g_n`` into a step, removes the step's row-space part the same way (Adam's per-coordinate
  scaling brings some back), and clips to the joint limits;
- then :func:`project_to_target` pulls the posture back onto the target: damped Gauss-Newton
  (Levenberg-Marquardt with damping ``lambda^2 = |p(q) - p*|`` in m^2, so undamped near the
  target and quadratically convergent), each iterate clipped to the joint limits. It is the
  second-order drift of a tangent step that it removes: two iterations per step, twenty at the end.
- restarts start at the best of ``samples`` random postures (uniform within the joint limits,
  projected onto the target the same way): forward evaluations only;
- each restart keeps its best iterate within ``1e-4`` m of the target; the best is polished
  onto the target (to ``tol``, default ``sqrt(eps)`` m) and evaluated exactly.

Objectives (``HELD_OBJECTIVES``), of the exact 3-D force polytope
(:func:`~jaxime.force_polytope_from_dynamics`, min-norm reading by default):

- ``"zero_margin"``: the force guaranteed in every direction about zero force (what the arm
  can push from rest, gravity included); the search climbs its signed form ``min_k offsets_k``
  (negative where zero force lies outside), which equals it wherever it is positive;
- ``"inradius"``: the same about the ellipsoid's centre (signed: ``min_k (o_k - n_k . c)``);
- ``"support"``: the largest force along a unit ``direction``, ``max_k vertex_k . d``.

All three are minima or maxima of smooth pieces: their gradient is a subgradient at ties,
which projected Adam with a decaying step handles (as in the planar search).
"""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._cache import stored_jit
from ..core import force_polytope_from_dynamics, polytope_support
from ..core.internal import as_float_array, check_finite, pytree_dataclass
from ..core.internal import linalg as la
from ._posture_search import optax_update

HELD_OBJECTIVES = ("zero_margin", "inradius", "support")
_TRACK = 1e-4  # [m] iterates this close to the target count as candidates (polished at the end)


@pytree_dataclass
class HeldPostureResult:
    """The best posture found at each target (batch axes ``...``), and every restart's.

    Attributes:
      q: ``(..., N)`` the best posture [rad or m].
      objective: ``(...)`` the objective there [N]: ``zero_margin``, ``inradius`` (both clipped at
        0, as :class:`~jaxime.Polytope` reports them) or the support along the direction.
      gap: ``(...)`` ``|p(q) - target|`` [m].
      reached: ``(...)`` bool, ``gap <= tol`` (joint limits always hold: every iterate is clipped).
      end_point: ``(..., 3)`` ``p(q)`` [m], world frame.
      target: ``(..., 3)`` the target [m].
      restart_q: ``(..., R, N)`` each restart's polished best posture.
      restart_objective: ``(..., R)`` the signed objective there (``-inf`` where it missed the target).
      nan_step: ``(..., R)`` int, the first step whose objective or gradient was NaN (``-1``: none).
    """

    q: jnp.ndarray
    objective: jnp.ndarray
    gap: jnp.ndarray
    reached: jnp.ndarray
    end_point: jnp.ndarray
    target: jnp.ndarray
    restart_q: jnp.ndarray
    restart_objective: jnp.ndarray
    nan_step: jnp.ndarray


def _limits(arm, dtype):
    r = jnp.asarray(np.asarray(arm.joint_ranges, float), dtype)
    return r[:, 0], r[:, 1]


def _position(arm, q):
    """The end point ``(3,)`` of one posture ``(N,)`` [m]."""
    return arm.point_position(q[None])[0]


def _row_solve(J, v, e):
    """``(J J^T + e I)^-1 v`` for ``J (3, N)`` by the closed-form 3x3 inverse."""
    a = la.mm(J, la.mT(J)) + e * jnp.eye(J.shape[0], dtype=J.dtype)
    return la.mm(la.inv(a), v[:, None])[:, 0]


def _tangent(J, g):
    """``g`` without its row-space part: ``g - J^T (J J^T + e I)^-1 J g``, ``e`` a round-off floor."""
    e = jnp.finfo(J.dtype).eps * (1 + jnp.sum(J * J))
    return g - la.mv(la.mT(J), _row_solve(J, la.mv(J, g), e))


def _gn_step(arm, q, target, lo, hi):
    """One Levenberg-Marquardt step towards the target, clipped to the limits; returns ``(q, gap before)``."""
    p, J = _position(arm, q), jax.jacfwd(lambda x: _position(arm, x))(q)
    err = target - p
    gap = la.safe_norm(err)
    dq = la.mv(la.mT(J), _row_solve(J, err, gap + jnp.finfo(q.dtype).eps))
    # A step longer than half a radian leaves the linearisation: shorten it (far from the target only).
    size = la.safe_norm(dq)
    dq = dq * jnp.minimum(1, 0.5 / jnp.where(size > 0, size, 1))
    return jnp.clip(q + dq, lo, hi), gap


def _project(arm, q, target, lo, hi, iters):
    q = jax.lax.fori_loop(0, iters, lambda _, q: _gn_step(arm, q, target, lo, hi)[0], q)
    return q, la.safe_norm(target - _position(arm, q))


# The projection and the objective run in chunks of a fixed size (the last one padded), so that
# every search, target grid and brute-force reference reuses one compiled program of each.
_CHUNK = 256


def _chunked(fn, static, *xs):
    """``fn(*static, *chunk)`` over the leading axis of ``xs`` in chunks of ``_CHUNK``, concatenated."""
    total = xs[0].shape[0]
    pad = (-total) % _CHUNK
    xs = [jnp.concatenate([x, jnp.broadcast_to(x[:1], (pad,) + x.shape[1:])]) if pad else x for x in xs]
    outs = [fn(*static, *(x[s : s + _CHUNK] for x in xs)) for s in range(0, total + pad, _CHUNK)]
    return jax.tree_util.tree_map(lambda *ys: jnp.concatenate(ys)[:total], *outs)


@jax.jit
def _project_chunk(arm, lo, hi, iters, q, target):
    return jax.vmap(lambda q, t: _project(arm, q, t, lo, hi, iters))(q, target)


def project_to_target(arm, q, target, *, iters=20):
    """Postures ``q`` moved onto the self-motion manifold of ``target``: damped Gauss-Newton.

    Each iteration is ``q <- clip(q + J^T (J J^T + |e| I)^-1 e)`` with ``e = target - p(q)``,
    ``J = dp/dq`` and the step shortened to 0.5 rad; the damping ``|e|`` [m^2] vanishes at the
    target, where the iteration is Gauss-Newton (quadratic). :func:`optimize_held_posture` uses
    it after every step, and it is the projection to use for a brute-force reference.

    Args:
      arm: a spatial arm with ``point_position(q)`` ``(..., 3)`` and ``joint_ranges`` ``(N, 2)``
        that traces under ``jit`` (:class:`~jaxime.models.ChainArm`).
      q: ``(..., N)`` postures; target: ``(..., 3)`` [m], world frame; both broadcast.
      iters: Gauss-Newton iterations.

    Returns:
      ``(q, gap)``: ``(..., N)`` postures within the joint limits and ``(...)`` their distance to the target [m].
    """
    dtype = arm.effort.dtype
    q = as_float_array("q", q, dtype)
    target = _check_target(target, dtype)
    batch = jnp.broadcast_shapes(q.shape[:-1], target.shape[:-1])
    n = q.shape[-1]
    qf = jnp.broadcast_to(q, batch + (n,)).reshape(-1, n)
    tf = jnp.broadcast_to(target, batch + (3,)).reshape(-1, 3)
    lo, hi = _limits(arm, dtype)
    out_q, gap = _chunked(_project_chunk, (arm, lo, hi, jnp.asarray(int(iters))), qf, tf)
    return out_q.reshape(batch + (n,)), gap.reshape(batch)


def _value_and_grad_fwd(fun):
    """``(fun(q), grad fun(q))`` by forward mode, one tangent per joint: for 7 joints it runs about as
    fast as reverse mode and compiles in under half the time (no transposed graph of the polytope)."""

    def vg(q):
        tangents = jnp.eye(q.shape[-1], dtype=q.dtype)
        return jax.vmap(lambda e: jax.jvp(fun, (q,), (e,)), out_axes=(None, 0))(tangents)

    return vg


def _check_target(target, dtype):
    target = as_float_array("target", target, dtype)
    if target.ndim < 1 or target.shape[-1] != 3:
        raise ValueError(
            f"target: expected shape (..., 3) [m], end points in the world frame, got {tuple(target.shape)}"
        )
    check_finite("target", target)
    return target


def _box_kernel(actuation, objective):
    """Whether to hand the core a concrete identity alignment (its box kernel, with vertices).

    Decided on the host and passed on as a static flag. Only the support needs vertices; the
    margins need the facets alone, which the general kernel (taken for a traced alignment) gives
    exactly as well (``Z``'s facets pulled back through ``Q``) and compiles faster.
    """
    A = np.asarray(actuation.alignment)
    square = A.ndim == 2 and A.shape[0] == A.shape[1]
    return objective == "support" and square and np.array_equal(A, np.eye(A.shape[0]))


def _signed(arm, actuation, q, objective, inv_mass, direction, redundancy, box):
    """``(signed, reported)`` objective at one posture: the signed one is what the search climbs."""
    if box:
        # A traced identity would send the core down the general slice path (no vertices for N >= 5):
        # a numpy constant keeps the box kernel's decision concrete inside jit.
        n = actuation.alignment.shape[-1]
        actuation = actuation.replace(alignment=np.eye(n, dtype=np.dtype(actuation.lower.dtype)))
    poly = force_polytope_from_dynamics(arm.dynamics(q[None]), actuation, inv_mass, redundancy=redundancy)
    if objective == "zero_margin":
        return jnp.min(poly.offsets[0], -1), poly.zero_margin[0]
    if objective == "inradius":
        return jnp.min(poly.offsets[0] - la.mv(poly.normals[0], poly.center[0]), -1), poly.inradius[0]
    s = polytope_support(poly, direction)[0]
    return s, s


@functools.partial(stored_jit, static_argnames=("objective", "redundancy", "box"))
def _objective_chunk(arm, actuation, inv_mass, d, q, *, objective, redundancy, box):
    return jax.vmap(lambda q: _signed(arm, actuation, q, objective, inv_mass, d, redundancy, box))(q)


def _evaluate(arm, actuation, q, inv_mass, d, objective, redundancy):
    """``(signed, reported)`` at postures ``q (B, N)``; NaN-free input gives NaN-free output."""
    fn = functools.partial(
        _objective_chunk, objective=objective, redundancy=redundancy, box=_box_kernel(actuation, objective)
    )
    return _chunked(fn, (arm, actuation, inv_mass, d), q)


def held_objective(
    arm, q, objective="zero_margin", *, actuation=None, inv_mass=0.0, direction=None, redundancy="min-norm"
):
    """The objective :func:`optimize_held_posture` reports, at postures ``q`` ``(..., N)`` [N].

    ``zero_margin`` and ``inradius`` as :class:`~jaxime.Polytope` reports them (clipped at 0), or
    the support along ``direction``; arguments as :func:`optimize_held_posture`'s.
    """
    dtype = arm.effort.dtype
    actuation, d = _check_objective(arm, actuation, objective, direction, dtype)
    q = as_float_array("q", q, dtype)
    flat = q.reshape(-1, q.shape[-1])
    _, rep = _evaluate(arm, actuation.replace(names=None), flat, jnp.asarray(inv_mass, dtype), d, objective, redundancy)
    return rep.reshape(q.shape[:-1])


def _check_objective(arm, actuation, objective, direction, dtype):
    if objective not in HELD_OBJECTIVES:
        raise ValueError(f"objective: expected one of {', '.join(HELD_OBJECTIVES)}, got {objective!r}")
    if objective == "support" and direction is None:
        raise ValueError("direction: objective 'support' needs a task direction (dx, dy, dz)")
    d = jnp.array([0.0, 0.0, 1.0], dtype) if direction is None else as_float_array("direction", direction, dtype)
    if d.shape != (3,) or not np.all(np.isfinite(np.asarray(d))) or not np.any(np.asarray(d) != 0):
        raise ValueError(f"direction: expected one non-zero vector (dx, dy, dz), got {direction!r}")
    return (arm.actuation() if actuation is None else actuation), d / la.safe_norm(d)


@functools.partial(stored_jit, static_argnames=("objective", "redundancy", "steps", "box"))
def _ascend(arm, actuation, q0, gap0, target, lo, hi, inv_mass, d, lr, *, objective, redundancy, steps, box):
    """Projected Adam from ``q0 (B, N)`` at ``target (B, 3)``: ``(best iterate, last iterate, NaN step)``."""
    dtype = q0.dtype
    B = q0.shape[0]
    opt = optax.adam(optax.cosine_decay_schedule(lr, max(steps, 1), alpha=1e-2))
    merit = lambda q: _signed(arm, actuation, q, objective, inv_mass, d, redundancy, box)[0]

    def step(q, g, st, t):
        """One step of one search: Adam on the tangent gradient, a tangent update, back onto the target."""
        J = jax.jacfwd(lambda x: _position(arm, x))(q)
        upd, st = optax_update(opt, -_tangent(J, g), st, q)
        q = jnp.clip(q + _tangent(J, upd), lo, hi)
        q, gap = _project(arm, q, t, lo, hi, 2)
        return q, gap, st

    def body(carry, k):
        q, gap, st, best, best_q, nan_step = carry
        f, g = jax.vmap(_value_and_grad_fwd(merit))(q)
        bad = jnp.isnan(f) | jnp.any(jnp.isnan(g), -1)
        nan_step = jnp.where(bad & (nan_step < 0), k, nan_step)
        better = (gap <= _TRACK) & ~bad & (f > best)
        best, best_q = jnp.where(better, f, best), jnp.where(better[:, None], q, best_q)
        q, gap, st = jax.vmap(step)(q, jnp.where(bad[:, None], 0, g), st, target)
        return (q, gap, st, best, best_q, nan_step), None

    init = (q0, gap0, jax.vmap(opt.init)(q0), jnp.full((B,), -jnp.inf, dtype), q0, jnp.full((B,), -1))
    (q, _, _, _, best_q, nan_step), _ = jax.lax.scan(body, init, jnp.arange(steps))
    return best_q, q, nan_step


def optimize_held_posture(
    arm,
    target,
    objective="zero_margin",
    *,
    actuation=None,
    inv_mass=0.0,
    direction=None,
    redundancy="min-norm",
    restarts=4,
    samples=16,
    steps=150,
    learning_rate=0.05,
    tol=None,
    seed=0,
):
    """The posture of a spatial arm that maximises a force-polytope objective with its end point at ``target``.

    Null-space projected Adam from random restarts, one compiled loop for every target and
    restart; see the module's notes for the method. Joint limits hold at every iterate.

    Args:
      arm: a spatial arm (:class:`~jaxime.models.ChainArm`, task axes ``xyz``): ``dynamics(q)``,
        ``point_position(q)``, ``actuation()``, ``joint_ranges`` and ``effort``, traceable under ``jit``.
      target: ``(..., 3)`` end points to hold [m], world frame.
      objective: ``"zero_margin"`` (default), ``"inradius"`` or ``"support"`` (``HELD_OBJECTIVES``).
      actuation: the :class:`~jaxime.Actuation` (default ``arm.actuation()``: ``|tau| <= effort``).
      inv_mass: ``1 / Mp`` [1/kg] (0: the end point held by a fixed handle).
      direction: ``(3,)`` task direction for ``"support"`` (normalised here).
      redundancy: the reading, ``"min-norm"`` (static, default) or ``"dynamic"``.
      restarts: starts per target; samples: random postures behind each start.
      steps: Adam steps (cosine-decayed from ``learning_rate`` [rad] to 1 % of it).
      tol: how close the result must come to the target [m] (default ``sqrt(eps)`` m).
      seed: seed of the random postures.

    Returns:
      A :class:`HeldPostureResult` with the batch shape of ``target``.

    Raises:
      ValueError: bad arguments, or an objective or gradient that became NaN (naming the target).

    Example:
      >>> from jaxime.models import ChainArm, example_robot
      >>> from jaxime.optim import optimize_held_posture
      >>> # needs the robots extra, and compiles for about 40 s: skipped when the examples are tested
      >>> arm = ChainArm.from_urdf(example_robot("panda"), link="panda_hand_tcp", axes="xyz")  # doctest: +SKIP
      >>> # the most force in every direction: skipped when the examples are tested
      >>> res = optimize_held_posture(arm, [0.5, 0.0, 0.4])  # doctest: +SKIP
      >>> res.q, res.objective, res.gap  # doctest: +SKIP
    """
    dtype = arm.effort.dtype
    actuation, d = _check_objective(arm, actuation, objective, direction, dtype)
    if tuple(getattr(arm, "axes", ("x", "y", "z"))) != ("x", "y", "z"):
        raise ValueError(f"arm: expected the task axes x, y, z (a 3-D force polytope), got {''.join(arm.axes)}")
    target = _check_target(target, dtype)
    restarts, samples, steps = int(restarts), int(samples), int(steps)
    if min(restarts, samples, steps) < 1:
        raise ValueError(f"restarts, samples, steps: expected at least 1, got {restarts}, {samples}, {steps}")
    batch = target.shape[:-1]
    t = target.reshape(-1, 3)
    T, R, S, n = t.shape[0], restarts, samples, len(arm.joints)
    lo, hi = _limits(arm, dtype)
    tol = math.sqrt(float(jnp.finfo(dtype).eps)) if tol is None else float(tol)
    actuation = actuation.replace(names=None)  # static metadata only: keep it out of the compilation key
    im = jnp.asarray(inv_mass, dtype)
    evaluate = lambda q: _evaluate(arm, actuation, q, im, d, objective, redundancy)
    project = lambda q, tt, iters: _chunked(_project_chunk, (arm, lo, hi, jnp.asarray(iters)), q, tt)

    # Starts: the best of S random postures per restart, each projected onto its target.
    u = jax.random.uniform(jax.random.PRNGKey(seed), (T * R * S, n), dtype)
    zs, gs = project(lo + (hi - lo) * u, jnp.repeat(t, R * S, 0), 30)
    fs, _ = evaluate(zs)
    fs = np.where((np.asarray(gs) <= _TRACK) & ~np.isnan(np.asarray(fs)), np.asarray(fs), -np.inf).reshape(T * R, S)
    pick = np.argmax(fs, 1)
    q0 = jnp.asarray(np.asarray(zs).reshape(T * R, S, n)[np.arange(T * R), pick])
    gap0 = jnp.asarray(np.asarray(gs).reshape(T * R, S)[np.arange(T * R), pick])
    t_r = jnp.repeat(t, R, 0)
    best_q, last_q, nan_step = _ascend(
        arm, actuation, q0, gap0, t_r, lo, hi, im, d, jnp.asarray(learning_rate, dtype),
        objective=objective, redundancy=redundancy, steps=steps, box=_box_kernel(actuation, objective),
    )  # fmt: skip
    nan_step = np.asarray(nan_step).reshape(T, R)
    bad = np.argwhere(nan_step >= 0)
    if bad.size:
        b, r = (int(v) for v in bad[0])
        raise ValueError(
            f"optimize_held_posture: the objective {objective!r} or its gradient became NaN at step "
            f"{int(nan_step[b, r])} of restart {r} for target {b} at {np.asarray(t[b]).tolist()} m; "
            "evaluate held_objective along that search to see where"
        )
    # Each restart's best iterate and its last compete, both polished onto the target.
    cand, gap = project(jnp.concatenate([best_q, last_q]), jnp.concatenate([t_r, t_r]), 20)
    signed, rep = evaluate(cand)
    gap, signed, rep, cand = (np.asarray(x).reshape((2, T, R) + x.shape[1:]) for x in (gap, signed, rep, cand))
    score = np.where((gap <= tol) & ~np.isnan(signed), signed, -np.inf)
    k = np.argmax(score, 0)  # (T, R): the best iterate (0) or the last (1)
    take = lambda x: np.take_along_axis(x, k.reshape((1, T, R) + (1,) * (x.ndim - 3)), 0)[0]
    rq, rs, rg, rr = take(cand), take(score), take(gap), take(rep)
    j = np.argmax(rs, 1)[:, None]
    q = np.take_along_axis(rq, j[..., None], 1)[:, 0]
    g = np.take_along_axis(rg, j, 1)[:, 0]
    f = np.take_along_axis(rr, j, 1)[:, 0]
    q = jnp.asarray(q, dtype)
    res = HeldPostureResult(
        q, jnp.asarray(f, dtype), jnp.asarray(g, dtype), jnp.asarray(g <= tol), arm.point_position(q), t,
        jnp.asarray(rq, dtype), jnp.asarray(rs, dtype), jnp.asarray(nan_step),
    )  # fmt: skip
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), res)
