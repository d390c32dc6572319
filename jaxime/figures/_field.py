"""Force ellipses and exact polygons drawn where they act, across a 2-link arm's workspace."""

import numpy as np

from ..planar import PAPER_INV_MASS, PlanarArm, joint_positions
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import evaluate
from ._cases import as_cases, paper_cases


def _nice(x):
    """The largest 1, 2 or 5 times a power of ten not above ``x``."""
    e = 10 ** np.floor(np.log10(x))
    return max(m * e for m in (1, 2, 5) if m * e <= x)


def ellipse_field_figure(
    path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, xs=(-1.0, -0.5, 0.0, 0.5, 1.0), ys=(0.5, 1.0, 1.5)
):
    """Force ellipses (extended IME) and exact polygons drawn at a grid of workspace points.

    Args:
      path: the PNG path; the numbers go to the same name with ``.npz``.
      arm, cases, inv_mass: as :func:`~jaxime.figures.joint_space_figure`.
      xs, ys: the points' coordinates [m] (branch ``q2 > 0``); every point must be reachable.

    Returns:
      Per case, the mean of ``w_m / inradius`` over the points (how much of the guaranteed force
      the ellipse's short axis captures) and the smallest ``inradius - w_m`` (>= 0: the ellipse
      lies inside the polygon).
    """
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = as_cases(cases, paper_cases())
    pts = np.array([(x, y) for y in ys for x in xs], float)
    q, ok = grids.reach_point(arm, pts, 1)
    if not bool(np.all(ok)):
        raise ValueError(f"xs, ys: every point must be reachable, got {pts[~ok].tolist()}")
    res = {c.key: evaluate(arm, c.actuation, q, inv_mass) for c in cases}
    extent = max(float(np.max(np.abs(e.polytope.vertices - e.polytope.center[:, None, :]))) for e in res.values())
    spacing = min(np.min(np.diff(np.sort(xs))), np.min(np.diff(np.sort(ys))))
    scale = 0.46 * spacing / extent  # [m/N]
    out = {"force_scale_m_per_N": float(scale), "inv_mass": float(inv_mass)}
    arrays = {"points": pts, "q": np.asarray(q)}
    for c in cases:
        ime, poly = res[c.key].force, res[c.key].polytope
        wm, rin = np.asarray(ime.w_m, float), np.asarray(poly.inradius, float)
        _, v = np.linalg.eigh(np.asarray(ime.shape_matrix, float))
        major = np.arctan2(v[..., 1, 1], v[..., 0, 1])  # direction of the long axis, mod pi
        out[c.key] = {"w_m_over_inradius_mean": float(np.mean(wm / rin)), "min_inradius_minus_w_m": float(np.min(rin - wm)),
                      "w_r_mean": float(np.mean(ime.w_r)), "long_axis_deg": np.degrees(major).tolist()}  # fmt: skip
        arrays.update(
            {f"{c.key}_shape": ime.shape_matrix, f"{c.key}_center": ime.center, f"{c.key}_vertices": poly.vertices}
        )

    a, b = (c.key for c in cases)
    turn = np.radians(np.subtract(out[b]["long_axis_deg"], out[a]["long_axis_deg"]))
    out["long_axis_difference_deg_mean"] = float(np.degrees(np.mean(np.abs(np.arctan(np.tan(turn))))))
    png, npz = grids.npz_path(path)
    bar = float(_nice(0.5 * spacing / scale))
    with plot.style():
        fig = plot.figure(12, 6.2)
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
        mid = len(pts) // 2
        for ax, c in zip(axes, cases, strict=False):
            ime, poly = res[c.key].force, res[c.key].polytope
            plot.draw_arm(
                ax,
                np.asarray(joint_positions(arm, q[mid])),
                color="0.6",
                lw=2,
                label=f"arm at ({pts[mid, 0]:g}, {pts[mid, 1]:g}) m",
            )
            for i, p in enumerate(pts):
                plot.draw_polygon(ax, poly.vertices[i], poly.count[i], scale=scale, at=p, fill=c.colour, color=c.colour, lw=1.0, ls="--",
                                  label="exact force polygon" if i == 0 else None)  # fmt: skip
                plot.draw_ellipse(ax, ime.center[i], ime.shape_matrix[i], scale=scale, at=p, color=c.colour, lw=2.0,
                                  label="extended IME (ellipse)" if i == 0 else None)  # fmt: skip
                ax.plot(*p, "k.", ms=3)
            x0, y0 = min(xs) - 0.35 * spacing, max(ys) + 0.55 * spacing
            ax.plot([x0, x0 + bar * scale], [y0, y0], "k-", lw=3)
            ax.text(x0 + bar * scale / 2, y0 + 0.04, f"{bar:g} N", ha="center", va="bottom")
            grids.workspace_outline(ax, arm)
            ax.set_aspect("equal")
            ax.set_title(c.label)
            ax.set_xlabel("x [m]")
            ax.legend(loc="lower right")
        axes[0].set_ylabel("y [m]")
        axes[0].set_xlim(min(xs) - 0.6 * spacing, max(xs) + 0.6 * spacing)
        axes[0].set_ylim(-0.15, max(ys) + 0.8 * spacing)
        fig.suptitle(
            f"Force ellipses and exact force polygons across the workspace, load Mp = {1 / inv_mass:g} kg",
            fontweight="bold",
        )
        grids.caption(
            fig,
            f"Each ellipse and polygon is drawn about the end point that produces it (branch q2 > 0), in force units scaled by "
            f"{scale:.3g} m/N (bar: {bar:g} N), the same in both panels. The scalar maps give each set's size; this shows its "
            "shape and direction, which turn with posture: the long axes of the two arms' ellipses differ by "
            f"{out['long_axis_difference_deg_mean']:.0f}° on average (mean w_r: {a} {out[a]['w_r_mean']:.2f}, "
            f"{b} {out[b]['w_r_mean']:.2f}). The ellipse lies inside the polygon at every point (w_m / inradius, "
            f"mean: {a} {out[a]['w_m_over_inradius_mean']:.2f}, {b} {out[b]['w_m_over_inradius_mean']:.2f}).",
            width=140,
        )
        files.save_arrays(npz, inv_mass=inv_mass, scale=scale, **arrays)
        files.save_figure(fig, png)
    return out
