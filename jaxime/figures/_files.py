"""Output files: atomic writes with the usual permissions, one JSON encoding, stale temporaries.

Every file ``reproduce`` and the figure writers produce goes through :func:`atomic_write`:
the bytes go to a hidden temporary file in the same folder, which is renamed over the
target once complete. A reader never sees a half-written file, and a failed write leaves
none behind. A run killed mid-write can leave a hidden temporary (``.name.*.part``);
:func:`remove_stale_temporaries` clears them at the start of the next run.
"""

import contextlib
import glob
import json
import os
import tempfile

import numpy as np

#: Temporary files are ``.<target name>.<random>.part`` in the target's folder.
TEMP_SUFFIX = ".part"


def _file_mode():
    """``0o666`` under the process's umask: the mode ``open()`` would give a new file (0644 under umask 022)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path, write):
    """Writes a file atomically: ``write(f)`` fills a temporary file (binary), which then replaces ``path``.

    The file gets the mode a plain ``open(path, "w")`` would give it (``0o666`` under the
    umask), not ``mkstemp``'s 0600.

    Args:
      path: the target file.
      write: ``write(f)`` with ``f`` a binary file object.
    """
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=TEMP_SUFFIX, dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def write_text(path, text):
    """Writes ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def save_figure(fig, path, dpi=None):
    """Writes a matplotlib figure as a PNG atomically (:func:`atomic_write`)."""
    atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi))


def save_arrays(path, **arrays):
    """Writes ``arrays`` to an ``.npz`` file atomically (:func:`atomic_write`)."""
    atomic_write(path, lambda f: np.savez_compressed(f, **{k: np.asarray(v) for k, v in arrays.items()}))


def remove_stale_temporaries(folder):
    """Removes the hidden temporaries a killed run left in ``folder``; returns their names."""
    stale = sorted(glob.glob(os.path.join(glob.escape(folder), "." + "*" + TEMP_SUFFIX)))
    for p in stale:
        with contextlib.suppress(FileNotFoundError):
            os.remove(p)
    return [os.path.basename(p) for p in stale]


def visible_files(folder, suffix):
    """The names of ``folder``'s files ending in ``suffix``, sorted, dot-files skipped."""
    return sorted(f for f in os.listdir(folder) if f.endswith(suffix) and not f.startswith("."))


def plain(x):
    """``x`` with numpy and JAX values, tuples and non-string keys turned into plain Python.

    Floats stay floats whatever their value (``inf`` and ``nan`` included), so that
    :func:`to_json` writes them as numbers (``Infinity``, ``NaN``), never as strings.
    """
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if hasattr(x, "__array__") and not isinstance(x, (str, bytes)):
        a = np.asarray(x)
        return plain(a.tolist()) if a.ndim else plain(a.item())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x)
    return x


def to_json(x, indent=1):
    """The JSON text of ``x`` (:func:`plain` first), as Python's ``json`` writes it.

    Non-finite floats come out as ``Infinity``, ``-Infinity`` and ``NaN``: JSON5 and
    Python's own reader take them; strict readers can map them with a ``parse_constant``.
    """
    return json.dumps(plain(x), indent=indent, allow_nan=True)


def write_json(path, x):
    """Writes ``to_json(x)`` to ``path`` atomically."""
    write_text(path, to_json(x) + "\n")


def is_number(x):
    """Whether ``x`` is a real number (not a bool), finite or not."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))
