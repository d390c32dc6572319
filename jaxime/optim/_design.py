"""Actuator design: the split of a torque budget that maximises a workspace objective.

The design variables are the symmetric actuator limits ``|tau_i| <= x_i`` of a
fixed alignment ``A``, on the simplex ``x >= 0, sum x = budget`` (the paper's
"same total torque" comparison), and optionally the link lengths at a fixed
total. The objective is an index (``w_m`` by default) over a task region, its
mean or its worst case, for a chosen load. Gradients flow through ``c_omp``,
``Q`` and the index.

Non-smoothness: ``c_omp`` is a max over facets, ``w_m = 1 / sigma_1`` a min over
directions (a kink where the ellipse is a circle), the worst case a min over
the region. The worst case is replaced by a soft minimum,
``-T log mean(exp(-w / T))`` (between the min and the mean, equal to the min as
``T -> 0``), with ``T`` annealed geometrically from 10% of the region's mean
index to 1e-4 of that; the facet max and the eigenvalue kink are left to
subgradients. Projected Adam with a cosine-decayed step (a subgradient method
with diminishing steps) then converges, and each step also evaluates the
exact objective, whose best value is what is returned. :func:`scan_budget_split`
evaluates the exact objective on a lattice of the simplex, as the reference.
"""

import functools
import itertools
import math

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..core import Actuation
from ..core.internal import as_float_array, check_finite, pytree_dataclass
from ..planar import posture_at_target
from ..planar.internal import check_arm
from ._posture_objectives import posture_objective
from ._posture_search import optax_update

KINDS = ("mean", "worst")
INDICES = ("w_v", "w_m", "w_r", "inradius")


@pytree_dataclass
class DesignResult:
    """The best design found, and the optimisation's trace.

    Attributes:
      limits: ``(M,)`` [N m], the best split of the budget.
      lengths: ``(N,)`` [m], the link lengths (the arm's own unless optimised).
      objective: ``()``, the exact objective there (mean or worst index over the region).
      mean: ``()``, the mean index over the region there.
      worst: ``()``, the worst index over the region there.
      trace: ``(steps,)``, the exact objective at every step.
      trace_limits: ``(steps, M)``, the limits at every step.
    """

    limits: jnp.ndarray
    lengths: jnp.ndarray
    objective: jnp.ndarray
    mean: jnp.ndarray
    worst: jnp.ndarray
    trace: jnp.ndarray
    trace_limits: jnp.ndarray


def region_points(bounds, resolution):
    """A regular grid over the box ``bounds = (x_min, x_max, y_min, y_max)`` [m], ``(resolution^2, 2)``."""
    x0, x1, y0, y1 = (float(b) for b in bounds)
    if not (x1 > x0 and y1 > y0):
        raise ValueError(f"region: expected x_min < x_max and y_min < y_max, got {tuple(bounds)}")
    xs, ys = np.linspace(x0, x1, int(resolution)), np.linspace(y0, y1, int(resolution))
    return np.stack(np.meshgrid(xs, ys, indexing="xy"), -1).reshape(-1, 2)


def _region_postures(arm, points, elbow):
    if arm.n_links != 2:
        raise ValueError(
            f"points: a Cartesian region needs a 2-link arm (one posture per point and elbow), got {arm.n_links} links; give postures"
        )
    q, gap = posture_at_target(arm, jnp.zeros(points.shape[:-1] + (0,), points.dtype), points, elbow)
    return q, gap


def workspace_objective(arm, actuation, postures, kind="mean", *, index="w_m", inv_mass=0.0, temperature=0.0):
    """The mean or worst index over a set of postures, ``()``.

    Args:
      arm, actuation: the arm and its actuation.
      postures: ``(P, N)`` [rad].
      kind: ``"mean"`` or ``"worst"``.
      index: ``"w_m"`` (default), ``"w_v"``, ``"w_r"`` or ``"inradius"``.
      inv_mass: ``1 / Mp`` [1/kg].
      temperature: ``T > 0`` replaces the worst case by ``-T log mean(exp(-w / T))``.
    """
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    if index not in INDICES:
        raise ValueError(f"index: expected one of {INDICES}, got {index!r}")
    w = posture_objective(arm, actuation, postures, index, inv_mass=inv_mass)
    return _aggregate(w, kind, temperature)


def _aggregate(w, kind, temperature):
    if kind == "mean":
        return jnp.mean(w)
    t = jnp.asarray(temperature, w.dtype)
    hot = t > 0
    ts = jnp.where(hot, t, 1)
    soft = -ts * (jax.nn.logsumexp(-w / ts) - math.log(w.shape[-1]))
    return jnp.where(hot, soft, jnp.min(w))


def _check_design(arm, alignment, budget, points, postures, kind, index):
    check_arm(arm)
    dtype = arm.lengths.dtype
    a = as_float_array("alignment", alignment, dtype)
    if a.ndim != 2 or a.shape[0] != arm.n_links:
        raise ValueError(
            f"alignment: expected shape ({arm.n_links}, M) for a {arm.n_links}-link arm, got {tuple(a.shape)}"
        )
    check_finite("alignment", a)
    budget = float(budget)
    if not (budget > 0 and math.isfinite(budget)):
        raise ValueError(f"budget: expected a positive total torque [N m], got {budget}")
    if kind not in KINDS:
        raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
    if index not in INDICES:
        raise ValueError(f"index: expected one of {INDICES}, got {index!r}")
    if (points is None) == (postures is None):
        raise ValueError("points, postures: give exactly one (a Cartesian region for a 2-link arm, or postures)")
    if points is not None:
        points = as_float_array("points", points, dtype)
        if points.ndim != 2 or points.shape[-1] != 2 or points.shape[0] < 1:
            raise ValueError(f"points: expected shape (P, 2) [m], got {tuple(points.shape)}")
        check_finite("points", points)
    else:
        postures = as_float_array("postures", postures, dtype)
        if postures.ndim != 2 or postures.shape[-1] != arm.n_links or postures.shape[0] < 1:
            raise ValueError(f"postures: expected shape (P, {arm.n_links}), got {tuple(postures.shape)}")
        check_finite("postures", postures)
    return a, budget, points, postures


@functools.partial(jax.jit, static_argnames=("index", "steps", "with_lengths", "from_points"))
def _design(
    arm,
    alignment,
    region,
    elbow,
    budget,
    total_length,
    inv_mass,
    lr,
    lr_len,
    worst_case,
    *,
    index,
    steps,
    with_lengths,
    from_points,
):
    dtype = alignment.dtype
    m = alignment.shape[1]
    n = arm.n_links
    l_min = 0.1 * total_length / n

    def evaluate(x, lengths, temperature):
        a = arm.with_lengths(lengths) if with_lengths else arm
        if from_points:
            q, gap = _region_postures(a, region, elbow)
            penalty = jnp.mean(gap) / total_length
        else:
            q, penalty = region, jnp.zeros((), dtype)
        act = Actuation(alignment, -x, x)
        w = posture_objective(a, act, q, index, inv_mass=inv_mass)
        # The kind is a traced flag, so that both kinds share one compilation.
        smooth = jnp.where(worst_case, _aggregate(w, "worst", temperature), jnp.mean(w))
        smooth = smooth - 10 * penalty * jnp.maximum(jnp.mean(w), 1e-12)
        exact = jnp.where(penalty > 0, -jnp.inf, jnp.where(worst_case, jnp.min(w), jnp.mean(w)))
        return smooth, (exact, jnp.mean(w), jnp.min(w))

    grad = jax.value_and_grad(evaluate, argnums=(0, 1), has_aux=True)
    x0 = jnp.full((m,), budget / m, dtype)
    l0 = arm.lengths
    w0 = posture_objective(
        arm.with_lengths(l0) if with_lengths else arm,
        Actuation(alignment, -x0, x0),
        _region_postures(arm, region, elbow)[0] if from_points else region,
        index,
        inv_mass=inv_mass,
    )
    t0 = 0.1 * jnp.mean(w0)
    opt_x = optax.adam(optax.cosine_decay_schedule(lr, steps, alpha=1e-3))
    opt_l = optax.adam(optax.cosine_decay_schedule(lr_len, steps, alpha=1e-3))

    def project_lengths(l):
        # Simplex of the total length, with a floor so that no link vanishes.
        free = total_length - n * l_min
        return l_min + _simplex(l - l_min, free)

    def body(carry, k):
        x, l, sx, sl, best, best_x, best_l, best_mean, best_worst, nan_step = carry
        temperature = t0 * (1e-4 ** (k.astype(dtype) / max(steps - 1, 1)))
        (_, (exact, mean, worst)), (gx, gl) = grad(x, l, temperature)
        bad = jnp.any(jnp.isnan(gx)) | jnp.any(jnp.isnan(gl)) | jnp.isnan(exact)
        nan_step = jnp.where(bad & (nan_step < 0), k, nan_step)
        better = exact > best
        best, best_mean, best_worst = (
            jnp.where(better, a, b) for a, b in ((exact, best), (mean, best_mean), (worst, best_worst))
        )
        best_x, best_l = jnp.where(better, x, best_x), jnp.where(better, l, best_l)
        # Adam scales each coordinate: hand it the gradient within the plane sum x = const, else
        # the common part (more of every limit is better) swamps the trade-off and projects away.
        ux, sx = optax_update(opt_x, -(gx - jnp.mean(gx)), sx, x)
        x_new = _simplex(x + ux, budget)
        if with_lengths:
            ul, sl = optax_update(opt_l, -(gl - jnp.mean(gl)), sl, l)
            l_new = project_lengths(l + ul)
        else:
            l_new = l
        return (x_new, l_new, sx, sl, best, best_x, best_l, best_mean, best_worst, nan_step), (exact, x)

    ninf = jnp.array(-jnp.inf, dtype)
    init = (x0, l0, opt_x.init(x0), opt_l.init(l0), ninf, x0, l0, ninf, ninf, jnp.array(-1))
    (_, _, _, _, best, best_x, best_l, best_mean, best_worst, nan_step), (trace, trace_x) = jax.lax.scan(
        body, init, jnp.arange(steps)
    )
    return best_x, best_l, best, best_mean, best_worst, trace, trace_x, nan_step


def design_actuation(
    arm,
    alignment,
    budget=2.0,
    *,
    points=None,
    postures=None,
    elbow=1.0,
    kind="mean",
    index="w_m",
    inv_mass=0.0,
    optimize_lengths=False,
    steps=400,
    learning_rate=None,
):
    """The actuator limits (and optionally link lengths) that maximise a workspace objective.

    Args:
      arm: a :class:`~jaxime.PlanarArm`.
      alignment: ``(N, M)`` actuator alignment (e.g. ``[[1, 0, 1], [0, 1, 1]]``).
      budget: total of the symmetric limits [N m], ``sum x = budget``.
      points: ``(P, 2)`` [m] task points of a 2-link arm (each reached with ``elbow``), or
      postures: ``(P, N)`` [rad] task postures (any arm; fixed, so no length optimisation).
      elbow: ``+1`` or ``-1``, the elbow branch for ``points``.
      kind: ``"mean"`` or ``"worst"`` index over the region.
      index: ``"w_m"`` (default), ``"w_v"``, ``"w_r"`` or ``"inradius"``.
      inv_mass: ``1 / Mp`` [1/kg] of the load (0: immovable).
      optimize_lengths: also choose the link lengths at their current total (with
        ``points`` only; each link keeps at least a tenth of the mean length, the masses stay).
      steps: projected-Adam steps.
      learning_rate: first step on the limits [N m] (default ``0.02 budget``).

    Returns:
      A :class:`DesignResult`.

    Raises:
      ValueError: bad arguments, a task point out of reach, or a NaN gradient.

    Example:
      >>> from jaxime.optim import design_actuation, region_points
      >>> arm = jaxime.PlanarArm.paper_simulation()
      >>> pts = region_points((0.4, 1.4, 0.2, 1.2), 12)
      >>> # compiles for about 20 s: skipped when the examples are tested
      >>> res = design_actuation(arm, [[1, 0, 1], [0, 1, 1]], 2.0, points=pts, kind="worst", inv_mass=2.0)  # doctest: +SKIP
      >>> res.limits, res.objective  # doctest: +SKIP
    """
    a, budget, points, postures = _check_design(arm, alignment, budget, points, postures, kind, index)
    if optimize_lengths and points is None:
        raise ValueError("optimize_lengths: needs a Cartesian region (points), as the postures change with the lengths")
    dtype = arm.lengths.dtype
    from_points = points is not None
    if from_points:
        _, gap = _region_postures(arm, points, elbow)
        far = np.nonzero(np.asarray(gap) > 0)[0]
        if far.size:
            p = np.asarray(points)[far[0]]
            raise ValueError(
                f"points: {far.size} task point(s) out of the arm's reach, e.g. ({p[0]:.4g}, {p[1]:.4g}) m; shrink the region"
            )
    region = points if from_points else postures
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps: expected at least 1, got {steps}")
    lr = 0.02 * budget if learning_rate is None else float(learning_rate)
    total = float(np.sum(np.asarray(arm.lengths)))
    out = _design(
        arm, a, region, jnp.asarray(elbow, dtype), jnp.asarray(budget, dtype), jnp.asarray(total, dtype), jnp.asarray(inv_mass, dtype),
        jnp.asarray(lr, dtype), jnp.asarray(0.01 * total, dtype), jnp.asarray(kind == "worst"),
        index=index, steps=steps, with_lengths=bool(optimize_lengths), from_points=from_points,
    )  # fmt: skip
    x, l, best, mean, worst, trace, trace_x, nan_step = out
    if int(nan_step) >= 0:
        raise ValueError(
            f"design_actuation: the objective or its gradient became NaN at step {int(nan_step)}, limits {np.asarray(trace_x[int(nan_step)])} N m; "
            "a split that leaves a joint without torque has no force ellipse: keep every joint driven"
        )
    return DesignResult(x, l, best, mean, worst, trace, trace_x)


def _simplex(x, scale):
    """Projection onto ``{x >= 0, sum x = scale}`` (optax's, which needs standard dtype promotion)."""
    with jax.numpy_dtype_promotion("standard"):
        return optax.projections.projection_simplex(x, scale)


def simplex_lattice(m, resolution):
    """Every ``x >= 0`` with ``sum x = 1`` on the lattice of step ``1 / resolution``, ``(K, m)``."""
    r = int(resolution)
    pts = [c for c in itertools.product(range(r + 1), repeat=m - 1) if sum(c) <= r]
    return np.array([list(c) + [r - sum(c)] for c in pts], float) / r


@functools.partial(jax.jit, static_argnames=("index",))
def _scan_chunk(arm, alignment, q, splits, inv_mass, *, index):
    def one(x):
        w = posture_objective(arm, Actuation(alignment, -x, x), q, index, inv_mass=inv_mass)
        # A split that drives fewer independent joint directions than joints has a flat torque set:
        # no force is guaranteed in every direction.
        g = alignment * x
        gram = g @ g.T
        n = gram.shape[0]
        flat = jnp.linalg.det(gram) <= 64 * n * jnp.finfo(g.dtype).eps * (jnp.trace(gram) / n) ** n
        return jnp.where(flat, 0.0, jnp.stack([_aggregate(w, "mean", 0.0), jnp.min(w)]))

    return jax.vmap(one)(splits)


def scan_budget_split(
    arm,
    alignment,
    budget=2.0,
    *,
    points=None,
    postures=None,
    elbow=1.0,
    index="w_m",
    inv_mass=0.0,
    resolution=60,
    chunk=256,
):
    """The exact objective on a lattice of budget splits: the brute-force reference for :func:`design_actuation`.

    Returns:
      ``(limits, mean, worst)``: ``(K, M)`` splits [N m] on the simplex
      ``sum x = budget`` with step ``budget / resolution``, and the mean and
      worst index over the region at each, ``(K,)``; 0 for a split whose
      actuators leave a joint direction undriven (a flat torque set). Splits that leave a joint
      without torque have index 0.
    """
    a, budget, points, postures = _check_design(arm, alignment, budget, points, postures, "mean", index)
    q = _region_postures(arm, points, elbow)[0] if points is not None else postures
    splits = budget * simplex_lattice(a.shape[1], resolution)
    dtype = arm.lengths.dtype
    size = min(int(chunk), len(splits))
    pad = (-len(splits)) % size
    padded = np.concatenate([splits, np.repeat(splits[:1], pad, 0)]) if pad else splits
    out = [
        np.asarray(
            _scan_chunk(arm, a, q, jnp.asarray(padded[s : s + size], dtype), jnp.asarray(inv_mass, dtype), index=index)
        )
        for s in range(0, len(padded), size)
    ]
    vals = np.concatenate(out)[: len(splits)]
    return splits, vals[:, 0], vals[:, 1]
