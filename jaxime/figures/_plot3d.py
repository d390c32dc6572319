"""Drawing 3-D force polytopes and ellipsoids on matplotlib's 3-D axes (host side, one posture).

The faces come from the polytope's own H-representation: for each facet plane, the vertices on
it, ordered around their centroid. Faces are drawn as whole polygons (edges only where facets
meet, no triangulation diagonals), shaded by a fixed light so that their orientation reads.
"""

import numpy as np

#: Light direction (from the viewer's upper left) for the face shading, unit.
LIGHT = np.array([-0.45, -0.55, 0.7]) / np.linalg.norm([-0.45, -0.55, 0.7])


def polytope_faces(vertices, normals, offsets, mask=None):
    """The facet polygons of a bounded 3-D polytope ``{x : normals @ x <= offsets}``.

    Args:
      vertices: ``(K, 3)``; mask: ``(K,)`` bool, the slots that hold a vertex (default all).
      normals: ``(H, 3)`` unit normals; offsets: ``(H,)`` (``inf``: no facet).

    Returns:
      ``(faces, face_normals)``: a list of ``(k, 3)`` vertex loops, counter-clockwise seen from
      outside, one per distinct facet with at least three vertices, and their unit normals ``(F, 3)``.
    """
    v = np.asarray(vertices, float)
    v = v[np.asarray(mask, bool)] if mask is not None else v
    n_all, o_all = np.asarray(normals, float), np.asarray(offsets, float)
    scale = float(np.max(np.abs(v))) if v.size else 1.0
    tol = 1e-7 * scale
    faces, face_normals, seen = [], [], set()
    for n, o in zip(n_all, o_all, strict=True):
        if not np.isfinite(o) or np.linalg.norm(n) == 0:
            continue
        on = np.flatnonzero(np.abs(v @ n - o) <= tol)
        if len(on) < 3 or frozenset(on) in seen:
            continue
        seen.add(frozenset(on))
        c = v[on].mean(0)
        e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.6 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(n, e1)
        loop = on[np.argsort(np.arctan2((v[on] - c) @ e2, (v[on] - c) @ e1))]
        faces.append(v[loop])
        face_normals.append(n)
    return faces, np.array(face_normals).reshape(-1, 3)


def shaded(color, face_normals, alpha, ambient=0.45):
    """RGBA face colours: ``color`` darkened by ``ambient + (1 - ambient) max(0, n . LIGHT)``."""
    from matplotlib import colors as mcolors

    rgb = np.asarray(mcolors.to_rgb(color))
    k = ambient + (1 - ambient) * np.clip(np.asarray(face_normals) @ LIGHT, 0, 1)
    out = np.concatenate([rgb[None] * k[:, None] + (1 - k[:, None]) * 0.15 * rgb[None], np.full((len(k), 1), alpha)], 1)
    return np.clip(out, 0, 1)


def draw_polytope3(ax, faces, face_normals, color, alpha=0.2, edge="0.15", lw=0.9, label=None):
    """Adds the faces as one translucent, shaded :class:`Poly3DCollection` with dark edges."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    coll = Poly3DCollection(
        faces, facecolors=shaded(color, face_normals, alpha), edgecolors=edge, linewidths=lw, label=label
    )
    ax.add_collection3d(coll)
    return coll


def draw_ellipsoid(ax, center, shape, color, alpha=0.8, n=28):
    """The ellipsoid ``center + shape^(1/2) u``, ``|u| = 1``, as a lit surface."""
    from matplotlib.colors import LightSource

    w, vec = np.linalg.eigh(0.5 * (np.asarray(shape, float) + np.asarray(shape, float).T))
    root = vec * np.sqrt(np.clip(w, 0, None))
    t, p = np.meshgrid(np.linspace(0, 2 * np.pi, 2 * n), np.linspace(0, np.pi, n))
    u = np.stack([np.cos(t) * np.sin(p), np.sin(t) * np.sin(p), np.cos(p)], -1)
    x = np.asarray(center, float) + u @ root.T
    az = np.degrees(np.arctan2(LIGHT[1], LIGHT[0]))
    alt = np.degrees(np.arcsin(LIGHT[2]))
    return ax.plot_surface(
        x[..., 0],
        x[..., 1],
        x[..., 2],
        color=color,
        alpha=alpha,
        linewidth=0,
        shade=True,
        lightsource=LightSource(az, alt),
        antialiased=True,
    )


def cube_limits(ax, points, pad=0.06):
    """Equal limits on all three axes around ``points`` ``(..., 3)``, and a cubic box."""
    p = np.asarray(points, float).reshape(-1, 3)
    lo, hi = p.min(0), p.max(0)
    mid, half = 0.5 * (lo + hi), 0.5 * np.max(hi - lo) * (1 + pad)
    ax.set_xlim(mid[0] - half, mid[0] + half)
    ax.set_ylim(mid[1] - half, mid[1] + half)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))


def force_axes(ax):
    """Axis labels in N and a light pane style."""
    ax.set_xlabel("$F_x$ [N]", labelpad=2)
    ax.set_ylabel("$F_y$ [N]", labelpad=2)
    ax.set_zlabel("$F_z$ [N]", labelpad=2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.set_facecolor((0.96, 0.96, 0.96, 1.0))
        axis.pane.set_edgecolor("0.8")
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.tick_params(labelsize=8, pad=0)
