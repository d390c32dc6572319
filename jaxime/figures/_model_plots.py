"""Drawings of MuJoCo models' indices: joint-space heat maps, and per posture the arm and its force polygon."""

import numpy as np

from . import _files as files
from . import _plot
from ._mujoco import chain_points, polygon


def _get(grid, name):
    """A field of an :class:`~jaxime.figures.IndexGrid`, or the entry of a mapping with the same names."""
    return grid[name] if isinstance(grid, dict) else getattr(grid, name)


_LABELS = {"w_m": "w_m (shortest semi-axis)", "w_v": "w_v (product of semi-axes)", "w_r": "w_r (isotropy)"}


def draw_map(fig, ax, grid, index, units, marks=None):
    """A heat map of ``index`` over the grid's two joints on ``ax``, with its colour bar and marked postures."""
    values = np.asarray(_get(grid, index), float)
    xs, ys = _get(grid, "x"), _get(grid, "y")
    dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    extent = (xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy)
    im = _plot.heatmap(
        ax, values, extent, cmap="viridis", vmin=0 if index == "w_r" else None, vmax=1 if index == "w_r" else None
    )
    ax.set_aspect("auto")
    label = _LABELS[index] + (f" [{units}]" if units else "")
    fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    _joint_axes(ax, grid)
    _marks(ax, marks)
    return im


def _joint_axes(ax, grid):
    names = _get(grid, "names")
    ax.set_xlabel(f"{names[0]} [rad]")
    ax.set_ylabel(f"{names[1]} [rad]")
    for axis, v in ((ax.xaxis, _get(grid, "x")), (ax.yaxis, _get(grid, "y"))):
        if np.isclose(v[0], -np.pi) and np.isclose(v[-1], np.pi):
            _plot.pi_ticks(axis)


def _marks(ax, marks):
    for k, (x, y) in enumerate(marks or []):
        ax.plot(x, y, "o", ms=7, mfc="white", mec="k", mew=1.2)
        ax.annotate(
            "abcdefgh"[k],
            (x, y),
            xytext=(7, 5),
            textcoords="offset points",
            fontsize=10,
            weight="bold",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )


def heatmap_figure(path, grid, index, title="", units="N"):
    """Writes a heat map of one index of an :class:`~jaxime.figures.IndexGrid` with a labelled colour bar.

    Args:
      path: the PNG path (written atomically).
      grid: an :class:`~jaxime.figures.IndexGrid` (:func:`~jaxime.figures.index_grid`), or a mapping
        with its field names (``x``, ``y``, ``names`` and the index).
      index: ``"w_m"``, ``"w_v"`` or ``"w_r"``.
      title: the plot's title; units: the index's units (``""`` for none).
    """
    with _plot.style():
        fig = _plot.figure(5.6, 4.4)
        ax = fig.add_subplot()
        draw_map(fig, ax, grid, index, units)
        ax.set_title(title)
        files.save_figure(fig, path)


def axis_label(row, name):
    """``task x (world -y)`` where the task axis is (nearly) a world axis."""
    row = np.asarray(row, float)
    k = int(np.argmax(np.abs(row)))
    if abs(row[k]) > 0.98:
        return f"task {name} (world {'+' if row[k] > 0 else '−'}{'xyz'[k]})"
    return f"task {name}"


def polytope_panels(path, arm, qs, ime, poly, title, peers=None, extra=None, gravity=None):
    """Per posture: the arm in the task plane (top) and its exact force polygon, ellipse and centre (bottom)."""
    frame = np.asarray(arm.frame, float)
    xl, yl = axis_label(frame[0], "x"), axis_label(frame[1], "y")
    with _plot.style():
        fig = _plot.figure(3.7 * len(qs) + 0.3, 7.0)
        axs = fig.subplots(2, len(qs), squeeze=False, height_ratios=[1, 2.1])
        sketches = [chain_points(arm, q, frame) for q in qs]
        allp = np.concatenate(sketches)
        span = np.max(allp.max(0) - allp.min(0))
        for k in range(len(qs)):
            top, ax = axs[0, k], axs[1, k]
            pts = sketches[k]
            _plot.draw_arm(top, pts)
            top.plot(*pts[-1], "o", color=_plot.BIARTICULAR, ms=6, zorder=5, label="end point")
            if gravity is not None and np.linalg.norm(gravity[:2]) > 1e-9:
                gdir = np.asarray(gravity[:2]) / np.linalg.norm(gravity[:2])
                o = allp.min(0) + 0.1 * span
                top.annotate("", xy=o + 0.18 * span * gdir, xytext=o, arrowprops={"arrowstyle": "->", "color": "0.4"})
                top.text(*(o + 0.05 * span * np.array([1, 0])), "g", color="0.4", fontsize=9)
            pad = 0.08 * span
            top.set_xlim(allp[:, 0].min() - pad, allp[:, 0].max() + pad)
            top.set_ylim(allp[:, 1].min() - pad, allp[:, 1].max() + pad)
            top.set_aspect("equal")
            qtext = ", ".join(f"{x:.2g}" for x in qs[k])
            top.set_title(f"({'abcdefgh'[k]}) q = ({qtext}) rad", fontsize=10 if len(qs[k]) <= 3 else 8.5)
            top.set_xlabel("task x [m]", fontsize=9)
            top.tick_params(labelsize=8)

            v = polygon(poly, k)
            _plot.draw_polygon(
                ax, v, fill=_plot.BIARTICULAR, color=_plot.BIARTICULAR, lw=1.8, label="exact force polygon"
            )
            _plot.draw_ellipse(
                ax,
                np.asarray(ime.center[k]),
                np.asarray(ime.shape_matrix[k]),
                color="k",
                lw=1.4,
                label="extended IME (ellipse)",
            )
            ax.plot(*np.asarray(ime.center[k]), "k+", ms=9, mew=1.5, label="ellipse centre")
            ax.plot(0, 0, "x", color="0.45", ms=6, mew=1.2, label="zero force")
            if extra is not None:
                _plot.draw_polygon(
                    ax, polygon(extra["poly"], k), color=_plot.CONVENTIONAL, lw=1.3, ls="--", label=extra["label"]
                )
            if peers is not None and peers[k] is not None:
                pv = peers[k]
                ax.plot(pv[:, 0], pv[:, 1], "o", ms=5.5, mfc="none", mec="0.15", mew=1.0, label="pycapacity vertices")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{xl} force [N]")
            ax.set_ylabel(f"{yl} force [N]")
            ax.grid(alpha=0.25)
        axs[0, 0].set_ylabel("task y [m]", fontsize=9)
        handles, labels = axs[1, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=9)
        fig.suptitle(title)
        files.save_figure(fig, path)


def maps_figure(path, grid, title, marks, units="N", ratio=None):
    panels = [("w_m", units), ("w_r", "")]
    with _plot.style():
        fig = _plot.figure(5.0 * (len(panels) + (ratio is not None)) + 0.3, 4.2)
        axs = fig.subplots(1, len(panels) + (ratio is not None), squeeze=False)[0]
        for ax, (index, u) in zip(axs, panels, strict=False):
            draw_map(fig, ax, grid, index, u, marks)
        if ratio is not None:
            ax = axs[-1]
            values, label = ratio
            xs, ys = _get(grid, "x"), _get(grid, "y")
            dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
            norm = _plot.ratio_norm(values)
            im = _plot.heatmap(ax, values, (xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy), cmap="RdBu_r", norm=norm)
            ax.set_aspect("auto")
            cb = fig.colorbar(im, ax=ax, label=label, shrink=0.9)
            ticks = _plot.ratio_ticks(norm)
            cb.set_ticks(ticks, labels=[f"{t:.3g}" for t in ticks])
            cb.minorticks_off()
            _joint_axes(ax, grid)
            _marks(ax, marks)
        fig.suptitle(title)
        files.save_figure(fig, path)
