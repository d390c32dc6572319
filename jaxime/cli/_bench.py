"""``jaxime bench``: the benchmark of :mod:`._benchmark`, which ships with the package (and which
``experiments/benchmark.py`` runs from a checkout).

The arguments are checked here first (sizes, workloads, the JSON path, the
device), so that a wrong one fails at once and by name; a workload that fails
while running makes the exit status 1.
"""

import contextlib
import importlib.util
import json
import math
import os
import pathlib
import sys
import tempfile

from ._args import CommandError, check_writable_file, show

SCRIPT = pathlib.Path(__file__).resolve().with_name("_benchmark.py")
#: The largest size a workload takes (postures, bytes or grid points): beyond it no machine has the memory.
SIZE_MAX = 1e13


def _script():
    if not SCRIPT.is_file():
        return None
    spec = importlib.util.spec_from_file_location("jaxime_benchmark", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def add_arguments(parser):
    mod = _script()
    if mod is None:
        raise CommandError(f"the benchmark module is missing from this installation ({SCRIPT}); reinstall jaxime")
    mod.add_arguments(parser)
    parser.set_defaults(_script=mod)


def check(args):
    mod = args._script
    _check_sizes(args.sizes, mod.DEFAULT_SIZES["cpu"])
    only = [w for w in args.only.replace(" ", "").split(",") if w]
    bad = [w for w in only if w not in mod.WORKLOADS]
    if bad or (args.only.strip() and not only):
        raise CommandError(
            f"--only: unknown workload {show(','.join(bad) or args.only)}; expected some of {', '.join(mod.WORKLOADS)}"
        )
    if not 1 <= args.repeat <= 1000:
        raise CommandError(f"--repeat: expected a whole number from 1 to 1000, got {args.repeat}")
    if args.json is not None:
        if not args.json.strip():
            raise CommandError(
                "--json: empty value (an unset shell variable?); give a file name or leave the option out"
            )
        check_writable_file("--json", args.json)
    args._x64 = args.dtype == "float64"
    args._cache = False  # the benchmark measures compilation
    return args


def _check_sizes(text, base):
    for item in (s.strip() for s in text.split(",")):
        if not item and text.strip():
            raise CommandError(f"--sizes: expected KEY=N items separated by commas, got {show(text)}")
        if not item:
            continue
        key, eq, val = item.partition("=")
        if key not in base and key != "chunk":
            raise CommandError(f"--sizes: unknown key {show(key)}; expected one of {', '.join(base)}, chunk")
        try:
            n = float(val) if eq else math.nan
        except ValueError:
            n = math.nan
        if not (math.isfinite(n) and 1 <= n <= SIZE_MAX and (key == "sweep" or n == int(n))):
            raise CommandError(f"--sizes: {key} expects a whole number from 1 to {SIZE_MAX:g}, got {show(val)}")


def _use_device(device):
    """Points JAX at ``device`` (``"cpu"`` or ``"gpu"``), or raises a :class:`CommandError` saying why it cannot."""
    import jax

    wanted = ("gpu", "cuda", "rocm") if device == "gpu" else ("cpu",)
    before = jax.config.jax_platforms
    try:
        jax.config.update("jax_platforms", "cuda" if device == "gpu" else "cpu")
        platform = jax.devices()[0].platform
        reason = f"JAX runs on {platform}"
    except (RuntimeError, AssertionError) as e:  # jax 0.10 asserts where no backend of that platform exists
        platform, reason = None, " ".join(str(e).split())[:200] or "no backend for that platform"
    if platform not in wanted:
        jax.config.update("jax_platforms", before)
        raise CommandError(
            f"--device {device}: JAX finds no {device.upper()} here ({reason}); use --device cpu, "
            "or install a JAX with GPU support (pip install 'jax[cuda12]')"
        )


def run(args):
    _use_device(args.device)
    keep = args.json is not None
    if not keep:  # the script reports failed workloads in its JSON: read them back from a temporary file
        fd, args.json = tempfile.mkstemp(prefix="jaxime-bench-", suffix=".json")
        os.close(fd)
    try:
        args._script.run(args)
        with open(args.json) as f:
            text = f.read()
        rows = json.loads(text).get("rows", []) if text.strip() else []
    finally:
        if not keep:
            with contextlib.suppress(OSError):
                os.remove(args.json)
    failed = [r for r in rows if r.get("impl") == "failed"]
    if failed:
        names = "; ".join(f"{r['workload']} ({' '.join(str(r.get('error', '')).split())[:120]})" for r in failed)
        print(f"jaxime bench: error: {len(failed)} workload(s) failed: {names}", file=sys.stderr)
        return 1
    return 0
