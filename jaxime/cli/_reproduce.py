"""``jaxime reproduce``: the paper's figures and the extended studies, with a report."""

import os
import sys

from ._args import check_writable_folder, int_type, reject_empty

#: Steps side by side by default: one per core, four at most (each process holds up to 2.5 GB).
MAX_DEFAULT_JOBS = 4


def default_jobs():
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, MAX_DEFAULT_JOBS))


def add_arguments(parser):
    parser.add_argument(
        "--out", default="results", metavar="DIR", help="folder for the figures, data and summary.md (default: results)"
    )
    parser.add_argument("--quick", action="store_true", help="smaller grids and batches (a few minutes)")
    parser.add_argument(
        "--jobs",
        type=int_type(1, 64),
        default=None,
        metavar="N",
        help=f"steps run side by side, in processes of their own; 1: one after the other, in one process "
        f"(default: one per core, {MAX_DEFAULT_JOBS} at most)",
    )


def check(args):
    reject_empty(args)
    check_writable_folder("--out", args.out)
    return args


def run(args):
    from ..figures import reproduce

    jobs = default_jobs() if args.jobs is None else args.jobs
    _, failures = reproduce(args.out, quick=args.quick, jobs=jobs)
    for name, msg in failures:
        print(f"jaxime reproduce: step failed: {name}: {' '.join(str(msg).split())[:300]}", file=sys.stderr)
    return 1 if failures else 0
