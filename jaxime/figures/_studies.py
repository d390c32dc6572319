"""The studies beyond the paper's single postures, written together: each a figure and its numbers."""

import os
import time

from ._field import ellipse_field_figure
from ._gradient import gradient_figure
from ._holding import holding_figure
from ._load import load_sweep_figure
from ._maps import joint_space_figure, workspace_figure
from ._vertical import vertical_plane_figure

#: ``(key in the numbers, file, caption)`` of each study, in order.
FIGURES = (
    ("joint_space", "joint_space_maps.png", "Indices (w_v, w_m, w_r, polygon inradius) over joint space for the conventional and bi-articular arm at the paper's 0.5 kg load, and their ratio; bands: they depend on q2 only."),
    ("workspace", "workspace_maps.png", "w_m and the polygon inradius over the Cartesian workspace (inverse kinematics, both elbow branches agree), conventional vs bi-articular, and their ratio."),
    ("ellipse_field", "ellipse_field.png", "Force ellipses and exact force polygons at 15 workspace points for both arms: the direction of the force sets, which the scalar maps cannot show."),
    ("vertical_plane", "vertical_plane.png", "Arm in a vertical plane pushing on the environment: the force available in every direction while it holds itself up, per elbow branch; grey where it cannot hold itself."),
    ("gradient", "gradient_map.png", "Gradient of w_m with respect to posture (jax.grad over the grid) for a 3-link arm with 6 animal-like actuators, as arrows over the w_m map."),
    ("load_sweep", "load_sweep.png", "Indices and ellipses as the load goes from 0 (DME, acceleration space) to infinite mass (MFE, force space) at the paper's Fig. 12 posture."),
    ("holding_3link", "holding_3link.png", (
        "A 3-link arm in a vertical plane (motors of 6, 4, 2 N m), end point held, over its workspace, each end point over its self-motion "
        "manifold: the share r² of the torque ellipse spent holding the arm at the best and the worst posture, where the min-norm reading says "
        "it cannot hold itself (the dynamic reading never does), and the best min-norm against the best dynamic w_m. "
        "For a designer: along one end point's self-motion the cost of holding the arm ranges from almost nothing to more than the whole "
        "torque ellipse, so choose the posture with that cost in view, not only the reach. "
        "Size the actuators by the min-norm (static) force, which the arm can apply while holding still; the dynamic reading is larger only "
        "because it counts force produced while the null-space joints accelerate."
    )),
)  # fmt: skip


def study_figures(out_dir, quick=False):
    """Writes the study figures (PNG) and their numbers (one ``.npz`` each) into ``out_dir``.

    Each file is written atomically: it is either complete or absent.

    Args:
      out_dir: folder (created if needed).
      quick: coarser grids (for tests and previews).

    Returns:
      A dict of plain numbers by figure, with ``captions`` (file -> one line), ``files`` and
      ``seconds``.
    """
    os.makedirs(out_dir, exist_ok=True)
    if quick:
        n = {"joint": 64, "work": 96, "grad": 40, "sweep": 61, "hold": 24, "samples": 24}
    else:
        n = {"joint": 200, "work": 240, "grad": 96, "sweep": 241, "hold": 64, "samples": 96}
    steps = {
        "joint_space": (joint_space_figure, {"n": n["joint"]}),
        "workspace": (workspace_figure, {"n": n["work"]}),
        "ellipse_field": (ellipse_field_figure, {}),
        "vertical_plane": (vertical_plane_figure, {"n": n["work"]}),
        "gradient": (gradient_figure, {"n": n["grad"], "arrows": 16 if not quick else 13}),
        "load_sweep": (load_sweep_figure, {"n": n["sweep"]}),
        "holding_3link": (holding_figure, {"n": n["hold"], "samples": n["samples"]}),
    }
    out, seconds = {}, {}
    for key, name, _ in FIGURES:
        fn, kw = steps[key]
        t0 = time.perf_counter()
        out[key] = fn(os.path.join(out_dir, name), **kw)
        seconds[key] = time.perf_counter() - t0
    out["captions"] = {name: caption for _, name, caption in FIGURES}
    out["files"] = [f for _, name, _ in FIGURES for f in (name, name[:-4] + ".npz")]
    out["seconds"] = seconds
    return out
