"""``jaxime reproduce``: the paper's results and the extended studies, as figures, data and a report."""

import json
import os
import tempfile
import time

import numpy as np

#: One line per figure for the report: file name -> what it shows.
CAPTIONS = {
    "fig3_torque_sets.png": "Joint-torque polygons of each actuator set and the inscribed ellipse (paper's Fig. 3); c_omp scales the ellipse until it touches the polygon.",
}


def save_figure(fig, path, dpi=120):
    """Writes a matplotlib figure atomically (a temporary file in the same folder, then a rename)."""
    import matplotlib.pyplot as plt

    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".png", dir=folder)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.remove(tmp)


def write_text(path, text):
    """Writes a text file atomically."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=folder)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.ndarray, np.generic)):
        return _jsonable(x.tolist())
    if isinstance(x, float) and not np.isfinite(x):
        return str(x)
    return x


def _step_paper(out, quick):
    from ._paper import paper_tables, torque_sets_figure

    tables = paper_tables()
    torque_sets_figure(os.path.join(out, "fig3_torque_sets.png"), save_figure)
    write_text(os.path.join(out, "paper_indices.json"), json.dumps(_jsonable(tables), indent=1))
    return {"paper": tables}


def _step_verify(out, quick):
    from ..sim import verify_load, verify_sensor
    from ._sim import load_forces_figure, sensor_forces_figures

    load = verify_load(quick=quick)
    sensor = verify_sensor(quick=quick)
    load_forces_figure(load, os.path.join(out, "load_fig5.png"))
    sensor_forces_figures(sensor, out)
    rows = {"load_on_end_point": {}, "force_sensor": {}}
    for r in load["rows"]:
        rows["load_on_end_point"][f"{r['case']}, {r['actuation']}"] = r["max_rel_error"]
    for r in sensor["rows"]:
        rows["force_sensor"][f"{r['actuation']}, {r['posture']}"] = r["max_rel_error"]
    write_text(os.path.join(out, "verify.json"), json.dumps(_jsonable({"load": load["rows"], "sensor": sensor["rows"]}), indent=1))
    clipped = sum(r["clipped"] for r in load["rows"]) + sum(r["clipped"] for r in sensor["rows"])
    captions = {
        "load_fig5.png": "Section III (paper's Fig. 5): a 0.5 kg load on the end point. Exact force polygon, extended IME, the two conventional readings "
        "(ignoring the bi-articular actuator; treating its torque as independent on both joints), and the forces MJX simulates for commands at the polygon's corners and edges.",
        "sensor_fig12.png": "Section IV (paper's Fig. 12), posture (0.765, 1.567): the three actuator sets of the experimental arm; polygon, ellipse, and the force sensor's readings (+) from MJX for 40 directions.",
        "sensor_fig13.png": "Paper's Fig. 13, extended posture (1.013, 1.115): as Fig. 12.",
        "sensor_fig14.png": "Paper's Fig. 14, flexed posture (0.460, 2.213): as Fig. 12.",
    }
    return {
        "verify": {
            "load_max_rel_error": load["max_rel_error"],
            "sensor_max_rel_error": sensor["max_rel_error"],
            "clipped_commands": clipped,
            "max relative error by case": rows,
            "captions": captions,
        }
    }


def _step_studies(out, quick):
    from ._studies import study_figures

    return {"studies": study_figures(out, quick=quick)}


def _step_optimisation(out, quick):
    from ._optim import optimisation_figures

    return {"optimisation": optimisation_figures(out, quick=quick)}


def _step_models(out, quick):
    from ._models import mujoco_model_figures

    return {"models": mujoco_model_figures(out, quick=quick)}


STEPS = (
    ("paper's indices and torque sets (Fig. 3)", _step_paper, True),
    ("simulated forces in MJX (Figs. 5, 12-14)", _step_verify, True),
    ("workspace maps, gradient field, load sweep", _step_studies, True),
    ("posture search and actuator design", _step_optimisation, True),
    ("models written by others (optional extra)", _step_models, False),
)


def check_output_folder(out):
    """Creates ``out`` if needed and checks it can be written; raises ``OSError`` with a plain message."""
    try:
        os.makedirs(out, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".write-test-", dir=out)
        os.close(fd)
        os.remove(tmp)
    except OSError as e:
        raise OSError(f"--out: cannot write to {out!r} ({e.strerror or e})") from None


def reproduce(out="results", quick=False, log=print):
    """Runs every step, writing figures, data and ``summary.md`` into ``out``.

    Returns:
      ``(numbers, failures)``: the key numbers by step, and ``(step, message)`` pairs.
    """
    import jax

    jax.config.update("jax_enable_x64", True)
    check_output_folder(out)
    numbers, failures, timings = {}, [], []
    t_all = time.perf_counter()
    for i, (name, fn, required) in enumerate(STEPS, 1):
        t0 = time.perf_counter()
        log(f"[{i}/{len(STEPS)}] {name} ...", flush=True) if log is print else log(f"[{i}/{len(STEPS)}] {name} ...")
        try:
            numbers.update(fn(out, quick))
            dt = time.perf_counter() - t0
            timings.append((name, dt, "done"))
            log(f"      done in {dt:.1f} s")
        except ImportError as e:
            dt = time.perf_counter() - t0
            status = "skipped (optional packages not installed)" if not required else f"failed: {e}"
            timings.append((name, dt, status))
            (failures.append((name, str(e))) if required else None)
            log(f"      {status}")
        except Exception as e:  # a failed step must not stop the others or half-write the report
            dt = time.perf_counter() - t0
            timings.append((name, dt, f"failed: {type(e).__name__}: {e}"))
            failures.append((name, f"{type(e).__name__}: {e}"))
            log(f"      failed: {type(e).__name__}: {e}")
    total = time.perf_counter() - t_all
    write_text(os.path.join(out, "numbers.json"), json.dumps(_jsonable(numbers), indent=1))
    write_text(os.path.join(out, "summary.md"), _summary(out, numbers, timings, total, quick))
    log(f"wrote {os.path.join(out, 'summary.md')} ({total:.1f} s in all)")
    return numbers, failures


def _table(rows, cols, fmt="{:.4g}"):
    head = "| " + " | ".join(c for c, _ in cols) + " |\n|" + "---|" * len(cols) + "\n"
    body = ""
    for r in rows:
        cells = []
        for _, key in cols:
            v = r.get(key, "")
            cells.append(fmt.format(v) if isinstance(v, float) else str(v))
        body += "| " + " | ".join(cells) + " |\n"
    return head + body


def _flat(d, prefix=""):
    """Scalar entries of nested numbers as ``(dotted key, value)`` rows."""
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += _flat(v, key + ".")
        elif isinstance(v, (int, float, str, np.generic)) and not isinstance(v, bool):
            rows.append((key, v))
    return rows


def _summary(out, numbers, timings, total, quick):
    lines = ["# jaxime: reproduced results", ""]
    lines.append(f"Made by `jaxime reproduce{' --quick' if quick else ''}` in {total:.0f} s. Every number below is computed by the library; figures are in this folder.")
    lines += ["", "## Steps", "", "| step | time [s] | status |", "|---|---|---|"]
    lines += [f"| {name} | {dt:.1f} | {status} |" for name, dt, status in timings]
    paper = numbers.get("paper")
    if paper:
        cols = [("posture", "posture"), ("actuation", "actuation"), ("c_omp", "c_omp"), ("w_v", "w_v"), ("w_m [N]", "w_m"), ("w_r", "w_r"), ("inradius [N]", "inradius")]
        lines += ["", "## The experimental arm (Table IV), infinite load (force sensor)", "", _table(paper["experiment"], cols)]
        cols = [("q [rad]", "q"), ("actuation", "actuation"), ("c_omp", "c_omp"), ("w_v", "w_v"), ("w_m [N]", "w_m"), ("w_r", "w_r"), ("inradius [N]", "inradius")]
        rows = [dict(r, q="(" + ", ".join(f"{v:.3f}" for v in r["q"]) + ")") for r in paper["simulation"]]
        lines += ["## The simulation arm (Table I), load 0.5 kg", "", _table(rows, cols)]
    for step, values in numbers.items():
        if step == "paper" or not isinstance(values, dict):
            continue
        caps = values.get("captions", {})
        CAPTIONS.update(caps)
        rows = [(k, v) for k, v in _flat({k: v for k, v in values.items() if k != "captions"})]
        if rows:
            lines += [f"## Numbers: {step}", "", "| quantity | value |", "|---|---|"]
            lines += [f"| {k} | {v:.6g} |" if isinstance(v, (float, np.floating)) else f"| {k} | {v} |" for k, v in rows]
            lines.append("")
    lines += ["## Figures", ""]
    for name in sorted(f for f in os.listdir(out) if f.endswith(".png")):
        cap = CAPTIONS.get(name, "")
        lines += [f"### {name}", "", f"![{name}]({name})", "", cap, ""]
    return "\n".join(lines) + "\n"
