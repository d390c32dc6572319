"""Measures a proposed change to jaxime's small-matrix helpers against the stock ones, side by side.

``jaxime._linalg.mm`` / ``mv`` / ``safe_norm`` reduce over the tiny matrix axis
with ``jnp.sum``; XLA turns each such reduce into its own kernel (GPU) or loop
(CPU) and materialises its result. The variant writes the same products as
Python-unrolled sums of elementwise terms, so a whole evaluator can fuse into
one kernel. Each variant runs in its own process (compiled functions are
cached per process), on the same grids, and the outputs are compared.

    python experiments/core_variants.py [--device gpu] [--json PATH]
"""

import argparse
import json
import os
import subprocess
import sys
import time


def unrolled_patch():
    import jax.numpy as jnp

    from jaxime import _linalg as la

    def mm(a, b):
        out = a[..., :, 0:1] * b[..., 0:1, :]
        for k in range(1, a.shape[-1]):
            out = out + a[..., :, k : k + 1] * b[..., k : k + 1, :]
        return out

    def mv(a, x):
        out = a[..., 0] * x[..., None, 0]
        for k in range(1, a.shape[-1]):
            out = out + a[..., k] * x[..., None, k]
        return out

    def safe_norm(x, axis=-1):
        if axis != -1:
            return la.safe_sqrt(jnp.sum(x * x, axis=axis))
        s = x[..., 0] * x[..., 0]
        for k in range(1, x.shape[-1]):
            s = s + x[..., k] * x[..., k]
        return la.safe_sqrt(s)

    la.mm, la.mv, la.safe_norm = mm, mv, safe_norm


def _sample(x):
    """About 4096 entries spread over every trailing component (a stride prime to 2 and 3)."""
    stride = max(1, x.size // 4096)
    while stride > 1 and (stride % 2 == 0 or stride % 3 == 0):
        stride += 1
    return x.ravel()[::stride].astype(float).tolist()


def child(variant, device, sizes):
    import jax

    jax.config.update("jax_platforms", "cuda" if device == "gpu" else "cpu")
    import jax.numpy as jnp
    import numpy as np

    import jaxime

    if variant == "unrolled":
        unrolled_patch()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import benchmark as B

    arm2, act2 = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    arm3 = jaxime.PlanarArm.create([0.4, 0.35, 0.25], [1.5, 1.0, 0.5])
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    act3 = jaxime.Actuation.create(np.array(a, float), np.array([1.0, 1.0, 0.8, 0.6, 0.6, 0.4]))
    b = jnp.float32(2.0)
    n2, n3, ng2, ng3, npoly = sizes
    ax2, ax3, axg2, axg3, axp = (B._axes(n, jnp.float32) for n in (n2, n3, ng2, ng3, npoly))

    def ime2(a1, a2, im):
        r = jaxime.extended_ime(arm2, act2, B._grid(a1, a2), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def ime3(a1, a2, a3, im):
        r = jaxime.extended_ime(arm3, act3, B._grid(a1, a2, a3), inv_mass=im)
        return r.w_v, r.w_m, r.w_r

    def grad2(a1, a2, im):
        return jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm2, act2, q, inv_mass=im).w_m))(B._grid(a1, a2))

    def grad3(a1, a2, a3, im):
        return jax.grad(lambda q: jnp.sum(jaxime.extended_ime(arm3, act3, q, inv_mass=im).w_m))(B._grid(a1, a2, a3))

    def poly2(a1, a2, im):
        p = jaxime.force_polytope(arm2, act2, B._grid(a1, a2), inv_mass=im)
        return p.vertices, p.inradius

    cases = dict(
        ime2=(ime2, (ax2, ax2, b), n2**2),
        ime3=(ime3, (ax3, ax3, ax3, b), n3**3),
        grad2=(grad2, (axg2, axg2, b), ng2**2),
        grad3=(grad3, (axg3, axg3, axg3, b), ng3**3),
        polytope2=(poly2, (axp, axp, b), npoly**2),
    )
    out = {}
    for name, (fn, args, count) in cases.items():
        jax.clear_caches()
        t = B._time_jax(fn, args, 5)
        res = jax.jit(fn)(*args)
        sample = [_sample(np.asarray(x)) for x in jax.tree_util.tree_leaves(res)]
        out[name] = dict(rate=count / t["best_s"], compile_s=t["compile_s"], peak_bytes=t["peak_bytes"], sample=sample)
        print(
            f"  {variant:<9} {name:<10} {count:>12,d} {count / t['best_s']:11.3e}/s  compile {t['compile_s']:.2f} s  peak {t['peak_bytes'] / 2**20 if t['peak_bytes'] else 0:.0f} MiB",
            flush=True,
        )
    print("JSON" + json.dumps(out))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--device", choices=("cpu", "gpu"), default="cpu")
    p.add_argument("--sizes", default="", help="n2,n3,ngrad2,ngrad3,npoly (default by device)")
    p.add_argument("--json", help="write both variants' rates and their largest relative difference")
    p.add_argument("--child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    default = "16384,384,8192,256,4096" if args.device == "gpu" else "512,48,256,24,256"
    sizes = [int(s) for s in (args.sizes or default).split(",")]
    if args.child:
        return child(args.child, args.device, sizes)
    import numpy as np

    results = {}
    for variant in ("stock", "unrolled"):
        cmd = [
            sys.executable,
            os.path.abspath(__file__),
            "--child",
            variant,
            "--device",
            args.device,
            "--sizes",
            ",".join(map(str, sizes)),
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True)
        sys.stdout.write("".join(line + "\n" for line in proc.stdout.splitlines() if not line.startswith("JSON")))
        if proc.returncode != 0:
            print(proc.stderr[-3000:])
            return 1
        results[variant] = json.loads([line for line in proc.stdout.splitlines() if line.startswith("JSON")][-1][4:])
        print(f"  ({variant}: {time.perf_counter() - t0:.0f} s)")
    print(f"  {'workload':<10} {'stock /s':>11} {'unrolled /s':>12} {'speed-up':>9} {'max rel diff':>13}")
    for name in results["stock"]:
        s, u = results["stock"][name], results["unrolled"][name]
        diffs = []
        for xs, xu in zip(s["sample"], u["sample"]):
            xs, xu = np.asarray(xs), np.asarray(xu)
            fin = np.isfinite(xs) & np.isfinite(xu)
            scale = max(np.max(np.abs(xs[fin])), 1e-30) if fin.any() else 1.0
            diffs.append(float(np.max(np.abs(xs[fin] - xu[fin])) / scale) if fin.any() else 0.0)
        s["max_rel_diff"] = u["max_rel_diff"] = max(diffs)
        print(f"  {name:<10} {s['rate']:11.3e} {u['rate']:12.3e} {u['rate'] / s['rate']:9.2f} {max(diffs):13.1e}")
    if args.json:
        for v in results.values():
            for r in v.values():
                r.pop("sample")
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
