"""A redundant arm in a vertical plane holding itself: what gravity costs, and the two readings.

A 3-link arm with its end point held (``inv_mass = 0``: a force sensor, a handle) and at rest
spends part of its actuators' capacity holding its own posture: the part of the gravity
torque outside the range of ``J^T``. In the min-norm reading (static equilibrium) that share
is ``holding = r^2`` and the ellipse left for force shrinks by ``sqrt(1 - r^2)``; where
``r^2 >= 1`` it is empty. The dynamic reading counts every command, with the arm's null-space
joints accelerating as they must, and is never empty. Each end point is evaluated over its
whole self-motion manifold (:func:`~jaxime.planar.self_motion_posture`), sampled densely, in
one compiled call per chunk of targets.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ..core import extended_ime_from_dynamics, force_polytope_from_dynamics
from ..core.internal import pytree_dataclass
from ..planar import dynamics, joint_positions, self_motion_posture, workspace_radii
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import padded_map
from ._cases import has_multi_joint_actuator


def _default_arm():
    """The redundant arm of the verification, and its motors (one per joint, 6, 4, 2 N m)."""
    from ..sim import redundant_actuations, redundant_arm

    motors = next(a for a in redundant_actuations().values() if not has_multi_joint_actuator(a))
    return redundant_arm(), motors


@pytree_dataclass
class HoldingMaps:
    """Per end point, over its self-motion manifold (numpy, leading axis the targets ``T``).

    Attributes:
      w_m: ``(T,)`` the best min-norm ``w_m`` [N] over the manifold.
      q_best: ``(T, 3)`` the posture that gives it [rad].
      holding_best: ``(T,)`` ``r^2`` at that posture.
      holding_worst: ``(T,)`` the largest ``r^2`` over the manifold.
      w_m_dynamic: ``(T,)`` the best ``w_m`` of the dynamic reading [N].
      q_dynamic: ``(T, 3)`` the posture that gives it [rad].
      inradius: ``(T,)`` the best min-norm polygon inradius [N] (about the ellipse's centre).
      zero_margin: ``(T,)`` the best min-norm force in every direction about zero force [N].
      ellipse_empty: ``(T,)`` the fraction of the manifold where the min-norm ellipse is empty (``r^2 >= 1``).
      polytope_empty: ``(T,)`` the fraction where no command holds the posture at all.
      dynamic_empty: ``(T,)`` the fraction where the dynamic reading's ellipse is empty (0: it never is).
      samples: ``(T,)`` the even samples of the manifold that reach the target.
    """

    w_m: np.ndarray
    q_best: np.ndarray
    holding_best: np.ndarray
    holding_worst: np.ndarray
    w_m_dynamic: np.ndarray
    q_dynamic: np.ndarray
    inradius: np.ndarray
    zero_margin: np.ndarray
    ellipse_empty: np.ndarray
    polytope_empty: np.ndarray
    dynamic_empty: np.ndarray
    samples: np.ndarray


def _sample(arm, actuation, targets, angles, loops):
    """The measures at postures ``(T, S)`` along each target's self-motion (``angles`` and ``loops`` ``(T, S)``)."""
    q, gap = self_motion_posture(arm, angles, targets[:, None, :], loops)  # (T, S, 3)
    ok = gap <= 16 * jnp.finfo(q.dtype).eps * jnp.sum(arm.lengths)
    dyn = dynamics(arm, q)
    mn = extended_ime_from_dynamics(dyn, actuation, 0.0)
    dy = extended_ime_from_dynamics(dyn, actuation, 0.0, redundancy="dynamic")
    poly = force_polytope_from_dynamics(dyn, actuation, 0.0)
    finite = ~poly.unbounded
    return {
        "q": q, "ok": ok, "angle": angles, "loop": loops, "w_m": mn.w_m, "holding": mn.holding, "empty": mn.empty,
        "w_m_dynamic": dy.w_m, "dynamic_empty": dy.empty, "polytope_empty": poly.empty,
        "inradius": jnp.where(finite, poly.inradius, -jnp.inf), "zero_margin": jnp.where(finite, poly.zero_margin, -jnp.inf),
    }  # fmt: skip


def _over_manifold(arm, actuation, angles, targets):
    """:class:`HoldingMaps` fields for a chunk of targets ``(T, 2)``.

    Two passes of ``2 K`` postures each, with one compiled body: ``K`` angles evenly on each
    loop, then ``K`` angles within one step of the best posture of each reading. The shares of
    the manifold (``ellipse_empty``, ...) and the worst posture come from the even first pass.
    """
    t, k = targets.shape[0], angles.shape[0]
    step = 2 * np.pi / k
    fine = jnp.linspace(-step, step, k, dtype=angles.dtype)

    def body(carry, _):
        s = _sample(arm, actuation, targets, *carry)

        def around(key):
            """``K`` angles within one step of the best posture by ``key``, on its loop."""
            i = jnp.argmax(jnp.where(s["ok"], s[key], -jnp.inf), -1)[:, None]
            return jnp.take_along_axis(s["angle"], i, 1) + fine, jnp.broadcast_to(
                jnp.take_along_axis(s["loop"], i, 1), (t, k)
            )

        (a_mn, l_mn), (a_dy, l_dy) = around("w_m"), around("w_m_dynamic")
        return (jnp.concatenate([a_mn, a_dy], -1), jnp.concatenate([l_mn, l_dy], -1)), s

    first = (
        jnp.broadcast_to(jnp.concatenate([angles, angles]), (t, 2 * k)),
        jnp.broadcast_to(jnp.repeat(jnp.arange(2), k), (t, 2 * k)),
    )
    _, s = jax.lax.scan(body, first, None, length=2)
    both = {key: jnp.concatenate([s[key][0], s[key][1]], 1) for key in ("q", "ok", "w_m", "holding", "w_m_dynamic")}
    even = {key: v[0] for key, v in s.items()}

    def best(key, field):
        i = jnp.argmax(jnp.where(both["ok"], both[key], -jnp.inf), -1)
        return jnp.take_along_axis(both[field], i.reshape((t,) + (1,) * (both[field].ndim - 1)), 1)[:, 0]

    ok, count = even["ok"], jnp.sum(even["ok"], -1)

    def share(key):
        return jnp.sum(ok & even[key], -1) / jnp.maximum(count, 1)

    def top(key):
        return jnp.max(jnp.where(ok, even[key], -jnp.inf), -1)

    return HoldingMaps(
        w_m=best("w_m", "w_m"),
        q_best=best("w_m", "q"),
        holding_best=best("w_m", "holding"),
        holding_worst=top("holding"),
        w_m_dynamic=best("w_m_dynamic", "w_m_dynamic"),
        q_dynamic=best("w_m_dynamic", "q"),
        inradius=top("inradius"),
        zero_margin=top("zero_margin"),
        ellipse_empty=share("empty"),
        polytope_empty=share("polytope_empty"),
        dynamic_empty=share("dynamic_empty"),
        samples=count,
    )


_over_manifold_jit = jax.jit(_over_manifold)


def holding_maps(arm, actuation, targets, samples=96):
    """:class:`HoldingMaps` of a 3-link arm at ``targets`` ``(T, 2)`` [m], end point held, at rest.

    Args:
      arm: a 3-link :class:`~jaxime.PlanarArm` (under gravity, for anything to hold).
      actuation: its :class:`~jaxime.Actuation`.
      targets: end points inside the workspace.
      samples: points per loop of the self-motion manifold (evenly in the loop's angle), and as
        many again about the best posture of each reading (a finer pass, one step either side).
    """
    dtype = arm.lengths.dtype
    angles = jnp.asarray(2 * np.pi * np.arange(samples) / samples, dtype)
    per_chunk = max(1, 2**16 // (4 * samples))
    size = 1 << (per_chunk.bit_length() - 1)  # a power of two
    return padded_map(
        _over_manifold_jit, [np.asarray(targets, dtype)], (arm, actuation, angles), minimum=min(size, 256), chunk=size
    )


def _grid(arm, n):
    reach = float(workspace_radii(arm)[1])
    half = 1.04 * reach
    x = grids.cell_centres(-half, half, n)
    pts = np.stack(np.meshgrid(x, x, indexing="xy"), -1)
    r = np.hypot(pts[..., 0], pts[..., 1])
    r_min = float(workspace_radii(arm)[0])
    inside = (r < reach * (1 - 1e-6)) & (r > r_min * (1 + 1e-6))
    return x, (-half, half, -half, half), pts, inside


def _on_grid(values, inside):
    out = np.full(inside.shape, np.nan)
    out[inside] = values
    return out


def _pct(v):
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    return {"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max())}


def _where_empty(out):
    """The sentence of panel (c)."""
    some, every = out["fraction_some_posture_ellipse_empty"], out["fraction_every_posture_ellipse_empty"]
    text = f"Some postures cannot hold the arm (min-norm ellipse empty) at {100 * some:.0f}% of the end points"
    text += "; at none does every posture fail." if every == 0 else f", every posture at {100 * every:.0f}%."
    none = out["fraction_some_posture_polytope_empty"]
    text += (
        " At every posture some command holds the arm (the polygon is never empty)."
        if none == 0
        else (f" At {100 * none:.0f}% some posture has no command at all that holds the arm (dashed).")
    )
    return text + " The dynamic reading is never empty."


def holding_figure(path, arm=None, actuation=None, n=64, samples=96):
    """A 3-link arm in a vertical plane, end point held, over its workspace: holding itself, and the two readings.

    Args:
      path: the PNG path; the maps go to the same name with ``.npz``.
      arm: a 3-link arm under gravity (default :func:`~jaxime.sim.redundant_arm`: links 0.4, 0.35,
        0.25 m, 1, 0.8, 0.5 kg, thin rods, vertical plane).
      actuation: default: its motors of :func:`~jaxime.sim.redundant_actuations` (one per joint, 6, 4, 2 N m).
      n: grid cells per axis over the workspace's bounding square (even).
      samples: points per loop of each end point's self-motion manifold.

    Returns:
      The key numbers: statistics over the reachable grid of each map, the fractions of the
      workspace where some or every posture cannot hold the arm, and the ratio of the readings.
    """
    import matplotlib.colors as mcolors

    if arm is None or actuation is None:
        default_arm, motors = _default_arm()
        arm = default_arm if arm is None else arm
        actuation = motors if actuation is None else actuation
    if arm.n_links != 3:
        raise ValueError(f"arm: expected a 3-link arm (self-motion manifold of one dimension), got {arm.n_links} links")
    x, extent, pts, inside = _grid(arm, n)
    m = holding_maps(arm, actuation, pts[inside], samples)
    maps = {k: _on_grid(getattr(m, k), inside) for k in ("w_m", "holding_best", "holding_worst", "w_m_dynamic", "inradius", "zero_margin",
                                                          "ellipse_empty", "polytope_empty", "dynamic_empty")}  # fmt: skip
    ratio = maps["w_m_dynamic"] / np.where(maps["w_m"] > 0, maps["w_m"], np.nan)
    some_empty = inside & (maps["ellipse_empty"] > 0)
    out = {
        "targets": int(inside.sum()),
        "samples_per_target": 2 * samples,
        "holding_at_best_posture": _pct(m.holding_best),
        "holding_worst_posture": _pct(m.holding_worst),
        "holding_spread_max": float(np.max(m.holding_worst - m.holding_best)),
        "w_m_min_norm_N": _pct(m.w_m),
        "w_m_dynamic_N": _pct(m.w_m_dynamic),
        "ratio_dynamic_over_min_norm": _pct(ratio[inside]),
        "inradius_min_norm_N": _pct(m.inradius),
        "zero_margin_min_norm_N": _pct(m.zero_margin),
        "fraction_some_posture_ellipse_empty": float(np.mean(m.ellipse_empty > 0)),
        "fraction_every_posture_ellipse_empty": float(np.mean(m.ellipse_empty == 1)),
        "fraction_some_posture_polytope_empty": float(np.mean(m.polytope_empty > 0)),
        "fraction_every_posture_polytope_empty": float(np.mean(m.polytope_empty == 1)),
        "manifold_fraction_ellipse_empty_max": float(np.max(m.ellipse_empty)),
        "fraction_dynamic_empty": float(np.mean(m.dynamic_empty > 0)),
        "min_samples_reaching": int(np.min(m.samples)),
    }
    png, npz = grids.npz_path(path)
    g = np.asarray(arm.gravity, float)
    lengths = ", ".join(f"{v:g}" for v in np.asarray(arm.lengths, float))
    masses = ", ".join(f"{v:g}" for v in np.asarray(arm.masses, float))
    limits = ", ".join(f"{v:g}" for v in np.asarray(actuation.upper, float))
    with plot.style():
        fig = plot.figure(13.5, 10.6)
        axes = fig.subplots(2, 3, sharex=True, sharey=True)
        hold_norm = mcolors.Normalize(0, max(1.0, float(np.nanmax(maps["holding_worst"]))))
        for ax, key, title in ((axes[0, 0], "holding_best", "(a) holding r² at the best posture"),
                               (axes[0, 1], "holding_worst", "(a′) holding r² at the worst posture")):  # fmt: skip
            im = plot.heatmap(ax, maps[key], extent, cmap="cividis", norm=hold_norm)
            ax.set_title(title, fontsize=10.5)
        fig.colorbar(
            im, ax=axes[0, :2], shrink=0.9, pad=0.02, label="r² = share of the torque ellipse spent holding the arm [–]"
        )
        if np.nanmax(maps["holding_worst"]) > 1 > np.nanmin(maps["holding_worst"]):
            axes[0, 1].contour(x, x, maps["holding_worst"], levels=[1.0], colors="w", linewidths=1.2)
        ax = axes[0, 2]
        frac = np.where(inside, maps["ellipse_empty"], np.nan)
        im = plot.heatmap(
            ax,
            np.where(frac > 0, frac, np.nan),
            extent,
            cmap="Reds",
            vmin=0,
            vmax=max(0.05, float(np.nanmax(frac))),
            bad=(0, 0, 0, 0),
        )
        plot.heatmap(
            ax,
            np.where(inside & ~some_empty, 1.0, np.nan),
            extent,
            cmap=mcolors.ListedColormap(["#e8f1e4"]).with_extremes(bad=(0, 0, 0, 0)),
        )
        if np.any(maps["polytope_empty"] > 0):
            ax.contour(
                x,
                x,
                np.where(inside, maps["polytope_empty"] > 0, 0).astype(float),
                levels=[0.5],
                colors="k",
                linewidths=1.0,
                linestyles="--",
            )
        fig.colorbar(im, ax=ax, shrink=0.9, label="share of the self-motion where r² ≥ 1 [–]")
        ax.set_title("(c) min-norm: cannot hold itself (red)\ndynamic reading: never empty", fontsize=10.5)
        top = float(np.nanmax(maps["w_m_dynamic"]))
        for ax, key, title in (
            (axes[1, 0], "w_m", "(b) best w_m, min-norm (static)"),
            (axes[1, 1], "w_m_dynamic", "(b′) best w_m, dynamic reading"),
        ):
            im = plot.heatmap(ax, maps[key], extent, vmin=0, vmax=top)
            ax.set_title(title, fontsize=10.5)
        fig.colorbar(im, ax=axes[1, :2], shrink=0.9, pad=0.02, label=r"$w_m$ [N]")
        im = plot.heatmap(axes[1, 2], ratio, extent, cmap="OrRd", vmin=1, vmax=max(1.05, float(np.nanmax(ratio))))
        fig.colorbar(im, ax=axes[1, 2], shrink=0.9, label="w_m dynamic / w_m min-norm [–]")
        axes[1, 2].set_title("(b″) ratio of the two readings", fontsize=10.5)
        picks = [(0.55, 0.35), (-0.45, 0.55), (0.3, -0.55), (-0.7, -0.2)]
        flat_pts = pts[inside]
        for p in picks:
            i = int(np.argmin(np.sum((flat_pts - np.asarray(p)) ** 2, 1)))
            for ax, q in ((axes[1, 0], m.q_best[i]), (axes[1, 1], m.q_dynamic[i])):
                j = np.asarray(joint_positions(arm, jnp.asarray(q, arm.lengths.dtype)))
                ax.plot(j[:, 0], j[:, 1], "-", color="0.9", lw=2.4, solid_capstyle="round", zorder=3)
                ax.plot(j[:, 0], j[:, 1], "-", color="0.2", lw=1.0, zorder=4)
                ax.plot(*j[-1], "o", color="w", mec="k", ms=4, zorder=5)
        for ax in axes.flat:
            grids.workspace_outline(ax, arm)
            ax.annotate(
                "", xy=(-0.92, 0.62), xytext=(-0.92, 0.95), arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.3}
            )
            ax.text(-0.86, 0.78, "g", fontsize=11, fontstyle="italic", va="center")
        for ax in axes[-1]:
            ax.set_xlabel("end point x [m]")
        for ax in axes[:, 0]:
            ax.set_ylabel("end point y [m]")
        fig.suptitle(
            "A redundant arm in a vertical plane holding itself, end point held: what gravity costs, and the two readings",
            fontweight="bold",
        )
        hb, hw, rt = out["holding_at_best_posture"], out["holding_worst_posture"], out["ratio_dynamic_over_min_norm"]
        grids.caption(
            fig,
            f"3-link arm (links {lengths} m, {masses} kg, thin rods, gravity ({g[0]:g}, {g[1]:g}) m/s²), one motor per joint "
            f"(limits {limits} N m); end point held (inv_mass = 0), at rest. Each end point's self-motion manifold is sampled at "
            f"{2 * samples} postures, then as many again about each reading's best; 'best' is the posture of largest min-norm w_m. (a) Holding the arm takes r² = {hb['median']:.2g} "
            f"of the torque ellipse at the best posture (median; at most {hb['max']:.2f}), (a′) but up to {hw['max']:.2f} at the worst "
            f"(white line: r² = 1, the min-norm ellipse is empty). (c) {_where_empty(out)} (b) The best static "
            f"(min-norm) w_m is {out['w_m_min_norm_N']['min']:.2f} to {out['w_m_min_norm_N']['max']:.2f} N; the dynamic "
            f"reading, which counts the force produced while the null-space joints accelerate, is {rt['min']:.2f} to {rt['max']:.2f} "
            f"times larger (median {rt['median']:.2f}). For a designer: along one end point's self-motion r² changes by up to "
            f"{out['holding_spread_max']:.2f}, so choose the posture with the cost of holding the arm in view, not only the reach. "
            f"Size the actuators by the min-norm map, the force the arm can apply while holding still, not by the dynamic one, "
            f"which it cannot sustain.",
            width=160,
        )
        files.save_arrays(npz, x=x, y=x, reachable=inside, **maps, ratio=ratio)
        files.save_figure(fig, png)
    return out
