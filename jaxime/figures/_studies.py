"""Studies beyond the paper's single postures: index maps, force-ellipse fields, a vertical-plane arm,
a gradient field and a load-mass sweep, each as a figure with its numbers.

Every map is one ``jax.jit`` call over the whole grid. Grids sample cell centres
(an even number of cells over ``[-pi, pi]``), so no sample sits exactly on a
singular posture; the library returns the exact limits there anyway.
"""

import os
import re
import textwrap
import time

import numpy as np

import jax
import jax.numpy as jnp

from . import _plot as plot
from ..core import Actuation, extended_ime_acceleration_from_dynamics, extended_ime_from_dynamics, force_polytope_from_dynamics
from ..planar import PAPER_INV_MASS, PlanarArm, animal_actuation, dynamics, extended_ime, joint_positions, posture_at_target

#: The paper's load (Section III): 0.5 kg, i.e. ``inv_mass = 2`` [1/kg].
#: The experimental posture of the paper's Fig. 12 [rad].
PAPER_POSTURE = (0.765, 1.567)
INDEX_LABELS = {"w_v": r"$w_v$ [N$^2$]", "w_m": r"$w_m$ [N]", "w_r": r"$w_r$ [–]", "inradius": "polygon inradius [N]"}
INDEX_NAMES = {"w_v": r"$w_v$", "w_m": r"$w_m$", "w_r": r"$w_r$", "inradius": "polygon inradius"}


def paper_cases(scale=1.0):
    """The paper's two actuations with the same torque budget ``2 * scale`` N m (eqs. 28-29).

    Returns:
      ``{label: (Actuation, colour)}``: conventional ``(scale, scale)``, bi-articular ``2 scale / 3`` each.
    """
    s = float(scale)
    third = f"{2 * s / 3:g}" if (2 * s) % 3 == 0 else f"{2 * s:g}/3"
    return {
        f"conventional ({s:g}, {s:g} N m)": (Actuation.conventional((s, s)), plot.CONVENTIONAL),
        f"bi-articular (3 × {third} N m)": (Actuation.biarticular((2 * s / 3,) * 3), plot.BIARTICULAR),
    }


def _normalise_cases(cases, default):
    """``{label: Actuation}`` or ``{label: (Actuation, colour)}`` -> the latter (default colours in order)."""
    if cases is None:
        return default
    if len(cases) != 2:
        raise ValueError(f"cases: expected two actuations (the ratio is the second over the first), got {len(cases)}")
    colours = (plot.CONVENTIONAL, plot.BIARTICULAR)
    return {k: (v if isinstance(v, tuple) else (v, colours[i])) for i, (k, v) in enumerate(cases.items())}


def _tag(cases, label):
    """A short key for a case: its first word if that is unique, else the label with spaces as ``_``."""
    first = [c.split()[0] for c in cases]
    word = label.split()[0]
    return word if first.count(word) == 1 else re.sub(r"\W+", "_", label).strip("_")


def _reach_point(arm, pts, elbow):
    """The 2-link posture at ``pts`` on one elbow branch, and whether it reaches."""
    q, gap = posture_at_target(arm, jnp.zeros(pts.shape[:-1] + (0,), arm.lengths.dtype), jnp.asarray(pts, arm.lengths.dtype), elbow)
    return q, gap == 0


@jax.jit
def _evaluate_flat(arm, actuation, q, inv_mass, mass, load_weight):
    dyn = dynamics(arm, q)
    dyn = dyn.replace(gravity=dyn.gravity * load_weight)
    ime = extended_ime_from_dynamics(dyn, actuation, inv_mass)
    acc = extended_ime_acceleration_from_dynamics(dyn, actuation, mass)
    poly = force_polytope_from_dynamics(dyn, actuation, inv_mass)
    return ime, acc, poly


def evaluate(arm, actuation, q, inv_mass=0.0, mass=0.0, fixed_object=False):
    """The force-space IME, the acceleration-space IME and the exact polygon over a batch, as numpy.

    One compiled call for the whole batch. Batches are padded to a few fixed sizes, so that maps of
    different resolutions (and arms that differ only in their parameters) share one compilation.

    Args:
      arm, actuation: as :func:`~jaxime.extended_ime` (the arm at rest).
      q: ``(..., N)`` postures [rad].
      inv_mass: ``1 / Mp`` [1/kg] for the force-space IME and the polygon, broadcasting with ``q``.
      mass: ``Mp`` [kg] for the acceleration-space IME, broadcasting with ``q``.
      fixed_object: with ``inv_mass = 0``, model the end point pushing on a fixed object
        (``xdd = 0``, so ``tau = J^T F + G``) rather than the limit of an ever heavier load, which
        under gravity falls with the end point (``xdd = gravity``). The two agree without gravity.

    Returns:
      ``(ExtendedIME, ExtendedIME, ForcePolytope)`` with numpy leaves and the broadcast batch shape.
    """
    dtype = arm.lengths.dtype
    q = np.asarray(q, dtype)
    inv_mass, mass = np.asarray(inv_mass, dtype), np.asarray(mass, dtype)
    batch = np.broadcast_shapes(q.shape[:-1], inv_mass.shape, mass.shape)
    k = int(np.prod(batch))
    size = max(2**15, 1 << (k - 1).bit_length())
    flat = [np.broadcast_to(a, batch + tail).reshape((k,) + tail) for a, tail in ((q, q.shape[-1:]), (inv_mass, ()), (mass, ()))]
    # Pad with copies of the first entry (a valid input) up to the bucket size.
    flat = [jnp.asarray(np.concatenate([a, np.repeat(a[:1], size - k, 0)])) for a in flat]
    res = _evaluate_flat(arm, actuation, *flat, jnp.asarray(0.0 if fixed_object else 1.0, dtype))
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[:k].reshape(batch + x.shape[1:]), res)


def _maps(arm, actuation, q, inv_mass, fixed_object=False):
    ime, _, poly = evaluate(arm, actuation, q, inv_mass, fixed_object=fixed_object)
    margin = np.maximum(np.min(poly.offsets, -1), 0)
    return {"w_v": ime.w_v, "w_m": ime.w_m, "w_r": ime.w_r, "inradius": poly.inradius, "margin": margin}


def _arm_text(arm, default=None):
    if default is not None:
        return default
    l, m = (np.asarray(a, float) for a in (arm.lengths, arm.masses))
    g = np.asarray(arm.gravity, float)
    plane = "horizontal plane" if not np.any(g) else f"gravity ({g[0]:g}, {g[1]:g}) m/s²"
    return f"{arm.n_links}-link arm (links {', '.join(f'{v:g}' for v in l)} m, {', '.join(f'{v:g}' for v in m)} kg, {plane})"


def _budget(cases):
    b = [float(np.sum(np.asarray(a.upper, float))) for a, _ in cases.values()]
    return f"{b[0]:g} N m" if np.allclose(b, b[0]) else " and ".join(f"{v:g}" for v in b) + " N m"


def _one_line(stats, name):
    if stats["fraction_bi_better"] == 1.0:
        return f"the bi-articular arm has the larger {name} everywhere"
    if stats["fraction_bi_better"] == 0.0:
        return f"the conventional arm has the larger {name} everywhere"
    return f"the bi-articular arm has the larger {name} on {100 * stats['fraction_bi_better']:.0f}% (black line: ratio 1)"


SIMULATION_ARM = "Paper's simulation arm (Table I: two 1 m thin rods of 1.0 and 0.5 kg, horizontal plane)"


def _centres(lo, hi, n):
    if n < 2 or n % 2:
        raise ValueError(f"n: expected an even number of grid cells (>= 2), got {n}; an even count keeps samples off q = 0")
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


def _caption(fig, text, width=150):
    fig.supxlabel("\n".join(textwrap.wrap(text, width)), fontsize=10, ha="center", x=0.5)


def _ratio_panel(fig, ax, ratio, extent, norm=None, label="ratio bi-articular / conventional"):
    norm = plot.ratio_norm(ratio) if norm is None else norm
    im = plot.heatmap(ax, ratio, extent, cmap="coolwarm", norm=norm, bad=(0, 0, 0, 0))
    cb = fig.colorbar(im, ax=ax, shrink=0.9)
    ticks = plot.ratio_ticks(norm)
    cb.set_ticks(ticks, labels=[f"{t:.3g}" for t in ticks])
    cb.minorticks_off()
    cb.set_label(label + " [–]")
    return im


def _contour_one(ax, ratio, x, y):
    r = np.where(np.isfinite(ratio), ratio, np.nan)
    if np.nanmin(r) < 1 < np.nanmax(r):
        ax.contour(x, y, r, levels=[1.0], colors="k", linewidths=1.0)


def _stats(ratio):
    r = ratio[np.isfinite(ratio)]
    return {"mean": float(np.mean(r)), "median": float(np.median(r)), "min": float(np.min(r)), "max": float(np.max(r)), "fraction_bi_better": float(np.mean(r > 1))}


def _paths(path):
    stem, _ = os.path.splitext(path)
    return stem + ".png", stem + ".npz"


def _workspace_outline(ax, arm):
    l1, l2 = np.asarray(arm.lengths, float)
    t = np.linspace(0, 2 * np.pi, 361)
    for r in {l1 + l2, abs(l1 - l2)} - {0.0}:
        ax.plot(r * np.cos(t), r * np.sin(t), color="k", lw=0.8)
    ax.plot(0, 0, "ks", ms=5)


# --------------------------------------------------------------------------------------- figure 1


def joint_space_figure(path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, n=200):
    """``w_v``, ``w_m``, ``w_r`` and the polygon inradius over ``(q1, q2)`` in ``[-pi, pi]^2``.

    Args:
      path: the PNG path; the numbers go to the same name with ``.npz``.
      arm: a 2-link arm (default: the paper's simulation arm, Table I).
      cases: ``{label: Actuation}`` (or ``{label: (Actuation, colour)}``) with two entries, the
        second divided by the first in the ratio column (default :func:`paper_cases`).
      inv_mass: ``1 / Mp`` [1/kg] (default the paper's 0.5 kg load).
      n: grid cells per axis (even).

    Returns:
      The key numbers: ratio statistics per index, and the largest change of any index along
      ``q1`` and between ``q2`` and ``-q2`` (relative to its maximum).
    """
    note = _arm_text(arm, SIMULATION_ARM if arm is None else None)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = _normalise_cases(cases, paper_cases())
    t = _centres(-np.pi, np.pi, n)
    q = jnp.asarray(np.stack(np.meshgrid(t, t, indexing="xy"), -1), arm.lengths.dtype)  # [row = q2, col = q1]
    vals = {name: _maps(arm, act, q, inv_mass) for name, (act, _) in cases.items()}
    names = list(cases)
    keys = ("w_v", "w_m", "w_r", "inradius")
    spread_q1 = max(float(np.max(np.ptp(v[k], axis=1)) / np.max(v[k])) for v in vals.values() for k in keys)
    odd_q2 = max(float(np.max(np.abs(v[k] - v[k][::-1])) / np.max(v[k])) for v in vals.values() for k in keys)
    ratios = {k: vals[names[1]][k] / vals[names[0]][k] for k in keys}
    out = {"q1_spread_rel": spread_q1, "q2_odd_part_rel": odd_q2, "inv_mass": float(inv_mass)}
    out.update({f"ratio_{k}": _stats(ratios[k]) for k in keys})

    png, npz = _paths(path)
    extent = (-np.pi, np.pi, -np.pi, np.pi)
    with plot.style():
        fig = plot.figure(12, 14.5)
        axes = fig.subplots(4, 3, sharex=True, sharey=True)
        norm = plot.ratio_norm(np.concatenate([r.ravel() for r in ratios.values()]))
        for row, k in enumerate(keys):
            top = max(np.max(vals[c][k]) for c in names)
            for col, c in enumerate(names):
                im = plot.heatmap(axes[row, col], vals[c][k], extent, vmin=0, vmax=top)
            fig.colorbar(im, ax=axes[row, :2], shrink=0.9, label=INDEX_LABELS[k], pad=0.02)
            _ratio_panel(fig, axes[row, 2], ratios[k], extent, norm)
            _contour_one(axes[row, 2], ratios[k], t, t)
            for col in range(3):
                axes[row, col].set_title([names[0], names[1], f"ratio of {INDEX_NAMES[k]}"][col], fontsize=10.5)
        for ax in axes.flat:
            plot.pi_ticks(ax.xaxis)
            plot.pi_ticks(ax.yaxis)
        for ax in axes[-1]:
            ax.set_xlabel(r"$q_1$ [rad]")
        for ax in axes[:, 0]:
            ax.set_ylabel(r"$q_2$ [rad]")
        fig.suptitle(f"Indices over joint space, load Mp = {1 / inv_mass:g} kg: conventional vs bi-articular arm", fontweight="bold")
        _caption(
            fig,
            f"{note}, at rest; torque budget {_budget(cases)} for each arm. Every index depends on q2 only and is even in "
            f"q2, so the maps are horizontal bands (largest change along q1: {spread_q1:.1e}, largest |f(q2) − f(−q2)|: "
            f"{odd_q2:.1e} of the maximum). Indices vanish at the singular postures q2 = 0, ±π. Ratio column (one colour "
            f"scale): red where the bi-articular arm is larger, black line at ratio 1. Ratio of w_m: mean "
            f"{out['ratio_w_m']['mean']:.3f}, {out['ratio_w_m']['min']:.3f} to {out['ratio_w_m']['max']:.3f}; of the inradius: "
            f"mean {out['ratio_inradius']['mean']:.3f}; of w_v: {out['ratio_w_v']['mean']:.3f} at every posture.",
        )
        plot.save_arrays(npz, q1=t, q2=t, inv_mass=inv_mass, **{f"{_tag(cases, c)}_{k}": vals[c][k] for c in names for k in keys})
        plot.save_figure(fig, png)
    return out


# --------------------------------------------------------------------------------------- figure 2


def _workspace_grid(arm, n):
    reach = float(np.sum(np.asarray(arm.lengths, float))) * 1.04
    x = _centres(-reach, reach, n)
    pts = np.stack(np.meshgrid(x, x, indexing="xy"), -1)
    qs, ok = zip(*(_reach_point(arm, pts, e) for e in (1, -1)))
    return x, (-reach, reach, -reach, reach), jnp.stack(qs), np.asarray(ok[0])


def workspace_figure(path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, n=240):
    """``w_m`` and the polygon inradius over the Cartesian workspace, both elbow branches.

    Arguments as :func:`joint_space_figure`. Returns the ratio statistics (area-weighted over the
    reachable workspace) and the largest relative difference between the two branches.
    """
    note = _arm_text(arm, SIMULATION_ARM if arm is None else None)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = _normalise_cases(cases, paper_cases())
    names = list(cases)
    x, extent, q, ok = _workspace_grid(arm, n)
    keys = ("w_m", "inradius")
    vals = {}
    branch = 0.0
    for c, (act, _) in cases.items():
        v = _maps(arm, act, q, inv_mass)  # (2 branches, n, n)
        for k in ("w_v", "w_m", "w_r", "inradius"):
            branch = max(branch, float(np.max(np.abs(v[k][0] - v[k][1])[ok]) / np.max(v[k][0][ok])))
        vals[c] = {k: np.where(ok, v[k][0], np.nan) for k in keys}
    ratios = {k: vals[names[1]][k] / vals[names[0]][k] for k in keys}
    out = {"branch_max_rel_diff": branch, "inv_mass": float(inv_mass)}
    out.update({f"ratio_{k}": _stats(ratios[k]) for k in keys})

    png, npz = _paths(path)
    with plot.style():
        fig = plot.figure(12, 8.6)
        axes = fig.subplots(2, 3, sharex=True, sharey=True)
        norm = plot.ratio_norm(np.concatenate([r.ravel() for r in ratios.values()]))
        for row, k in enumerate(keys):
            top = max(np.nanmax(vals[c][k]) for c in names)
            for col, c in enumerate(names):
                im = plot.heatmap(axes[row, col], vals[c][k], extent, vmin=0, vmax=top)
                axes[row, col].set_title(c, fontsize=10.5)
            fig.colorbar(im, ax=axes[row, :2], shrink=0.9, label=INDEX_LABELS[k], pad=0.02)
            _ratio_panel(fig, axes[row, 2], ratios[k], extent, norm)
            _contour_one(axes[row, 2], ratios[k], x, x)
            axes[row, 2].set_title(f"ratio of {INDEX_NAMES[k]}", fontsize=10.5)
        for ax in axes.flat:
            _workspace_outline(ax, arm)
        for ax in axes[-1]:
            ax.set_xlabel("x [m]")
        for ax in axes[:, 0]:
            ax.set_ylabel("y [m]")
        fig.suptitle(f"Indices over the workspace, load Mp = {1 / inv_mass:g} kg", fontweight="bold")
        _caption(
            fig,
            f"{note}, at rest, shoulder at the origin (square); torque budget {_budget(cases)} for each arm. Each point is "
            "reached by inverse kinematics; shown is the branch q2 > 0. The branch q2 < 0 gives the same values (largest "
            f"difference of any index: {branch:.1e} of its maximum), and every index depends on the distance from the "
            "shoulder only, so the maps are rings. White: out of reach. Over the reachable area the w_m ratio is "
            f"{out['ratio_w_m']['min']:.2f} to {out['ratio_w_m']['max']:.2f} (mean {out['ratio_w_m']['mean']:.3f}) and "
            f"{_one_line(out['ratio_w_m'], 'w_m')}; inradius ratio {out['ratio_inradius']['min']:.2f} to "
            f"{out['ratio_inradius']['max']:.2f}.",
            width=140,
        )
        plot.save_arrays(npz, x=x, y=x, reachable=ok, inv_mass=inv_mass, **{f"{_tag(cases, c)}_{k}": vals[c][k] for c in names for k in keys})
        plot.save_figure(fig, png)
    return out


# --------------------------------------------------------------------------------------- figure 3


def ellipse_field_figure(path, arm=None, cases=None, inv_mass=PAPER_INV_MASS, xs=(-1.0, -0.5, 0.0, 0.5, 1.0), ys=(0.5, 1.0, 1.5)):
    """Force ellipses (extended IME) and exact polygons drawn at a grid of workspace points.

    Returns:
      Per case, the mean of ``w_m / inradius`` over the points (how much of the guaranteed force
      the ellipse's short axis captures) and the smallest ``inradius - w_m`` (>= 0: the ellipse
      lies inside the polygon).
    """
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = _normalise_cases(cases, paper_cases())
    pts = np.array([(x, y) for y in ys for x in xs], float)
    q, ok = _reach_point(arm, pts, 1)
    if not bool(np.all(ok)):
        raise ValueError(f"xs, ys: every point must be reachable, got {pts[~np.asarray(ok)].tolist()}")
    res = {c: evaluate(arm, act, q, inv_mass)[::2] for c, (act, _) in cases.items()}
    extent = max(float(np.max(np.abs(np.asarray(p.vertices) - np.asarray(p.center)[:, None, :]))) for _, p in res.values())
    spacing = min(np.min(np.diff(np.sort(xs))), np.min(np.diff(np.sort(ys))))
    scale = 0.46 * spacing / extent  # [m/N]
    out = {"force_scale_m_per_N": float(scale), "inv_mass": float(inv_mass)}
    arrays = {"points": pts, "q": np.asarray(q)}
    for c, (ime, poly) in res.items():
        wm, rin = np.asarray(ime.w_m, float), np.asarray(poly.inradius, float)
        tag = _tag(cases, c)
        w, v = np.linalg.eigh(np.asarray(ime.shape_matrix, float))
        major = np.arctan2(v[..., 1, 1], v[..., 0, 1])  # direction of the long axis, mod pi
        out[tag] = {"w_m_over_inradius_mean": float(np.mean(wm / rin)), "min_inradius_minus_w_m": float(np.min(rin - wm)),
                    "w_r_mean": float(np.mean(ime.w_r)), "long_axis_deg": np.degrees(major).tolist()}
        arrays.update({f"{tag}_shape": np.asarray(ime.shape_matrix), f"{tag}_center": np.asarray(ime.center), f"{tag}_vertices": np.asarray(poly.vertices)})

    tags = [_tag(cases, c) for c in cases]
    turn = np.radians(np.subtract(out[tags[1]]["long_axis_deg"], out[tags[0]]["long_axis_deg"]))
    out["long_axis_difference_deg_mean"] = float(np.degrees(np.mean(np.abs(np.arctan(np.tan(turn))))))
    png, npz = _paths(path)
    bar = float(_nice(0.5 * spacing / scale))
    with plot.style():
        fig = plot.figure(12, 6.2)
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
        mid = len(pts) // 2
        for ax, (c, (ime, poly)) in zip(axes, res.items()):
            colour = cases[c][1]
            plot.draw_arm(ax, np.asarray(joint_positions(arm, q[mid])), color="0.6", lw=2, label=f"arm at ({pts[mid, 0]:g}, {pts[mid, 1]:g}) m")
            for i, p in enumerate(pts):
                plot.draw_polygon(ax, poly.vertices[i], poly.count[i], scale=scale, at=p, fill=colour, color=colour, lw=1.0, ls="--",
                                  label="exact force polygon" if i == 0 else None)
                plot.draw_ellipse(ax, ime.center[i], ime.shape_matrix[i], scale=scale, at=p, color=colour, lw=2.0, label="extended IME (ellipse)" if i == 0 else None)
                ax.plot(*p, "k.", ms=3)
            x0, y0 = min(xs) - 0.35 * spacing, max(ys) + 0.55 * spacing
            ax.plot([x0, x0 + bar * scale], [y0, y0], "k-", lw=3)
            ax.text(x0 + bar * scale / 2, y0 + 0.04, f"{bar:g} N", ha="center", va="bottom")
            _workspace_outline(ax, arm)
            ax.set_aspect("equal")
            ax.set_title(c)
            ax.set_xlabel("x [m]")
            ax.legend(loc="lower right")
        axes[0].set_ylabel("y [m]")
        axes[0].set_xlim(min(xs) - 0.6 * spacing, max(xs) + 0.6 * spacing)
        axes[0].set_ylim(-0.15, max(ys) + 0.8 * spacing)
        fig.suptitle(f"Force ellipses and exact force polygons across the workspace, load Mp = {1 / inv_mass:g} kg", fontweight="bold")
        _caption(
            fig,
            f"Each ellipse and polygon is drawn about the end point that produces it (branch q2 > 0), in force units scaled by "
            f"{scale:.3g} m/N (bar: {bar:g} N), the same in both panels. The scalar maps give each set's size; this shows its "
            "shape and direction, which turn with posture: the long axes of the two arms' ellipses differ by "
            f"{out['long_axis_difference_deg_mean']:.0f}° on average (mean w_r: {tags[0]} {out[tags[0]]['w_r_mean']:.2f}, "
            f"{tags[1]} {out[tags[1]]['w_r_mean']:.2f}). The ellipse lies inside the polygon at every point (w_m / inradius, "
            f"mean: {tags[0]} {out[tags[0]]['w_m_over_inradius_mean']:.2f}, {tags[1]} {out[tags[1]]['w_m_over_inradius_mean']:.2f}).",
            width=140,
        )
        plot.save_arrays(npz, inv_mass=inv_mass, scale=scale, **arrays)
        plot.save_figure(fig, png)
    return out


def _nice(x):
    e = 10 ** np.floor(np.log10(x))
    return max(m * e for m in (1, 2, 5) if m * e <= x)


# --------------------------------------------------------------------------------------- figure 4


def vertical_plane_figure(path, arm=None, cases=None, n=240):
    """The force available in every direction about zero force for an arm in a vertical plane.

    The end point pushes on the environment (``inv_mass = 0``) while the actuators also hold the
    arm up; the margin (:attr:`~jaxime.Polytope.zero_margin`) depends on ``q1`` through gravity, so the two
    elbow branches differ at a point (the branch ``q2 < 0`` is the mirror image ``x -> -x`` of
    ``q2 > 0`` for vertical gravity). Shown: the branch ``q2 > 0`` and the better branch at each point.

    Args:
      path: the PNG path; the numbers go to the same name with ``.npz``.
      arm: a 2-link arm with gravity (default: the simulation arm with ``gravity = (0, -9.81)``).
      cases: as :func:`joint_space_figure` (default :func:`paper_cases` with a 12 N m budget: with
        the paper's 2 N m the arm holds itself only in a thin band about the vertical).
      n: grid cells per axis (even).

    Returns:
      Per map (``q2_pos``, ``best_branch``) and case the fraction of the reachable area where the
      arm holds itself and the largest margin [N], with ratio statistics where both hold; and the
      largest mismatch of the mirror symmetry between the branches.
    """
    note = _arm_text(arm, "Simulation arm (Table I) with gravity (0, −9.81) m/s²" if arm is None else None)
    arm = PlanarArm.paper_simulation(gravity=(0.0, -9.81)) if arm is None else arm
    cases = _normalise_cases(cases, paper_cases(6.0))
    names = list(cases)
    x, extent, q, ok = _workspace_grid(arm, n)
    raw = {c: np.where(ok, _maps(arm, act, q, 0.0, fixed_object=True)["margin"], np.nan) for c, (act, _) in cases.items()}
    mirror = max(float(np.nanmax(np.abs(v[1] - v[0][:, ::-1])) / np.nanmax(v)) for v in raw.values())
    maps = {"q2_pos": {c: v[0] for c, v in raw.items()}, "best_branch": {c: np.fmax(v[0], v[1]) for c, v in raw.items()}}
    out = {"mirror_symmetry_rel_diff": mirror}
    arrays = {"x": x, "y": x, "reachable": ok}
    for tag, vals in maps.items():
        conv, bi = vals[names[0]], vals[names[1]]
        both = ok & (conv > 0) & (bi > 0)
        out[tag] = {
            "conventional_holds_fraction": float(np.mean(conv[ok] > 0)),
            "biarticular_holds_fraction": float(np.mean(bi[ok] > 0)),
            "only_biarticular_fraction": float(np.mean((bi[ok] > 0) & (conv[ok] == 0))),
            "conventional_max_N": float(np.nanmax(conv)),
            "biarticular_max_N": float(np.nanmax(bi)),
            "ratio_where_both_hold": _stats(np.where(both, bi / np.where(both, conv, 1), np.nan)),
        }
        arrays.update({f"conventional_{tag}": conv, f"biarticular_{tag}": bi})

    png, npz = _paths(path)
    import matplotlib.colors as mcolors
    from matplotlib.patches import Patch

    only_bi, only_conv = "#6a3d9a", "#33a02c"
    clear = (0, 0, 0, 0)
    with plot.style():
        fig = plot.figure(12, 9.6)
        main, foot = fig.subfigures(2, 1, height_ratios=[7.6, 1.6])
        axes = main.subplots(2, 3, sharex=True, sharey=True)
        top = max(np.nanmax(v) for v in raw.values())
        for row, (tag, label) in enumerate((("q2_pos", "branch q2 > 0"), ("best_branch", "better branch"))):
            vals = maps[tag]
            conv, bi = vals[names[0]], vals[names[1]]
            for col, c in enumerate(names):
                v, ax = vals[c], axes[row, col]
                plot.heatmap(ax, np.where(ok & (v == 0), 1.0, np.nan), extent, cmap=mcolors.ListedColormap([plot.NO_VALUE]).with_extremes(bad=clear))
                im = plot.heatmap(ax, np.where(v > 0, v, np.nan), extent, vmin=0, vmax=top, bad=clear)
                ax.set_title(f"{c}, {label}", fontsize=10.5)
            main.colorbar(im, ax=axes[row, :2], shrink=0.9, label="force in every direction about 0 [N]", pad=0.02)
            both = (conv > 0) & (bi > 0)
            ratio = np.where(both, bi / np.where(both, conv, 1), np.nan)
            ax = axes[row, 2]
            cats = np.select([ok & (conv == 0) & (bi > 0), ok & (conv > 0) & (bi == 0), ok & (conv == 0) & (bi == 0)], [0.0, 1.0, 2.0], np.nan)
            plot.heatmap(ax, cats, extent, cmap=mcolors.ListedColormap([only_bi, only_conv, plot.NO_VALUE]).with_extremes(bad=clear), vmin=-0.5, vmax=2.5)
            _ratio_panel(main, ax, np.clip(ratio, 1 / 8, 8), extent, mcolors.LogNorm(1 / 8, 8), label="ratio bi / conv")
            _contour_one(ax, ratio, x, x)
            ax.set_title(f"ratio bi-articular / conventional, {label}", fontsize=10.5)
        for ax in axes.flat:
            _workspace_outline(ax, arm)
            ax.annotate("", xy=(-1.75, 1.25), xytext=(-1.75, 1.95), arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))
            ax.text(-1.65, 1.6, "g", fontsize=12, fontstyle="italic", va="center")
        for ax in axes[-1]:
            ax.set_xlabel("x [m]")
        for ax in axes[:, 0]:
            ax.set_ylabel("y [m]")
        handles = [Patch(color=plot.NO_VALUE, label="cannot hold itself without pushing (0 N)"),
                   Patch(color=only_bi, label="only the bi-articular arm holds itself"),
                   Patch(color=only_conv, label="only the conventional arm holds itself")]
        foot.legend(handles=handles, loc="outside upper center", ncols=3, frameon=False)
        fig.suptitle("Arm in a vertical plane pushing on a fixed object: force available in every direction", fontweight="bold")
        p, bb = out["q2_pos"], out["best_branch"]
        _caption(
            foot,
            f"{note}, at rest, end point against a fixed object (no end-point acceleration); torque budget "
            f"{_budget(cases)} for each arm ({names[0]}, {names[1]}). Shown: the distance from zero force to the "
            "boundary of the force polygon, the force the arm can push in every direction while its actuators also carry "
            "its weight; grey (0) where zero force is out of reach. It depends on q1 through gravity, so the map is not a "
            "ring and the elbow branches differ (q2 < 0 is the mirror image of q2 > 0: largest mismatch "
            f"{mirror:.0e}). Area where the arm holds itself, branch q2 > 0: conventional {100 * p['conventional_holds_fraction']:.0f}%, "
            f"bi-articular {100 * p['biarticular_holds_fraction']:.0f}%; better branch: {100 * bb['conventional_holds_fraction']:.0f}% and "
            f"{100 * bb['biarticular_holds_fraction']:.0f}%. Median ratio where both hold: {bb['ratio_where_both_hold']['median']:.2f} "
            "(colour clipped at 1/8 and 8).",
            width=140,
        )
        plot.save_arrays(npz, **arrays)
        plot.save_figure(fig, png)
    return out


# --------------------------------------------------------------------------------------- figure 5


def _w_m_3(q23, q1, arm, actuation, inv_mass):
    q = jnp.concatenate([jnp.reshape(q1, (1,)).astype(q23.dtype), q23])
    return extended_ime(arm, actuation, q, inv_mass=inv_mass).w_m


_w_m_and_grad = jax.jit(jax.vmap(jax.value_and_grad(_w_m_3), in_axes=(0, None, None, None, None)))


def _pad(x, minimum=2**12):
    k = x.shape[0]
    size = max(minimum, 1 << (k - 1).bit_length())
    return jnp.asarray(np.concatenate([x, np.repeat(x[:1], size - k, 0)])), k


def gradient_data(arm=None, actuation=None, inv_mass=PAPER_INV_MASS, n=96, q1=0.0, step=1e-3):
    """``w_m`` and ``jax.grad`` of it over ``(q2, q3)`` in ``[-pi, pi]^2`` for a 3-link arm.

    Args:
      arm: a 3-link arm (default: links 0.5, 0.4, 0.3 m, thin rods of 1 kg/m).
      actuation: default :func:`animal_actuation`.
      inv_mass: ``1 / Mp`` [1/kg].
      n: grid cells per axis (even).
      q1: the fixed shoulder angle [rad].
      step: the step [rad] of the uphill check.

    Returns:
      A dict of numpy arrays: ``q2``, ``q3`` (cell centres), ``w_m`` ``[row = q3, col = q2]``,
      ``grad`` (``(n, n, 2)``, d/dq2 and d/dq3 [N/rad]), ``w_m_step`` (``w_m`` after a step of
      ``step`` rad along the gradient), and ``w_m_q1`` (``w_m`` with ``q1 + 1.3`` rad).
    """
    arm = PlanarArm.create([0.5, 0.4, 0.3], masses=[0.5, 0.4, 0.3]) if arm is None else arm
    actuation = animal_actuation() if actuation is None else actuation
    t = _centres(-np.pi, np.pi, n)
    dtype = arm.lengths.dtype
    q23, k = _pad(np.stack(np.meshgrid(t, t, indexing="xy"), -1).reshape(-1, 2).astype(dtype))
    q1, im = jnp.asarray(q1, dtype), jnp.asarray(inv_mass, dtype)
    w, g = _w_m_and_grad(q23, q1, arm, actuation, im)
    unit = g / jnp.maximum(jnp.linalg.norm(g, axis=-1, keepdims=True), jnp.finfo(dtype).tiny)
    # The same compiled function evaluates the step and the shifted shoulder angle.
    w_step, _ = _w_m_and_grad(q23 + step * unit, q1, arm, actuation, im)
    w_q1, _ = _w_m_and_grad(q23, q1 + 1.3, arm, actuation, im)
    w, g, w_step, w_q1 = (np.asarray(a, float)[:k] for a in (w, g, w_step, w_q1))
    r = lambda a, *s: a.reshape((n, n) + s)  # noqa: E731
    return {"q2": t, "q3": t, "w_m": r(w), "grad": r(g, 2), "w_m_step": r(w_step), "w_m_q1": r(w_q1)}


def gradient_figure(path, arm=None, actuation=None, inv_mass=PAPER_INV_MASS, n=96, arrows=16):
    """The gradient of ``w_m`` with respect to posture, as arrows over the ``w_m`` map.

    Returns:
      The fraction of grid points where a small step along the gradient raises ``w_m``, and the
      largest change of ``w_m`` when ``q1`` changes (relative to its maximum).
    """
    note = (_arm_text(arm) if arm is not None else "Arm: links 0.5, 0.4, 0.3 m (thin rods, 1 kg/m), horizontal plane")
    acts = ("actuators: one mono-articular per joint, bi-articular on joints 1-2 and 2-3, one tri-articular, each 0.5 N m"
            if actuation is None else f"{actuation.n_actuators} actuators")
    d = gradient_data(arm, actuation, inv_mass, n)
    w, g = d["w_m"], d["grad"]
    gn = np.linalg.norm(g, axis=-1)
    moving = gn > 0
    out = {
        "uphill_fraction": float(np.mean(d["w_m_step"][moving] > w[moving])),
        "q1_spread_rel": float(np.max(np.abs(d["w_m_q1"] - w)) / np.max(w)),
        "w_m_max_N": float(np.max(w)),
        "grad_finite_fraction": float(np.mean(np.isfinite(g))),
    }
    png, npz = _paths(path)
    extent = (-np.pi, np.pi, -np.pi, np.pi)
    k = max(1, n // arrows)
    sl = (slice(k // 2, None, k), slice(k // 2, None, k))
    t = d["q2"]
    u = g / np.where(gn > 0, gn, 1)[..., None]
    import matplotlib.colors as mcolors

    with plot.style():
        fig = plot.figure(12, 6.4)
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
        im = plot.heatmap(axes[0], w, extent)
        fig.colorbar(im, ax=axes[0], shrink=0.85, label=r"$w_m$ [N]")
        X, Y = np.meshgrid(t, t, indexing="xy")
        axes[0].quiver(X[sl], Y[sl], u[..., 0][sl], u[..., 1][sl], color="white", edgecolor="black", linewidth=0.6,
                       angles="xy", scale_units="xy", scale=1 / (0.75 * k * (t[1] - t[0])), width=0.005)
        axes[0].set_title(r"$w_m$ and the direction of $\nabla_q w_m$ (arrows, unit length)")
        pos = gn[gn > 0]
        im = plot.heatmap(axes[1], np.where(gn > 0, gn, np.nan), extent, cmap="magma",
                          norm=mcolors.LogNorm(vmin=max(np.percentile(pos, 1), 1e-6 * pos.max()), vmax=pos.max()))
        fig.colorbar(im, ax=axes[1], shrink=0.85, label=r"$|\nabla_q w_m|$ [N/rad]")
        axes[1].set_title(r"size of the gradient $|\nabla_q w_m|$")
        for ax in axes:
            plot.pi_ticks(ax.xaxis)
            plot.pi_ticks(ax.yaxis)
            ax.set_xlabel(r"$q_2$ [rad]")
        axes[0].set_ylabel(r"$q_3$ [rad]")
        fig.suptitle(r"Gradient of $w_m$ with respect to posture (jax.grad over the grid), 3-link arm with 6 actuators", fontweight="bold")
        _caption(
            fig,
            f"{note}, at rest, load {1 / inv_mass:g} kg; {acts}. Redundant arm: minimum-norm joint acceleration. q1 = 0: "
            "the indices do not depend on q1 (largest change when q1 moves "
            f"1.3 rad: {out['q1_spread_rel']:.1e} of the maximum). A step of 1e-3 rad along the arrow raises w_m at "
            f"{100 * out['uphill_fraction']:.1f}% of the {moving.sum()} grid points. Right: the gradient's size (log scale); "
            "it is largest along thin lines of steep change, such as the flanks of the narrow ridges of high w_m.",
            width=140,
        )
        plot.save_arrays(npz, inv_mass=inv_mass, **d)
        plot.save_figure(fig, png)
    return out


# --------------------------------------------------------------------------------------- figure 6


def _sweep(arm, actuation, q, masses, drawn):
    """Force- and acceleration-space IMEs over ``masses`` and at the exact and nearly exact ends, in one call."""
    finite = np.isfinite(drawn)
    inv = np.concatenate([1 / masses, [0.0, 1e-9], np.where(finite, 1 / np.where(finite, drawn, 1), 0)])
    mass = np.concatenate([masses, [0.0, 1e-9], np.where(finite, drawn, 0)])
    force, acc, poly = evaluate(arm, actuation, q, inv, mass)
    n = len(masses)
    pick = lambda tree, i: jax.tree_util.tree_map(lambda x: x[i], tree)  # noqa: E731
    sl, d = slice(0, n), slice(n + 2, None)
    return (pick(force, sl), pick(acc, sl), pick(force, n), pick(acc, n), pick(force, n + 1), pick(acc, n + 1),
            pick(force, d), pick(acc, d), pick(poly, n))


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def load_sweep_figure(path, arm=None, cases=None, q=PAPER_POSTURE, n=241, drawn=(0.05, 0.2, 0.5, 2.0, np.inf)):
    """How the extended IME moves from the DME (``Mp = 0``) to the MFE (``Mp = inf``) at one posture.

    Returns:
      Per case: the relative differences between the force-space IME at ``Mp = 1e9`` kg and
      the MFE, and between the acceleration-space IME at ``Mp = 1e-9`` kg and the DME (indices
      and ellipse matrix); the same at the plotted ends ``1e3`` / ``1e-3`` kg; and the largest
      mismatch between the two spaces (``w_m,acc Mp = w_m,force``, equal ``w_r``).
    """
    note = _arm_text(arm, SIMULATION_ARM if arm is None else None)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = _normalise_cases(cases, paper_cases())
    masses = np.logspace(-3, 3, n)
    q = np.asarray(q, float)
    drawn = np.asarray(drawn, float)
    res = {c: _sweep(arm, act, q, masses, drawn) for c, (act, _) in cases.items()}
    out = {"q": [float(v) for v in np.asarray(q)]}
    arrays = {"masses": masses, "drawn": drawn}
    idx = ("w_m", "w_v", "w_r")
    for c, (force, acc, mfe, dme, near_mfe, near_dme, f_drawn, a_drawn, poly) in res.items():
        tag = _tag(cases, c)
        o = {}
        for k in idx:
            o[f"mfe_vs_1e9kg_{k}"] = _rel(getattr(near_mfe, k), getattr(mfe, k))
            o[f"dme_vs_1e-9kg_{k}"] = _rel(getattr(near_dme, k), getattr(dme, k))
            o[f"mfe_vs_1e3kg_{k}"] = _rel(getattr(force, k)[-1], getattr(mfe, k))
            o[f"dme_vs_1e-3kg_{k}"] = _rel(getattr(acc, k)[0], getattr(dme, k))
            arrays.update({f"{tag}_force_{k}": np.asarray(getattr(force, k)), f"{tag}_acc_{k}": np.asarray(getattr(acc, k)),
                           f"{tag}_mfe_{k}": np.asarray(getattr(mfe, k)), f"{tag}_dme_{k}": np.asarray(getattr(dme, k))})
        o["mfe_vs_1e9kg_matrix"] = _rel(near_mfe.matrix, mfe.matrix)
        o["dme_vs_1e-9kg_matrix"] = _rel(near_dme.matrix, dme.matrix)
        o["space_mismatch"] = max(_rel(np.asarray(acc.w_m) * masses, force.w_m), _rel(acc.w_r, force.w_r))
        o["mfe_w_m_N"], o["dme_w_m_m_s2"] = float(mfe.w_m), float(dme.w_m)
        out[tag] = o
    names = list(cases)
    out["ratio_w_m_at_mfe"] = float(res[names[1]][2].w_m / res[names[0]][2].w_m)
    out["ratio_w_m_at_dme"] = float(res[names[1]][3].w_m / res[names[0]][3].w_m)

    png, npz = _paths(path)
    import matplotlib

    mass_colours = matplotlib.colormaps["plasma"](np.linspace(0.0, 0.82, len(drawn) + 1))  # [0, drawn...]
    with plot.style():
        fig = plot.figure(12.5, 12.2)
        top, bottom = fig.subfigures(2, 1, height_ratios=[1.9, 1.0])
        gs = top.add_gridspec(2, 3)
        ax_fm, ax_fv = top.add_subplot(gs[0, 0]), top.add_subplot(gs[0, 1])
        ax_am, ax_av = top.add_subplot(gs[1, 0], sharex=ax_fm), top.add_subplot(gs[1, 1], sharex=ax_fm)
        ax_r = top.add_subplot(gs[:, 2], sharex=ax_fm)
        for c, (force, acc, mfe, dme, *_rest) in res.items():
            colour = cases[c][1]
            for ax, k, space, end in ((ax_fm, "w_m", force, mfe), (ax_fv, "w_v", force, mfe), (ax_am, "w_m", acc, dme), (ax_av, "w_v", acc, dme)):
                ax.loglog(masses, getattr(space, k), color=colour, lw=2, label=c)
                ax.axhline(float(getattr(end, k)), color=colour, ls=":", lw=1.5)
            ax_r.semilogx(masses, force.w_r, color=colour, lw=2, label=c)
            ax_r.semilogx(masses[::6], acc.w_r[::6], "o", color=colour, ms=3.5, mfc="white", mew=1)
            ax_r.axhline(float(mfe.w_r), color=colour, ls=":", lw=1.5)
            ax_r.axhline(float(dme.w_r), color=colour, ls="-.", lw=1.2)
        from matplotlib.lines import Line2D

        ax_fm.set_title(r"(a) $w_m$ in force space: → MFE as Mp → ∞", fontsize=10.5)
        ax_fv.set_title(r"$w_v$ in force space: → MFE as Mp → ∞", fontsize=10.5)
        ax_am.set_title(r"$w_m$ in acceleration space: → DME as Mp → 0", fontsize=10.5)
        ax_av.set_title(r"$w_v$ in acceleration space: → DME as Mp → 0", fontsize=10.5)
        ax_r.set_title(r"$w_r$ (the same in both spaces)", fontsize=10.5)
        ax_fm.set_ylabel(r"$w_m$ [N]")
        ax_fv.set_ylabel(r"$w_v$ [N$^2$]")
        ax_am.set_ylabel(r"$w_m$ [m/s$^2$]")
        ax_av.set_ylabel(r"$w_v$ [(m/s$^2$)$^2$]")
        ax_r.set_ylabel(r"$w_r$ [–]")
        for ax in (ax_fm, ax_fv, ax_am, ax_av, ax_r):
            ax.axvline(1 / PAPER_INV_MASS, color="0.6", lw=0.8)
            ax.set_xlim(masses[0], masses[-1])
            ax.grid(True, which="major", alpha=0.3)
        for ax in (ax_am, ax_av, ax_r):
            ax.set_xlabel("load mass Mp [kg]")
        ax_fm.legend(handles=[*ax_fm.get_lines()[:1], ax_fm.get_lines()[2],
                              Line2D([], [], color="0.3", ls=":", label="MFE value (Mp = ∞, exact)")], loc="lower right", fontsize=9)
        ax_am.legend(handles=[Line2D([], [], color="0.3", ls=":", label="DME value (Mp = 0, exact)"),
                              Line2D([], [], color="0.6", lw=0.8, label="paper's load 0.5 kg")], loc="lower left", fontsize=9)
        ax_r.legend(handles=[Line2D([], [], color="0.3", ls=":", label="MFE (Mp = ∞)"), Line2D([], [], color="0.3", ls="-.", label="DME (Mp = 0)"),
                             Line2D([], [], color="0.3", ls="", marker="o", ms=3.5, mfc="white", label="acceleration space")], loc="upper left", fontsize=9)

        axes = bottom.subplots(1, 4)
        for j, (c, (force, acc, mfe, dme, near_mfe, near_dme, f_drawn, a_drawn, poly)) in enumerate(res.items()):
            axf, axa = axes[j], axes[2 + j]
            for i, m in enumerate(drawn):
                lab = "∞" if np.isinf(m) else f"{m:g}"
                plot.draw_ellipse(axf, f_drawn.center[i], f_drawn.shape[i], color=mass_colours[i + 1], lw=1.8, label=f"{lab} kg")
            plot.draw_polygon(axf, poly.vertices, poly.count, color="k", lw=1, ls="--", label="polygon, ∞ kg")
            for i, m in enumerate(np.concatenate([[0.0], drawn[np.isfinite(drawn)]])):
                k = 0 if m == 0 else 1 + int(np.nonzero(drawn == m)[0][0])
                plot.draw_ellipse(axa, a_drawn.center[k - 1] if m else dme.center, a_drawn.shape[k - 1] if m else dme.shape,
                                  color=mass_colours[k], lw=1.8, label=("0 kg (DME)" if m == 0 else f"{m:g} kg"))
            short = _tag(cases, c)
            axf.set_title(f"(b) force, {short}", fontsize=10.5)
            axa.set_title(f"(c) acceleration, {short}", fontsize=10.5)
            axf.set_xlabel(r"$F_x$ [N]")
            axa.set_xlabel(r"$\ddot x$ [m/s$^2$]")
            axf.set_ylabel(r"$F_y$ [N]")
            axa.set_ylabel(r"$\ddot y$ [m/s$^2$]")
        for ax in axes:
            ax.set_aspect("equal", adjustable="datalim")
            ax.axhline(0, color="0.8", lw=0.6, zorder=0)
            ax.axvline(0, color="0.8", lw=0.6, zorder=0)
        for a, b in ((axes[0], axes[1]), (axes[2], axes[3])):
            lim = max(np.max(np.abs(ax.dataLim.get_points())) for ax in (a, b)) * 1.08
            for ax in (a, b):
                ax.set_xlim(-lim, lim)
                ax.set_ylim(-lim, lim)
                ax.set_aspect("equal", adjustable="box")
        handles = [Line2D([], [], color=mass_colours[0], lw=1.8, label="0 kg (DME)")]
        handles += [Line2D([], [], color=mass_colours[i + 1], lw=1.8, label=("∞ kg (MFE)" if np.isinf(m) else f"{m:g} kg")) for i, m in enumerate(drawn)]
        handles.append(Line2D([], [], color="k", lw=1, ls="--", label="exact polygon, ∞ kg"))
        bottom.legend(handles=handles, loc="outside lower center", ncols=len(handles), title="load mass Mp", fontsize=9.5, frameon=False)
        fig.suptitle(f"Load sweep at q = ({float(q[0]):.3f}, {float(q[1]):.3f}) rad: from the DME (Mp = 0) to the MFE (Mp = ∞)", fontweight="bold")
        oc, ob = out[_tag(cases, names[0])], out[_tag(cases, names[1])]
        _caption(
            fig,
            f"{note}, at rest; {names[0]} and {names[1]}. "
            "Force-space indices tend to the MFE's (dotted) as Mp → ∞ and vanish as Mp → 0; acceleration-space indices tend to "
            "the DME's (dotted) as Mp → 0. Ends checked: at 1e3 kg w_m is within "
            f"{max(oc['mfe_vs_1e3kg_w_m'], ob['mfe_vs_1e3kg_w_m']):.1e} of the MFE value and at 1e-3 kg within "
            f"{max(oc['dme_vs_1e-3kg_w_m'], ob['dme_vs_1e-3kg_w_m']):.1e} of the DME value (at 1e9 / 1e-9 kg: "
            f"{max(oc['mfe_vs_1e9kg_matrix'], ob['mfe_vs_1e9kg_matrix']):.0e} / {max(oc['dme_vs_1e-9kg_matrix'], ob['dme_vs_1e-9kg_matrix']):.0e} "
            "in the ellipse matrix). (b) force ellipses, with the exact polygon of the infinite load; (c) acceleration "
            "ellipses (at Mp = ∞ the acceleration set shrinks to a point).",
            width=150,
        )
        plot.save_arrays(npz, **arrays)
        plot.save_figure(fig, png)
    return out


# ------------------------------------------------------------------------------------------ all


FIGURES = (
    ("joint_space_maps.png", "Indices (w_v, w_m, w_r, polygon inradius) over joint space for the conventional and bi-articular arm at the paper's 0.5 kg load, and their ratio; bands: they depend on q2 only."),
    ("workspace_maps.png", "w_m and the polygon inradius over the Cartesian workspace (inverse kinematics, both elbow branches agree), conventional vs bi-articular, and their ratio."),
    ("ellipse_field.png", "Force ellipses and exact force polygons at 15 workspace points for both arms: the direction of the force sets, which the scalar maps cannot show."),
    ("vertical_plane.png", "Arm in a vertical plane pushing on the environment: the force available in every direction while it holds itself up, per elbow branch; grey where it cannot hold itself."),
    ("gradient_map.png", "Gradient of w_m with respect to posture (jax.grad over the grid) for a 3-link arm with 6 animal-like actuators, as arrows over the w_m map."),
    ("load_sweep.png", "Indices and ellipses as the load goes from 0 (DME, acceleration space) to infinite mass (MFE, force space) at the paper's Fig. 12 posture."),
)


def study_figures(out_dir, quick=False):
    """Writes the six study figures (PNG) and their numbers (one ``.npz`` each) into ``out_dir``.

    Each file is written atomically: it is either complete or absent.

    Args:
      out_dir: folder (created if needed).
      quick: coarser grids (for tests and previews).

    Returns:
      A dict of plain numbers by figure, with ``captions`` (file -> one line) and ``seconds``.
    """
    os.makedirs(out_dir, exist_ok=True)
    n = {"joint": 64, "work": 96, "grad": 40, "sweep": 61} if quick else {"joint": 200, "work": 240, "grad": 96, "sweep": 241}
    steps = (
        ("joint_space", joint_space_figure, {"n": n["joint"]}),
        ("workspace", workspace_figure, {"n": n["work"]}),
        ("ellipse_field", ellipse_field_figure, {}),
        ("vertical_plane", vertical_plane_figure, {"n": n["work"]}),
        ("gradient", gradient_figure, {"n": n["grad"], "arrows": 16 if not quick else 13}),
        ("load_sweep", load_sweep_figure, {"n": n["sweep"]}),
    )
    out, seconds = {}, {}
    for (key, fn, kw), (name, _) in zip(steps, FIGURES):
        t0 = time.perf_counter()
        out[key] = fn(os.path.join(out_dir, name), **kw)
        seconds[key] = time.perf_counter() - t0
    out["captions"] = dict(FIGURES)
    out["files"] = [f for name, _ in FIGURES for f in (name, name[:-4] + ".npz")]
    out["seconds"] = seconds
    return out
