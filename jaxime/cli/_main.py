"""The ``jaxime`` command line: one subcommand per module, loaded on demand."""

import argparse
import importlib
import sys

from ._args import CommandError

# subcommand -> (module, one-line help). Each module defines add_arguments(parser) and run(args) -> int.
SUBCOMMANDS = {
    "eval": ("jaxime.cli._eval", "evaluate the extended IME, indices and force polytope at one posture"),
    "mjcf": ("jaxime.cli._sim", "print the MuJoCo model (MJCF) of an arm and its actuators"),
    "verify": ("jaxime.cli._sim", "check simulated forces (MJX) against the force polytope"),
    "optimize": ("jaxime.cli._optim", "search the posture that maximises an index"),
    "design": ("jaxime.cli._optim", "split a torque budget between actuators to maximise an index"),
    "heatmap": ("jaxime.cli._models", "draw an index over two joints of a MuJoCo model"),
    "reproduce": ("jaxime.cli._reproduce", "reproduce the paper's figures and the extended studies"),
    "bench": ("jaxime.cli._bench", "measure throughput on this machine"),
}


def _parser():
    parser = argparse.ArgumentParser(prog="jaxime", description="Manipulability of arms with multi-joint actuators.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_[0].upper() + help_[1:] + ".")
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as e:
            if e.name != module:
                raise
            sub._name_parser_map.pop(name)
            sub._choices_actions = [a for a in sub._choices_actions if a.dest != name]
            continue
        getattr(mod, "add_arguments_" + name.replace("-", "_"), getattr(mod, "add_arguments", None))(p)
        p.set_defaults(_run=getattr(mod, "run_" + name.replace("-", "_"), getattr(mod, "run", None)))
    return parser


def main(argv=None):
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except CommandError as e:
        print(f"jaxime {args.command}: error: {e}", file=sys.stderr)
        return 2
    except (ValueError, TypeError) as e:
        print(f"jaxime {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
