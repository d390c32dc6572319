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

The objectives are in ``_posture_objectives``, the compiled loop in ``_posture_search``, the grid
reference in ``_posture_grid``.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np

from ..core.internal import is_concrete, pytree_dataclass
from ..planar import forward_kinematics
from ..planar.internal import project_to_workspace
from ._posture_objectives import group_of, joint_bounds, prepare, sqrt_eps
from ._posture_search import search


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


def _chart(n, has_target):
    """How postures are parametrised: ``free`` joints, a self-motion ``loop`` (3 links), or closed-form ``ik``."""
    if not has_target:
        return "free"
    return "loop" if n == 3 else "ik"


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
    batch, im, d, t = prepare(arm, actuation, objective, inv_mass, direction, target)
    group, which = group_of(objective)
    actuation = actuation.replace(names=None)  # static metadata only: keep it out of the compilation key
    n, dtype = arm.n_links, arm.lengths.dtype
    lo, hi = joint_bounds(arm, joint_lower, joint_upper)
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
        t, inside, edge = project_to_workspace(arm, t, sqrt_eps(dtype) * float(jnp.sum(arm.lengths)))
    eps = float(jnp.finfo(dtype).eps)
    rtol = max(1e-9, 1e4 * eps) if rtol is None else float(rtol)
    delta = max(1e-5, 10 * math.sqrt(eps))
    out = search(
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
