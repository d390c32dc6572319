"""``jaxime reproduce``: the paper's results and the extended studies, as figures, data and a report.

:func:`reproduce` computes in whatever precision JAX is set to; the command line switches
float64 on before it calls it.
"""

import dataclasses
import functools
import math
import os
import signal
import tempfile
import time
import typing

import numpy as np

from . import _files as files

#: Captions of the figures the steps below do not caption themselves.
CAPTIONS = {
    "fig3_torque_sets.png": "Joint-torque polygons of each actuator set and the inscribed ellipse (paper's Fig. 3); c_omp scales the ellipse until it touches the polygon.",
}

VERIFY_CAPTIONS = {
    "load_fig5.png": "Section III (paper's Fig. 5): a 0.5 kg load on the end point. Exact force polygon, extended IME, the two conventional readings "
    "(ignoring the bi-articular actuator; treating its torque as independent on both joints), and the forces MJX simulates for commands at the polygon's corners and edges.",
    "sensor_fig10.png": "Paper's Fig. 10: the torque of each actuator of the two bi-articular sets against the force direction θ_msl, for the commands behind Figs. 12-14 "
    "(each actuator at a bound), at each of the three postures: exactly the commands MJX runs.",
    "sensor_fig11.png": "Paper's Fig. 11: the same for the conventional arm's two motors.",
    "sensor_fig12.png": "Section IV (paper's Fig. 12), posture (0.765, 1.567): the three actuator sets of the experimental arm; polygon, ellipse, and the force sensor's readings (+) from MJX for 40 directions.",
    "sensor_fig13.png": "Paper's Fig. 13, extended posture (1.013, 1.115): as Fig. 12.",
    "sensor_fig14.png": "Paper's Fig. 14, flexed posture (0.460, 2.213): as Fig. 12.",
}


def _step_paper(out, quick):
    from ._paper import paper_tables, torque_sets_figure

    tables = paper_tables()
    torque_sets_figure(os.path.join(out, "fig3_torque_sets.png"))
    files.write_json(os.path.join(out, "paper_indices.json"), tables)
    return {"paper": tables}


def _step_verify(out, quick):
    from ..planar import PAPER_POSTURES, simulation_actuations
    from ..sim import verify_load, verify_sensor
    from ._sim import actuator_torques_figures, load_forces_figure, sensor_forces_figures

    load = verify_load(quick=quick)
    sensor = verify_sensor(quick=quick)
    load_forces_figure(load, os.path.join(out, "load_fig5.png"))
    captions = dict(VERIFY_CAPTIONS)
    for path in sensor_forces_figures(sensor, out):
        captions.setdefault(os.path.basename(path), OTHER_SENSOR_CAPTION)
    actuator_torques_figures(sensor, out)
    paper_load = set(simulation_actuations())
    rows = {"load_on_end_point": {}, "force_sensor": {}}
    for r in load.rows:
        key = (
            f"{r.case}, {r.actuation}"
            if r.actuation in paper_load
            else f"{r.arm}, {r.case}, {r.actuation}, {r.reading}"
        )
        rows["load_on_end_point"][key] = r.max_rel_error
    for r in sensor.rows:
        key = f"{r.actuation}, {r.posture}" if r.posture in PAPER_POSTURES else f"{r.arm}, {r.actuation}, {r.posture}"
        rows["force_sensor"][key] = r.max_rel_error
    files.write_json(
        os.path.join(out, "verify.json"),
        {"load": [dataclasses.asdict(r) for r in load.rows], "sensor": [dataclasses.asdict(r) for r in sensor.rows]},
    )
    by_arm = {}
    for r in (*load.rows, *sensor.rows):
        kind = "load" if hasattr(r, "case") else "sensor"
        by_arm.setdefault(f"{kind}, {r.arm}", []).append(r.max_rel_error)
    return {
        "verify": {
            "load_max_rel_error": load.max_rel_error,
            "sensor_max_rel_error": sensor.max_rel_error,
            "max_rel_error_by_arm": {k: max(v) for k, v in by_arm.items()},
            "clipped_commands": sum(r.clipped for r in load.rows) + sum(r.clipped for r in sensor.rows),
            "max relative error by case": rows,
            "captions": captions,
        }
    }


OTHER_SENSOR_CAPTION = (
    "Set-up 2 for the redundant arm of the verification (3 links of 0.4/0.35/0.25 m in a vertical plane, jaxime.sim.redundant_arm): a "
    "sensor holds its end point at rest, read through the min-norm reading (static equilibrium); per actuator set and posture, the "
    "min-norm polygon and ellipse and MJX's readings for commands at the polygon's vertices, its other joints held (the holds carry "
    "what the commands leave: near nothing)."
)


def _step_studies(out, quick):
    from ._studies import study_figures

    return {"studies": study_figures(out, quick=quick)}


def _step_optimisation(out, quick):
    from ._optim import optimisation_figures

    return {"optimisation": optimisation_figures(out, quick=quick)}


def _step_models(out, quick):
    from ._models import mujoco_model_figures

    return {"models": mujoco_model_figures(out, quick=quick)}


def _step_spatial(out, quick):
    from ._spatial_map import spatial_figures

    return {"spatial": spatial_figures(out, quick=quick)}


#: ``(name, step, required)``: a required step that fails makes the run fail; an optional one
#: whose packages are missing is skipped.
STEPS = (
    ("paper's indices and torque sets (Fig. 3)", _step_paper, True),
    ("simulated forces in MJX (Figs. 5, 10-14)", _step_verify, True),
    ("workspace maps, gradient field, load sweep, a redundant arm holding itself", _step_studies, True),
    ("posture search and actuator design", _step_optimisation, True),
    ("models written by others (optional extra)", _step_models, False),
    ("a spatial arm: the Panda's 3-D force polytopes (optional extra: robots)", _step_spatial, False),
)

#: Seconds of each step's first run (``--quick``, one after the other, a 2-core CPU): steps
#: side by side start the longest first.
FIRST_RUN_SECONDS = {
    "_step_optimisation": 112,
    "_step_models": 86,
    "_step_verify": 54,
    "_step_spatial": 37,
    "_step_studies": 28,
    "_step_paper": 10,
}


def check_output_folder(out):
    """Creates ``out`` if needed and checks it can be written; raises ``OSError`` with a plain message."""
    try:
        os.makedirs(out, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".write-test-", suffix=files.TEMP_SUFFIX, dir=out)
        os.close(fd)
        os.remove(tmp)
    except OSError as e:
        raise OSError(f"--out: cannot write to {out!r} ({e.strerror or e})") from None


def reproduce(out="results", quick=False, log=None, jobs=1):
    """Runs every step, writing figures, data and ``summary.md`` into ``out``.

    Computes in the precision JAX is set to: the published numbers are float64, which the
    command line (``jaxime reproduce``) switches on before calling this.

    Args:
      out: the folder (created if needed). Hidden temporaries that a killed run left there are removed first.
      quick: coarser grids and fewer cases (a preview).
      log: called with one line of progress at a time (default: ``print``, flushed).
      jobs: how many steps run at once. 1: one after the other, in this process. More: in
        ``jobs`` worker processes (``spawn``), each taking the next step when it has finished
        one, with this process's float64 setting, dtype promotion and compilation cache; the
        steps share nothing but ``out``. A run whose programs are cached is mostly tracing, one
        core per process, so two cores take it in about two thirds of the time; XLA's
        compilation already uses every core, so a first run gains less. On a GPU each of the
        ``w = min(jobs, steps)`` workers takes ``0.75 / w`` of its memory
        (``XLA_PYTHON_CLIENT_MEM_FRACTION``) unless JAX's GPU memory variables are set. Other JAX settings made with ``jax.config.update`` do not
        reach the workers (environment variables do); a script that calls this with ``jobs > 1``
        needs the ``if __name__ == "__main__":`` guard that ``spawn`` asks for.

    Returns:
      ``(numbers, failures)``: the key numbers by step, and ``(step, message)`` pairs.
    """
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 1:
        raise ValueError(f"jobs: expected a whole number of at least 1, got {jobs!r}")
    log = functools.partial(print, flush=True) if log is None else log
    check_output_folder(out)
    stale = files.remove_stale_temporaries(out)
    if stale:
        log(f"removed {len(stale)} unfinished file(s) of an earlier run")
    t_all = time.perf_counter()
    steps = STEPS
    if jobs == 1:
        results = []
        for i, (name, fn, required) in enumerate(steps, 1):
            log(f"[{i}/{len(steps)}] {name} ...")
            results.append(_run_step(fn, required, out, quick))
            log(_status_line(results[-1]))
    else:
        results = _run_side_by_side(steps, out, quick, log, int(jobs))
    numbers, failures, timings = {}, [], []
    for (name, _, _), (found, status, failure, dt) in zip(steps, results, strict=True):
        numbers.update(found)
        timings.append((name, dt, status))
        if failure is not None:
            failures.append((name, failure))
    total = time.perf_counter() - t_all
    files.write_json(os.path.join(out, "numbers.json"), numbers)
    files.write_text(os.path.join(out, "summary.md"), summary(out, numbers, timings, total, quick))
    log(f"wrote {os.path.join(out, 'summary.md')} ({total:.1f} s in all)")
    return numbers, failures


class StepResult(typing.NamedTuple):
    numbers: dict
    status: str
    failure: str | None  # why a step that had to run did not finish; None: done or skipped
    seconds: float


def _run_step(fn, required, out, quick):
    """One step's :class:`StepResult`; a failure is caught and reported."""
    t0 = time.perf_counter()
    numbers, failure = {}, None
    try:
        numbers, status = fn(out, quick), "done"
    except ImportError as e:
        status = f"skipped (optional packages not installed: {e})" if not required else f"failed: {e}"
        failure = str(e) if required else None
    except Exception as e:  # noqa: BLE001 - a failed step must not stop the others or half-write the report
        status, failure = f"failed: {type(e).__name__}: {e}", f"{type(e).__name__}: {e}"
    return StepResult(numbers, status, failure, time.perf_counter() - t0)


def _status_line(result):
    return f"      {result.status} in {result.seconds:.1f} s" if result.status == "done" else f"      {result.status}"


def _run_side_by_side(steps, out, quick, log, jobs):
    """:func:`_run_step` of every step in ``jobs`` worker processes, the longest first; results in the steps' order.

    A worker that dies (killed, out of memory) takes the pool with it: the steps it left undone
    run again one at a time, each in a fresh process, so that only the step that stops its
    process fails.
    """
    order = sorted(range(len(steps)), key=lambda i: -FIRST_RUN_SECONDS.get(getattr(steps[i][1], "__name__", ""), 0))
    workers = min(jobs, len(steps))
    log(f"running {len(steps)} steps, {workers} at a time, in processes of their own")
    results = [None] * len(steps)
    undone = _in_workers(order, steps, out, quick, log, workers, results)
    if undone:
        log(f"a worker process stopped: running the {len(undone)} step(s) it left undone again, one at a time")
        for i in undone:
            _in_workers([i], steps, out, quick, log, 1, results, last_try=True)
    return results


def _in_workers(order, steps, out, quick, log, workers, results, last_try=False):
    """Runs ``steps[i]`` for ``i`` in ``order`` in a pool of ``workers``, filling ``results``; returns those
    left undone because a worker died (with ``last_try``, they are recorded as failed instead)."""
    import concurrent.futures
    import concurrent.futures.process
    import multiprocessing

    undone = []
    pool = concurrent.futures.ProcessPoolExecutor(
        workers,
        mp_context=multiprocessing.get_context("spawn"),  # not fork: JAX's threads do not survive a fork
        initializer=_start_worker,
        initargs=(_jax_settings(), _memory_share(workers)),
    )
    try:
        pending = {pool.submit(_run_step, steps[i][1], steps[i][2], out, quick): i for i in order}
        for done in concurrent.futures.as_completed(pending):
            i = pending[done]
            try:
                results[i] = done.result()
            except concurrent.futures.process.BrokenProcessPool as e:
                if not last_try:
                    undone.append(i)
                    continue
                why = f"its process stopped ({e})"
                results[i] = StepResult({}, f"failed: {why}", why, math.nan)
            except Exception as e:  # noqa: BLE001 - not sent to or from its process (a step that cannot be pickled)
                results[i] = StepResult({}, f"failed: {type(e).__name__}: {e}", f"{type(e).__name__}: {e}", math.nan)
            log(f"[{i + 1}/{len(steps)}] {steps[i][0]}")
            log(_status_line(results[i]))
    except BaseException:  # Ctrl-C: stop the workers now, not after the steps they were given
        _stop_workers(pool)
        raise
    _stop_workers(pool)  # idle now: left to exit by themselves, they take a second or two
    return sorted(undone, key=order.index)


def _stop_workers(pool):
    if hasattr(pool, "terminate_workers"):  # Python 3.14
        pool.terminate_workers()
        return
    processes = list((pool._processes or {}).values())  # shutdown() forgets them
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(5)


#: What a step's process takes from this one's JAX configuration (other settings keep JAX's defaults
#: or the worker's environment variables).
_SETTINGS = (
    "jax_enable_x64",
    "jax_numpy_dtype_promotion",
    "jax_compilation_cache_dir",
    "jax_persistent_cache_min_compile_time_secs",
    "jax_persistent_cache_min_entry_size_bytes",
)

#: JAX's variables for a GPU's memory: set by the caller, they are left as they are.
_GPU_MEMORY = (
    "XLA_CLIENT_MEM_FRACTION",
    "XLA_PYTHON_CLIENT_MEM_FRACTION",
    "XLA_PYTHON_CLIENT_PREALLOCATE",
    "XLA_PYTHON_CLIENT_ALLOCATOR",
)


def _jax_settings():
    import jax

    return {name: getattr(jax.config, name) for name in _SETTINGS}


def _memory_share(workers):
    """A GPU's memory split between the workers (JAX's default is 0.75 for one process)."""
    if any(name in os.environ for name in _GPU_MEMORY):
        return {}
    # The older name: every jaxlib reads it; the newer (XLA_CLIENT_MEM_FRACTION) only recent ones.
    return {"XLA_PYTHON_CLIENT_MEM_FRACTION": f"{0.75 / workers:.3f}"}


def _start_worker(settings, environment):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    os.environ.update(environment)  # read when the worker first computes, not when it imports jax
    import jax

    for name, value in settings.items():
        jax.config.update(name, value)


def _table(rows, cols, fmt="{:.4g}"):
    head = "| " + " | ".join(c for c, _ in cols) + " |\n|" + "---|" * len(cols) + "\n"
    body = ""
    for r in rows:
        cells = [fmt.format(v) if isinstance(v := r.get(key, ""), float) else str(v) for _, key in cols]
        body += "| " + " | ".join(cells) + " |\n"
    return head + body


def _flat(d, prefix=""):
    """Scalar entries of nested numbers as ``(dotted key, value)`` rows."""
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            rows += _flat(v, key + ".")
        elif isinstance(v, (int, float, str, np.generic)) and not isinstance(v, (bool, np.bool_)):
            rows.append((key, v))
    return rows


def summary(out, numbers, timings, total, quick):
    """The Markdown report: steps and their times, the paper's tables, every step's numbers, every figure."""
    captions = dict(CAPTIONS)
    lines = ["# jaxime: reproduced results", ""]
    lines.append(
        f"Made by `jaxime reproduce{' --quick' if quick else ''}` in {total:.0f} s. Every number below is computed by the library; figures are in this folder."
    )
    lines += ["", "## Steps", "", "| step | time [s] | status |", "|---|---|---|"]
    lines += [
        f"| {name} | {dt:.1f} | {status} |" if math.isfinite(dt) else f"| {name} | - | {status} |"
        for name, dt, status in timings
    ]
    paper = numbers.get("paper")
    if paper:
        cols = [
            ("posture", "posture"),
            ("actuation", "actuation"),
            ("c_omp", "c_omp"),
            ("w_v", "w_v"),
            ("w_m [N]", "w_m"),
            ("w_r", "w_r"),
            ("inradius [N]", "inradius"),
        ]
        lines += [
            "",
            "## The experimental arm (Table IV), end point held (force sensor)",
            "",
            _table(paper["experiment"], cols),
        ]
        cols[0] = ("q [rad]", "q")
        rows = [dict(r, q="(" + ", ".join(f"{v:.3f}" for v in r["q"]) + ")") for r in paper["simulation"]]
        lines += ["## The simulation arm (Table I), load 0.5 kg", "", _table(rows, cols)]
    for step, values in numbers.items():
        if step == "paper" or not isinstance(values, dict):
            continue
        captions.update(values.get("captions", {}))
        rows = _flat({k: v for k, v in values.items() if k != "captions"})
        if rows:
            lines += [f"## Numbers: {step}", "", "| quantity | value |", "|---|---|"]
            lines += [
                f"| {k} | {v:.6g} |" if isinstance(v, (float, np.floating)) else f"| {k} | {v} |" for k, v in rows
            ]
            lines.append("")
    lines += ["## Figures", ""]
    for name in files.visible_files(out, ".png"):
        lines += [f"### {name}", "", f"![{name}]({name})", "", captions.get(name, ""), ""]
    return "\n".join(lines) + "\n"
