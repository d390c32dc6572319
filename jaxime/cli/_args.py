"""What every subcommand shares: the user-facing error, numbers with ranges, output checks, JSON.

Nothing here imports JAX or jaxime's numerics: arguments are checked before any
heavy import, so a wrong option costs milliseconds, not a compilation.
"""

import argparse
import json
import math
import os
import re
import tempfile


class CommandError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def show(text, limit=40):
    """``repr(text)``, cut to ``limit`` characters: an echoed value stays short."""
    text = str(text)
    if len(text) > limit:
        return repr(text[:limit]) + f"... ({len(text)} characters)"
    return repr(text)


def option_name(dest):
    """``"inv_mass"`` -> ``"--inv-mass"``: every option is spelled as its destination."""
    return "--" + dest.replace("_", "-")


# ---------------------------------------------------------------- argv and parser


#: A token that starts like a negative number: ``-0.5``, ``-.5``, ``-1e3,2``, ``-inf``.
_NEGATIVE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def join_negative_values(argv):
    """``["--q", "-0.5,1"]`` -> ``["--q=-0.5,1"]``, so that argparse reads negative values as values.

    argparse takes any token that starts with ``-`` and is not a plain number
    for an option; a comma-separated list such as ``-0.5,1.0`` is such a token.
    """
    out = []
    for tok in argv:
        prev = out[-1] if out else ""
        if _NEGATIVE.match(tok) and prev.startswith("--") and "=" not in prev:
            out[-1] = f"{prev}={tok}"
        else:
            out.append(tok)
    return out


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the message, then where the options are listed."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def error(self, message):
        message = re.sub(r"argument (--[\w-]+)(/--[\w-]+)*:", r"\1:", message)
        if len(message) > 300:
            message = message[:300] + "..."
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def int_type(low, high, what="a whole number"):
    """An argparse ``type``: a whole number in ``[low, high]``, named in the error."""

    def parse(text):
        try:
            value = int(str(text).strip())
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} from {low} to {high}, got {show(text)}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"expected {what} from {low} to {high}, got {show(text)}")
        return value

    return parse


def float_type(low, high, what="a number", zero=False):
    """An argparse ``type``: a finite number in ``[low, high]`` (or exactly 0 with ``zero``)."""

    def parse(text):
        value = _float(text)
        ok = value is not None and (low <= value <= high or (zero and value == 0))
        if not ok:
            span = f"0 or {low:g} to {high:g}" if zero else f"{low:g} to {high:g}"
            raise argparse.ArgumentTypeError(f"expected {what} from {span}, got {show(text)}")
        return value

    return parse


def _float(text):
    try:
        value = float(str(text).strip())
    except ValueError:
        return None
    return value if math.isfinite(value) else None


def reject_empty(args):
    """An empty value (``--mjcf ""``, what an unset shell variable gives) is an error, never "absent"."""
    for dest, value in vars(args).items():
        if isinstance(value, str) and not value.strip() and not dest.startswith("_"):
            raise CommandError(
                f"{option_name(dest)}: empty value (an unset shell variable?); give a value or leave the option out"
            )


def reject(args, dests, why):
    """Raises if any option of ``dests`` was given: it does not apply, and ``why`` says so."""
    for dest in dests:
        value = getattr(args, dest, None)
        if value is not None and value is not False:
            raise CommandError(f"{option_name(dest)}: {why}")


# ---------------------------------------------------------------- numbers


def parse_floats(option, text, count=None, *, low=-math.inf, high=math.inf, what="numbers", positive=False):
    """``"1,-2.5,3"`` -> list of floats, each finite and in ``[low, high]``; ``count`` checks the length."""
    items = str(text).replace(" ", "").split(",")
    values = []
    for item in items:
        value = _float(item)
        if item == "" or value is None:
            raise CommandError(f"{option}: expected comma-separated finite {what}, got {show(text)}")
        values.append(value)
    if count is not None and len(values) != count:
        raise CommandError(f"{option}: expected {count} comma-separated {what}, got {len(values)} ({show(text)})")
    for v in values:
        if not low <= v <= high or (positive and v <= 0):
            span = f"above 0 up to {high:g}" if positive and low <= 0 else f"from {low:g} to {high:g}"
            raise CommandError(f"{option}: expected {what} {span}, got {v:g}")
    return values


def parse_rows(option, text, *, low=-math.inf, high=math.inf, what="numbers"):
    """``"1,0,1;0,1,1"`` -> rows of floats of equal length (rows separated by ``;``)."""
    rows = [parse_floats(option, r, low=low, high=high, what=what) for r in str(text).split(";")]
    if len({len(r) for r in rows}) != 1:
        raise CommandError(f"{option}: expected rows of equal length separated by ';', got {show(text)}")
    return rows


# ---------------------------------------------------------------- outputs


def check_writable_folder(option, path):
    """Creates folder ``path`` if needed and checks that a file can be written there, before any work."""
    try:
        os.makedirs(path, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".jaxime-write-test-", dir=path)
        os.close(fd)
        os.remove(tmp)
    except OSError as e:
        raise CommandError(f"{option}: cannot write to folder {show(path, 80)} ({e.strerror or e})") from None


def check_writable_file(option, path, suffix=None):
    """Checks that file ``path`` can be written (its folder exists and takes files), before any work."""
    if suffix and not path.lower().endswith(suffix):
        raise CommandError(f"{option}: expected a {suffix} file name, got {show(path, 80)}")
    if os.path.isdir(path):
        raise CommandError(f"{option}: {show(path, 80)} is a folder; give a file name")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CommandError(f"{option}: the folder {show(folder, 80)} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=".jaxime-write-test-", dir=folder)
        os.close(fd)
        os.remove(tmp)
    except OSError as e:
        raise CommandError(f"{option}: cannot write to {show(path, 80)} ({e.strerror or e})") from None
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise CommandError(f"{option}: {show(path, 80)} exists and is not writable")


def apply_umask(path):
    """Gives a file the mode the user's umask asks for (``0666 & ~umask``)."""
    mask = os.umask(0)
    os.umask(mask)
    os.chmod(path, 0o666 & ~mask)


# ---------------------------------------------------------------- results


def jsonable(x):
    """Arrays and numbers as JSON-ready Python values: floats (``inf`` stays a float), ints, bools, lists."""
    import numpy as np

    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    a = np.asarray(x)
    if a.ndim:
        return [jsonable(v) for v in a]
    if a.dtype == bool:
        return bool(a)
    if np.issubdtype(a.dtype, np.integer):
        return int(a)
    if np.issubdtype(a.dtype, np.floating):
        return float(a)
    return a.item()


def dumps(obj):
    """One JSON object; infinities and NaN as Python's json writes them: ``Infinity``, ``-Infinity``, ``NaN``."""
    return json.dumps(jsonable(obj), allow_nan=True)


#: The library's argument names, as the command line spells them.
_CLI_WORDS = (
    (r"\bwith joints=", "with --joints"),
    (r"\bjoints=", "--joints"),
    (r"^site, body:", "--site, --body:"),
    (r"^(q|qd|point|axes|frame|joints|site|body|lengths|masses|gravity|limits|lower|upper|alignment|seed):", r"--\1:"),
    (r"^inv_mass:", "--inv-mass:"),
    (r"^mass:", "--mass:"),
    (r"^mjcf:", "--model:"),
    (r"^load_mass:", "--load-mass:"),
)


def cli_words(message):
    """A library error in the command line's words (``--joints``, not ``joints=``), on one line."""
    text = " ".join(str(message).split())
    for pattern, repl in _CLI_WORDS:
        text = re.sub(pattern, repl, text)
    return text if len(text) <= 600 else text[:600] + "..."
