"""Index maps of a 2-link arm: over joint space, and over the Cartesian workspace (both elbow branches).

Every map is one compiled call over the whole grid (:func:`~jaxime.figures._batch.evaluate`).
"""

import jax.numpy as jnp
import numpy as np

from ..planar import PAPER_INV_MASS, PlanarArm
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import evaluate
from ._cases import INDEX_LABELS, INDEX_NAMES, as_cases, budget_text, paper_cases

KEYS = ("w_v", "w_m", "w_r", "inradius")


def _index_maps(arm, actuation, q, inv_mass):
    """``{index: (...)}`` over the batch ``q``: the ellipse's three indices and the polygon's inradius."""
    ev = evaluate(arm, actuation, q, inv_mass)
    return {"w_v": ev.force.w_v, "w_m": ev.force.w_m, "w_r": ev.force.w_r, "inradius": ev.polytope.inradius}


def joint_space_figure(path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, n=200):
    """``w_v``, ``w_m``, ``w_r`` and the polygon inradius over ``(q1, q2)`` in ``[-pi, pi]^2``.

    Args:
      path: the PNG path; the numbers go to the same name with ``.npz``.
      arm: a 2-link arm (default: the paper's simulation arm, Table I).
      cases: two :class:`~jaxime.figures.Case` (or ``{label: Actuation}``), the second divided
        by the first in the ratio column (default :func:`~jaxime.figures.paper_cases`).
      inv_mass: ``1 / Mp`` [1/kg] (default the paper's 0.5 kg load).
      n: grid cells per axis (even).

    Returns:
      The key numbers: ratio statistics per index, and the largest change of any index along
      ``q1`` and between ``q2`` and ``-q2`` (relative to its maximum).
    """
    note = grids.SIMULATION_ARM if arm is None else grids.arm_text(arm)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = as_cases(cases, paper_cases())
    t = grids.cell_centres(-np.pi, np.pi, n)
    q = jnp.asarray(np.stack(np.meshgrid(t, t, indexing="xy"), -1), arm.lengths.dtype)  # [row = q2, col = q1]
    vals = {c.key: _index_maps(arm, c.actuation, q, inv_mass) for c in cases}
    first, second = (c.key for c in cases)
    spread_q1 = max(float(np.max(np.ptp(v[k], axis=1)) / np.max(v[k])) for v in vals.values() for k in KEYS)
    odd_q2 = max(float(np.max(np.abs(v[k] - v[k][::-1])) / np.max(v[k])) for v in vals.values() for k in KEYS)
    ratios = {k: vals[second][k] / vals[first][k] for k in KEYS}
    out = {"q1_spread_rel": spread_q1, "q2_odd_part_rel": odd_q2, "inv_mass": float(inv_mass)}
    out.update({f"ratio_{k}": grids.ratio_stats(ratios[k]) for k in KEYS})

    png, npz = grids.npz_path(path)
    extent = (-np.pi, np.pi, -np.pi, np.pi)
    with plot.style():
        fig = plot.figure(12, 14.5)
        axes = fig.subplots(4, 3, sharex=True, sharey=True)
        norm = plot.ratio_norm(np.concatenate([r.ravel() for r in ratios.values()]))
        for row, k in enumerate(KEYS):
            top = max(np.max(vals[c.key][k]) for c in cases)
            for col, c in enumerate(cases):
                im = plot.heatmap(axes[row, col], vals[c.key][k], extent, vmin=0, vmax=top)
                axes[row, col].set_title(c.label, fontsize=10.5)
            fig.colorbar(im, ax=axes[row, :2], shrink=0.9, label=INDEX_LABELS[k], pad=0.02)
            grids.ratio_panel(fig, axes[row, 2], ratios[k], extent, norm)
            grids.contour_one(axes[row, 2], ratios[k], t, t)
            axes[row, 2].set_title(f"ratio of {INDEX_NAMES[k]}", fontsize=10.5)
        for ax in axes.flat:
            plot.pi_ticks(ax.xaxis)
            plot.pi_ticks(ax.yaxis)
        for ax in axes[-1]:
            ax.set_xlabel(r"$q_1$ [rad]")
        for ax in axes[:, 0]:
            ax.set_ylabel(r"$q_2$ [rad]")
        fig.suptitle(
            f"Indices over joint space, load Mp = {1 / inv_mass:g} kg: conventional vs bi-articular arm",
            fontweight="bold",
        )
        grids.caption(
            fig,
            f"{note}, at rest; torque budget {budget_text(cases)} for each arm. Every index depends on q2 only and is even in "
            f"q2, so the maps are horizontal bands (largest change along q1: {spread_q1:.1e}, largest |f(q2) − f(−q2)|: "
            f"{odd_q2:.1e} of the maximum). Indices vanish at the singular postures q2 = 0, ±π. Ratio column (one colour "
            f"scale): red where the bi-articular arm is larger, black line at ratio 1. Ratio of w_m: mean "
            f"{out['ratio_w_m']['mean']:.3f}, {out['ratio_w_m']['min']:.3f} to {out['ratio_w_m']['max']:.3f}; of the inradius: "
            f"mean {out['ratio_inradius']['mean']:.3f}; of w_v: {out['ratio_w_v']['mean']:.3f} at every posture.",
        )
        files.save_arrays(
            npz, q1=t, q2=t, inv_mass=inv_mass, **{f"{c.key}_{k}": vals[c.key][k] for c in cases for k in KEYS}
        )
        files.save_figure(fig, png)
    return out


def workspace_figure(path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, n=240):
    """``w_m`` and the polygon inradius over the Cartesian workspace, both elbow branches.

    Arguments as :func:`joint_space_figure`. Returns the ratio statistics (area-weighted over the
    reachable workspace) and the largest relative difference between the two branches.
    """
    note = grids.SIMULATION_ARM if arm is None else grids.arm_text(arm)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = as_cases(cases, paper_cases())
    g = grids.workspace_grid(arm, n)
    x, extent, ok = g.x, tuple(g.extent), g.reachable
    keys = ("w_m", "inradius")
    vals = {}
    branch = 0.0
    for c in cases:
        v = _index_maps(arm, c.actuation, g.q, inv_mass)  # (2 branches, n, n)
        for k in KEYS:
            branch = max(branch, float(np.max(np.abs(v[k][0] - v[k][1])[ok]) / np.max(v[k][0][ok])))
        vals[c.key] = {k: np.where(ok, v[k][0], np.nan) for k in keys}
    first, second = (c.key for c in cases)
    ratios = {k: vals[second][k] / vals[first][k] for k in keys}
    out = {"branch_max_rel_diff": branch, "inv_mass": float(inv_mass)}
    out.update({f"ratio_{k}": grids.ratio_stats(ratios[k]) for k in keys})

    png, npz = grids.npz_path(path)
    with plot.style():
        fig = plot.figure(12, 8.6)
        axes = fig.subplots(2, 3, sharex=True, sharey=True)
        norm = plot.ratio_norm(np.concatenate([r.ravel() for r in ratios.values()]))
        for row, k in enumerate(keys):
            top = max(np.nanmax(vals[c.key][k]) for c in cases)
            for col, c in enumerate(cases):
                im = plot.heatmap(axes[row, col], vals[c.key][k], extent, vmin=0, vmax=top)
                axes[row, col].set_title(c.label, fontsize=10.5)
            fig.colorbar(im, ax=axes[row, :2], shrink=0.9, label=INDEX_LABELS[k], pad=0.02)
            grids.ratio_panel(fig, axes[row, 2], ratios[k], extent, norm)
            grids.contour_one(axes[row, 2], ratios[k], x, x)
            axes[row, 2].set_title(f"ratio of {INDEX_NAMES[k]}", fontsize=10.5)
        for ax in axes.flat:
            grids.workspace_outline(ax, arm)
        for ax in axes[-1]:
            ax.set_xlabel("x [m]")
        for ax in axes[:, 0]:
            ax.set_ylabel("y [m]")
        fig.suptitle(f"Indices over the workspace, load Mp = {1 / inv_mass:g} kg", fontweight="bold")
        grids.caption(
            fig,
            f"{note}, at rest, shoulder at the origin (square); torque budget {budget_text(cases)} for each arm. Each point is "
            "reached by inverse kinematics; shown is the branch q2 > 0. The branch q2 < 0 gives the same values (largest "
            f"difference of any index: {branch:.1e} of its maximum), and every index depends on the distance from the "
            "shoulder only, so the maps are rings. White: out of reach. Over the reachable area the w_m ratio is "
            f"{out['ratio_w_m']['min']:.2f} to {out['ratio_w_m']['max']:.2f} (mean {out['ratio_w_m']['mean']:.3f}) and "
            f"{grids.ratio_sentence(out['ratio_w_m'], 'w_m')}; inradius ratio {out['ratio_inradius']['min']:.2f} to "
            f"{out['ratio_inradius']['max']:.2f}.",
            width=140,
        )
        files.save_arrays(
            npz,
            x=x,
            y=x,
            reachable=ok,
            inv_mass=inv_mass,
            **{f"{c.key}_{k}": vals[c.key][k] for c in cases for k in keys},
        )
        files.save_figure(fig, png)
    return out
