"""Compare two ``numbers.json`` files of ``jaxime reproduce``: which numbers moved, and by how much.

    python experiments/compare_numbers.py OLD/numbers.json NEW/numbers.json [--rtol 1e-9] [--atol 1e-12] [--all]

Walks both files together and prints every number that differs by more than
``rtol * max(|old|, |new|) + atol`` (timings and speed-ups, which change from run to run, are
left out unless ``--all``; ``atol`` lets round-off residuals such as a symmetry check's 3e-15
agree), then the entries found in only one of them. Infinity may be written ``Infinity`` (Python's json) or
``"inf"`` (older files); both read as the same number. Exits 1 if anything differs.
"""

import argparse
import json
import math
import sys


def _number(x):
    if isinstance(x, bool):
        return None
    if isinstance(x, (int, float)):
        return float(x)
    if isinstance(x, str) and x.strip().lower() in ("inf", "+inf", "-inf", "nan", "infinity", "-infinity"):
        return float(x)
    return None


def _is_timing(path):
    """Wall times (``seconds``, ``*_s``, ``*_s_per_*``, ``seconds_with_compile``) and ratios of them (``speedup_*``)."""
    return any("seconds" in p or p.endswith("_s") or "_s_" in p or p.startswith("speedup") for p in path)


def walk(old, new, path=()):
    """Yields ``(kind, path, old, new)``: ``"number"`` and ``"text"`` differences, ``"only old"``, ``"only new"``."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in old.keys() | new.keys():
            if k not in new:
                yield "only old", path + (k,), old[k], None
            elif k not in old:
                yield "only new", path + (k,), None, new[k]
            else:
                yield from walk(old[k], new[k], path + (k,))
    elif isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        for i, (a, b) in enumerate(zip(old, new, strict=False)):
            yield from walk(a, b, path + (str(i),))
    elif _number(old) is not None and _number(new) is not None:
        yield "number", path, _number(old), _number(new)
    elif old != new:
        yield "text", path, old, new


def relative(a, b):
    """``|a - b| / max(|a|, |b|)``; 0 for equal values (infinities included), inf where one is not finite."""
    if a == b or (math.isnan(a) and math.isnan(b)):
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def agree(a, b, rtol, atol):
    """``|a - b| <= rtol max(|a|, |b|) + atol``, with equal infinities and NaNs agreeing."""
    if a == b or (math.isnan(a) and math.isnan(b)):
        return True
    if not (math.isfinite(a) and math.isfinite(b)):
        return False
    return abs(a - b) <= rtol * max(abs(a), abs(b)) + atol


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--rtol", type=float, default=1e-9)
    parser.add_argument("--atol", type=float, default=1e-12)
    parser.add_argument("--all", action="store_true", help="include timings and text (captions)")
    args = parser.parse_args()
    with open(args.old) as f:
        old = json.load(f)
    with open(args.new) as f:
        new = json.load(f)
    differ, same, only = [], 0, []
    for kind, path, a, b in walk(old, new):
        if not args.all and (_is_timing(path) or "captions" in path):
            continue
        if kind == "number":
            if agree(a, b, args.rtol, args.atol):
                same += 1
            else:
                differ.append((".".join(path), a, b, relative(a, b)))
        elif kind == "text":
            differ.append((".".join(path), a, b, None))
        else:
            only.append((kind, ".".join(path)))
    print(
        f"{same} numbers agree (rtol {args.rtol:g}, atol {args.atol:g}); {len(differ)} differ; {len(only)} entries in one file only"
    )
    for key, a, b, r in sorted(differ):
        print(f"  {key}: {a!r} -> {b!r}" + ("" if r is None else f"  (rel. {r:.2e})"))
    for kind, key in sorted(only):
        print(f"  [{kind}] {key}")
    return 1 if differ or only else 0


if __name__ == "__main__":
    sys.exit(main())
