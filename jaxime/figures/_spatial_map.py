"""The Panda's guaranteed force over a workspace slice, each point at its best posture; and the ``reproduce`` step.

At every target of a grid in the x-z plane (fixed y) the end point is held there and
:func:`~jaxime.optim.optimize_held_posture` finds the posture with the largest ``zero_margin``
(the force the arm can push in every direction starting from rest, gravity on): the heat map
is that best value, and a second panel says which joint's torque limit sets it.
"""

import os
import time

import jax.numpy as jnp
import numpy as np

from ..core.internal import pytree_dataclass
from ..optim import held_objective, optimize_held_posture, project_to_target
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._spatial import POSTURES, joint_margins, panda_arm, peer_figure, polytopes_figure

#: Search settings: ``(cells per axis, restarts, samples per restart, Adam steps)``.
FULL, QUICK = (12, 4, 16, 120), (8, 2, 8, 60)
X_RANGE, Z_RANGE = (0.0, 0.96), (-0.12, 1.08)  # [m]


@pytree_dataclass
class PandaForceMap:
    """The best ``zero_margin`` over a grid of targets in the x-z plane (numpy; rows z, columns x).

    Attributes:
      x: ``(nx,)``, z: ``(nz,)`` cell centres [m]; y: the slice's y [m].
      zero_margin: ``(nz, nx)`` [N], NaN where the search found no posture on the target.
      q: ``(nz, nx, 7)`` the best posture [rad]; gap: ``(nz, nx)`` its distance to the target [m].
      limiting_joint: ``(nz, nx)`` int, the joint (1-7) whose torque limit sets it (0: unreached).
      start: ``(nz, nx)`` the baseline [N]: the best of ``samples`` other random postures per cell,
        projected onto the target as the search projects them (NaN where none reached it).
      seconds: the search's wall time.
    """

    x: np.ndarray
    z: np.ndarray
    y: float
    zero_margin: np.ndarray
    q: np.ndarray
    gap: np.ndarray
    limiting_joint: np.ndarray
    start: np.ndarray
    seconds: float


def panda_force_map(arm, n=12, restarts=4, samples=16, steps=120, y=0.0, seed=0):
    """:class:`PandaForceMap` over ``n x n`` cells of ``X_RANGE x Z_RANGE`` at ``y``."""
    x, z = grids.cell_centres(*X_RANGE, n), grids.cell_centres(*Z_RANGE, n)
    pts = np.stack(np.meshgrid(x, np.full(1, y), z, indexing="xy"), -1)[0].transpose(1, 0, 2)  # (nz, nx, 3)
    dtype = arm.effort.dtype
    t0 = time.perf_counter()
    res = optimize_held_posture(
        arm, jnp.asarray(pts, dtype), "zero_margin", restarts=restarts, samples=samples, steps=steps, seed=seed
    )
    seconds = time.perf_counter() - t0
    ok = np.asarray(res.reached)
    q = np.asarray(res.q)
    dyn = arm.dynamics(res.q)
    margins = joint_margins(dyn.jacobian, dyn.bias, arm.effort)
    limiting = np.where(ok, np.argmin(margins, -1) + 1, 0)
    # The baseline: as many random postures per cell as each restart drew, projected the same way.
    rng = np.random.default_rng(seed + 1)
    lo, hi = arm.joint_ranges.T
    rand = lo + (hi - lo) * rng.random((samples,) + pts.shape[:2] + (len(lo),))
    rq, rgap = project_to_target(arm, rand, jnp.asarray(pts, dtype)[None], iters=30)
    rf = np.where(np.asarray(rgap) <= 1e-6, np.asarray(held_objective(arm, rq)), -np.inf).max(0)
    rf = np.where(np.isfinite(rf), rf, np.nan)  # no random posture reached the target
    zm = np.where(ok, np.asarray(res.objective), np.nan)
    return PandaForceMap(x, z, float(y), zm, q, np.asarray(res.gap), limiting, np.where(ok, rf, np.nan), seconds)


def force_map_figure(path, arm=None, n=12, restarts=4, samples=16, steps=120):
    """Heat map of the Panda's best guaranteed force over the x-z plane, and the joint that limits it.

    Returns:
      :class:`PandaForceMap` (its numbers also go to the ``.json`` beside ``path``).
    """
    import matplotlib
    from matplotlib import colors as mcolors

    arm = panda_arm() if arm is None else arm
    m = panda_force_map(arm, n, restarts, samples, steps)
    extent = (*X_RANGE, *Z_RANGE)
    marks = {k: np.asarray(arm.point_position(jnp.asarray(v, arm.effort.dtype))) for k, v in POSTURES.items()}
    reached = np.isfinite(m.zero_margin)
    gain = m.zero_margin - m.start
    with plot.style():
        fig = plot.figure(12.5, 6.6)
        ax0, ax1 = fig.subplots(1, 2, sharey=True)
        im = plot.heatmap(ax0, m.zero_margin, extent, cmap="viridis")
        fig.colorbar(im, ax=ax0, shrink=0.85, label="guaranteed force about zero force [N]")
        ax0.set_title("(a) best zero-force margin over the self-motion", fontsize=10.5)
        joints = sorted(set(m.limiting_joint[reached].tolist()))
        palette = matplotlib.colormaps["tab10"]
        cmap = mcolors.ListedColormap([palette(j - 1) for j in range(1, 8)]).with_extremes(bad="white")
        im1 = ax1.imshow(
            np.ma.masked_where(~reached, m.limiting_joint),
            origin="lower",
            extent=extent,
            cmap=cmap,
            norm=mcolors.BoundaryNorm(np.arange(0.5, 8.5), 7),
            aspect="equal",
        )
        cb = fig.colorbar(im1, ax=ax1, shrink=0.85, ticks=range(1, 8), label="joint whose torque limit sets it")
        cb.minorticks_off()
        ax1.set_title("(b) the limiting joint at that posture", fontsize=10.5)
        for ax in (ax0, ax1):
            ax.plot(0, 0, "ks", ms=7)
            ax.set_xlabel("end point x [m]")
            for k, p in marks.items():
                ax.plot(p[0], p[2], "x", color="w" if ax is ax0 else "k", ms=7, mew=2)
                ax.annotate(
                    k,
                    (p[0], p[2]),
                    xytext=(4, 4),
                    textcoords="offset points",
                    color="w" if ax is ax0 else "k",
                    fontsize=10,
                )
        ax0.set_ylabel("end point z [m]")
        fig.suptitle(
            f"Franka Panda: the force it can push in every direction from rest, at its best posture (y = {m.y:g} m)",
            fontweight="bold",
        )
        vals = m.zero_margin[reached]
        based = np.isfinite(gain)
        text = (
            f"Each of the {reached.sum()} reached cells (of {n}x{n}; white: no posture on the target) holds the end "
            "point (panda_hand_tcp) there, gravity on, min-norm reading; optimize_held_posture climbs the exact "
            f"polytope's zero-force margin in the null space ({restarts} restarts x {steps} projected Adam steps, each "
            f"from the best of {samples} random postures; {m.seconds:.0f} s). Best margin {vals.min():.1f} to "
            f"{vals.max():.1f} N (median {np.median(vals):.1f}). Against the best of {samples} other random postures "
            f"projected onto the target (at the {based.sum()} cells where any reached it) the search gains "
            f"{np.median(gain[based]):.2f} N (median; {gain[based].min():.2g} to {gain[based].max():.2g}). Limiting "
            f"joints: {', '.join(str(j) for j in joints)}: away from the edge of reach the best posture attains the "
            "bound of wrist joint 6 (12 N m at a fixed lever arm to the tool point). x: the postures of the polytope "
            "figure; black square: the base. Self-collision is not modelled."
        )
        grids.caption(fig, text, width=150)
        png, _ = grids.npz_path(path)
        files.write_json(
            os.path.splitext(png)[0] + ".json",
            {
                "grid": [n, n],
                "y_m": m.y,
                "x_range_m": X_RANGE,
                "z_range_m": Z_RANGE,
                "reached_cells": int(reached.sum()),
                "restarts": restarts,
                "samples": samples,
                "steps": steps,
                "search_s": m.seconds,
                "zero_margin_N": {"min": float(vals.min()), "median": float(np.median(vals)), "max": float(vals.max())},
                "gain_over_random_N": {
                    "cells": int(based.sum()),
                    "median": float(np.median(gain[based])),
                    "min": float(np.min(gain[based])),
                    "max": float(np.max(gain[based])),
                },
                "max_gap_m": float(np.max(m.gap[reached])),
                "limiting_joint_counts": {str(j): int(np.sum(m.limiting_joint == j)) for j in joints},
                "cells": [
                    {
                        "x_m": float(m.x[c]),
                        "z_m": float(m.z[r]),
                        "zero_margin_N": float(m.zero_margin[r, c]),
                        "q_rad": m.q[r, c],
                        "limiting_joint": int(m.limiting_joint[r, c]),
                    }
                    for r, c in zip(*np.nonzero(reached), strict=True)
                ],
            },
        )
        files.save_figure(fig, png)
    return m


CAPTIONS = {
    "spatial_panda_polytopes.png": (
        "Franka Panda (example-robot-data URDF, pure-JAX chain): exact 3-D force polytopes (min-norm, A = I, URDF "
        "effort limits, gravity on, end point held) with their inscribed extended-IME ellipsoids at four postures, "
        "same axes in N."
    ),
    "spatial_panda_heatmap.png": (
        "Franka Panda: the best guaranteed force about zero force (the polytope's zero margin) over a grid in the x-z "
        "plane, each target at the posture found by null-space gradient search, and the joint whose limit sets it."
    ),
    "spatial_panda_vs_pycapacity.png": (
        "Franka Panda, posture (a): jaxime's exact force polytope beside pycapacity's force_polytope for the same J, "
        "limits and gravity torque; worst vertex difference in the caption."
    ),
}


def spatial_figures(out_dir, quick=False):
    """Writes the Panda figures into ``out_dir`` and returns their key numbers.

    Raises:
      ImportError: ``example-robot-data`` (the ``robots`` extra) is missing. Without pycapacity the
        side-by-side figure is left out and the numbers say so.
    """
    from ._peers import have_pycapacity

    arm = panda_arm()
    os.makedirs(out_dir, exist_ok=True)
    n, restarts, samples, steps = QUICK if quick else FULL
    seconds, out = {}, {}
    t = time.perf_counter()
    poly = polytopes_figure(os.path.join(out_dir, "spatial_panda_polytopes.png"), arm)
    seconds["polytopes"] = time.perf_counter() - t
    out["polytopes"] = {
        "zero_margin_N_min": float(poly.zero_margin.min()),
        "inradius_N_min": float(poly.inradius.min()),
        "ellipsoid_slack_N_min": float(poly.slack.min()),
    }
    t = time.perf_counter()
    m = force_map_figure(os.path.join(out_dir, "spatial_panda_heatmap.png"), arm, n, restarts, samples, steps)
    seconds["heatmap"] = time.perf_counter() - t
    vals = m.zero_margin[np.isfinite(m.zero_margin)]
    out["heatmap"] = {
        "cells": int(vals.size),
        "zero_margin_N_min": float(vals.min()),
        "zero_margin_N_max": float(vals.max()),
        "median_gain_over_random_N": float(np.nanmedian(m.zero_margin - m.start)),
        "max_gap_m": float(np.max(m.gap[np.isfinite(m.zero_margin)])),
        "search_s": m.seconds,
    }
    captions = dict(CAPTIONS)
    if have_pycapacity():
        t = time.perf_counter()
        peer = peer_figure(os.path.join(out_dir, "spatial_panda_vs_pycapacity.png"), arm)
        seconds["pycapacity"] = time.perf_counter() - t
        out["pycapacity"] = {"worst_vertex_difference_N": peer.worst_vertex_difference, "relative": peer.relative}
    else:
        captions.pop("spatial_panda_vs_pycapacity.png")
        out["pycapacity"] = "not installed (pip install 'jaxime[peers]'): side-by-side figure left out"
    out["seconds"] = seconds
    out["captions"] = captions
    return out
