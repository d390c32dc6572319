"""Plotting helpers shared by the figures: one style, ellipses, polygons, arms, heat maps.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot), so
drawing changes no global state and needs no display. Matplotlib is imported on
first use, so that importing jaxime stays light.
"""

import numpy as np

#: Case colours (colour-blind safe): conventional blue, bi-articular vermillion.
CONVENTIONAL = "#0072B2"
BIARTICULAR = "#D55E00"
#: Unreachable points are left white; "no value" regions inside the workspace are grey.
NO_VALUE = "#c8c8c8"

STYLE = {
    "font.size": 11,
    "axes.titlesize": 11,
    "axes.labelsize": 11,
    "xtick.labelsize": 10,
    "ytick.labelsize": 10,
    "legend.fontsize": 9.5,
    "legend.framealpha": 0.9,
    "figure.titlesize": 13,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "image.interpolation": "nearest",
    "savefig.dpi": 110,
}


def style():
    """A context in which figures get the shared style (``with style(): ...``)."""
    import matplotlib

    return matplotlib.rc_context(STYLE)


def figure(width, height):
    """A new figure of ``width`` x ``height`` inches with constrained layout."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height), layout="constrained")


def ellipse_points(center, shape, n=181):
    """Boundary ``center + shape^(1/2) u``, ``|u| = 1``, of a 2-D ellipse, ``(n, 2)``.

    Args:
      center: ``(2,)``.
      shape: ``(2, 2)`` symmetric positive semi-definite (:attr:`~jaxime.ExtendedIME.shape_matrix`).
    """
    shape = np.asarray(shape, float)
    w, v = np.linalg.eigh(0.5 * (shape + shape.T))
    root = v * np.sqrt(np.clip(w, 0, None))
    t = np.linspace(0, 2 * np.pi, n)
    return np.asarray(center, float) + np.stack([np.cos(t), np.sin(t)], 1) @ root.T


def draw_ellipse(ax, center, shape, scale=1.0, at=(0.0, 0.0), **kwargs):
    """Draws the ellipse ``at + scale * (center + shape^(1/2) u)`` (``scale`` maps its units to the axes')."""
    p = np.asarray(at, float) + scale * ellipse_points(center, shape)
    return ax.plot(p[:, 0], p[:, 1], **kwargs)[0]


def polygon_points(vertices, count=None):
    """The closed vertex loop ``(count + 1, 2)`` of a :class:`~jaxime.Polytope` (one posture)."""
    v = np.asarray(vertices, float)
    v = v[: int(count)] if count is not None else v
    return np.concatenate([v, v[:1]])


def draw_polygon(ax, vertices, count=None, scale=1.0, at=(0.0, 0.0), fill=None, **kwargs):
    """Draws a polygon's outline (and, with ``fill`` a colour, its interior)."""
    p = np.asarray(at, float) + scale * polygon_points(vertices, count)
    if fill is not None:
        ax.fill(p[:, 0], p[:, 1], color=fill, lw=0, alpha=kwargs.pop("fill_alpha", 0.15))
    return ax.plot(p[:, 0], p[:, 1], **kwargs)[0]


def draw_arm(ax, points, color="0.35", lw=2.5, label=None):
    """Draws an arm from its joint positions ``(N + 1, 2)`` (:func:`~jaxime.planar.joint_positions`)."""
    p = np.asarray(points, float)
    line = ax.plot(p[:, 0], p[:, 1], "-", color=color, lw=lw, solid_capstyle="round", label=label, zorder=3)[0]
    ax.plot(p[1:-1, 0], p[1:-1, 1], "o", ms=5, mfc="white", mec=color, mew=1.5, zorder=4)
    ax.plot(p[0, 0], p[0, 1], "s", ms=7, color=color, zorder=4)
    return line


def ratio_norm(ratio, floor=1.05):
    """A log colour norm centred at 1, symmetric in ``log(ratio)``, for a diverging map."""
    from matplotlib import colors as mcolors

    r = np.asarray(ratio, float)
    r = r[np.isfinite(r) & (r > 0)]
    top = float(np.exp(np.max(np.abs(np.log(r))))) if r.size else floor
    top = max(top, floor)
    return mcolors.LogNorm(vmin=1 / top, vmax=top)


def ratio_ticks(norm, per_side=3):
    """Round colour-bar ticks for :func:`ratio_norm`: 1 and up to ``per_side`` on each side, evenly in log."""
    up = np.array([1.02, 1.05, 1.1, 1.2, 1.5, 2, 3, 4, 5, 8, 10, 20, 50, 100, 200, 500, 1000])
    ticks = [1.0]
    for sign, end in ((1, norm.vmax), (-1, 1 / norm.vmin)):
        cands = up[up <= end * 1.0001]
        if cands.size == 0:
            continue
        span = np.log(end)
        kept = []
        for target in span * np.arange(1, per_side + 1) / per_side:
            c = float(cands[np.argmin(np.abs(np.log(cands) - target))])
            if all(abs(np.log(c) - np.log(k)) > 0.2 * span for k in [1.0, *kept]):
                kept.append(c)
        ticks += [k**sign for k in kept]
    return sorted(set(ticks))


def heatmap(ax, values, extent, cmap="viridis", norm=None, vmin=None, vmax=None, bad="white"):
    """``imshow`` of ``values[row = y, col = x]`` over ``extent = (x0, x1, y0, y1)``; NaN is drawn ``bad``."""
    import matplotlib

    cm = matplotlib.colormaps[cmap].with_extremes(bad=bad) if isinstance(cmap, str) else cmap
    return ax.imshow(
        np.ma.masked_invalid(values),
        origin="lower",
        extent=extent,
        cmap=cm,
        norm=norm,
        vmin=vmin,
        vmax=vmax,
        aspect="equal",
    )


def pi_ticks(axis, lo=-np.pi, hi=np.pi):
    """Ticks at multiples of pi/2 labelled as such."""
    k = np.arange(np.ceil(lo / (np.pi / 2) - 1e-9), np.floor(hi / (np.pi / 2) + 1e-9) + 1)
    names = {-4: "−2π", -3: "−3π/2", -2: "−π", -1: "−π/2", 0: "0", 1: "π/2", 2: "π", 3: "3π/2", 4: "2π"}
    axis.set_ticks(k * np.pi / 2, [names.get(int(i), f"{int(i)}π/2") for i in k])
