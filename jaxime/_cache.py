"""JAX's persistent compilation cache, pointed at jaxime's folder: compiled programs kept between runs.

The command line turns it on for every run; in Python it is one call,
:func:`enable_compilation_cache`, and nothing in the library turns it on by itself.
"""

import contextlib
import functools
import hashlib
import os
import pathlib

#: The environment variable that moves the cache, or turns it off (``off`` or empty).
ENV = "JAXIME_CACHE_DIR"
_OFF = ("", "off", "0", "false", "no", "none")


def cache_dir(path=None):
    """The cache folder :func:`enable_compilation_cache` uses, or ``None`` where it is turned off.

    In order: ``path``; ``$JAXIME_CACHE_DIR`` (``off`` or empty: no cache);
    ``$XDG_CACHE_HOME/jaxime/jax``; ``~/.cache/jaxime/jax``.
    """
    if path is not None:
        return os.fspath(path)
    if ENV in os.environ:
        value = os.environ[ENV]
        return None if value.strip().lower() in _OFF else os.path.expanduser(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxime", "jax")


def enable_compilation_cache(path=None):
    """Keeps jaxime's compiled programs on disk, so that the next process skips their compilation.

    Turns on JAX's persistent compilation cache (``jax_compilation_cache_dir``)
    for every program, however small or quick to compile
    (``jax_persistent_cache_min_compile_time_secs = 0``,
    ``jax_persistent_cache_min_entry_size_bytes = -1``). Call it once, before
    the first computation; it changes JAX's global configuration, for all of
    JAX, not only jaxime. The command line calls it on every run.

    Args:
      path: the cache folder (created if needed). Default: ``$JAXIME_CACHE_DIR``
        if set (``off`` or empty turns the cache off), else
        ``$XDG_CACHE_HOME/jaxime/jax``, else ``~/.cache/jaxime/jax``.

    Returns:
      The folder used, or ``None`` where ``$JAXIME_CACHE_DIR`` turns the cache off.

    Raises:
      OSError: the folder cannot be created.

    Example:
      >>> import jaxime
      >>> jaxime.enable_compilation_cache()  # switches a process-wide JAX setting on  # doctest: +SKIP
      '/home/me/.cache/jaxime/jax'
    """
    folder = cache_dir(path)
    if folder is None:
        return None
    os.makedirs(folder, exist_ok=True)
    import jax

    jax.config.update("jax_compilation_cache_dir", folder)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    return folder


def stored_call(name, fn, *args):
    """``jax.jit(fn)(*args)``, its traced program kept on disk beside the compiled ones.

    A process that calls ``fn`` once spends most of its time tracing it, which
    JAX's compilation cache does not keep. Here the traced program is exported
    (:mod:`jax.export`) into ``<compilation cache>/exported`` and read back by
    the next process with the same ``name``, argument structure, shapes and
    dtypes, jaxime source, jax version and backend, so that its run is a
    compilation-cache hit with no tracing. Without the compilation cache
    (:func:`enable_compilation_cache` not called, or turned off) this is a plain
    ``jax.jit`` call; so is it when the program cannot be exported or stored.

    Args:
      name: a file-name-safe word that names the program.
      fn: a pure function of ``args`` (pytrees of arrays) returning nested
        dicts, lists or tuples of arrays (what :mod:`jax.export` can store).
      *args: its arguments.

    Returns:
      ``fn(*args)``, as jax arrays.
    """
    import jax
    import numpy as np

    leaves, tree = jax.tree_util.tree_flatten(args)
    leaves = [np.asarray(x) for x in leaves]

    def flat(*xs):
        return fn(*jax.tree_util.tree_unflatten(tree, xs))

    folder = program_folder()
    if folder is None:
        return jax.jit(flat)(*leaves)
    key = (
        name,
        _source_digest(),
        jax.__version__,
        jax.default_backend(),
        bool(jax.config.jax_enable_x64),
        str(tree),
        [(x.shape, x.dtype.str) for x in leaves],
    )
    path = os.path.join(folder, f"{name}-{hashlib.sha256(repr(key).encode()).hexdigest()[:40]}.jaxexport")
    try:
        with open(path, "rb") as f:
            return jax.export.deserialize(bytearray(f.read())).call(*leaves)
    except Exception:  # absent, unreadable or from a jax that reads it differently: export it again
        pass
    try:
        exported = jax.export.export(jax.jit(flat))(*leaves)
        data = exported.serialize()
    except Exception:  # a program jax.export cannot store
        return jax.jit(flat)(*leaves)
    with contextlib.suppress(OSError):  # a read-only cache: the next run traces again
        os.makedirs(folder, exist_ok=True)
        partial = f"{path}.{os.getpid()}.tmp"
        with open(partial, "wb") as f:
            f.write(data)
        os.replace(partial, path)  # atomic: a reader beside sees the old file or the whole new one
    return exported.call(*leaves)


def program_folder():
    """Where :func:`stored_call` keeps programs: ``<compilation cache>/exported``, or ``None`` with no cache."""
    import jax

    folder = jax.config.jax_compilation_cache_dir
    return os.path.join(folder, "exported") if folder else None


@functools.cache
def _source_digest():
    """A digest of jaxime's own source files: a stored program is only reused by the code that traced it."""
    h = hashlib.sha256()
    root = pathlib.Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()
