"""``jaxime reproduce``."""

from ._args import CommandError


def add_arguments(parser):
    parser.add_argument("--out", default="results", metavar="DIR", help="folder for the figures, data and summary.md (default: results)")
    parser.add_argument("--quick", action="store_true", help="smaller grids and batches (a minute or two)")


def run(args):
    from ..figures import check_output_folder, reproduce

    try:
        check_output_folder(args.out)
    except OSError as e:
        raise CommandError(str(e)) from None
    _, failures = reproduce(args.out, quick=args.quick)
    for name, msg in failures:
        print(f"jaxime reproduce: step failed: {name}: {msg}")
    return 1 if failures else 0
