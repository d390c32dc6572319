"""``sweep`` over a ``jax.distributed`` cluster of local CPU processes equals the one-process result bit for bit.

Each test starts P processes (``jax.distributed.initialize`` on a free local
port, 2 CPU devices each, JAX's Gloo collectives), runs the same sweep in every
one, and compares what every process read back with a sweep on one device of
this process: min, max, mean and the first argmin / argmax in row-major order,
on a function with exact ties across the whole grid.
"""

import functools
import json
import os
import socket
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

ALL = ("min", "max", "mean", "argmin", "argmax")
FIELDS = ALL + ("argmin_point", "argmax_point")

# Shared by the workers and the reference below: 2-link `w_m` from the generic `extended_ime`, and a
# function with exact ties (its max 4 and min -4 are reached at many points of the grid, across tiles and
# processes), over a (q1, q2, inv_mass) grid.
_PROBLEM = textwrap.dedent(
    """
    import jax.numpy as jnp
    import jaxime

    def problem(n, dtype):
        arm, act = jaxime.PlanarArm.paper_simulation(dtype=dtype), jaxime.Actuation.biarticular(dtype=dtype)
        axes = (jnp.linspace(-3.0, 3.0, n, dtype=dtype), jnp.linspace(-2.9, 3.1, n + 2, dtype=dtype), jnp.linspace(0.0, 4.0, 6, dtype=dtype))

        def fn(q):
            ime = jaxime.extended_ime(arm, act, q[:, :2], inv_mass=q[:, 2])
            return {"w_m": ime.w_m, "ties": jnp.round(4 * jnp.sin(q[:, 0]) * jnp.sin(q[:, 1])) + 0 * q[:, 2]}

        return fn, axes
    """
)

_WORKER = _PROBLEM + textwrap.dedent(
    """
    import json, sys
    import jax
    import numpy as np

    coordinator, count, pid, n, dtype, chunk = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5], int(sys.argv[6])
    # As tests/conftest.py sets it for the reference (float32 runs pass float32 inputs).
    jax.config.update("jax_enable_x64", True)
    jax.config.update("jax_numpy_dtype_promotion", "strict")
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=count, process_id=pid, initialization_timeout=60)

    fn, axes = problem(n, dtype)
    out = jaxime.sweep(fn, axes, chunk=chunk, reductions=("min", "max", "mean", "argmin", "argmax"))
    report = {
        "process_index": jax.process_index(),
        "process_count": jax.process_count(),
        "devices": len(jax.devices()),
        "local_devices": len(jax.local_devices()),
        "result_devices": sorted(d.id for d in out["w_m"].max.sharding.device_set),
        "all_devices": sorted(d.id for d in jax.devices()),
        "values": {
            name: {key: np.asarray(getattr(r, key)).astype(np.float64).tolist() for key in ("min", "max", "mean", "argmin", "argmax", "argmin_point", "argmax_point")}
            for name, r in out.items()
        },
    }
    print("REPORT " + json.dumps(report), flush=True)
    jax.distributed.shutdown()
    """
)

_ns = {}
exec(_PROBLEM, _ns)
_problem = _ns["problem"]


def _free_port():
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _run_cluster(count, n, dtype, chunk, devices_per_process=2, timeout=240):
    """Runs the worker in ``count`` processes of one ``jax.distributed`` cluster; each process's report and the reference.

    The one-device reference is computed here while the processes run.
    """
    env = dict(os.environ)
    env["JAX_PLATFORMS"] = "cpu"
    env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={devices_per_process}"
    env.pop("JAX_COORDINATOR_ADDRESS", None)
    coordinator = f"localhost:{_free_port()}"
    args = [coordinator, str(count), None, str(n), dtype, str(chunk)]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _WORKER, *args[:2], str(i), *args[3:]],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in range(count)
    ]
    try:
        want = _reference(n, dtype, chunk)
        outs = [p.communicate(timeout=timeout) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    reports = []
    for i, (p, (stdout, stderr)) in enumerate(zip(procs, outs, strict=True)):
        lines = [line for line in stdout.splitlines() if line.startswith("REPORT ")]
        assert p.returncode == 0 and lines, f"process {i} of {count} failed:\n{stdout}\n{stderr[-4000:]}"
        reports.append(json.loads(lines[-1][len("REPORT ") :]))
    return reports, want


@functools.cache
def _reference(n, dtype, chunk):
    """The same sweep in this process, on one CPU device as the processes run, its axes too (also where a GPU is)."""
    cpu = jax.devices("cpu")[:1]
    with jax.default_device(cpu[0]):
        fn, axes = _problem(n, dtype)
        out = jaxime.sweep(fn, axes, chunk=chunk, reductions=ALL, devices=cpu)
    return {
        name: {key: np.asarray(getattr(r, key)).astype(np.float64).tolist() for key in FIELDS}
        for name, r in out.items()
    }


def _check(count, n, dtype, chunk):
    devices_per_process = 2
    reports, want = _run_cluster(count, n, dtype, chunk, devices_per_process)
    total = count * devices_per_process
    for i, rep in enumerate(reports):
        # The processes formed one cluster, and the result lives on every device of every process.
        assert rep["process_index"] == i and rep["process_count"] == count
        assert rep["devices"] == total and rep["local_devices"] == devices_per_process
        assert rep["result_devices"] == rep["all_devices"] and len(rep["all_devices"]) == total
        for name, fields in want.items():
            for key, value in fields.items():
                # json round-trips float64 exactly: equal here means the same bits.
                assert rep["values"][name][key] == value, (
                    f"process {i} of {count}: {name}.{key} {rep['values'][name][key]} != {value}"
                )
    # The ties are real, and broken toward the first point in row-major order.
    ties = want["ties"]
    assert ties["max"] == 4.0 and ties["min"] == -4.0
    _, axes = _problem(n, dtype)
    grid = jnp.stack(jnp.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    v = np.asarray(jnp.round(4 * jnp.sin(grid[:, 0]) * jnp.sin(grid[:, 1])))
    assert np.sum(v == 4.0) > 100 and np.sum(v == -4.0) > 100
    shape = tuple(a.shape[0] for a in axes)
    assert ties["argmax"] == list(np.unravel_index(np.argmax(v), shape))
    assert ties["argmin"] == list(np.unravel_index(np.argmin(v), shape))
    # The first maximum is not in the first tile: the fold across tiles and devices decided it.
    assert np.argmax(v) >= chunk * total


@pytest.mark.parametrize("count", [2, 4])
def test_sweep_over_local_processes_equals_one_process_exactly(count):
    # 41 x 43 x 6 = 10578 points in tiles of 97: 110 tiles, the last block partial on 4 and 8 devices.
    _check(count, n=41, dtype="float64", chunk=97)


@pytest.mark.slow
@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("count", [2, 4])
def test_larger_sweep_over_local_processes_equals_one_process_exactly(count, dtype):
    # 401 x 403 x 6 = 9.7e5 points; float32 shows the mean's rounding does not depend on the device count.
    _check(count, n=401, dtype=dtype, chunk=4099)


def test_processes_called_with_different_grids_raise_a_named_error():
    worker = _WORKER.replace("fn, axes = problem(n, dtype)", "fn, axes = problem(n + pid, dtype)")
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_force_host_platform_device_count=1")
    coordinator = f"localhost:{_free_port()}"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", worker, coordinator, "2", str(i), "7", "float64", "16"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for i in range(2)
    ]
    try:
        outs = [p.communicate(timeout=120) for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()
    for p, (stdout, stderr) in zip(procs, outs, strict=True):
        assert p.returncode != 0 and "REPORT" not in stdout
        assert "ValueError: sweep: process" in stderr and "same fn, axes, chunk" in stderr, stderr[-3000:]
