"""Figures of the simulated forces against the theory (the paper's Fig. 5 and Figs. 12-14)."""

import os

import numpy as np

import jax.numpy as jnp

from . import _plot
from ..core import Actuation
from ..planar import PlanarArm, extended_ime
from ..sim._verify import FIG5_POSTURE

FIG5_LOAD = 0.5
_TITLES = {
    "conventional 1/1": "conventional arm: A = I, limits 1, 1 N m",
    "bi-articular 2/3/2/3/2/3": "bi-articular arm: A = [[1, 0, 1], [0, 1, 1]], limits 2/3 N m each",
}


def _limits(axes, points, pad=0.12):
    p = np.concatenate([np.asarray(x, float).reshape(-1, 2) for x in points])
    lo, hi = p.min(0), p.max(0)
    c, r = (lo + hi) / 2, (1 + pad) * np.max(hi - lo) / 2
    for ax in axes:
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_aspect("equal")


def _force_axes(ax):
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.axvline(0, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("$F_x$ [N]")
    ax.set_ylabel("$F_y$ [N]")
    ax.grid(alpha=0.25)


def _legends(fig, axes, ratio):
    """Force panels above, each panel's legend in its own box below (so none covers the data)."""
    grid = fig.add_gridspec(2, len(axes), height_ratios=[1, ratio])
    for i, ax in enumerate(axes):
        ax.set_subplotspec(grid[0, i])
        box = fig.add_subplot(grid[1, i])
        box.axis("off")
        box.legend(*ax.get_legend_handles_labels(), loc="upper center", fontsize=8.5, frameon=False)


def _fmt_q(q):
    return "(" + ", ".join(f"{v:.3f}" for v in q) + ") rad"


def load_forces_figure(result, path):
    """Fig. 5: forces on a 0.5 kg load, exact polygon, extended IME and the MJX forces, both arms.

    Args:
      result: :func:`~jaxime.verify_load`'s output.
      path: PNG path (written atomically).
    """
    data = result["figure"]
    arm = PlanarArm.paper_simulation()
    q = jnp.asarray(FIG5_POSTURE)
    conv = [
        ("conventional IME ignoring the bi-articular actuator (A = I, limits 2/3 N m)", Actuation.conventional((2 / 3, 2 / 3)), "-"),
        ("conventional IME with the bi-articular torque on each joint (A = I, limits 4/3 N m)", Actuation.conventional((4 / 3, 4 / 3)), "--"),
    ]
    with _plot.style():
        fig = _plot.figure(12.5, 8.2)
        axes = fig.subplots(1, 2)
        allpts = []
        for ax, (name, d), colour in zip(axes, data.items(), (_plot.CONVENTIONAL, _plot.BIARTICULAR)):
            verts, count = d["polygon"]
            _plot.draw_polygon(ax, verts, count, fill=colour, color=colour, lw=2, label="exact force polygon (theory)")
            center, shape = d["ellipse"]
            label = "IME" if "conventional" in name else "extended IME"
            _plot.draw_ellipse(ax, center, shape, color=colour, lw=1.8, ls=(0, (4, 2)), label=label + " (theory)")
            f, kind = d["force"], d["kind"]
            ax.plot(*f[kind == 0].T, "o", ms=7, mfc="none", mec="k", mew=1.3, label="MJX: commands at the bounds' corners (vertices)")
            ax.plot(*f[kind == 1].T, ".", ms=6, color="k", label="MJX: commands along the edges")
            ax.plot(*f[kind == 2].T, "x", ms=5, color="0.25", mew=1.0, label="MJX: commands on the torque ellipse")
            allpts += [verts, _plot.ellipse_points(center, shape)]
            if "bi-articular" in name:
                for text, act, ls in conv:
                    ime = extended_ime(arm, act, q, inv_mass=1 / FIG5_LOAD)
                    _plot.draw_ellipse(ax, ime.center, ime.shape_matrix, color="0.35", lw=1.0, ls=ls, label=text)
                    allpts.append(_plot.ellipse_points(ime.center, ime.shape_matrix))
            _force_axes(ax)
            ax.set_title(_TITLES.get(name, name))
        _limits(axes, allpts)
        _legends(fig, axes, 0.3)
        err = result["max_rel_error"]
        fig.suptitle(
            f"Section III: forces the arm applies to a {FIG5_LOAD} kg load on its end point, horizontal plane, at rest, "
            f"q = (π/6, 2π/3) rad\nMJX forces (markers) against the theory (lines): largest relative error {err:.1e} over all cases"
        )
        _plot.save_figure(fig, path)
    return path


def sensor_forces_figures(result, folder):
    """Figs. 12-14: per posture, the three actuator sets' polygons, MFEs and sensor readings.

    Args:
      result: :func:`~jaxime.check_sensor`'s (or :func:`~jaxime.verify_sensor`'s) output.
      folder: where ``sensor_<posture>.png`` files go (written atomically).

    Returns:
      The paths written.
    """
    cases = result["cases"]
    actuations = list(dict.fromkeys(a for a, _ in cases))
    postures = list(dict.fromkeys(p for _, p in cases))
    colours = (_plot.CONVENTIONAL, _plot.BIARTICULAR, "#009E73")
    paths = []
    with _plot.style():
        for pname in postures:
            fig = _plot.figure(14, 6.6)
            axes = fig.subplots(1, len(actuations))
            allpts = []
            for ax, aname, colour in zip(np.atleast_1d(axes), actuations, colours):
                d = cases[(aname, pname)]
                verts, count = d["polygon"]
                center, shape = d["ellipse"]
                _plot.draw_polygon(ax, verts, count, fill=colour, color=colour, lw=2, label="exact force polygon (theory)")
                label = "IME (MFE)" if "conventional" in aname else "extended IME (MFE)"
                _plot.draw_ellipse(ax, center, shape, color=colour, lw=1.6, ls=":", label=label)
                ax.plot(*d["force"].T, "+", ms=9, mew=1.4, color="k", label="MJX sensor readings (overlapping at the vertices)")
                _force_axes(ax)
                ax.set_title(f"{aname} N m\nlargest error {d['rel_error'].max():.1e} (relative)")
                allpts += [verts, _plot.ellipse_points(center, shape)]
            _limits(np.atleast_1d(axes), allpts)
            _legends(fig, np.atleast_1d(axes), 0.2)
            q = next(r["q"] for r in result["rows"] if r["posture"] == pname)
            fig.suptitle(
                f"Section IV, {pname}: forces at a sensor holding the end point of the experimental arm, q = {_fmt_q(q)}\n"
                f"each command maximises the force in one of {len(d['force'])} directions, so every reading lands on a polygon vertex"
            )
            slug = pname.split(" (")[0].lower().replace(". ", "").replace(" ", "_")
            path = os.path.join(folder, f"sensor_{slug}.png")
            _plot.save_figure(fig, path)
            paths.append(path)
    return paths
