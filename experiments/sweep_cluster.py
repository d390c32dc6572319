"""One grid sweep over every device of a ``jax.distributed`` cluster: run this once per host.

Every process runs the same command, differing only in ``--process-id``; process 0's host
is the coordinator. The reductions come back on every process; process 0 prints them.

    # host 0 (the coordinator), host 1, ... host P-1:
    python experiments/sweep_cluster.py --coordinator host0:12345 --num-processes P --process-id 0
    python experiments/sweep_cluster.py --coordinator host0:12345 --num-processes P --process-id 1
    ...

The three settings may come from the environment instead (``JAX_COORDINATOR_ADDRESS``,
``JAX_NUM_PROCESSES``, ``JAX_PROCESS_ID``); under SLURM, Open MPI or Kubernetes JAX finds
them itself (``srun python experiments/sweep_cluster.py``). To try it on one machine,
``--launch-local P`` starts P local CPU processes of this script with ``--cpu-devices``
devices each (this is how docs/CLUSTER.md's scaling table was measured):

    python experiments/sweep_cluster.py --launch-local 4 --cpu-devices 1 --points 1e8

Options set the grid (``--points``, split as n x n x 8 over (q1, q2, inv_mass)), the measure
(``--measure closed`` for ``planar2_indices``, ``generic`` for ``extended_ime``), ``--chunk``,
``--dtype`` and ``--json PATH`` (process 0 writes the result and timings there).
"""

import argparse
import json
import math
import os
import socket
import subprocess
import sys
import time


def _env_int(name):
    value = os.environ.get(name)
    return int(value) if value not in (None, "") else None


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--coordinator", default=os.environ.get("JAX_COORDINATOR_ADDRESS"), help="host:port of process 0")
    p.add_argument("--num-processes", type=int, default=_env_int("JAX_NUM_PROCESSES"))
    p.add_argument("--process-id", type=int, default=_env_int("JAX_PROCESS_ID"))
    p.add_argument("--points", type=float, default=1e8, help="grid size, as n x n x 8 (q1, q2, inv_mass)")
    p.add_argument("--measure", choices=("closed", "generic"), default="closed")
    p.add_argument(
        "--chunk", type=int, default=None, help="points per device per step (default 2^18 on CPU, 2^24 on GPU)"
    )
    p.add_argument("--dtype", choices=("float32", "float64"), default="float32")
    p.add_argument("--repeat", type=int, default=3, help="timed runs after the first (compiling) one")
    p.add_argument("--cpu-devices", type=int, default=None, help="CPU only: devices per process (XLA_FLAGS)")
    p.add_argument("--json", default=None, help="process 0 writes the result here")
    p.add_argument("--launch-local", type=int, default=None, metavar="P", help="start P local processes of this script")
    return p.parse_args(argv)


def launch_local(args, argv):
    """Starts ``args.launch_local`` processes of this script on this machine, one cluster; their exit status."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        port = s.getsockname()[1]
    rest, skip = [], False
    for a in argv:  # drop --launch-local and its value
        if skip:
            skip = False
        elif a == "--launch-local":
            skip = True
        elif not a.startswith("--launch-local="):
            rest.append(a)
    env = dict(os.environ, JAX_PLATFORMS=os.environ.get("JAX_PLATFORMS", "cpu"))
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        *rest,
        "--coordinator",
        f"localhost:{port}",
        "--num-processes",
        str(args.launch_local),
    ]
    procs = [subprocess.Popen([*cmd, "--process-id", str(i)], env=env) for i in range(args.launch_local)]
    return max(p.wait() for p in procs)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    args = parse(argv)
    if args.launch_local:
        return launch_local(args, argv)
    if args.cpu_devices:
        os.environ["XLA_FLAGS"] = (
            f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count={args.cpu_devices}"
        )

    import jax

    if args.dtype == "float64":
        jax.config.update("jax_enable_x64", True)
    detected = any(k in os.environ for k in ("SLURM_JOB_ID", "OMPI_COMM_WORLD_SIZE"))
    if args.num_processes not in (None, 1) or args.coordinator or detected:
        # Arguments left None are found by JAX (SLURM, Open MPI) or from JAX_COORDINATOR_ADDRESS.
        jax.distributed.initialize(args.coordinator, args.num_processes, args.process_id)

    import jax.numpy as jnp
    import numpy as np
    from jax.experimental import multihost_utils

    import jaxime

    dtype = jnp.dtype(args.dtype)
    arm, act = jaxime.PlanarArm.paper_simulation(dtype=dtype), jaxime.Actuation.biarticular(dtype=dtype)
    loads = 8
    n = max(2, int(round(math.sqrt(float(args.points) / loads))))
    axes = (
        jnp.linspace(-math.pi, math.pi, n, dtype=dtype),
        jnp.linspace(-math.pi, math.pi, n, dtype=dtype),
        jnp.linspace(0, 4, loads, dtype=dtype),
    )
    gpu = jax.devices()[0].platform != "cpu"
    chunk = args.chunk or (1 << 24 if gpu else 1 << 18)

    if args.measure == "closed":

        def fn(q):
            r = jaxime.planar2_indices(arm, act, q[:, :2], q[:, 2])
            return {"w_m": r.w_m, "w_r": r.w_r}

    else:

        def fn(q):
            r = jaxime.extended_ime(arm, act, q[:, :2], inv_mass=q[:, 2])
            return {"w_m": r.w_m, "w_r": r.w_r}

    def run():
        multihost_utils.sync_global_devices("sweep start")  # time the same interval on every process
        t0 = time.perf_counter()
        out = jax.block_until_ready(jaxime.sweep(fn, axes, chunk=chunk, reductions=("min", "max", "mean", "argmax")))
        return out, time.perf_counter() - t0

    out, first = run()
    times = [run()[1] for _ in range(args.repeat)]
    # The cluster's time is its slowest process's.
    first, best = (
        float(np.max(multihost_utils.process_allgather(np.array(t)))) for t in (first, min(times) if times else first)
    )
    count = n * n * loads
    report = {
        "processes": jax.process_count(),
        "devices": len(jax.devices()),
        "device_kind": jax.devices()[0].device_kind,
        "measure": args.measure,
        "dtype": args.dtype,
        "points": count,
        "chunk": chunk,
        "first_s": first,
        "best_s": best,
        "points_per_s": count / best,
        "result": {
            name: {
                "min": float(r.min),
                "max": float(r.max),
                "mean": float(r.mean),
                "argmax_point": np.asarray(r.argmax_point).tolist(),
            }
            for name, r in out.items()
        },
    }
    if jax.process_index() == 0:
        print(json.dumps(report, indent=1), flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
