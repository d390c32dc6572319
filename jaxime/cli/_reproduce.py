"""``jaxime reproduce``: the paper's figures and the extended studies, with a report."""

import sys

from ._args import check_writable_folder, reject_empty


def add_arguments(parser):
    parser.add_argument(
        "--out", default="results", metavar="DIR", help="folder for the figures, data and summary.md (default: results)"
    )
    parser.add_argument("--quick", action="store_true", help="smaller grids and batches (a few minutes)")


def check(args):
    reject_empty(args)
    check_writable_folder("--out", args.out)
    return args


def run(args):
    from ..figures import reproduce

    _, failures = reproduce(args.out, quick=args.quick)
    for name, msg in failures:
        print(f"jaxime reproduce: step failed: {name}: {' '.join(str(msg).split())[:300]}", file=sys.stderr)
    return 1 if failures else 0
