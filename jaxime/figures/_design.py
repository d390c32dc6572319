"""The actuator design figure: the split of a torque budget that maximises ``w_m`` over a task region.

``actuator_design.png``: the budget split that maximises the mean and worst ``w_m`` over a task
region, by gradient, over the scanned simplex of splits.
"""

import os
import time

import jax.numpy as jnp
import numpy as np

from ..core import Actuation
from ..optim import design_actuation, region_points, scan_budget_split, workspace_objective
from ..planar import PAPER_INV_MASS, PlanarArm, joint_positions, posture_at_target
from . import _files as files
from . import _grids as grids
from . import _plot as plot

DESIGN_REGION = (-0.5, 0.5, 0.7, 1.7)  # a 1 m square in front of the paper's arm [m]


def design_figure(path, quick=False, budget=2.0, inv_mass=PAPER_INV_MASS):
    """The best split of a 2 N m budget over (mono 1, mono 2, bi) for the mean and the worst ``w_m``.

    The paper's simulation arm, task region ``DESIGN_REGION`` (``k x k`` points, elbow up; ``k =
    10``, quick 5), load 0.5 kg. Gradient design (400 steps; quick 200) against the exact objective
    on a simplex lattice of step ``budget / r`` (``r = 100``; quick 30).
    """
    k, steps, r = (5, 200, 30) if quick else (10, 400, 100)
    bi = np.asarray(Actuation.biarticular().alignment, float)  # the paper's: two mono-articular, one bi-articular
    arm = PlanarArm.paper_simulation()
    points = region_points(DESIGN_REGION, k)
    q, _ = posture_at_target(arm, jnp.zeros((len(points), 0)), jnp.asarray(points), 1.0)
    t0 = time.perf_counter()
    splits, mean, worst = scan_budget_split(arm, bi, budget, points=points, inv_mass=inv_mass, resolution=r)
    t_scan = time.perf_counter() - t0
    out = {
        "budget": budget,
        "inv_mass": inv_mass,
        "region": list(DESIGN_REGION),
        "points": len(points),
        "lattice": len(splits),
        "scan_s": t_scan,
    }
    designs = {}
    conventional = Actuation.conventional((budget / 2, budget / 2))
    equal = Actuation.biarticular((budget / 3,) * 3)
    edge = splits[:, 2] == 0
    for kind, vals in (("mean", mean), ("worst", worst)):
        t0 = time.perf_counter()
        res = design_actuation(arm, bi, budget, points=points, kind=kind, inv_mass=inv_mass, steps=steps)
        res.objective.block_until_ready()
        seconds = time.perf_counter() - t0
        i = int(np.argmax(vals))
        designs[kind] = (res, vals, i)
        conv = float(workspace_objective(arm, conventional, q, kind, inv_mass=inv_mass))
        out[kind] = {
            "best_limits": np.asarray(res.limits).tolist(), "best": float(res.objective),
            "lattice_best_limits": splits[i].tolist(), "lattice_best": float(vals[i]),
            "gain_over_lattice": float((res.objective - vals[i]) / vals[i]),
            "conventional_1_1": conv, "best_conventional_split": splits[edge][int(np.argmax(vals[edge]))].tolist(),
            "best_conventional": float(np.max(vals[edge])),
            "paper_equal_split": float(workspace_objective(arm, equal, q, kind, inv_mass=inv_mass)),
            "ratio_to_conventional": float(res.objective / conv), "seconds_with_compile": seconds,
        }  # fmt: skip
    png = os.path.splitext(path)[0] + ".png"
    with plot.style():
        fig = plot.figure(15.5, 5.4)
        ax_reg, ax_mean, ax_worst = fig.subplots(1, 3)
        _draw_region(ax_reg, arm, points, q)
        for ax, kind in ((ax_mean, "mean"), (ax_worst, "worst")):
            res, vals, i = designs[kind]
            _draw_simplex(fig, ax, splits, vals, budget, r, res, splits[i], kind)
        fig.suptitle(
            f"Actuator design: splitting a {budget:g} N m budget between two mono- and one bi-articular actuator",
            fontweight="bold",
        )
        m, w = out["mean"], out["worst"]
        grids.caption(
            fig,
            f"The paper's simulation arm (Table I), load {1 / inv_mass:g} kg, task region of {len(points)} points (left). Colour: the "
            f"exact objective on a lattice of {len(splits)} splits (step {budget / r:.3g} N m); the bi-articular limit is "
            f"{budget:g} − mono 1 − mono 2. White path: projected Adam from the equal split, gradients through c_omp, Q and "
            f"w_m, worst case as a soft minimum annealed to the minimum. Best mean w_m {m['best']:.4f} N at "
            f"({', '.join(f'{v:.3f}' for v in m['best_limits'])}) N m vs {m['conventional_1_1']:.4f} N for the conventional "
            f"arm (1, 1) and {m['paper_equal_split']:.4f} N for the paper's equal split; best worst-case w_m {w['best']:.4f} N at "
            f"({', '.join(f'{v:.3f}' for v in w['best_limits'])}) N m vs {w['conventional_1_1']:.4f} N and "
            f"{w['paper_equal_split']:.4f} N.",
            width=170,
            fontsize=9.5,
        )
        files.save_figure(fig, png)
    return out


def _draw_region(ax, arm, points, q):
    reach = float(np.sum(np.asarray(arm.lengths)))
    t = np.linspace(0, np.pi, 181)
    ax.plot(reach * np.cos(t), reach * np.sin(t), color="k", lw=0.8)
    ax.plot(points[:, 0], points[:, 1], ".", color=plot.BIARTICULAR, ms=4, label="task points")
    x0, x1, y0, y1 = DESIGN_REGION
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color=plot.BIARTICULAR, lw=1)
    for j in (0, len(points) - 1):
        plot.draw_arm(ax, joint_positions(arm, q[j]), color="0.4", lw=2)
    ax.set_aspect("equal")
    ax.set_xlim(-reach * 1.05, reach * 1.05)
    ax.set_ylim(-0.2, reach * 1.05)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Task region (elbow up), arm reach 2 m")
    ax.legend(loc="lower right", fontsize=8.5)


def _draw_simplex(fig, ax, splits, vals, budget, r, res, lattice_best, kind):
    img = np.full((r + 1, r + 1), np.nan)
    idx = np.rint(splits[:, :2] / budget * r).astype(int)
    img[idx[:, 1], idx[:, 0]] = vals
    h = budget / r / 2
    im = plot.heatmap(
        ax, img, (-h, budget + h, -h, budget + h), vmin=np.nanmin(vals[vals > 0]) if np.any(vals > 0) else None
    )
    fig.colorbar(im, ax=ax, shrink=0.85, label=f"{kind} w_m over the region [N]")
    path = np.asarray(res.trace_limits)
    ax.plot(path[:, 0], path[:, 1], "-", color="w", lw=1.2)
    ax.plot(*np.asarray(res.limits)[:2], "*", color="#E69F00", ms=15, mec="k", label="gradient design")
    ax.plot(*lattice_best[:2], "x", color="r", ms=9, mew=2, label="lattice best")
    ax.plot(budget / 3, budget / 3, "o", color="w", mec="k", ms=7, label="paper: equal split")
    ax.plot(budget / 2, budget / 2, "s", color=plot.CONVENTIONAL, mec="k", ms=7, label="conventional (no bi)")
    ax.set_xlabel("mono-articular 1 limit [N m]")
    ax.set_ylabel("mono-articular 2 limit [N m]")
    ax.set_title(f"{kind.capitalize()} w_m: best {float(res.objective):.4f} N")
    ax.legend(loc="upper right", fontsize=8)
