"""Figures of the simulated forces against the theory (the paper's Fig. 5 and Figs. 12-14), and the
actuator commands behind Figs. 12-14 (the paper's Figs. 10 and 11)."""

import os
import re

import numpy as np

from ..core import Actuation
from ..planar import PAPER_POSTURES, PlanarArm, experiment_actuations, simulation_actuations
from ..sim import FIG5_POSTURE
from . import _files as files
from . import _plot
from ._batch import evaluate
from ._cases import arm_kind, describe_alignment, has_multi_joint_actuator

FIG5_LOAD = 0.5
#: Colours of the experimental arm's actuator sets, by the order of ``experiment_actuations()``.
SET_COLOURS = (_plot.CONVENTIONAL, _plot.BIARTICULAR, "#009E73")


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
      result: :func:`~jaxime.sim.verify_load`'s :class:`~jaxime.sim.LoadVerification` (its
        ``figure`` entries name the sets of :func:`~jaxime.planar.simulation_actuations`).
      path: PNG path (written atomically).
    """
    actuations = simulation_actuations()
    arm = PlanarArm.paper_simulation()
    q = np.asarray(FIG5_POSTURE, float)
    conv = [
        (
            "conventional IME ignoring the bi-articular actuator (A = I, limits 2/3 N m)",
            Actuation.conventional((2 / 3, 2 / 3)),
            "-",
        ),
        (
            "conventional IME with the bi-articular torque on each joint (A = I, limits 4/3 N m)",
            Actuation.conventional((4 / 3, 4 / 3)),
            "--",
        ),
    ]
    with _plot.style():
        fig = _plot.figure(12.5, 8.2)
        axes = fig.subplots(1, 2)
        allpts = []
        for ax, d in zip(axes, result.figure, strict=False):
            act = actuations[d.actuation]
            multi = has_multi_joint_actuator(act)
            colour = _plot.BIARTICULAR if multi else _plot.CONVENTIONAL
            _plot.draw_polygon(
                ax, d.vertices, d.count, fill=colour, color=colour, lw=2, label="exact force polygon (theory)"
            )
            _plot.draw_ellipse(
                ax,
                d.center,
                d.shape_matrix,
                color=colour,
                lw=1.8,
                ls=(0, (4, 2)),
                label=("extended IME" if multi else "IME") + " (theory)",
            )
            f = np.asarray(d.force)
            ax.plot(
                *f[d.of_kind("vertex")].T,
                "o",
                ms=7,
                mfc="none",
                mec="k",
                mew=1.3,
                label="MJX: commands at the bounds' corners (vertices)",
            )
            ax.plot(*f[d.of_kind("edge")].T, ".", ms=6, color="k", label="MJX: commands along the edges")
            ax.plot(
                *f[d.of_kind("ellipse")].T,
                "x",
                ms=5,
                color="0.25",
                mew=1.0,
                label="MJX: commands on the torque ellipse",
            )
            allpts += [d.vertices[: d.count], _plot.ellipse_points(d.center, d.shape_matrix)]
            if multi:
                for text, other, ls in conv:
                    ime = evaluate(arm, other, q, 1 / FIG5_LOAD).force
                    _plot.draw_ellipse(ax, ime.center, ime.shape_matrix, color="0.35", lw=1.0, ls=ls, label=text)
                    allpts.append(_plot.ellipse_points(ime.center, ime.shape_matrix))
            _force_axes(ax)
            ax.set_title(f"{arm_kind(act)}: {describe_alignment(act)}")
        _limits(axes, allpts)
        _legends(fig, axes, 0.3)
        # The rows of the paper's arm: its actuator sets, horizontal and vertical, at rest and moving.
        err = max(r.max_rel_error for r in result.rows if r.actuation in actuations)
        fig.suptitle(
            f"Section III: forces the arm applies to a {FIG5_LOAD} kg load on its end point, horizontal plane, at rest, "
            f"q = (π/6, 2π/3) rad\nMJX forces (markers) against the theory (lines): largest relative error {err:.1e} over all of this arm's cases"
        )
        files.save_figure(fig, path)
    return path


def _posture_slug(posture):
    """``'Fig. 13 (extended)'`` -> ``'fig13'``: the file name of a posture of ``PAPER_POSTURES``."""
    return posture.split(" (")[0].lower().replace(". ", "").replace(" ", "_")


def _is_paper(case):
    """Whether a sensor case is the paper's (the experimental arm's sets at its postures)."""
    return case.posture in PAPER_POSTURES and case.actuation in experiment_actuations()


def _row(result, case):
    return next(r for r in result.rows if (r.arm, r.actuation, r.posture) == (case.arm, case.actuation, case.posture))


def _sensor_panel(ax, case, colour, multi):
    """One set at one posture: its polygon, ellipse (MFE) and the sensor's readings; the points drawn."""
    poly, ime = case.polytope, case.ime
    _plot.draw_polygon(
        ax, poly.vertices, poly.count, fill=colour, color=colour, lw=2, label="exact force polygon (theory)"
    )
    _plot.draw_ellipse(
        ax,
        ime.center,
        ime.shape_matrix,
        color=colour,
        lw=1.6,
        ls=":",
        label="extended IME (MFE)" if multi else "IME (MFE)",
    )
    ax.plot(
        *np.asarray(case.force).T,
        "+",
        ms=9,
        mew=1.4,
        color="k",
        label="MJX sensor readings (overlapping at the vertices)",
    )
    _force_axes(ax)
    return [np.asarray(poly.vertices)[: int(poly.count)], _plot.ellipse_points(ime.center, ime.shape_matrix)]


def sensor_forces_figures(result, folder):
    """Figs. 12-14: per posture, the three actuator sets' polygons, MFEs and sensor readings.

    The paper's cases (the experimental arm's sets at :data:`~jaxime.planar.PAPER_POSTURES`) give
    one figure per posture, ``sensor_fig12.png`` to ``sensor_fig14.png``; any other arm in the
    result (the redundant arm of :func:`~jaxime.sim.verify_sensor`, a custom one) one figure,
    ``sensor_<arm>.png``, with a row per actuator set and a column per posture.

    Args:
      result: :func:`~jaxime.sim.verify_sensor`'s (or :func:`~jaxime.sim.check_sensor`'s) :class:`~jaxime.sim.SensorCheck`.
      folder: where the files go (written atomically).

    Returns:
      The paths written.
    """
    known = experiment_actuations()
    paper = [c for c in result.cases if _is_paper(c)]
    others = [c for c in result.cases if not _is_paper(c)]
    actuations = list(dict.fromkeys(c.actuation for c in paper))
    paths = []
    with _plot.style():
        for pname in dict.fromkeys(c.posture for c in paper):
            fig = _plot.figure(14, 6.6)
            axes = np.atleast_1d(fig.subplots(1, len(actuations)))
            allpts = []
            for ax, aname, colour in zip(axes, actuations, SET_COLOURS, strict=False):
                case = next(c for c in paper if (c.actuation, c.posture) == (aname, pname))
                allpts += _sensor_panel(ax, case, colour, has_multi_joint_actuator(known[aname]))
                ax.set_title(f"{aname} N m\nlargest error {np.max(case.rel_error):.1e} (relative)")
            _limits(axes, allpts)
            _legends(fig, axes, 0.2)
            fig.suptitle(
                f"Section IV, {pname}: forces at a sensor holding the end point of the experimental arm, q = {_fmt_q(case.q)}\n"
                f"each command maximises the force in one of {len(case.force)} directions, so every reading lands on a polygon vertex"
            )
            path = os.path.join(folder, f"sensor_{_posture_slug(pname)}.png")
            files.save_figure(fig, path)
            paths.append(path)
        for arm in dict.fromkeys(c.arm for c in others):
            mine = [c for c in others if c.arm == arm]
            sets, postures = (
                list(dict.fromkeys(c.actuation for c in mine)),
                list(dict.fromkeys(c.posture for c in mine)),
            )
            fig = _plot.figure(max(4.3 * len(postures) + 0.4, 10.5), 4.3 * len(sets) + 1.6)
            axes = fig.subplots(len(sets), len(postures), squeeze=False)
            for row, aname in enumerate(sets):
                allpts = []
                for col, pname in enumerate(postures):
                    case = next(c for c in mine if (c.actuation, c.posture) == (aname, pname))
                    allpts += _sensor_panel(axes[row, col], case, SET_COLOURS[row % len(SET_COLOURS)], True)
                    r = _row(result, case)
                    axes[row, col].set_title(
                        f"{aname}\n{pname} = {_fmt_q(case.q)}\nlargest error {r.max_rel_error:.1e}, holds {r.max_holding:.1e} N m",
                        fontsize=9.5,
                    )
                _limits(axes[row], allpts)
            handles, labels = axes[0, 0].get_legend_handles_labels()
            fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=9, frameon=False)
            fig.suptitle(
                f"Set-up 2 for the {arm} arm: a sensor holds the end point, at rest, {case.reading} reading (static equilibrium)\n"
                f"commands at the polygon's vertices ({len(case.force)} directions); its other joints held, the holds carry what the commands leave"
            )
            path = os.path.join(folder, f"sensor_{re.sub(r'[^0-9A-Za-z]+', '_', arm).strip('_')}.png")
            files.save_figure(fig, path)
            paths.append(path)
    return paths


def actuator_torques_figures(result, folder):
    """Figs. 10 and 11: each actuator's torque against ``theta_msl`` for the commands behind Figs. 12-14.

    The commands are the ones the simulation ran (:attr:`~jaxime.sim.SensorCase.ctrl` of the paper's
    cases): for the force direction ``theta_msl`` (evenly in ``[0, 2 pi)``), every actuator at its
    upper or lower bound, whichever maximises the force along that direction at the posture.

    Args:
      result: :func:`~jaxime.sim.verify_sensor`'s (or :func:`~jaxime.sim.check_sensor`'s) :class:`~jaxime.sim.SensorCheck`.
      folder: where ``sensor_fig10.png`` (the sets with a bi-articular actuator) and
        ``sensor_fig11.png`` (the conventional arm) go.

    Returns:
      The paths written.
    """
    known = experiment_actuations()
    paper = [c for c in result.cases if _is_paper(c)]
    actuations, postures = (
        list(dict.fromkeys(c.actuation for c in paper)),
        list(dict.fromkeys(c.posture for c in paper)),
    )
    colour = dict(zip(actuations, SET_COLOURS, strict=False))
    groups = (
        ("sensor_fig10.png", "arm with the bi-articular driving mechanism (paper's Fig. 10)", [a for a in actuations if has_multi_joint_actuator(known[a])]),
        ("sensor_fig11.png", "conventional arm (paper's Fig. 11)", [a for a in actuations if not has_multi_joint_actuator(known[a])]),
    )  # fmt: skip
    paths = []
    with _plot.style():
        for name, what, sets in groups:
            if not sets:
                continue
            names = known[sets[0]].names or tuple(f"motor {i + 1}" for i in range(known[sets[0]].n_actuators))
            rows = len(names)
            fig = _plot.figure(4.2 * len(postures) + 0.6, 1.9 * rows + 2.2)
            axes = fig.subplots(rows, len(postures), sharex=True, sharey="row", squeeze=False)
            for col, pname in enumerate(postures):
                for aname in sets:
                    case = next(c for c in paper if (c.actuation, c.posture) == (aname, pname))
                    ctrl = np.asarray(case.ctrl, float)
                    k = ctrl.shape[0]
                    theta = 2 * np.pi * np.arange(k) / k
                    for row in range(rows):
                        ax = axes[row, col]
                        ax.step(np.append(theta, 2 * np.pi), np.append(ctrl[:, row], ctrl[0, row]), where="post", color=colour[aname], lw=1.6,
                                label=f"{aname} N m")  # fmt: skip
                        ax.plot(theta, ctrl[:, row], ".", color=colour[aname], ms=4)
                for row in range(rows):
                    ax = axes[row, col]
                    ax.axhline(0, color="0.8", lw=0.7, zorder=0)
                    ax.grid(alpha=0.25)
                    if col == 0:
                        ax.set_ylabel(f"{names[row]} [N m]")
                axes[0, col].set_title(f"posture of {pname}\nq = {_fmt_q(case.q)}", fontsize=10)
                _plot.pi_ticks(axes[-1, col].xaxis, 0, 2 * np.pi)
                axes[-1, col].set_xlabel(r"$\theta_{msl}$, direction of the force [rad]")
                axes[-1, col].set_xlim(0, 2 * np.pi)
            handles, labels = axes[0, 0].get_legend_handles_labels()
            fig.legend(
                handles[: len(sets)],
                labels[: len(sets)],
                loc="outside lower center",
                ncols=len(sets),
                fontsize=9.5,
                frameon=False,
            )
            fig.suptitle(
                f"Torque of the actuators, {what}: the {k} commands behind Figs. 12-14\n"
                "each actuator at a bound, the one that maximises the force along θ_msl (the commands MJX runs)"
            )
            path = os.path.join(folder, name)
            files.save_figure(fig, path)
            paths.append(path)
    return paths
