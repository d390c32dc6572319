"""Figures of the posture search and the actuator design, with their numbers (``jaxime reproduce``)."""

import os
import time

from ._design import design_figure
from ._search import best_posture_map_figure, search_vs_grid_figure

#: ``(key in the numbers, file, caption)`` of each figure, in order.
FIGURES = (
    ("search", "posture_search_vs_grid.png", "Gradient posture search vs brute-force grids for every objective (2-link free, 3-link at a target): at least as good, and the time each takes."),
    ("map", "best_posture_map.png", "Best w_m and force along +x reachable at each point of a 3-link arm's workspace (one batched search along the self-motion manifolds), and the gain of six animal-like actuators over three motors."),
    ("design", "actuator_design.png", "The split of a 2 N m budget between two mono- and one bi-articular actuator that maximises the mean and the worst w_m over a task region, by gradient, over the scanned simplex."),
)  # fmt: skip


def optimisation_figures(out_dir, quick=False):
    """Writes the posture-search, best-posture-map and actuator-design figures into ``out_dir``.

    Each PNG is written atomically. ``quick`` uses coarser grids and fewer cases (well under a
    minute together on a 2-core CPU, compilation included).

    Returns:
      A dict of plain numbers by figure, with ``captions`` (file -> one line) and ``seconds``.
    """
    os.makedirs(out_dir, exist_ok=True)
    writers = {"search": search_vs_grid_figure, "map": best_posture_map_figure, "design": design_figure}
    out, seconds = {}, {}
    for key, name, _ in FIGURES:
        t0 = time.perf_counter()
        out[key] = writers[key](os.path.join(out_dir, name), quick=quick)
        seconds[key] = time.perf_counter() - t0
    out["captions"] = {name: caption for _, name, caption in FIGURES}
    out["seconds"] = seconds
    return out
