"""``jaxime bench``: runs ``experiments/benchmark.py`` of the source tree (the same code, the same flags)."""

import importlib.util
import pathlib

from ._args import CommandError

SCRIPT = pathlib.Path(__file__).resolve().parent.parent / "experiments" / "benchmark.py"


def _script():
    if not SCRIPT.is_file():
        return None
    spec = importlib.util.spec_from_file_location("jaxime_benchmark", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def add_arguments(parser):
    mod = _script()
    if mod is not None:
        mod.add_arguments(parser)


def run(args):
    mod = _script()
    if mod is None:
        raise CommandError(
            f"the benchmark ships with jaxime's source tree ({SCRIPT} is missing); run it from a checkout: python experiments/benchmark.py"
        )
    return mod.run(args)
