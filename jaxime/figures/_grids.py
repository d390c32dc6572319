"""Grids the study figures share: cell centres, the workspace by inverse kinematics, ratio panels.

Grids sample cell centres (an even number of cells over ``[-pi, pi]``), so no sample
sits exactly on a singular posture; the library returns the exact limits there anyway.
"""

import os
import textwrap

import jax.numpy as jnp
import numpy as np

from ..core.internal import pytree_dataclass
from ..planar import posture_at_target, workspace_radii
from . import _plot as plot

#: The paper's simulation arm, as the captions name it.
SIMULATION_ARM = "Paper's simulation arm (Table I: two 1 m thin rods of 1.0 and 0.5 kg, horizontal plane)"


def cell_centres(lo, hi, n):
    """The centres of ``n`` (even) equal cells over ``[lo, hi]``."""
    if n < 2 or n % 2:
        raise ValueError(
            f"n: expected an even number of grid cells (>= 2), got {n}; an even count keeps samples off q = 0"
        )
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


def reach_point(arm, pts, elbow):
    """The 2-link posture at ``pts`` ``(..., 2)`` on one elbow branch, and whether it reaches."""
    dtype = arm.lengths.dtype
    q, gap = posture_at_target(arm, jnp.zeros(np.shape(pts)[:-1] + (0,), dtype), jnp.asarray(pts, dtype), elbow)
    return q, np.asarray(gap) == 0


@pytree_dataclass
class WorkspaceGrid:
    """A square grid over a 2-link arm's workspace, with both elbow branches' postures.

    Attributes:
      x: ``(n,)`` cell centres [m], the same along y.
      extent: ``(4,)`` ``(x0, x1, y0, y1)`` of the square [m].
      q: ``(2, n, n, 2)`` postures [rad], branch ``q2 > 0`` first, ``[branch, row = y, col = x]``.
      reachable: ``(n, n)`` bool.
    """

    x: np.ndarray
    extent: np.ndarray
    q: np.ndarray
    reachable: np.ndarray


def workspace_grid(arm, n):
    """:class:`WorkspaceGrid` of ``n x n`` cells over a square 4 % larger than the arm's reach."""
    reach = float(np.sum(np.asarray(arm.lengths, float))) * 1.04
    x = cell_centres(-reach, reach, n)
    pts = np.stack(np.meshgrid(x, x, indexing="xy"), -1)
    (q_up, ok), (q_down, _) = (reach_point(arm, pts, e) for e in (1, -1))
    return WorkspaceGrid(
        x, np.array([-reach, reach, -reach, reach]), np.stack([np.asarray(q_up), np.asarray(q_down)]), ok
    )


def workspace_outline(ax, arm):
    """The workspace's boundary circles (radii from :func:`~jaxime.planar.workspace_radii`) and the shoulder."""
    r_min, r_max = (float(r) for r in workspace_radii(arm))
    t = np.linspace(0, 2 * np.pi, 361)
    for r in {r_max, r_min} - {0.0}:
        ax.plot(r * np.cos(t), r * np.sin(t), color="k", lw=0.8)
    ax.plot(0, 0, "ks", ms=5)


def arm_text(arm):
    """``'2-link arm (links 1, 1 m, 1, 0.5 kg, horizontal plane)'``."""
    l, m = (np.asarray(a, float) for a in (arm.lengths, arm.masses))
    g = np.asarray(arm.gravity, float)
    plane = "horizontal plane" if not np.any(g) else f"gravity ({g[0]:g}, {g[1]:g}) m/s²"
    return f"{arm.n_links}-link arm (links {', '.join(f'{v:g}' for v in l)} m, {', '.join(f'{v:g}' for v in m)} kg, {plane})"


def npz_path(path):
    """``(png, npz)``: the figure's path and the path of its numbers."""
    stem, _ = os.path.splitext(path)
    return stem + ".png", stem + ".npz"


def caption(fig, text, width=150, fontsize=10):
    """A caption under the figure, wrapped at ``width`` characters."""
    fig.supxlabel("\n".join(textwrap.wrap(text, width)), fontsize=fontsize, ha="center", x=0.5)


def ratio_stats(ratio):
    """``mean, median, min, max`` of the finite ratios, and the fraction above 1."""
    r = ratio[np.isfinite(ratio)]
    return {
        "mean": float(np.mean(r)),
        "median": float(np.median(r)),
        "min": float(np.min(r)),
        "max": float(np.max(r)),
        "fraction_bi_better": float(np.mean(r > 1)),
    }


def ratio_sentence(stats, name):
    """Where the bi-articular arm is larger, in words."""
    if stats["fraction_bi_better"] == 1.0:
        return f"the bi-articular arm has the larger {name} everywhere"
    if stats["fraction_bi_better"] == 0.0:
        return f"the conventional arm has the larger {name} everywhere"
    return (
        f"the bi-articular arm has the larger {name} on {100 * stats['fraction_bi_better']:.0f}% (black line: ratio 1)"
    )


def ratio_panel(fig, ax, ratio, extent, norm=None, label="ratio bi-articular / conventional"):
    """A diverging log-colour map of ``ratio`` with round ticks; NaN is transparent."""
    norm = plot.ratio_norm(ratio) if norm is None else norm
    im = plot.heatmap(ax, ratio, extent, cmap="coolwarm", norm=norm, bad=(0, 0, 0, 0))
    cb = fig.colorbar(im, ax=ax, shrink=0.9)
    ticks = plot.ratio_ticks(norm)
    cb.set_ticks(ticks, labels=[f"{t:.3g}" for t in ticks])
    cb.minorticks_off()
    cb.set_label(label + " [–]")
    return im


def contour_one(ax, ratio, x, y):
    """The line ``ratio = 1``, where it crosses the map."""
    r = np.where(np.isfinite(ratio), ratio, np.nan)
    if np.nanmin(r) < 1 < np.nanmax(r):
        ax.contour(x, y, r, levels=[1.0], colors="k", linewidths=1.0)
