"""Best-posture search: the joint angles that maximise a manipulability objective.

The search is projected Adam (optax) on a parametrisation of the postures,
run as one compiled ``lax.scan`` for every target and random restart at once:

- Free end point: the parameters are the joint angles. Joint limits are a
  box enforced by projection after every step (clipping, so a maximiser on a
  limit is reached exactly; a joint whose range spans a full turn wraps).
- End point at a target, 3 links: the parameter is the angle along a loop of
  the self-motion manifold (:func:`~jaxime.self_motion_posture`), exact for
  every value and smooth through the elbow-branch flips; restarts alternate
  between the (up to) two loops. 2 links: the two elbow branches are compared.
  4 or more links: the first ``N - 2`` joints are the parameters and the last
  two follow in closed form (:func:`~jaxime.posture_at_target`); where the
  last two cannot reach, a Newton step on the gap after every step projects
  back onto the reachable set and the loss adds the gap as a penalty, so the
  result meets the target to rounding. Joint limits on angles that are not
  parameters enter as an exact (L1) penalty and are checked at the end.
- Restarts: each starts at the best of ``samples`` uniformly random points in
  parameter space (forward evaluations only), which puts restarts into narrow
  basins far more often than a single random point; with a target they
  alternate between the elbow branches or the manifold's loops.
- The objective ``f`` is maximised through ``asinh(f / s)``, with ``s`` the
  median ``|f|`` over the restarts' first postures: a monotone map (same
  maximiser) that behaves like ``log f`` for large values, so steps are
  relative and alike for every index and unit, stays finite at ``f = 0`` (a
  singular posture under a finite load) and is defined for negative forces.
- ``w_v`` and the forces along a direction are ``+inf`` at singular postures
  of an immovable load (``inv_mass = 0``), so their supremum is ``+inf``: the
  search climbs towards the singular set (``asinh`` keeps each step bounded)
  and a final snap sets the relative joints within 0.05 rad of ``0`` or
  ``pi`` to that value, kept only if the objective improves. The result is then
  ``objective = inf`` at an exactly singular posture.
- Convergence: the best iterate of a restart is certified when no posture a
  distance ``delta`` away along any direction of ``{-1, 0, 1}^P`` in parameter
  space (``delta = max(1e-5, 10 sqrt(eps))`` rad) improves ``f`` by more than
  ``rtol`` relative. This test holds at kinks (``w_m``, the inradius and the
  polytope's support are maxima and minima of smooth pieces, whose gradient
  does not vanish at the optimum) as well as at smooth maxima.
- A NaN in the objective or its gradient is recorded with its step and
  posture, and :func:`optimize_posture` raises naming them.

Objectives (``OBJECTIVES``): ``w_v``, ``w_m``, ``w_r`` of the extended IME,
``inradius`` of the exact force polygon, ``force`` (the ellipse's support
``d . center + sqrt(d^T shape d)`` along a unit direction ``d``) and
``polytope_force`` (the polygon's support ``max_k vertex_k . d``).
"""

import functools
import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..core import ellipse_support, polytope_support
from ..core.internal import as_float_array, check_finite, is_concrete, pytree_dataclass
from ..core.internal import linalg as la
from ..planar import extended_ime, force_polytope, forward_kinematics, posture_at_target, self_motion_posture
from ..planar.internal import check_arm, edge_posture, project_to_workspace

OBJECTIVES = ("w_v", "w_m", "w_r", "inradius", "force", "polytope_force")
DIRECTIONAL = ("force", "polytope_force")
#: Units of each objective, for reports.
UNITS = {"w_v": "N^2", "w_m": "N", "w_r": "", "inradius": "N", "force": "N", "polytope_force": "N"}
_SNAP_TOL = 0.05


@pytree_dataclass
class PostureResult:
    """The best posture found for each target (batch axes ``...``), and every restart's.

    Attributes:
      q: ``(..., N)`` [rad], the best posture.
      objective: ``(...)``, the objective's exact value at ``q`` (``inf`` where
        the supremum is infinite and attained, see the module's notes).
      converged: ``(...)`` bool: no probe a small step away in parameter space
        improves the objective by more than ``rtol`` relative (a local maximum,
        smooth or at a kink), or the objective is ``inf``.
      reachable: ``(...)`` bool: the end point is on the requested target within
        ``sqrt(eps)`` times the arm's reach and the joint limits hold (always
        true without a target).
      end_point: ``(..., 2)`` [m], the end point at ``q``.
      target: ``(..., 2)`` [m], the target searched: the requested one, or the
        nearest point of the workspace annulus where that is out of reach
        (``end_point`` without a target).
      restart_q: ``(..., R, N)``, each restart's best posture.
      restart_objective: ``(..., R)``, the objective there (``-inf`` where the
        restart missed the target).
      nan_step: ``(..., R)`` int, the first step whose objective or gradient was
        NaN (``-1``: none); :func:`optimize_posture` raises when any is set.
    """

    q: jnp.ndarray
    objective: jnp.ndarray
    converged: jnp.ndarray
    reachable: jnp.ndarray
    end_point: jnp.ndarray
    target: jnp.ndarray
    restart_q: jnp.ndarray
    restart_objective: jnp.ndarray
    nan_step: jnp.ndarray


def _check_objective(objective, direction):
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}")
    if objective in DIRECTIONAL and direction is None:
        raise ValueError(f"direction: objective {objective!r} needs a task direction (dx, dy)")


def _unit_direction(direction, dtype):
    d = as_float_array("direction", direction, dtype)
    if d.ndim < 1 or d.shape[-1] != 2:
        raise ValueError(f"direction: expected shape (..., 2), got {tuple(d.shape)}")
    check_finite("direction", d)
    n = la.safe_norm(d)
    if is_concrete(n) and np.any(np.asarray(n) == 0):
        raise ValueError("direction: expected a non-zero vector (dx, dy)")
    return d / jnp.where(n > 0, n, 1)[..., None]


def posture_objective(arm, actuation, q, objective="w_m", *, inv_mass=0.0, direction=None, qd=None):
    """A named objective at postures ``q``: what :func:`optimize_posture` maximises.

    Args:
      arm, actuation: a :class:`~jaxime.PlanarArm` and its :class:`~jaxime.Actuation`.
      q: ``(..., N)`` [rad].
      objective: one of ``OBJECTIVES``.
      inv_mass: ``1 / Mp`` [1/kg], broadcasting with the batch of ``q``.
      direction: ``(..., 2)`` task direction for ``force`` and ``polytope_force``
        (normalised here).
      qd: ``(..., N)`` joint velocities [rad/s] or ``None`` (rest).

    Returns:
      ``(...)``: ``w_v`` [N^2], ``w_m`` [N], ``w_r``, ``inradius`` [N] or the force [N].
    """
    _check_objective(objective, direction)
    if objective in ("w_v", "w_m", "w_r", "force"):
        ime = extended_ime(arm, actuation, q, qd, inv_mass)
        if objective == "force":
            return ellipse_support(ime, _unit_direction(direction, ime.w_m.dtype))
        return getattr(ime, objective)
    q = as_float_array("q", q, arm.lengths.dtype)
    if arm.n_links > 2 and q.ndim > 1:
        # The redundant polygon is written for one posture at a time: map over the batch.
        dtype = q.dtype
        im = jnp.asarray(inv_mass, dtype)
        d = jnp.zeros((2,), dtype) if direction is None else jnp.asarray(direction, dtype)
        qd_ = jnp.zeros_like(q) if qd is None else jnp.asarray(qd, dtype)
        batch = jnp.broadcast_shapes(q.shape[:-1], qd_.shape[:-1], im.shape, d.shape[:-1])
        flat = lambda x, tail: jnp.broadcast_to(x, batch + tail).reshape((-1,) + tail)
        n = q.shape[-1]
        one = lambda q, qd, im, d: posture_objective(
            arm, actuation, q, objective, inv_mass=im, direction=None if direction is None else d, qd=qd
        )
        out = jax.vmap(one)(flat(q, (n,)), flat(qd_, (n,)), flat(im, ()), flat(d, (2,)))
        return out.reshape(batch)
    poly = force_polytope(arm, actuation, q, qd, inv_mass)
    if objective == "inradius":
        return poly.inradius
    return polytope_support(poly, _unit_direction(direction, poly.inradius.dtype))


#: Objectives computed from one core call each: a search compiles once per group and picks the
#: member by a traced index (an exact select, so an infinite or NaN neighbour cannot leak in).
#: The inradius stands alone: without the support, XLA drops the polygon's costly vertices.
GROUPS = {"ellipse": ("w_v", "w_m", "w_r", "force"), "inradius": ("inradius",), "polytope": ("polytope_force",)}


def _group_of(objective):
    group = next(g for g, members in GROUPS.items() if objective in members)
    return group, GROUPS[group].index(objective)


def _group_value(arm, actuation, q, group, which, inv_mass, direction):
    """The objective ``GROUPS[group][which]`` at one posture (``which`` may be traced)."""
    if group == "ellipse":
        ime = extended_ime(arm, actuation, q, None, inv_mass)
        vals = jnp.stack([ime.w_v, ime.w_m, ime.w_r, ellipse_support(ime, direction)])
    else:
        poly = force_polytope(arm, actuation, q, None, inv_mass)
        vals = jnp.stack([poly.inradius if group == "inradius" else polytope_support(poly, direction)])
    return vals[which]


def _joint_bounds(arm, joint_lower, joint_upper):
    n, dtype = arm.n_links, arm.lengths.dtype
    lo = (
        jnp.full((n,), -jnp.pi, dtype)
        if joint_lower is None
        else jnp.broadcast_to(as_float_array("joint_lower", joint_lower, dtype), (n,))
    )
    hi = (
        jnp.full((n,), jnp.pi, dtype)
        if joint_upper is None
        else jnp.broadcast_to(as_float_array("joint_upper", joint_upper, dtype), (n,))
    )
    check_finite("joint_lower", lo)
    check_finite("joint_upper", hi)
    if np.any(np.asarray(lo) > np.asarray(hi)):
        raise ValueError(
            f"joint_lower, joint_upper: expected lower <= upper for every joint, got {np.asarray(lo)} and {np.asarray(hi)}"
        )
    return lo, hi


def _prepare(arm, actuation, objective, inv_mass, direction, target):
    check_arm(arm, actuation)
    _check_objective(objective, direction)
    dtype = arm.lengths.dtype
    inv_mass = as_float_array("inv_mass", inv_mass, dtype)
    check_finite("inv_mass", inv_mass)
    if np.any(np.asarray(inv_mass) < 0):
        raise ValueError(f"inv_mass: expected values >= 0, got {np.asarray(inv_mass)}")
    d = jnp.array([1.0, 0.0], dtype) if direction is None else _unit_direction(direction, dtype)
    if target is not None:
        target = as_float_array("target", target, dtype)
        if target.ndim < 1 or target.shape[-1] != 2:
            raise ValueError(f"target: expected shape (..., 2) [m], got {tuple(target.shape)}")
        check_finite("target", target)
        if arm.n_links < 2:
            raise ValueError("target: a 1-link arm reaches only its circle; search without a target")
    tb = () if target is None else target.shape[:-1]
    batch = jnp.broadcast_shapes(inv_mass.shape, d.shape[:-1], tb)
    flat = int(np.prod(batch, dtype=int))
    inv_mass = jnp.broadcast_to(inv_mass, batch).reshape(flat)
    d = jnp.broadcast_to(d, batch + (2,)).reshape(flat, 2)
    t = jnp.zeros((flat, 2), dtype) if target is None else jnp.broadcast_to(target, batch + (2,)).reshape(flat, 2)
    return batch, inv_mass, d, t


def optax_update(opt, grads, state, params):
    """``opt.update`` under standard dtype promotion: optax's Adam raises floats to its int32 step
    count, which strict promotion rejects; everything else here is strict-clean."""
    with jax.numpy_dtype_promotion("standard"):
        return opt.update(grads, state, params)


def _tol(dtype):
    return math.sqrt(float(jnp.finfo(dtype).eps))


def _chart(n, has_target):
    """How postures are parametrised: ``free`` joints, a self-motion ``loop`` (3 links), or closed-form ``ik``."""
    if not has_target:
        return "free"
    return "loop" if n == 3 else "ik"


def _project_box(z, lo, hi):
    """Projection onto the box; a coordinate whose range spans a full turn wraps around instead."""
    span = hi - lo
    full = span >= 2 * jnp.pi * (1 - 1e-12)
    wrapped = lo + jnp.mod(z - lo, jnp.where(full, span, 1))
    return jnp.where(full, wrapped, jnp.clip(z, lo, hi))


def _newton_gap(arm, z, target, elbow, lo, hi, tiny, iters):
    """Newton steps on the gap of :func:`posture_at_target`: a projection onto the free joints that reach."""

    def step(z, _):
        v, gv = jax.value_and_grad(lambda z: posture_at_target(arm, z, target, elbow)[1])(z)
        return _project_box(z - v / (jnp.sum(gv * gv) + tiny) * gv, lo, hi), None

    return jax.lax.scan(step, z, None, iters)[0]


def _forward_value_and_grad(fun):
    """``(fun(z, b), d fun / d z)`` by forward mode, one tangent per parameter.

    With at most a few parameters this costs about as much to run as reverse mode
    and compiles in about half the time (no transposed graph).
    """

    def vg(z, b):
        f = lambda z: fun(z, b)
        if z.shape[-1] == 0:
            return f(z), jnp.zeros_like(z)
        value, grads = jax.vmap(lambda e: jax.jvp(f, (z,), (e,)), out_axes=(None, 0))(
            jnp.eye(z.shape[-1], dtype=z.dtype)
        )
        return value, grads

    return vg


def _median_scale(f):
    """The median of the finite, non-zero ``|f|`` (1 if there are none): the scale of ``asinh(f / s)``."""
    a = jnp.abs(f)
    s = jnp.nanmedian(jnp.where(jnp.isfinite(a) & (a > 0), a, jnp.nan))
    return jax.lax.stop_gradient(jnp.where(jnp.isfinite(s) & (s > 0), s, 1))


def _probe_directions(p, dtype):
    """Unit vectors along every non-zero point of ``{-1, 0, 1}^p``, ``(3^p - 1, p)``."""
    if p == 0:
        return jnp.zeros((1, 0), dtype)
    pts = np.array(list(itertools.product([-1.0, 0.0, 1.0], repeat=p)))
    pts = pts[np.any(pts != 0, 1)]
    return jnp.asarray(pts / np.linalg.norm(pts, axis=1, keepdims=True), dtype)


@functools.partial(jax.jit, static_argnames=("group", "steps", "chart"))
def _search(
    arm,
    actuation,
    z0,
    branch,
    target,
    edge,
    inv_mass,
    direction,
    lower,
    upper,
    lr,
    rtol,
    delta,
    which,
    *,
    group,
    steps,
    chart,
):
    n = arm.n_links
    p = z0.shape[-1]
    dtype = z0.dtype
    if chart == "loop":
        lo_z, hi_z = jnp.full((p,), -jnp.pi, dtype), jnp.full((p,), jnp.pi, dtype)
    else:
        lo_z, hi_z = lower[:p], upper[:p]
    limited = jnp.arange(n) >= (p if chart != "loop" else 0)  # joints whose limits are a penalty
    reach = jnp.sum(arm.lengths)
    rho = jnp.asarray(10.0, dtype)
    tiny = jnp.finfo(dtype).tiny ** 0.5
    ok_tol = 1e-3 * _tol(dtype)
    R = z0.shape[1]  # z0: (targets, restarts, samples, parameters)

    def per_target(z0, t, on_edge, im, d):
        def posture(z, br):
            """``(q, penalty)``: the posture of parameters ``z`` and its normalised gap plus limit violation."""
            if chart == "free":
                return z, jnp.zeros((), dtype)
            if chart == "loop":
                q, gap = self_motion_posture(arm, z[0], t, br)
            else:
                q, gap = posture_at_target(arm, z, t, 1 - 2 * br)
            lim = jnp.sum(jnp.where(limited, jnp.maximum(lower - q, 0) + jnp.maximum(q - upper, 0), 0))
            return q, gap / reach + lim

        def value(q):
            return _group_value(arm, actuation, q, group, which, im, d)

        value_grad = jax.vmap(_forward_value_and_grad(lambda z, br: value(posture(z, br)[0])))
        penalty_grad = jax.vmap(_forward_value_and_grad(lambda z, br: posture(z, br)[1]))

        def restore(z, br, iters):
            if chart != "ik":
                return z
            return jax.vmap(lambda z, br: _newton_gap(arm, z, t, 1 - 2 * br, lo_z, hi_z, tiny, iters))(z, br)

        opt = optax.adam(optax.cosine_decay_schedule(lr, max(steps, 1), alpha=1e-3))

        def body(carry, k):
            z, state, scale, best, best_z, nan_step, nan_q = carry
            # One objective evaluation per step; the merit asinh(f / s) - rho * penalty is assembled by
            # hand so that the scale s can come from this very evaluation at step 0.
            f, gf = value_grad(z, branch)
            pen, gp = penalty_grad(z, branch)
            scale = jnp.where(k == 0, _median_scale(f), scale)
            merit = jnp.arcsinh(f / scale) - rho * pen
            fin = jnp.where(jnp.isinf(f), 0, f)
            slope = jnp.where(jnp.isinf(f), 0, 1 / jnp.sqrt(scale**2 + fin**2))
            g = -(gf * slope[:, None] - rho * gp)
            bad = jnp.isnan(f) | jnp.any(jnp.isnan(gf), -1)
            first = bad & (nan_step < 0)
            nan_step = jnp.where(first, k, nan_step)
            nan_q = jnp.where(first[:, None], jax.vmap(posture)(z, branch)[0], nan_q)
            better = merit > best
            best = jnp.where(better, merit, best)
            best_z = jnp.where(better[:, None], z, best_z)
            upd, state = optax_update(opt, g, state, z)
            z = restore(_project_box(z + upd, lo_z, hi_z), branch, 1)
            return (z, state, scale, best, best_z, nan_step, nan_q), None

        # Each restart starts at the best of its random samples: cheap forward evaluations that put
        # restarts into narrow basins (self-motion loops often have several maxima) far more often.
        S = z0.shape[1]
        zs = restore(z0.reshape(R * S, p), jnp.repeat(branch, S), 4)
        qs, pen_s = jax.vmap(posture)(zs, jnp.repeat(branch, S))
        fs = jax.vmap(value)(qs)
        score = jnp.where(jnp.isnan(fs), -jnp.inf, jnp.arcsinh(fs / _median_scale(fs)) - rho * pen_s).reshape(R, S)
        z0 = jnp.take_along_axis(zs.reshape(R, S, p), jnp.argmax(score, 1)[:, None, None], 1)[:, 0]
        init = (
            z0,
            opt.init(z0),
            jnp.ones((), dtype),
            jnp.full((R,), -jnp.inf, dtype),
            z0,
            jnp.full((R,), -1),
            jnp.zeros((R, n), dtype),
        )
        (_, _, _, _, best_z, nan_step, nan_q), _ = jax.lax.scan(body, init, jnp.arange(steps))
        best_z = restore(best_z, branch, 4)
        q, pen = jax.vmap(posture)(best_z, branch)
        # Every candidate is evaluated in one batch: the restarts' best postures, the probes that
        # certify them, the edge posture (targets on the workspace's edge) and the snapped postures.
        dirs = _probe_directions(p, dtype)
        D = dirs.shape[0]
        probe_z = _project_box(best_z[:, None, :] + delta * dirs, lo_z, hi_z).reshape(R * D, p)
        probe_br = jnp.repeat(branch, D)
        probe_z = restore(probe_z, probe_br, 4)
        probe_q, probe_pen = jax.vmap(posture)(probe_z, probe_br)
        if chart == "free":
            k = jnp.round(q / jnp.pi) * jnp.pi
            near = (jnp.abs(q - k) <= _SNAP_TOL) & (k >= lower) & (k <= upper) & (jnp.arange(n) > 0)
            extra = jnp.where(near, k, q)  # snapped to the singular set
        else:
            extra = edge_posture(arm, t)[None]
        fc = jax.vmap(value)(jnp.concatenate([q, probe_q, extra]))
        f, f_probe, f_extra = fc[:R], fc[R : R + R * D], fc[R + R * D :]
        f_probe = jnp.where(probe_pen <= jnp.repeat(pen, D) + ok_tol, f_probe, -jnp.inf)
        gain = jnp.max(f_probe.reshape(R, D), -1) - f
        conv = ~(gain > rtol * jnp.abs(f))
        met = pen <= ok_tol
        if chart != "free":
            # On the workspace's edge a single posture reaches: take it in closed form.
            q = jnp.where(on_edge, extra, q)
            f, conv, met = jnp.where(on_edge, f_extra[0], f), conv | on_edge, met | on_edge
        else:
            take = f_extra > f
            q, f = jnp.where(take[:, None], extra, q), jnp.where(take, f_extra, f)
        conv = (conv & ~jnp.isnan(f)) | (f == jnp.inf)
        f_clean = jnp.where(jnp.isnan(f), -jnp.inf, f)
        # Restarts that meet the target and limits first; if none does, the best of all.
        i = jnp.where(jnp.any(met), jnp.argmax(jnp.where(met, f_clean, -jnp.inf)), jnp.argmax(f_clean))
        return q[i], f[i], conv[i], met[i], q, jnp.where(met, f, -jnp.inf), nan_step, nan_q

    return jax.vmap(per_target)(z0, target, edge, inv_mass, direction)


def optimize_posture(
    arm,
    actuation,
    objective="w_m",
    *,
    inv_mass=0.0,
    direction=None,
    target=None,
    joint_lower=None,
    joint_upper=None,
    restarts=8,
    samples=16,
    steps=300,
    learning_rate=0.05,
    rtol=None,
    seed=0,
):
    """The posture that maximises an objective, by projected Adam from random restarts.

    One compiled loop searches every target (and load, and direction) with every
    restart at once; see the module's notes for the method, the handling of
    infinite values and the convergence test.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links.
      actuation: an :class:`~jaxime.Actuation` on its ``N`` joints.
      objective: ``"w_v"``, ``"w_m"``, ``"w_r"``, ``"inradius"``, ``"force"``
        (the ellipse's support along ``direction``) or ``"polytope_force"``.
      inv_mass: ``1 / Mp`` [1/kg] (0: an immovable load), broadcasting with the
        batch of ``target`` and ``direction``.
      direction: ``(..., 2)`` task direction for the force objectives.
      target: ``(..., 2)`` [m] end points to hold fixed, or ``None`` (free). A
        target off the workspace annulus is replaced by its nearest point on it
        and flagged ``reachable = False``.
      joint_lower, joint_upper: ``(N,)`` joint limits [rad] (default ``-pi``, ``pi``).
      restarts: starts per target (alternating elbow branches or loops with a target).
      samples: each restart starts at the best of this many random points.
      steps: Adam steps per start (cosine-decayed from ``learning_rate`` to 1e-3 of it).
      learning_rate: first step size [rad].
      rtol: the convergence test's relative tolerance (default ``max(1e-9, 1e4 eps)``).
      seed: seed of the random starts.

    Returns:
      A :class:`PostureResult` whose batch shape is that of ``target``,
      ``direction`` and ``inv_mass`` broadcast together.

    Raises:
      ValueError: bad arguments, or an objective or gradient that became NaN
        (the message names the step, the restart, the target and the posture).

    Example:
      >>> from jaxime.optim import optimize_posture
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> # compiles for about 20 s: skipped when the examples are tested
      >>> res = optimize_posture(arm, act, "w_m", inv_mass=2.0)  # doctest: +SKIP
      >>> res.q, res.objective, res.converged  # doctest: +SKIP
      >>> arm3, act3 = jaxime.planar.three_link_arm(), jaxime.planar.animal_actuation()
      >>> xs, ys = jnp.linspace(0.2, 1.0, 5), jnp.linspace(-0.4, 0.4, 5)
      >>> grid = jnp.stack(jnp.meshgrid(xs, ys), -1)  # (ny, nx, 2) targets
      >>> # about 30 s: skipped when the examples are tested
      >>> best = optimize_posture(arm3, act3, "w_m", target=grid).objective  # doctest: +SKIP
      >>> best.shape  # doctest: +SKIP
      (5, 5)
    """
    batch, im, d, t = _prepare(arm, actuation, objective, inv_mass, direction, target)
    group, which = _group_of(objective)
    actuation = actuation.replace(names=None)  # static metadata only: keep it out of the compilation key
    n, dtype = arm.n_links, arm.lengths.dtype
    lo, hi = _joint_bounds(arm, joint_lower, joint_upper)
    chart = _chart(n, target is not None)
    p = {"free": n, "loop": 1, "ik": n - 2}[chart]
    restarts, steps = int(restarts), int(steps)
    if restarts < 1 or steps < 1:
        raise ValueError(f"restarts, steps: expected at least 1, got {restarts} and {steps}")
    flat = t.shape[0]
    samples = int(samples)
    if samples < 1:
        raise ValueError(f"samples: expected at least 1, got {samples}")
    u = jax.random.uniform(jax.random.PRNGKey(seed), (flat, restarts, samples, p), dtype)
    lo_z, hi_z = (
        (jnp.full((p,), -jnp.pi, dtype), jnp.full((p,), jnp.pi, dtype)) if chart == "loop" else (lo[:p], hi[:p])
    )
    z0 = lo_z + (hi_z - lo_z) * u
    branch = jnp.arange(restarts) % 2
    inside = edge = jnp.zeros((flat,), bool)
    if chart != "free":
        t, inside, edge = project_to_workspace(arm, t, _tol(dtype) * float(jnp.sum(arm.lengths)))
    eps = float(jnp.finfo(dtype).eps)
    rtol = max(1e-9, 1e4 * eps) if rtol is None else float(rtol)
    delta = max(1e-5, 10 * math.sqrt(eps))
    out = _search(
        arm, actuation, z0, branch, t, edge, im, d, lo, hi,
        jnp.asarray(learning_rate, dtype), jnp.asarray(rtol, dtype), jnp.asarray(delta, dtype), jnp.asarray(which),
        group=group, steps=steps if p > 0 else 1, chart=chart,
    )  # fmt: skip
    q, f, conv, met, rq, rf, nan_step, nan_q = out
    if is_concrete(nan_step):
        _raise_on_nan(objective, np.asarray(nan_step), np.asarray(nan_q), np.asarray(t), chart != "free")
    end = forward_kinematics(arm, q)
    reachable = met & (inside | (chart == "free"))
    res = PostureResult(q, f, conv, reachable, end, t if chart != "free" else end, rq, rf, nan_step)
    return jax.tree_util.tree_map(lambda x: x.reshape(batch + x.shape[1:]), res)


def _raise_on_nan(objective, nan_step, nan_q, targets, has_target):
    bad = np.argwhere(nan_step >= 0)
    if not bad.size:
        return
    b, r = (int(v) for v in bad[0])
    if has_target:
        where = f" for target {b} at ({targets[b, 0]:.6g}, {targets[b, 1]:.6g}) m"
    else:
        where = f" for case {b}" if targets.shape[0] > 1 else ""
    q = ", ".join(f"{v:.6g}" for v in nan_q[b, r])
    raise ValueError(
        f"optimize_posture: the objective {objective!r} or its gradient became NaN at step {int(nan_step[b, r])} "
        f"of restart {r}{where}, posture q = ({q}) rad ({bad.shape[0]} search(es) affected); "
        "evaluate jaxime.extended_ime / jaxime.force_polytope at that posture to see which quantity fails"
    )


@functools.partial(jax.jit, static_argnames=("group", "nf", "has_target"))
def _grid_chunk(arm, actuation, pts, t, im, d, lo, hi, which, *, group, nf, has_target):
    z, br = pts[:, :nf], pts[:, nf]
    if has_target:
        q, gap = posture_at_target(arm, z, t, br)
        ok = (gap <= 1e-3 * _tol(pts.dtype) * jnp.sum(arm.lengths)) & jnp.all((q >= lo) & (q <= hi), -1)
    else:
        q, ok = z, jnp.ones(z.shape[0], bool)
    f = jax.vmap(lambda q: _group_value(arm, actuation, q, group, which, im, d))(q)
    f = jnp.where(ok & ~jnp.isnan(f), f, -jnp.inf)
    i = jnp.argmax(f)
    return q[i], f[i], jnp.any(ok)


def grid_search_posture(
    arm,
    actuation,
    objective="w_m",
    *,
    resolution=201,
    inv_mass=0.0,
    direction=None,
    target=None,
    joint_lower=None,
    joint_upper=None,
    chunk=1 << 16,
):
    """The best posture on a regular grid: the brute-force reference for :func:`optimize_posture`.

    Without a target the grid spans every joint's limits (``resolution^N``
    postures, limits included); with one it spans the first ``N - 2`` joints,
    each with both elbow branches of the last two in closed form (for 3 links:
    a sweep of ``q_1`` along the self-motion manifold). One target, load and
    direction per call, evaluated in chunks of ``chunk`` postures.

    Returns:
      A :class:`PostureResult` without batch axes (its one "restart" is the grid).
    """
    _, im, d, t = _prepare(arm, actuation, objective, inv_mass, direction, target)
    group, which = _group_of(objective)
    actuation = actuation.replace(names=None)
    if t.shape[0] != 1:
        raise ValueError(f"grid_search_posture: one case per call, got {t.shape[0]} (targets, loads or directions)")
    n, dtype = arm.n_links, arm.lengths.dtype
    lo, hi = _joint_bounds(arm, joint_lower, joint_upper)
    has_target = target is not None
    nf = n - 2 if has_target else n
    inside, tt = jnp.array(True), t[0]
    if has_target:
        moved, inside_b, edge_b = project_to_workspace(arm, t, _tol(dtype) * float(jnp.sum(arm.lengths)))
        tt, inside = moved[0], inside_b[0]
        if bool(edge_b[0]):
            q = edge_posture(arm, tt)
            f = posture_objective(arm, actuation, q, objective, inv_mass=im[0], direction=d[0])
            end = forward_kinematics(arm, q)
            return PostureResult(q, f, jnp.array(True), inside, end, tt, q[None], f[None], jnp.array([-1]))
    axes = [np.linspace(float(lo[i]), float(hi[i]), int(resolution)) for i in range(nf)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, nf) if nf else np.zeros((1, 0))
    branches = (1.0, -1.0) if has_target else (1.0,)
    pts = np.concatenate([np.concatenate([pts, np.full((len(pts), 1), b)], 1) for b in branches])
    size = min(int(chunk), len(pts))
    pad = (-len(pts)) % size
    pts = np.concatenate([pts, np.repeat(pts[:1], pad, 0)]) if pad else pts
    best_q, best_f, any_ok = None, -np.inf, False
    for s in range(0, len(pts), size):
        q, f, ok = _grid_chunk(
            arm,
            actuation,
            jnp.asarray(pts[s : s + size], dtype),
            tt,
            im[0],
            d[0],
            lo,
            hi,
            jnp.asarray(which),
            group=group,
            nf=nf,
            has_target=has_target,
        )
        any_ok |= bool(ok)
        if best_q is None or float(f) > best_f:
            best_q, best_f = q, float(f)
    f = jnp.asarray(best_f, dtype)
    end = forward_kinematics(arm, best_q)
    reachable = jnp.asarray(any_ok) & inside
    return PostureResult(
        best_q, f, jnp.array(True), reachable, end, tt if has_target else end, best_q[None], f[None], jnp.array([-1])
    )
