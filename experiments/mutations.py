"""Mutation check: plant named errors in the core formulas and see the test suite catch each.

Each mutation replaces one exact snippet of the library (it must occur once) in a copy of the
source tree, then runs the fast tests that cover it; a mutation is *killed* when they fail. Run by
hand (it takes minutes; the tests of each mutation run in a fresh copy), and record the score:

    python experiments/mutations.py                      # all mutations
    python experiments/mutations.py --only c_omp_no_sqrt # one
    python experiments/mutations.py --json results/mutations.json
"""

import argparse
import json
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]

# name: (file, snippet, replacement, tests that must catch it, what the error means)
MUTATIONS = {
    "c_omp_no_sqrt": (
        "jaxime/core/_actuation.py",
        "support = la.safe_sqrt(jnp.sum(normals * la.mv(k0[..., None, :, :], normals), -1))",
        "support = jnp.sum(normals * la.mv(k0[..., None, :, :], normals), -1)",
        ["tests/test_actuation.py"],
        "c_omp without the square root (the paper's printed eq. 23)",
    ),
    "zonotope_support_no_abs": (
        "jaxime/core/_actuation.py",
        "return jnp.sum(jnp.abs(la.mm(normals, generators(act))), -1)",
        "return jnp.abs(jnp.sum(la.mm(normals, generators(act)), -1))",
        ["tests/test_actuation.py"],
        "the zonotope's support h(n) summed before the absolute value",
    ),
    "slice_level_not_reduced": (
        "jaxime/core/_ime.py",
        "level = jnp.maximum(1 - r2, 0)  # the slice is K (x - center) . (x - center) <= level",
        "level = jnp.ones_like(r2)  # the slice is K (x - center) . (x - center) <= level",
        ["tests/test_redundant.py"],
        "the redundant ellipse at level 1 instead of 1 - r^2 (issue 11's bug)",
    ),
    "bias_projected_onto_range": (
        "jaxime/core/_maps.py",
        "b = (\n        dyn.bias\n        + la.mv(la.mm(M, j_pinv),",
        "b = (\n        0.5 * dyn.bias\n        + la.mv(la.mm(M, j_pinv),",
        ["tests/test_redundant.py"],
        "half the bias torque of a redundant arm",
    ),
    "jdot_qd_sign": (
        "jaxime/core/_maps.py",
        "acc = dyn.jdot_qd - dyn.gravity",
        "acc = -dyn.jdot_qd - dyn.gravity",
        ["tests/test_ime.py"],
        "the sign of Jd qd in a square arm's bias force (the paper's eq. 4)",
    ),
    "inradius_max_facet": (
        "jaxime/core/_polytope.py",
        "inradius = jnp.where(mn.singular & (beta > 0), 0, jnp.min(dist, -1))",
        "inradius = jnp.where(mn.singular & (beta > 0), 0, jnp.mean(jnp.where(jnp.isinf(dist), 0, dist), -1))",
        ["tests/test_polytope.py"],
        "the redundant polygon's inradius as the mean facet distance, not the nearest",
    ),
    "zero_margin_about_center": (
        "jaxime/core/_polytope_result.py",
        "zero_margin = jnp.where(empty, 0, jnp.maximum(jnp.min(offsets, -1), 0))",
        "zero_margin = jnp.where(empty, 0, jnp.maximum(jnp.max(offsets, -1), 0))",
        ["tests/test_polytope.py"],
        "the zero-force margin from the farthest facet",
    ),
    "w_r_not_rooted": (
        "jaxime/core/_ime.py",
        "w_r = la.safe_sqrt(jnp.where(lam_max == 0, 0, lam_min / jnp.where(lam_max == 0, 1, lam_max)))",
        "w_r = jnp.where(lam_max == 0, 0, lam_min / jnp.where(lam_max == 0, 1, lam_max))",
        ["tests/test_ime.py"],
        "w_r as the eigenvalue ratio, not the axis ratio",
    ),
    "dynamic_reading_gravity": (
        "jaxime/core/_maps.py",
        "c = la.mv(B, dyn.bias) - dyn.jdot_qd + (1 - gamma)[..., None] * g",
        "c = la.mv(B, dyn.bias) - dyn.jdot_qd + (1 + gamma)[..., None] * g",
        ["tests/test_redundant.py"],
        "the load's weight counted twice in the dynamic reading",
    ),
}


def _copy_tree(dest):
    for name in ("jaxime", "tests", "pyproject.toml", "README.md", ".ci", "experiments"):
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif src.exists():
            shutil.copy2(src, dest / name)


def _run(name, mutation, timeout):
    path, old, new, tests, _ = mutation
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        _copy_tree(tmp)
        if old is not None:
            text = (tmp / path).read_text()
            if text.count(old) != 1:
                return "stale", 0.0  # the snippet moved: update the table
            (tmp / path).write_text(text.replace(old, new))
        start = time.perf_counter()
        # The copy comes first on sys.path (cwd), ahead of an editable install of the original.
        proc = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
            cwd=tmp,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        return ("killed" if proc.returncode != 0 else "survived"), time.perf_counter() - start


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="*", default=None, help="mutation names (default: all)")
    parser.add_argument("--timeout", type=float, default=900)
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    names = args.only or list(MUTATIONS)
    unknown = sorted(set(names) - set(MUTATIONS))
    if unknown:
        parser.error(f"--only: unknown mutations {unknown}; known: {sorted(MUTATIONS)}")
    # The unmutated tree must pass the same tests, or a "kill" means nothing.
    files = sorted({t for n in names for t in MUTATIONS[n][3]})
    base, seconds = _run("baseline", (None, None, None, files, ""), args.timeout)
    print(f"baseline ({' '.join(files)}): {'passes' if base == 'survived' else 'FAILS'} in {seconds:.0f} s")
    if base != "survived":
        return 1
    results = {}
    for n in names:
        status, seconds = _run(n, MUTATIONS[n], args.timeout)
        results[n] = {"status": status, "seconds": round(seconds, 1), "what": MUTATIONS[n][4]}
        print(f"{n:28s} {status:9s} {seconds:6.0f} s  {MUTATIONS[n][4]}")
    killed = sum(r["status"] == "killed" for r in results.values())
    print(f"score: {killed}/{len(results)} killed")
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0 if killed == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
