"""The load sweep: the extended IME from the DME (``Mp = 0``) to the MFE (``Mp = inf``) at one posture."""

import jax
import numpy as np

from ..core import ExtendedIME, Polytope
from ..core.internal import pytree_dataclass
from ..planar import PAPER_INV_MASS, PAPER_POSTURES, PlanarArm
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from ._batch import evaluate
from ._cases import as_cases, paper_cases

#: The experimental posture of the paper's Fig. 12 [rad].
PAPER_POSTURE = PAPER_POSTURES["Fig. 12"]


@pytree_dataclass
class LoadSweep:
    """Force- and acceleration-space IMEs of one actuation over load masses (numpy leaves).

    Attributes:
      force, acceleration: over the swept masses ``(n,)``.
      mfe, dme: the exact ends, ``inv_mass = 0`` (force space) and ``mass = 0`` (acceleration space).
      near_mfe, near_dme: at ``Mp = 1e9`` kg and ``Mp = 1e-9`` kg.
      force_drawn, acceleration_drawn: at the drawn masses ``(D,)`` (``inf``: the MFE; its
        acceleration-space entry is that of ``mass = 0``, not drawn).
      polytope: the exact polygon at the infinite load.
    """

    force: ExtendedIME
    acceleration: ExtendedIME
    mfe: ExtendedIME
    dme: ExtendedIME
    near_mfe: ExtendedIME
    near_dme: ExtendedIME
    force_drawn: ExtendedIME
    acceleration_drawn: ExtendedIME
    polytope: Polytope


def load_sweep(arm, actuation, q, masses, drawn):
    """:class:`LoadSweep` over ``masses`` and at the exact and nearly exact ends, in one call."""
    finite = np.isfinite(drawn)
    inv = np.concatenate([1 / masses, [0.0, 1e-9], np.where(finite, 1 / np.where(finite, drawn, 1), 0)])
    mass = np.concatenate([masses, [0.0, 1e-9], np.where(finite, drawn, 0)])
    ev = evaluate(arm, actuation, q, inv, mass)
    n = len(masses)
    force, acc = ev.force, ev.acceleration

    def pick(tree, i):
        return jax.tree_util.tree_map(lambda x: x[i], tree)

    sl, d = slice(0, n), slice(n + 2, None)
    return LoadSweep(pick(force, sl), pick(acc, sl), pick(force, n), pick(acc, n), pick(force, n + 1), pick(acc, n + 1),
                     pick(force, d), pick(acc, d), ev.take(n).polytope)  # fmt: skip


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
    note = grids.SIMULATION_ARM if arm is None else grids.arm_text(arm)
    arm = PlanarArm.paper_simulation() if arm is None else arm
    cases = as_cases(cases, paper_cases())
    masses = np.logspace(-3, 3, n)
    q = np.asarray(q, float)
    drawn = np.asarray(drawn, float)
    res = {c.key: load_sweep(arm, c.actuation, q, masses, drawn) for c in cases}
    out = {"q": [float(v) for v in np.asarray(q)]}
    arrays = {"masses": masses, "drawn": drawn}
    idx = ("w_m", "w_v", "w_r")
    for tag, s in res.items():
        force, acc, mfe, dme, near_mfe, near_dme = s.force, s.acceleration, s.mfe, s.dme, s.near_mfe, s.near_dme
        o = {}
        for k in idx:
            o[f"mfe_vs_1e9kg_{k}"] = _rel(getattr(near_mfe, k), getattr(mfe, k))
            o[f"dme_vs_1e-9kg_{k}"] = _rel(getattr(near_dme, k), getattr(dme, k))
            o[f"mfe_vs_1e3kg_{k}"] = _rel(getattr(force, k)[-1], getattr(mfe, k))
            o[f"dme_vs_1e-3kg_{k}"] = _rel(getattr(acc, k)[0], getattr(dme, k))
            arrays.update(
                {
                    f"{tag}_force_{k}": np.asarray(getattr(force, k)),
                    f"{tag}_acc_{k}": np.asarray(getattr(acc, k)),
                    f"{tag}_mfe_{k}": np.asarray(getattr(mfe, k)),
                    f"{tag}_dme_{k}": np.asarray(getattr(dme, k)),
                }
            )
        o["mfe_vs_1e9kg_matrix"] = _rel(near_mfe.matrix, mfe.matrix)
        o["dme_vs_1e-9kg_matrix"] = _rel(near_dme.matrix, dme.matrix)
        o["space_mismatch"] = max(_rel(np.asarray(acc.w_m) * masses, force.w_m), _rel(acc.w_r, force.w_r))
        o["mfe_w_m_N"], o["dme_w_m_m_s2"] = float(mfe.w_m), float(dme.w_m)
        out[tag] = o
    first, second = (c.key for c in cases)
    out["ratio_w_m_at_mfe"] = float(res[second].mfe.w_m / res[first].mfe.w_m)
    out["ratio_w_m_at_dme"] = float(res[second].dme.w_m / res[first].dme.w_m)

    png, npz = grids.npz_path(path)
    import matplotlib

    mass_colours = matplotlib.colormaps["plasma"](np.linspace(0.0, 0.82, len(drawn) + 1))  # [0, drawn...]
    with plot.style():
        fig = plot.figure(12.5, 12.2)
        top, bottom = fig.subfigures(2, 1, height_ratios=[1.9, 1.0])
        gs = top.add_gridspec(2, 3)
        ax_fm, ax_fv = top.add_subplot(gs[0, 0]), top.add_subplot(gs[0, 1])
        ax_am, ax_av = top.add_subplot(gs[1, 0], sharex=ax_fm), top.add_subplot(gs[1, 1], sharex=ax_fm)
        ax_r = top.add_subplot(gs[:, 2], sharex=ax_fm)
        for c in cases:
            force, acc, mfe, dme, colour = (
                res[c.key].force,
                res[c.key].acceleration,
                res[c.key].mfe,
                res[c.key].dme,
                c.colour,
            )
            for ax, k, space, end in (
                (ax_fm, "w_m", force, mfe),
                (ax_fv, "w_v", force, mfe),
                (ax_am, "w_m", acc, dme),
                (ax_av, "w_v", acc, dme),
            ):
                ax.loglog(masses, getattr(space, k), color=colour, lw=2, label=c.label)
                ax.axhline(float(getattr(end, k)), color=colour, ls=":", lw=1.5)
            ax_r.semilogx(masses, force.w_r, color=colour, lw=2, label=c.label)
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
        ax_fm.legend(
            handles=[
                *ax_fm.get_lines()[:1],
                ax_fm.get_lines()[2],
                Line2D([], [], color="0.3", ls=":", label="MFE value (Mp = ∞, exact)"),
            ],
            loc="lower right",
            fontsize=9,
        )
        ax_am.legend(
            handles=[
                Line2D([], [], color="0.3", ls=":", label="DME value (Mp = 0, exact)"),
                Line2D([], [], color="0.6", lw=0.8, label="paper's load 0.5 kg"),
            ],
            loc="lower left",
            fontsize=9,
        )
        ax_r.legend(
            handles=[
                Line2D([], [], color="0.3", ls=":", label="MFE (Mp = ∞)"),
                Line2D([], [], color="0.3", ls="-.", label="DME (Mp = 0)"),
                Line2D([], [], color="0.3", ls="", marker="o", ms=3.5, mfc="white", label="acceleration space"),
            ],
            loc="upper left",
            fontsize=9,
        )

        axes = bottom.subplots(1, 4)
        for j, c in enumerate(cases):
            s = res[c.key]
            dme, f_drawn, a_drawn, poly = s.dme, s.force_drawn, s.acceleration_drawn, s.polytope
            axf, axa = axes[j], axes[2 + j]
            for i, m in enumerate(drawn):
                lab = "∞" if np.isinf(m) else f"{m:g}"
                plot.draw_ellipse(
                    axf,
                    f_drawn.center[i],
                    f_drawn.shape_matrix[i],
                    color=mass_colours[i + 1],
                    lw=1.8,
                    label=f"{lab} kg",
                )
            plot.draw_polygon(axf, poly.vertices, poly.count, color="k", lw=1, ls="--", label="polygon, ∞ kg")
            for m in np.concatenate([[0.0], drawn[np.isfinite(drawn)]]):
                k = 0 if m == 0 else 1 + int(np.nonzero(drawn == m)[0][0])
                plot.draw_ellipse(
                    axa,
                    a_drawn.center[k - 1] if m else dme.center,
                    a_drawn.shape_matrix[k - 1] if m else dme.shape_matrix,
                    color=mass_colours[k],
                    lw=1.8,
                    label=("0 kg (DME)" if m == 0 else f"{m:g} kg"),
                )
            short = c.key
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
        handles += [
            Line2D([], [], color=mass_colours[i + 1], lw=1.8, label=("∞ kg (MFE)" if np.isinf(m) else f"{m:g} kg"))
            for i, m in enumerate(drawn)
        ]
        handles.append(Line2D([], [], color="k", lw=1, ls="--", label="exact polygon, ∞ kg"))
        bottom.legend(
            handles=handles,
            loc="outside lower center",
            ncols=len(handles),
            title="load mass Mp",
            fontsize=9.5,
            frameon=False,
        )
        fig.suptitle(
            f"Load sweep at q = ({float(q[0]):.3f}, {float(q[1]):.3f}) rad: from the DME (Mp = 0) to the MFE (Mp = ∞)",
            fontweight="bold",
        )
        oc, ob = out[first], out[second]
        grids.caption(
            fig,
            f"{note}, at rest; {cases[0].label} and {cases[1].label}. "
            "Force-space indices tend to the MFE's (dotted) as Mp → ∞ and vanish as Mp → 0; acceleration-space indices tend to "
            "the DME's (dotted) as Mp → 0. Ends checked: at 1e3 kg w_m is within "
            f"{max(oc['mfe_vs_1e3kg_w_m'], ob['mfe_vs_1e3kg_w_m']):.1e} of the MFE value and at 1e-3 kg within "
            f"{max(oc['dme_vs_1e-3kg_w_m'], ob['dme_vs_1e-3kg_w_m']):.1e} of the DME value (at 1e9 / 1e-9 kg: "
            f"{max(oc['mfe_vs_1e9kg_matrix'], ob['mfe_vs_1e9kg_matrix']):.0e} / {max(oc['dme_vs_1e-9kg_matrix'], ob['dme_vs_1e-9kg_matrix']):.0e} "
            "in the ellipse matrix). (b) force ellipses, with the exact polygon of the infinite load; (c) acceleration "
            "ellipses (at Mp = ∞ the acceleration set shrinks to a point).",
            width=150,
        )
        files.save_arrays(npz, **arrays)
        files.save_figure(fig, png)
    return out
