"""Two or more versions of jaxime, the same workloads, one machine, one run: where a rate moved, and why.

Each version is a folder holding a ``jaxime`` package (``git archive REV jaxime | tar -x -C DIR``).
Every workload runs in its own process per version, the versions alternating, so that a machine
whose speed drifts treats them alike. Beside the rate (best of ``--repeat``), each row gives what
does not drift: XLA's own count of flops and bytes per posture, and the compiled program's
fusions (kernels on a GPU) and reductions.

    python experiments/versions_side_by_side.py /tmp/v_old /tmp/v_new --only p2s,ime2 --json out.json

Workloads (float32; the arms of ``experiments/benchmark.py``):
  p2, p2s: ``planar2_indices`` (closed form) on a grid / on scattered postures;
  ime2, ime3, ime3d: ``extended_ime``, 2 links, and 3 links with 6 actuators in the min-norm
  and the dynamic reading; ime3s: the min-norm one on scattered postures;
  grad2, grad3: ``jax.grad`` of the summed ``w_m`` through ``extended_ime``;
  poly3: the exact 3-D force polytope of a random 7-DOF box-actuated arm (vertices, facets,
  inradius), ``force_polytope_from_dynamics`` held, with a bias.

``--hlo DIR`` keeps each compiled program's optimised HLO (``DIR/WORKLOAD_VERSION.hlo.txt``): on a
GPU, its fusions are the kernels.
"""

import argparse
import json
import os
import subprocess
import sys

WORKLOADS = ("p2", "p2s", "ime2", "ime3", "ime3s", "ime3d", "grad2", "grad3", "poly3")

# The child: one workload (argv: name, postures, repeats) on the version first on its PYTHONPATH.
CHILD = r"""
import json, re, sys, time
import numpy as np
import jax, jax.numpy as jnp
import jaxime

name, size, repeat, hlo = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
dt = jnp.float32
axes = lambda n: jnp.asarray(-np.pi + 2 * np.pi / n * (np.arange(n) + 0.5), dt)
grid = lambda *a: jnp.stack(jnp.meshgrid(*a, indexing="ij"), -1)

def scattered(n, joints):
    k = jax.lax.iota(jnp.uint32, n)
    mults = (2654435761, 2246822519, 3266489917)[:joints]
    return jnp.stack([(k * jnp.uint32(a)).astype(dt) * (2 * np.pi / 2**32) - np.pi for a in mults], -1)

arm2, act2 = jaxime.PlanarArm.paper_simulation(dtype=dt), jaxime.Actuation.biarticular(dtype=dt)
arm3 = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5], dtype=dt)
A = np.array([[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]], float)
act3 = jaxime.Actuation.create(A, np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]), dtype=dt)
b = jnp.asarray(2.0, dt)
idx = lambda r: (r.w_v, r.w_m, r.w_r)
side2, side3 = round(size ** 0.5), round(size ** (1 / 3))

if name == "p2":
    fn, args, n = (lambda x, y, im: idx(jaxime.planar2_indices(arm2, act2, grid(x, y), inv_mass=im))), (axes(side2),) * 2, side2**2
elif name == "p2s":
    fn, args, n = (lambda im: idx(jaxime.planar2_indices(arm2, act2, scattered(size, 2), inv_mass=im))), (), size
elif name == "ime2":
    fn, args, n = (lambda x, y, im: idx(jaxime.extended_ime(arm2, act2, grid(x, y), inv_mass=im))), (axes(side2),) * 2, side2**2
elif name in ("ime3", "ime3d"):
    reading = "dynamic" if name == "ime3d" else "min-norm"
    kw = {} if reading == "min-norm" else {"redundancy": reading}
    fn = lambda x, y, z, im: idx(jaxime.extended_ime(arm3, act3, grid(x, y, z), inv_mass=im, **kw))
    args, n = (axes(side3),) * 3, side3**3
elif name == "ime3s":
    fn = lambda im: idx(jaxime.extended_ime(arm3, act3, scattered(size, 3), inv_mass=im))
    args, n = (), size
elif name == "poly3":
    rng = np.random.default_rng(0)
    J = jnp.asarray(rng.normal(size=(size, 3, 7)) * 0.3, dt)
    bias = jnp.asarray(rng.normal(size=(size, 7)) * 5.0, dt)
    e = rng.uniform(10.0, 80.0, 7).astype(np.float32)
    act7 = jaxime.Actuation.create(np.eye(7, dtype=np.float32), lower=-e, upper=e)

    def fn(J, bias, im):
        p = jaxime.force_polytope_from_dynamics(jaxime.Dynamics.create(J, bias=bias), act7, 0.0)
        return p.vertices, p.vertex_mask, p.normals, p.offsets, p.inradius

    args, n = (J, bias), size
elif name == "grad2":
    fn = lambda x, y, im: jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm2, act2, q, inv_mass=im).w_m))(grid(x, y))
    args, n = (axes(side2),) * 2, side2**2
elif name == "grad3":
    fn = lambda x, y, z, im: jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm3, act3, q, inv_mass=im).w_m))(grid(x, y, z))
    args, n = (axes(side3),) * 3, side3**3
args = (*args, b)
t0 = time.perf_counter()
compiled = jax.jit(fn).lower(*args).compile()
compile_s = time.perf_counter() - t0
cost = compiled.cost_analysis()
cost = cost[0] if isinstance(cost, (list, tuple)) else cost
text = compiled.as_text()
if hlo:
    with open(hlo, "w") as f:
        f.write(text)
jax.block_until_ready(compiled(*args))
times = []
for _ in range(repeat):
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(*args))
    times.append(time.perf_counter() - t0)
print("ROW", json.dumps(dict(
    workload=name, postures=n, per_s=n / min(times), compile_s=compile_s,
    flops=cost.get("flops", 0) / n, bytes=cost.get("bytes accessed", 0) / n,
    fusions=len(re.findall(r"^\s*\S+ = \S+ fusion\(", text, re.M)),
    reduces=len(re.findall(r" reduce\(", text)), device=str(jax.devices()[0].device_kind), module=jaxime.__file__,
)))
"""

DEFAULT_SIZES = dict(
    p2=2**20, p2s=2**20, ime2=2**18, ime3=48**3, ime3s=2**17, ime3d=48**3, grad2=2**16, grad3=32**3, poly3=4096
)


def _parse_sizes(text):
    sizes = dict(DEFAULT_SIZES)
    for item in filter(None, (text or "").split(",")):
        key, _, value = item.partition("=")
        if key not in sizes:
            raise SystemExit(f"--sizes: unknown workload {key!r}; expected one of {', '.join(WORKLOADS)}")
        sizes[key] = int(float(value))
    return sizes


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("versions", nargs="+", help="folders that each hold a jaxime package")
    p.add_argument("--only", default=",".join(WORKLOADS), help="comma-separated workloads")
    p.add_argument("--sizes", default="", help="NAME=COUNT,... postures per workload")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", help="write the rows here")
    p.add_argument("--hlo", metavar="DIR", help="write each compiled program's optimised HLO here")
    p.add_argument("--timeout", type=float, help="seconds one workload of one version may take (compile included)")
    args = p.parse_args(argv)
    for v in args.versions:
        if not os.path.isfile(os.path.join(v, "jaxime", "__init__.py")):
            raise SystemExit(f"versions: {v!r} holds no jaxime package")
    only = [w for w in args.only.split(",") if w]
    unknown = sorted(set(only) - set(WORKLOADS))
    if unknown:
        raise SystemExit(f"--only: unknown workloads {unknown}; expected some of {', '.join(WORKLOADS)}")
    sizes = _parse_sizes(args.sizes)
    rows = []
    for name in only:
        for v in args.versions:
            path = os.pathsep.join(filter(None, (os.path.abspath(v), os.environ.get("PYTHONPATH"))))
            env = dict(os.environ, PYTHONPATH=path)
            hlo = ""
            if args.hlo:
                os.makedirs(args.hlo, exist_ok=True)
                tag = os.path.basename(os.path.normpath(os.path.abspath(v)))
                hlo = os.path.abspath(os.path.join(args.hlo, f"{name}_{tag}.hlo.txt"))
            cmd = [sys.executable, "-c", CHILD, name, str(sizes[name]), str(args.repeat), hlo]
            # Run from the version's folder: ``-c`` puts the working directory first on the path.
            try:
                run = subprocess.run(cmd, env=env, cwd=v, capture_output=True, text=True, timeout=args.timeout)
            except subprocess.TimeoutExpired:
                print(f"{name} {v}: over --timeout {args.timeout:g} s", file=sys.stderr, flush=True)
                continue
            found = [line[4:] for line in run.stdout.splitlines() if line.startswith("ROW ")]
            if run.returncode or not found:
                print(f"{name} {v}: failed\n{run.stderr[-2000:]}", file=sys.stderr)
                continue
            row = dict(json.loads(found[0]), version=v)
            if not os.path.realpath(row["module"]).startswith(os.path.realpath(v) + os.sep):
                raise SystemExit(f"versions: {v!r} imported jaxime from {row['module']}")
            rows.append(row)
            print(
                f"{name:6s} {os.path.basename(os.path.normpath(v)):>12s} {row['per_s']:10.3g}/s "
                f"flops {row['flops']:7.0f} bytes {row['bytes']:7.0f} fusions {row['fusions']:3d} "
                f"reduces {row['reduces']:3d} compile {row['compile_s']:5.2f} s",
                flush=True,
            )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
