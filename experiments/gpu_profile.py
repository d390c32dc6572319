"""Where the generic evaluators' time goes: XLA's cost count per posture, a kernel timeline, Nsight Compute.

    python experiments/gpu_profile.py cost [--json PATH]     # flops, bytes and kernels per posture, and the rate
    python experiments/gpu_profile.py trace [--json PATH]    # each kernel's time per call (JAX's profiler)
    ncu --profile-from-start off --csv ... python experiments/gpu_profile.py ncu ime3

``cost`` compiles each workload at a size that fills an H100 and prints, per posture, XLA's
count of floating-point operations and of bytes moved between kernels (its ``cost_analysis``),
the number of kernels the program launches, and the measured rate. Against the datasheet these
give the floors of ``PERFORMANCE.md``. ``ncu`` runs one workload once, at a smaller size, with
the profiler on only around that call, so Nsight Compute reports exactly that call's kernels.
``trace`` runs each workload three times under JAX's own profiler (no Nsight needed) and reads
the device's kernel events from its Perfetto trace: the time of each kernel per call, and how
much of the call the device was busy.
"""

import argparse
import json
import re
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxime
from jaxime.cli._benchmark import _axes, _grid, _scattered  # the benchmark's own grids

ON_GPU = jax.default_backend() == "gpu"
F32 = jnp.float32


def _arm3():
    arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5], dtype=F32)
    a = np.array([[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]], float)
    return arm, jaxime.Actuation.create(a, np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]), dtype=F32)


def workloads(scale):
    """``{name: (fn, args, postures)}``; ``scale`` 1 fills an H100, smaller values shrink every size."""
    arm2, act2 = jaxime.PlanarArm.paper_simulation(dtype=F32), jaxime.Actuation.biarticular(dtype=F32)
    arm3, act3 = _arm3()
    im = jnp.asarray(2.0, F32)
    n2, n3, ns3 = int(16384 * scale**0.5), int(384 * scale ** (1 / 3)), int((1 << 26) * scale)
    g2, g3 = int(8192 * scale**0.5), int(256 * scale ** (1 / 3))
    np3 = int((1 << 20) * scale)

    def ime2(a, im):
        r = jaxime.extended_ime(arm2, act2, _grid(a, a), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def ime3(a, im):
        r = jaxime.extended_ime(arm3, act3, _grid(a, a, a), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def ime3s(im):
        r = jaxime.extended_ime(arm3, act3, _scattered(ns3, F32, 3), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def grad2(a, im):
        return jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm2, act2, q, inv_mass=im).w_m))(_grid(a, a))

    def grad3(a, im):
        return jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm3, act3, q, inv_mass=im).w_m))(_grid(a, a, a))

    rng = np.random.default_rng(0)
    J = jnp.asarray(rng.normal(size=(np3, 3, 7)) * 0.3, F32)
    bias = jnp.asarray(rng.normal(size=(np3, 7)) * 5.0, F32)
    e = rng.uniform(10.0, 80.0, 7)
    act7 = jaxime.Actuation.create(np.eye(7), lower=-e, upper=e, dtype=F32)

    def poly3(J, bias):
        p = jaxime.force_polytope_from_dynamics(jaxime.Dynamics.create(J, bias=bias), act7, 0.0)
        return p.vertices, p.vertex_mask, p.normals, p.offsets, p.inradius

    return {
        "ime2": (ime2, (_axes(n2, F32), im), n2**2),
        "ime3": (ime3, (_axes(n3, F32), im), n3**3),
        "ime3s": (ime3s, (im,), ns3),
        "grad2": (grad2, (_axes(g2, F32), im), g2**2),
        "grad3": (grad3, (_axes(g3, F32), im), g3**3),
        "poly3": (poly3, (J, bias), np3),
    }


def _kernels(hlo_text):
    """Ops of the entry computation that launch work: fusions, library calls, loops."""
    entry = hlo_text[hlo_text.index("ENTRY") :]
    entry = entry[: entry.index("\n}")]
    kinds = re.findall(r"= \S+ (fusion|custom-call|while|convolution|dot|reduce|scatter|gather|sort)\(", entry)
    return {k: kinds.count(k) for k in sorted(set(kinds))}


def cost(json_path):
    rows = []
    for name, (fn, args, count) in workloads(1.0 if ON_GPU else 1 / 256).items():
        t0 = time.perf_counter()
        compiled = jax.jit(fn).lower(*args).compile()
        compile_s = time.perf_counter() - t0
        c = compiled.cost_analysis()
        c = c[0] if isinstance(c, (list, tuple)) else c
        jax.block_until_ready(compiled(*args))
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            jax.block_until_ready(compiled(*args))
            best = min(best, time.perf_counter() - t0)
        row = dict(
            workload=name,
            postures=count,
            rate=count / best,
            best_s=best,
            compile_s=compile_s,
            flops_per_posture=c.get("flops", float("nan")) / count,
            transcendentals_per_posture=c.get("transcendentals", float("nan")) / count,
            bytes_per_posture=c.get("bytes accessed", float("nan")) / count,
            kernels=_kernels(compiled.as_text()),
        )
        rows.append(row)
        print(
            f"{name:6} {count:>11,d} postures  {row['rate']:.3e}/s  compile {compile_s:5.2f} s  "
            f"{row['flops_per_posture']:7.0f} flop  {row['transcendentals_per_posture']:5.1f} transc  "
            f"{row['bytes_per_posture']:7.0f} B per posture  kernels {row['kernels']}",
            flush=True,
        )
        del compiled
    if json_path:
        with open(json_path, "w") as f:
            json.dump(dict(device=str(jax.devices()[0].device_kind), jax=jax.__version__, rows=rows), f, indent=1)


def _device_events(folder):
    """``(name, duration in µs)`` of every event on a device (GPU) track of the Perfetto trace in ``folder``."""
    import gzip
    import pathlib

    (path,) = pathlib.Path(folder).rglob("*perfetto_trace.json.gz")
    events = json.loads(gzip.decompress(path.read_bytes()))["traceEvents"]
    tracks = {e["pid"]: e["args"]["name"] for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}
    device = {pid for pid, name in tracks.items() if "/device:" in name}
    return [(e["name"], float(e["dur"])) for e in events if e.get("ph") == "X" and e.get("pid") in device]


def trace(json_path, calls=3):
    import tempfile

    rows = []
    for name, (fn, args, count) in workloads(1.0 if ON_GPU else 1 / 256).items():
        compiled = jax.jit(fn).lower(*args).compile()
        jax.block_until_ready(compiled(*args))
        with tempfile.TemporaryDirectory() as folder:
            t0 = time.perf_counter()
            with jax.profiler.trace(folder, create_perfetto_trace=True):
                for _ in range(calls):
                    jax.block_until_ready(compiled(*args))
            wall = (time.perf_counter() - t0) / calls
            events = _device_events(folder)
        by_kernel = {}
        for k, dur in events:
            t, n = by_kernel.get(k, (0.0, 0))
            by_kernel[k] = (t + dur / calls, n + 1)
        busy = sum(t for t, _ in by_kernel.values()) * 1e-6
        top = sorted(by_kernel.items(), key=lambda kv: -kv[1][0])[:8]
        rows.append(
            dict(
                workload=name,
                postures=count,
                wall_s=wall,
                device_busy_s=busy,
                kernels_per_call=sum(n for _, n in by_kernel.values()) / calls,
                top=[dict(kernel=k, us_per_call=t, share=t * 1e-6 / busy if busy else 0.0) for k, (t, _) in top],
            )
        )
        print(
            f"{name:6} {count:>11,d} postures  call {wall * 1e3:8.2f} ms (profiled)  device busy {busy * 1e3:8.2f} ms  "
            f"{rows[-1]['kernels_per_call']:.0f} kernels per call",
            flush=True,
        )
        for k, (t, _) in top:
            print(f"         {t / 1e3:8.3f} ms  {t * 1e-6 / busy if busy else 0:5.1%}  {k[:90]}", flush=True)
        del compiled
    if json_path:
        with open(json_path, "w") as f:
            json.dump(dict(device=str(jax.devices()[0].device_kind), jax=jax.__version__, rows=rows), f, indent=1)


def ncu(name):
    import cupy

    fn, args, count = workloads(1 / 64)[name]
    compiled = jax.jit(fn).lower(*args).compile()
    jax.block_until_ready(compiled(*args))
    cupy.cuda.runtime.profilerStart()
    jax.block_until_ready(compiled(*args))
    cupy.cuda.runtime.profilerStop()
    print(f"{name}: profiled one call of {count} postures")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("cost", "trace", "ncu"))
    p.add_argument("workload", nargs="?", default="ime3")
    p.add_argument("--json")
    a = p.parse_args(argv)
    {"cost": lambda: cost(a.json), "trace": lambda: trace(a.json), "ncu": lambda: ncu(a.workload)}[a.mode]()


if __name__ == "__main__":
    sys.exit(main())
