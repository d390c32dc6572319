"""The ``jaxime`` command line: one subcommand per module, loaded on demand.

A run has three stages, in this order:

1. parse and check every argument in plain Python (no JAX import: ``--help`` and
   a wrong option answer in milliseconds);
2. start JAX once: float64 (``jax_enable_x64``) and the persistent compilation
   cache (:func:`jaxime.enable_compilation_cache`);
3. compute and print.

Every failure ends as one line on stderr: exit status 2 for a wrong argument,
1 for a failure while working, 130 for Ctrl-C.
"""

import argparse
import contextlib
import importlib
import os
import sys

from ._args import CommandError, Parser, cli_words, join_negative_values

# subcommand -> (module, one-line help). Each module defines add_arguments, check and run,
# optionally suffixed with the subcommand's name (add_arguments_mjcf, check_mjcf, run_mjcf).
SUBCOMMANDS = {
    "eval": ("jaxime.cli._eval", "evaluate the extended IME, indices and exact polytope at one posture"),
    "mjcf": ("jaxime.cli._sim", "print the MuJoCo model (MJCF) of a planar arm and its actuators"),
    "verify": ("jaxime.cli._sim", "check simulated forces (MJX) against the polytope and the ellipse"),
    "optimize": ("jaxime.cli._optim", "search the posture that maximises an index"),
    "design": ("jaxime.cli._optim", "split a torque budget between actuators to maximise an index"),
    "heatmap": ("jaxime.cli._models", "draw an index over two joints of a MuJoCo model"),
    "reproduce": ("jaxime.cli._reproduce", "reproduce the paper's figures and the extended studies"),
    "bench": ("jaxime.cli._bench", "measure throughput on this machine"),
}

EPILOG = """\
Compiled programs are kept between runs in JAX's persistent compilation cache, in
$JAXIME_CACHE_DIR, else $XDG_CACHE_HOME/jaxime/jax, else ~/.cache/jaxime/jax;
JAXIME_CACHE_DIR=off (or empty) turns it off. Numbers are float64.
Exit status: 0 done, 1 failed while working, 2 wrong arguments, 130 interrupted.
"""


def _command(argv):
    """The subcommand named in ``argv`` (the first token that is one), or ``None``."""
    for tok in argv:
        if tok in SUBCOMMANDS:
            return tok
        if not tok.startswith("-"):
            return None
    return None


def _hook(module, kind, name):
    return getattr(module, f"{kind}_{name}", None) or getattr(module, kind)


def _parser(command):
    """The parser; only ``command``'s options are built (so ``jaxime --help`` imports no subcommand)."""
    from jaxime import __version__

    parser = Parser(
        prog="jaxime",
        description="Manipulability of arms with multi-joint actuators.",
        epilog=EPILOG,
        formatter_class=_Formatter,
    )
    parser.add_argument("--version", action="version", version=f"jaxime {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_[0].upper() + help_[1:] + ".", formatter_class=_Formatter)
        if name == command:
            module = importlib.import_module(module_name)
            _hook(module, "add_arguments", name)(p)
            p.set_defaults(_module=module)
    return parser


class _Formatter(argparse.HelpFormatter):
    """A text with line breaks keeps them (the descriptions); one without is wrapped (groups, options)."""

    def __init__(self, prog):
        super().__init__(prog, max_help_position=32)

    def _fill_text(self, text, width, indent):
        if "\n" in text.strip():
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def start_jax(x64=True, cache=True):
    """The one place where the command line sets JAX up: float64, and the compilation cache."""
    import jax

    if x64:
        jax.config.update("jax_enable_x64", True)
    if cache:
        from .._cache import enable_compilation_cache

        with contextlib.suppress(OSError):  # a read-only home folder: run without the cache
            enable_compilation_cache()


def _error(command, message):
    print(f"jaxime{' ' + command if command else ''}: error: {message}", file=sys.stderr)


def main(argv=None):
    """The ``jaxime`` entry point: returns the exit status (0 done, 1 failed, 2 wrong arguments, 130 interrupted)."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    command = _command(argv)
    try:
        return _main(argv, command)
    except KeyboardInterrupt:
        print(f"jaxime{' ' + command if command else ''}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (| head): stop quietly, as other tools do
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


def _main(argv, command):
    try:
        parser = _parser(command)
    except CommandError as e:  # a subcommand that cannot run here (bench outside a source checkout)
        _error(command, str(e))
        return 2
    try:
        args = parser.parse_args(join_negative_values(argv))
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if args.command is None:
        _error(None, f"give a command: {', '.join(SUBCOMMANDS)} (jaxime COMMAND --help for each)")
        return 2
    module = args._module
    try:
        args = _hook(module, "check", command)(args)
        start_jax(x64=getattr(args, "_x64", True), cache=getattr(args, "_cache", True))
        return int(_hook(module, "run", command)(args) or 0)
    except CommandError as e:
        _error(command, str(e))
        return 2
    except (ValueError, TypeError) as e:  # the library's own checks, in the command line's words
        if os.environ.get("JAXIME_DEBUG"):
            raise
        _error(command, cli_words(e))
        return 2
    except BrokenPipeError:
        raise
    except OSError as e:
        where = f": {e.filename}" if getattr(e, "filename", None) else ""
        _error(command, f"{e.strerror or e}{where}")
        return 1
    except Exception as e:
        if os.environ.get("JAXIME_DEBUG"):
            raise
        _error(command, f"{type(e).__name__}: {cli_words(e)} (set JAXIME_DEBUG=1 to see where)")
        return 1


if __name__ == "__main__":
    sys.exit(main())
