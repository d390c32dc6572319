"""The ``jaxime`` command line: one subcommand per module, loaded on demand."""

import argparse
import importlib
import sys

# subcommand -> (module, one-line help). Each module defines add_arguments(parser) and run(args) -> int.
SUBCOMMANDS = {
    "eval": ("jaxime._cli_eval", "evaluate the extended IME, indices and force polytope at one posture"),
    "mjcf": ("jaxime._cli_sim", "print the MuJoCo model (MJCF) of an arm and its actuators"),
    "verify": ("jaxime._cli_sim", "check simulated forces (MJX) against the force polytope"),
    "optimize": ("jaxime._cli_opt", "search the posture that maximises an index"),
    "design": ("jaxime._cli_opt", "split a torque budget between actuators to maximise an index"),
    "heatmap": ("jaxime._cli_mujoco", "draw an index over two joints of a MuJoCo model"),
    "reproduce": ("jaxime._cli_reproduce", "reproduce the paper's figures and the extended studies"),
    "bench": ("jaxime._cli_bench", "measure throughput on this machine"),
}


class CommandError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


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
