"""The posture search against brute-force grids, and the best posture over a redundant arm's workspace.

1. ``posture_search_vs_grid.png``: the gradient search against brute-force grids, every objective,
   2-link (free) and 3-link (end point at a target), with the time each takes.
2. ``best_posture_map.png``: the best ``w_m`` and force reachable at every point of a 3-link arm's
   workspace, from one batched search, and the gain of animal-like actuators over motors.
"""

import functools
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation
from ..optim import grid_search_posture, optimize_posture, posture_objective
from ..planar import PAPER_INV_MASS, PlanarArm, animal_actuation, joint_positions, three_link_arm
from . import _files as files
from . import _grids as grids
from . import _plot as plot

#: Axis labels of the objectives, by identifier.
NAMES = {
    "w_v": "w_v",
    "w_m": "w_m",
    "w_r": "w_r",
    "inradius": "inradius",
    "force": "force (ellipse)",
    "polytope_force": "force (polygon)",
}


def _load_label(inv_mass):
    return "Mp = inf" if inv_mass == 0 else f"{1 / inv_mass:g} kg"


def _timed(fn, repeats=2):
    """``(result, seconds)``: the best wall time of ``repeats`` calls after one warm-up (compilation) call."""
    out = jax.block_until_ready(fn())
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return out, best


def search_vs_grid_cases(quick):
    two = [("w_v", None, PAPER_INV_MASS), ("w_m", None, PAPER_INV_MASS), ("w_r", None, PAPER_INV_MASS), ("inradius", None, PAPER_INV_MASS),
           ("force", (1.0, 0.0), PAPER_INV_MASS), ("polytope_force", (1.0, 0.0), PAPER_INV_MASS),
           ("w_m", None, 0.0), ("w_r", None, 0.0), ("inradius", None, 0.0)]  # fmt: skip
    three = [(o, d, PAPER_INV_MASS) for o, d, _ in two[:6]] + [
        ("w_v", None, 0.0),
        ("w_m", None, 0.0),
        ("force", (1.0, 0.0), 0.0),
    ]
    if quick:
        # One compilation per objective dominates at this size: two objectives, each at two loads where bounded.
        two = [("force", (1.0, 0.0), PAPER_INV_MASS)]
        three = [("w_m", None, PAPER_INV_MASS), ("w_m", None, 0.0)]
    return two, three


def search_vs_grid_figure(path, quick=False):
    """Runs the gradient search and a brute-force grid on every case, draws and returns the comparison.

    2-link: the paper's simulation arm and bi-articular actuation, free end point, grid of
    ``n x n`` postures over ``[-pi, pi]^2`` (``n = 2001``; quick: 401). 3-link (links 0.5, 0.4,
    0.3 m, six animal-like actuators of 0.5 N m) with the end point at (0.6, 0.4) m: the grid
    sweeps ``q1`` (20001 values; quick: 2001) with both elbow branches, i.e. the self-motion
    manifold. Times are the best of two warm calls, compilation excluded (reported separately).
    """
    n2, n3 = (401, 2001) if quick else (2001, 20001)
    two, three = search_vs_grid_cases(quick)
    arm2, act2 = PlanarArm.paper_simulation(), Actuation.biarticular()
    arm3, act3 = three_link_arm(), animal_actuation()
    target = np.array([0.6, 0.4])
    rows = []
    for label, arm, act, cases, n, tgt in (
        ("2-link", arm2, act2, two, n2, None),
        ("3-link at target", arm3, act3, three, n3, target),
    ):
        for objective, d, im in cases:
            t0 = time.perf_counter()
            optimize_posture(arm, act, objective, inv_mass=im, direction=d, target=tgt).objective.block_until_ready()
            compile_s = time.perf_counter() - t0
            search = functools.partial(optimize_posture, arm, act, objective, inv_mass=im, direction=d, target=tgt)
            res, t_search = _timed(search)
            # Compile the grid's chunk on a grid just over one chunk, then time the full grid once.
            chunk = 1 << 16 if tgt is None else (1 << 11 if quick else 1 << 13)
            warm = 257 if tgt is None else chunk // 2 + 1
            grid_search_posture(arm, act, objective, inv_mass=im, direction=d, target=tgt, resolution=warm, chunk=chunk)
            t0 = time.perf_counter()
            grid = grid_search_posture(
                arm, act, objective, inv_mass=im, direction=d, target=tgt, resolution=n, chunk=chunk
            )
            t_grid = time.perf_counter() - t0
            f, g = float(res.objective), float(grid.objective)
            rows.append({
                "case": label, "objective": objective, "inv_mass": im, "direction": d, "search": f, "grid": g,
                "gain": (f - g) / abs(g) if np.isfinite(g) and g != 0 else 0.0, "converged": bool(res.converged),
                "search_s": t_search, "grid_s": t_grid, "compile_s": compile_s, "q": np.asarray(res.q).tolist(),
                "grid_points": n * n if tgt is None else 2 * n,
            })  # fmt: skip
    landscape = _landscape(arm2, act2, quick)
    png = os.path.splitext(path)[0] + ".png"
    with plot.style():
        fig = plot.figure(15, 5.6)
        ax_gain, ax_time, ax_map = fig.subplots(1, 3, width_ratios=(1.25, 1.25, 1))
        x = np.arange(len(rows))
        colours = [plot.CONVENTIONAL if r["case"] == "2-link" else plot.BIARTICULAR for r in rows]
        labels = [f"{NAMES[r['objective']]}, {_load_label(r['inv_mass'])}" for r in rows]
        gains = np.array([r["gain"] for r in rows])
        ax_gain.bar(x, gains, color=colours)
        ax_gain.axhline(-1e-3, color="k", ls="--", lw=1)
        ax_gain.text(
            x[-1] + 0.4, -1e-3, "  −1e-3 (test tolerance)", va="center", ha="left", fontsize=8.5, clip_on=False
        )
        ax_gain.set_yscale("symlog", linthresh=1e-8)
        ax_gain.set_ylim(-1e-2, max(1e-1, gains.max() * 3))
        ax_gain.set_ylabel("(search − grid best) / |grid best| [–]")
        ax_gain.set_title("Search result relative to the grid's best")
        two = np.array([r["case"] == "2-link" for r in rows])
        ax_time.scatter(x, [r["grid_s"] for r in rows], marker="s", color="0.3", label="brute-force grid", zorder=3)
        for sel, colour, name in ((two, plot.CONVENTIONAL, "2-link"), (~two, plot.BIARTICULAR, "3-link")):
            ax_time.scatter(
                x[sel],
                [r["search_s"] for r, s_ in zip(rows, sel, strict=False) if s_],
                marker="o",
                color=colour,
                label=f"gradient search, {name}",
                zorder=3,
            )
        ax_time.set_yscale("log")
        ax_time.set_ylabel("wall time on this CPU, warm [s]")
        ax_time.set_title("Time to the answer (compilation excluded)")
        ax_time.legend(loc="center right", fontsize=8.5)
        for ax in (ax_gain, ax_time):
            ax.set_xticks(x, labels, rotation=90, fontsize=8.5)
            ax.grid(axis="y", alpha=0.3)
            split = sum(r["case"] == "2-link" for r in rows) - 0.5
            ax.axvline(split, color="0.6", lw=0.8)
        ax_gain.text(
            0.02, 0.97, "2-link, free", color=plot.CONVENTIONAL, transform=ax_gain.transAxes, va="top", fontsize=9
        )
        ax_gain.text(
            0.98,
            0.97,
            "3-link, end point fixed",
            color=plot.BIARTICULAR,
            transform=ax_gain.transAxes,
            va="top",
            ha="right",
            fontsize=9,
        )
        _draw_landscape(fig, ax_map, landscape)
        fig.suptitle("Best-posture search by projected Adam vs brute-force grids", fontweight="bold")
        sp = np.array([r["grid_s"] / r["search_s"] for r in rows])
        grids.caption(
            fig,
            f"Left: every bar at or above −1e-3 means the search is at least as good as the grid. 2-link: the paper's arm (Table I) "
            f"with its bi-articular actuation, end point free, grid {n2}×{n2} over [−π, π]²; 3-link: links 0.5/0.4/0.3 m, six "
            f"actuators of 0.5 N m, end point at (0.6, 0.4) m, grid = q1 sweep of {n3} values × 2 elbow branches along the "
            f"self-motion manifold. Forces along +x. With the end point free, w_v and the force are unbounded (singular postures) "
            f"when Mp = inf: they are compared at 0.5 kg only. Middle: each search (8 restarts × 300 steps) is {np.min(sp):.0f}× to "
            f"{np.max(sp):.0f}× faster than its grid (median {np.median(sp):.0f}×); the 1-D sweep of a 3-link target is cheap, the "
            f"2-D grid is not. Compilation (once per core call: w_v, w_m, w_r and the ellipse's force share one): "
            f"{np.median([r['compile_s'] for r in rows if r['compile_s'] > 0.5] or [0.0]):.1f} s (median).",
            width=170,
            fontsize=9.5,
        )
        files.save_figure(fig, png)
    return {
        "cases": rows,
        "worst_gain": float(np.min(gains)),
        "speedup_median": float(np.median(sp)),
        "speedup_min": float(np.min(sp)),
        "speedup_max": float(np.max(sp)),
        "grid_2link": n2,
        "grid_3link": n3,
    }


def _landscape(arm, act, quick):
    """The force along +x over ``(q1, q2)`` and the search's restarts, for the map panel."""
    n = 121 if quick else 301
    g = np.linspace(-np.pi, np.pi, n)
    q = np.stack(np.meshgrid(g, g, indexing="xy"), -1)  # rows: q2, columns: q1
    f = np.asarray(
        posture_objective(arm, act, jnp.asarray(q), "force", inv_mass=PAPER_INV_MASS, direction=jnp.array([1.0, 0.0]))
    )
    res = optimize_posture(arm, act, "force", inv_mass=PAPER_INV_MASS, direction=(1.0, 0.0))
    i = np.unravel_index(np.argmax(f), f.shape)
    return {
        "g": g,
        "f": f,
        "restarts": np.asarray(res.restart_q),
        "best": np.asarray(res.q),
        "grid_best": (g[i[1]], g[i[0]]),
    }


def _draw_landscape(fig, ax, data):
    g, f = data["g"], data["f"]
    im = plot.heatmap(ax, f, (g[0], g[-1], g[0], g[-1]), cmap="viridis", vmin=0)
    fig.colorbar(im, ax=ax, shrink=0.85, label="force along +x, ellipse [N]")
    r = data["restarts"]
    ax.plot(r[:, 0], r[:, 1], "o", mfc="none", mec="w", ms=7, label="restarts' ends")
    ax.plot(*data["best"], "*", color="#E69F00", ms=13, mec="k", label="search best")
    ax.plot(*data["grid_best"], "x", color="r", ms=9, mew=2, label=f"grid best ({len(g)}²)")
    plot.pi_ticks(ax.xaxis)
    plot.pi_ticks(ax.yaxis)
    ax.set_xlabel("q1 [rad]")
    ax.set_ylabel("q2 [rad]")
    ax.set_title("2-link, force along +x, Mp = 0.5 kg")
    ax.legend(loc="lower left", fontsize=8, framealpha=0.8)


def best_posture_map_figure(path, quick=False):
    """The best ``w_m`` and force along +x at every workspace point of the 3-link arm, one batched search each.

    Grid of ``n x n`` targets over the workspace's bounding square (``n = 31``; quick: 13), load
    0.5 kg; the third panel divides the best ``w_m`` of the six animal-like actuators (0.5 N m
    each) by that of three joint motors with the same budget (1 N m each).
    """
    n, restarts, steps = (13, 4, 200) if quick else (31, 8, 250)
    arm, act = three_link_arm(), animal_actuation(0.5)
    # Three joint motors of 1 N m, written as six actuators (three of zero range) so that their search
    # shares the compiled code of the six-actuator one.
    pad = np.zeros((3, 6))
    pad[:, :3] = np.eye(3)
    lim = jnp.array([1.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    motors = Actuation(jnp.asarray(pad), -lim, lim)
    reach = float(np.sum(np.asarray(arm.lengths)))
    x = (np.arange(n) + 0.5) / n * 2 * reach - reach
    pts = np.stack(np.meshgrid(x, x, indexing="xy"), -1)
    inside = np.hypot(pts[..., 0], pts[..., 1]) < reach
    targets = jnp.asarray(pts[inside])
    out, maps = {}, {}
    for key, a, objective, d in (
        ("w_m", act, "w_m", None),
        ("force", act, "force", (1.0, 0.0)),
        ("w_m_motors", motors, "w_m", None),
    ):
        t0 = time.perf_counter()
        res = optimize_posture(
            arm, a, objective, inv_mass=PAPER_INV_MASS, direction=d, target=targets, restarts=restarts, steps=steps
        )
        res.objective.block_until_ready()
        seconds = time.perf_counter() - t0
        m = np.full((n, n), np.nan)
        m[inside] = np.asarray(res.objective)
        maps[key] = (m, res)
        out[key] = {
            "targets": int(inside.sum()), "seconds_with_compile": seconds, "max": float(np.nanmax(m)),
            "converged_fraction": float(np.mean(np.asarray(res.converged))), "reachable_fraction": float(np.mean(np.asarray(res.reachable))),
        }  # fmt: skip
    ratio = maps["w_m"][0] / maps["w_m_motors"][0]
    out["ratio_w_m"] = {
        "min": float(np.nanmin(ratio)),
        "max": float(np.nanmax(ratio)),
        "mean": float(np.nanmean(ratio)),
    }
    # Indices do not change when the whole arm turns (no gravity), and the grid is symmetric under
    # quarter turns: the best w_m must be too. A search that missed the best posture would show here.
    m = maps["w_m"][0]
    out["w_m_quarter_turn_spread"] = float(np.nanmax(np.abs(m - np.rot90(m))) / np.nanmax(m))
    png = os.path.splitext(path)[0] + ".png"
    extent = (-reach, reach, -reach, reach)
    with plot.style():
        fig = plot.figure(15.5, 5.6)
        axes = fig.subplots(1, 3, sharex=True, sharey=True)
        for ax, key, label, title in (
            (axes[0], "w_m", "best w_m [N]", "Best w_m (six actuators)"),
            (axes[1], "force", "best force along +x [N]", "Best force along +x (six actuators)"),
        ):
            im = plot.heatmap(ax, maps[key][0], extent, vmin=0)
            fig.colorbar(im, ax=ax, shrink=0.85, label=label)
            ax.set_title(title)
        norm = plot.ratio_norm(ratio)
        im = plot.heatmap(axes[2], ratio, extent, cmap="coolwarm", norm=norm)
        cb = fig.colorbar(im, ax=axes[2], shrink=0.85, label="best w_m, six actuators / three motors [–]")
        ticks = plot.ratio_ticks(norm)
        cb.set_ticks(ticks, labels=[f"{t:.3g}" for t in ticks])
        cb.minorticks_off()
        axes[2].set_title("Gain over joint motors, same 3 N m budget")
        _draw_best_arms(axes[0], arm, maps["w_m"][1], pts[inside], reach)
        _draw_best_arms(axes[1], arm, maps["force"][1], pts[inside], reach)
        t = np.linspace(0, 2 * np.pi, 361)
        for ax in axes:
            ax.plot(reach * np.cos(t), reach * np.sin(t), color="k", lw=0.8)
            ax.set_xlabel("x [m]")
        axes[0].set_ylabel("y [m]")
        fig.suptitle("Best achievable manipulability at each point of a redundant arm's workspace", fontweight="bold")
        grids.caption(
            fig,
            f"3-link arm (links 0.5, 0.4, 0.3 m, thin rods of 1 kg/m, shoulder at the origin, horizontal plane), load 0.5 kg at rest. "
            f"At each of {int(inside.sum())} targets ({n}×{n} grid, white: out of reach) the search moves along the self-motion "
            f"manifold ({restarts} restarts × {steps} Adam steps, all targets in one batched call). Grey arms: the best posture at a "
            f"few targets (dots). Six actuators: a mono-articular per joint, bi-articular 1-2 and 2-3, a tri-articular, 0.5 N m "
            f"each. Without gravity the best w_m can depend on the distance from the shoulder only: the map and its quarter turn "
            f"differ by {out['w_m_quarter_turn_spread']:.1e} of the maximum (a missed optimum would show). The force along +x "
            f"depends on the direction too.",
            width=170,
            fontsize=9.5,
        )
        files.save_figure(fig, png)
    return out


def _draw_best_arms(ax, arm, res, targets, reach):
    picks = [(0.35, 0.35), (-0.6, 0.6), (0.9, -0.3), (-0.2, -0.8), (0.0, 0.1)]
    q = np.asarray(res.q)
    for p in picks:
        i = int(np.argmin(np.sum((targets - np.asarray(p)) ** 2, 1)))
        pts = np.asarray(joint_positions(arm, jnp.asarray(q[i])))
        ax.plot(pts[:, 0], pts[:, 1], "-", color="0.85", lw=2.2, solid_capstyle="round", zorder=3)
        ax.plot(pts[:, 0], pts[:, 1], "-", color="0.25", lw=1.0, zorder=4)
        ax.plot(pts[-1, 0], pts[-1, 1], "o", color="w", mec="k", ms=4, zorder=5)
