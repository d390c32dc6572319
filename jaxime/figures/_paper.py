"""The paper's numbers and its torque-set figure (Fig. 3), computed by the library."""

import jax.numpy as jnp
import numpy as np

from ..core import Actuation, torque_ellipse, zonotope_vertices
from ..planar import (
    PAPER_INV_MASS,
    PAPER_POSTURES,
    PlanarArm,
    experiment_actuations,
    extended_ime,
    force_polytope,
    simulation_actuations,
)
from . import _files as files
from . import _plot as plot
from ._cases import has_multi_joint_actuator

#: The simulation arm's postures in the tables: Fig. 5's and Fig. 12's [rad].
SIMULATION_POSTURES = ((np.pi / 6, 2 * np.pi / 3), PAPER_POSTURES["Fig. 12"])


def _row(arm, act, q, inv_mass):
    ime = extended_ime(arm, act, jnp.asarray(q), inv_mass=inv_mass)
    poly = force_polytope(arm, act, jnp.asarray(q), inv_mass=inv_mass)
    return {k: float(getattr(ime, k)) for k in ("c_omp", "w_v", "w_m", "w_r")} | {"inradius": float(poly.inradius)}


def paper_tables():
    """Indices of the paper's arms, in the precision JAX computes in (float64 when x64 is on).

    Returns:
      ``{"experiment": rows, "simulation": rows}``: the experimental arm (Table IV) at its three
      postures with the end point held (the force sensor), and the simulation arm (Table I) at
      ``Mp = 0.5 kg``; each row ``posture``/``q``, ``actuation``, ``c_omp``, ``w_v``, ``w_m``,
      ``w_r`` and the polygon's ``inradius``.
    """
    exp = PlanarArm.paper_experiment()
    rows = []
    for fig, q in PAPER_POSTURES.items():
        for name, act in experiment_actuations().items():
            rows.append({"posture": fig, "q": list(q), "actuation": name} | _row(exp, act, q, 0.0))
    sim = PlanarArm.paper_simulation()
    sim_rows = []
    for q in SIMULATION_POSTURES:
        for name, act in simulation_actuations().items():
            sim_rows.append({"q": [float(v) for v in q], "actuation": name} | _row(sim, act, q, PAPER_INV_MASS))
    return {"experiment": rows, "simulation": sim_rows}


def torque_sets():
    """Fig. 3's actuator sets: ``{title: Actuation}`` (the paper's two, a big bi-articular one, six pull-only muscles)."""
    paper = list(simulation_actuations().values())
    conventional = next(a for a in paper if not has_multi_joint_actuator(a))
    biarticular = next(a for a in paper if has_multi_joint_actuator(a))
    return {
        "conventional\nlimits 1, 1 N m": conventional,
        "bi-articular\nlimits 2/3, 2/3, 2/3 N m": biarticular,
        "big bi-articular\nlimits 0.5, 0.5, 1 N m": Actuation.biarticular((0.5, 0.5, 1.0)),
        "antagonistic muscles (pull only)\n6 muscles, 0 to 0.5 N m each": Actuation.create(
            [[1.0, -1.0, 0.0, 0.0, 1.0, -1.0], [0.0, 0.0, 1.0, -1.0, 1.0, -1.0]],
            lower=np.zeros(6),
            upper=np.full(6, 0.5),
        ),
    }


def torque_sets_figure(path):
    """Fig. 3: each actuator set's joint-torque polygon with its inscribed ellipse.

    Args:
      path: the PNG path (written atomically).
    """
    sets = torque_sets()
    t = np.linspace(0, 2 * np.pi, 200)
    circle = np.stack([np.cos(t), np.sin(t)], -1)
    with plot.style():
        fig = plot.figure(13, 3.8)
        axes = fig.subplots(1, len(sets))
        for ax, (title, act) in zip(axes, sets.items(), strict=False):
            v = np.asarray(zonotope_vertices(act))
            ell = torque_ellipse(act)
            w, u = np.linalg.eigh(np.asarray(ell.shape_matrix))
            pts = np.asarray(ell.center) + circle @ (u * np.sqrt(np.clip(w, 0, None))).T
            ax.fill(*np.vstack([v, v[:1]]).T, color="tab:blue", alpha=0.15, lw=0)
            ax.plot(*np.vstack([v, v[:1]]).T, color="tab:blue", lw=2, label="reachable torques")
            ax.plot(*pts.T, color="tab:red", lw=2, label=f"inscribed ellipse, c_omp = {float(ell.c_omp):.3f}")
            ax.plot(*np.asarray(ell.center), "k+", ms=8)
            ax.set_title(title, fontsize=10)
            ax.set_xlabel("joint 1 torque [N m]")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7.5, loc="upper left")
            lim = 1.25 * np.max(np.abs(v))
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, 1.45 * lim)
        axes[0].set_ylabel("joint 2 torque [N m]")
        fig.suptitle(
            "Joint torques the actuators can produce, and the ellipse the extended IME maps (paper's Fig. 3)",
            fontsize=11,
        )
        files.save_figure(fig, path)
