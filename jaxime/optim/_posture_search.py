"""The compiled posture search: projected Adam from sampled restarts in one ``lax.scan``, certified by probes."""

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._cache import stored_jit
from ..planar import posture_at_target, self_motion_posture
from ..planar.internal import edge_posture
from ._posture_objectives import group_value, sqrt_eps

_SNAP_TOL = 0.05


def optax_update(opt, grads, state, params):
    """``opt.update`` under standard dtype promotion: optax's Adam raises floats to its int32 step
    count, which strict promotion rejects; everything else here is strict-clean."""
    with jax.numpy_dtype_promotion("standard"):
        return opt.update(grads, state, params)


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


@functools.partial(stored_jit, static_argnames=("group", "steps", "chart"))
def search(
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
    ok_tol = 1e-3 * sqrt_eps(dtype)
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
            return group_value(arm, actuation, q, group, which, im, d)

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
