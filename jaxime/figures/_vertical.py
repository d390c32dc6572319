"""A 2-link arm in a vertical plane pushing on a fixed object: the force left after holding itself up."""

import numpy as np

from ..planar import PlanarArm
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import evaluate
from ._cases import as_cases, budget_text, paper_cases

#: Region colours of the ratio panel.
ONLY_BI, ONLY_CONV = "#6a3d9a", "#33a02c"


def vertical_plane_figure(path, arm=None, cases=None, n=240):
    """The force available in every direction about zero force for an arm in a vertical plane.

    The end point pushes on a fixed object (``inv_mass = 0``, the held end point) while the
    actuators also hold the arm up. The margin, :attr:`~jaxime.Polytope.zero_margin`, depends on
    ``q1`` through gravity, so the two elbow branches differ at a point (the branch ``q2 < 0`` is
    the mirror image ``x -> -x`` of ``q2 > 0`` for vertical gravity). Shown: the branch
    ``q2 > 0`` and the better branch at each point.

    Args:
      path: the PNG path; the numbers go to the same name with ``.npz``.
      arm: a 2-link arm with gravity (default: the simulation arm with ``gravity = (0, -9.81)``).
      cases: as :func:`~jaxime.figures.joint_space_figure` (default
        :func:`~jaxime.figures.paper_cases` with a 12 N m budget: with the paper's 2 N m the arm
        holds itself only in a thin band about the vertical). The first is read as the
        conventional arm, the second as the bi-articular one.
      n: grid cells per axis (even).

    Returns:
      Per map (``q2_pos``, ``best_branch``) and case the fraction of the reachable area where the
      arm holds itself and the largest margin [N], with ratio statistics where both hold; and the
      largest mismatch of the mirror symmetry between the branches.
    """
    import matplotlib.colors as mcolors
    from matplotlib.patches import Patch

    note = "Simulation arm (Table I) with gravity (0, −9.81) m/s²" if arm is None else grids.arm_text(arm)
    arm = PlanarArm.paper_simulation(gravity=(0.0, -9.81)) if arm is None else arm
    cases = as_cases(cases, paper_cases(6.0))
    g = grids.workspace_grid(arm, n)
    x, extent, ok = g.x, tuple(g.extent), g.reachable
    raw = {c.key: np.where(ok, evaluate(arm, c.actuation, g.q, 0.0).polytope.zero_margin, np.nan) for c in cases}
    mirror = max(float(np.nanmax(np.abs(v[1] - v[0][:, ::-1])) / np.nanmax(v)) for v in raw.values())
    maps = {
        "q2_pos": {k: v[0] for k, v in raw.items()},
        "best_branch": {k: np.fmax(v[0], v[1]) for k, v in raw.items()},
    }
    out = {"mirror_symmetry_rel_diff": mirror}
    arrays = {"x": x, "y": x, "reachable": ok}
    first, second = (c.key for c in cases)
    for tag, vals in maps.items():
        conv, bi = vals[first], vals[second]
        both = ok & (conv > 0) & (bi > 0)
        out[tag] = {
            "conventional_holds_fraction": float(np.mean(conv[ok] > 0)),
            "biarticular_holds_fraction": float(np.mean(bi[ok] > 0)),
            "only_biarticular_fraction": float(np.mean((bi[ok] > 0) & (conv[ok] == 0))),
            "conventional_max_N": float(np.nanmax(conv)),
            "biarticular_max_N": float(np.nanmax(bi)),
            "ratio_where_both_hold": grids.ratio_stats(np.where(both, bi / np.where(both, conv, 1), np.nan)),
        }
        arrays.update({f"conventional_{tag}": conv, f"biarticular_{tag}": bi})

    png, npz = grids.npz_path(path)
    clear = (0, 0, 0, 0)
    with plot.style():
        fig = plot.figure(12, 9.6)
        main, foot = fig.subfigures(2, 1, height_ratios=[7.6, 1.6])
        axes = main.subplots(2, 3, sharex=True, sharey=True)
        top = max(np.nanmax(v) for v in raw.values())
        for row, (tag, label) in enumerate((("q2_pos", "branch q2 > 0"), ("best_branch", "better branch"))):
            vals = maps[tag]
            conv, bi = vals[first], vals[second]
            for col, c in enumerate(cases):
                v, ax = vals[c.key], axes[row, col]
                plot.heatmap(
                    ax,
                    np.where(ok & (v == 0), 1.0, np.nan),
                    extent,
                    cmap=mcolors.ListedColormap([plot.NO_VALUE]).with_extremes(bad=clear),
                )
                im = plot.heatmap(ax, np.where(v > 0, v, np.nan), extent, vmin=0, vmax=top, bad=clear)
                ax.set_title(f"{c.label}, {label}", fontsize=10.5)
            main.colorbar(im, ax=axes[row, :2], shrink=0.9, label="force in every direction about 0 [N]", pad=0.02)
            both = (conv > 0) & (bi > 0)
            ratio = np.where(both, bi / np.where(both, conv, 1), np.nan)
            ax = axes[row, 2]
            cats = np.select(
                [ok & (conv == 0) & (bi > 0), ok & (conv > 0) & (bi == 0), ok & (conv == 0) & (bi == 0)],
                [0.0, 1.0, 2.0],
                np.nan,
            )
            plot.heatmap(
                ax,
                cats,
                extent,
                cmap=mcolors.ListedColormap([ONLY_BI, ONLY_CONV, plot.NO_VALUE]).with_extremes(bad=clear),
                vmin=-0.5,
                vmax=2.5,
            )
            grids.ratio_panel(
                main, ax, np.clip(ratio, 1 / 8, 8), extent, mcolors.LogNorm(1 / 8, 8), label="ratio bi / conv"
            )
            grids.contour_one(ax, ratio, x, x)
            ax.set_title(f"ratio bi-articular / conventional, {label}", fontsize=10.5)
        for ax in axes.flat:
            grids.workspace_outline(ax, arm)
            ax.annotate(
                "", xy=(-1.75, 1.25), xytext=(-1.75, 1.95), arrowprops={"arrowstyle": "-|>", "color": "k", "lw": 1.5}
            )
            ax.text(-1.65, 1.6, "g", fontsize=12, fontstyle="italic", va="center")
        for ax in axes[-1]:
            ax.set_xlabel("x [m]")
        for ax in axes[:, 0]:
            ax.set_ylabel("y [m]")
        handles = [Patch(color=plot.NO_VALUE, label="cannot hold itself without pushing (0 N)"),
                   Patch(color=ONLY_BI, label="only the bi-articular arm holds itself"),
                   Patch(color=ONLY_CONV, label="only the conventional arm holds itself")]  # fmt: skip
        foot.legend(handles=handles, loc="outside upper center", ncols=3, frameon=False)
        fig.suptitle(
            "Arm in a vertical plane pushing on a fixed object: force available in every direction", fontweight="bold"
        )
        p, bb = out["q2_pos"], out["best_branch"]
        grids.caption(
            foot,
            f"{note}, at rest, end point against a fixed object (no end-point acceleration); torque budget "
            f"{budget_text(cases)} for each arm ({cases[0].label}, {cases[1].label}). Shown: the distance from zero force to the "
            "boundary of the force polygon, the force the arm can push in every direction while its actuators also carry "
            "its weight; grey (0) where zero force is out of reach. It depends on q1 through gravity, so the map is not a "
            "ring and the elbow branches differ (q2 < 0 is the mirror image of q2 > 0: largest mismatch "
            f"{mirror:.0e}). Area where the arm holds itself, branch q2 > 0: conventional {100 * p['conventional_holds_fraction']:.0f}%, "
            f"bi-articular {100 * p['biarticular_holds_fraction']:.0f}%; better branch: {100 * bb['conventional_holds_fraction']:.0f}% and "
            f"{100 * bb['biarticular_holds_fraction']:.0f}%. Median ratio where both hold: {bb['ratio_where_both_hold']['median']:.2f} "
            "(colour clipped at 1/8 and 8).",
            width=140,
        )
        files.save_arrays(npz, **arrays)
        files.save_figure(fig, png)
    return out
