"""JAX's persistent compilation cache, pointed at jaxime's folder: compiled programs kept between runs.

The command line turns it on for every run; in Python it is one call,
:func:`enable_compilation_cache`, and nothing in the library turns it on by itself.
With it on, :class:`stored_jit` keeps jaxime's larger programs traced beside it too.
"""

import contextlib
import functools
import hashlib
import inspect
import os
import pathlib
import pickle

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
    JAX, not only jaxime. The command line calls it on every run. jaxime's
    larger programs are then also kept traced, in the folder's ``programs``
    (:class:`stored_jit`), so that a later process does not trace them either.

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


class stored_jit:  # noqa: N801 - used as jax.jit is, as a decorator
    """``jax.jit`` whose traced programs, while the compilation cache is on, are kept on disk.

    JAX's persistent cache keeps the compiled program but not its tracing,
    which a fresh process still pays: for jaxime's larger programs (a posture
    search, MJX's kernels, the figures' batches) seconds each. With the cache
    on (:func:`enable_compilation_cache`), a call from outside any trace looks
    in ``<compilation cache>/programs`` for the program exported
    (:mod:`jax.export`) by an earlier process, keyed by the function, its static
    arguments, ``key``, the arguments' structure, shapes and dtypes, jaxime's
    source, jax's version, the backend and its devices, and runs it without
    tracing (its compilation is then JAX's cache hit); the first such call
    traces, exports and stores it. Called under a trace (inside your own
    ``jit`` or ``grad``) or ``jax.disable_jit()``, with arrays spread over
    several devices, with the cache off, or where a program cannot be
    exported, it is the plain ``jax.jit``.

    Use it as ``jax.jit``: ``@stored_jit`` or
    ``@functools.partial(stored_jit, static_argnames=(...))``. ``.lower`` and
    the other attributes are ``jax.jit``'s. A function that closes over values
    must name them in ``key`` (:meth:`call`), or they would be taken from the
    program that was stored first. Files of an older jaxime source are removed
    when the new one is written.
    """

    def __init__(self, fn, *, static_argnames=()):
        import jax

        functools.update_wrapper(self, fn)
        self._fn = fn
        self._static = tuple(static_argnames)
        self._jitted = jax.jit(fn, static_argnames=self._static)
        self._name = f"{fn.__module__}.{fn.__qualname__}".replace("<", "").replace(">", "")
        kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
        params = inspect.signature(fn).parameters.values()
        self._positional = [p.name for p in params if p.kind in kinds]
        self._varargs = any(p.kind == inspect.Parameter.VAR_POSITIONAL for p in params)

    def __getattr__(self, attr):
        return getattr(self._jitted, attr)

    def __call__(self, *args, **kwargs):
        return self.call((), *args, **kwargs)

    def call(self, key, *args, **kwargs):
        """``self(*args, **kwargs)``, with ``key`` (picklable) added to what names the stored program."""
        names = self._positional[: len(args)]
        first = next((i for i, n in enumerate(names) if n in self._static), None)
        if first is not None:  # a static argument given by position: it and those after it by keyword
            if self._varargs and len(args) > len(self._positional):
                return self._jitted(*args, **kwargs)
            kwargs = {**dict(zip(self._positional[first:], args[first:], strict=False)), **kwargs}
            args = args[:first]
        return _stored(self._name, self._jitted, self._static, key, args, kwargs)


_LOADED = {}  # the programs this process has read or exported, by digest
_LOADED_MAX = 64


def _stored(name, jitted, static_names, key, args, kwargs):
    import jax

    folder = program_folder()
    static = {k: v for k, v in kwargs.items() if k in static_names}
    dynamic = {k: v for k, v in kwargs.items() if k not in static_names}
    leaves, tree = jax.tree_util.tree_flatten((args, dynamic))
    if folder is None or jax.config.jax_disable_jit or any(_not_stored(x, jax) for x in leaves):
        return jitted(*args, **kwargs)
    try:
        avals = [jax.typeof(x) for x in leaves]
        what = (name, key, sorted(static.items()), tree, [(a.shape, str(a.dtype), a.weak_type) for a in avals])
        digest = hashlib.sha256(pickle.dumps(what, protocol=4) + _environment().encode()).hexdigest()[:40]
    except Exception:  # an argument or static value that cannot be named (not picklable)
        return jitted(*args, **kwargs)
    program = _LOADED.get(digest)
    if program is not None:
        return program(*leaves)
    stem = f"{name}-{_source_digest()[:12]}"
    path = os.path.join(folder, f"{stem}-{digest}{PROGRAM_SUFFIX}")
    program = _read_program(path)
    if program is not None:
        try:
            out = program(*leaves)
        except Exception:  # read, but not runnable here (another jax wrote it): trace again
            program = None
    if program is None:
        out_trees = []

        def flat(*xs):
            a, k = jax.tree_util.tree_unflatten(tree, xs)
            out, out_tree = jax.tree_util.tree_flatten(jitted(*a, **k, **static))
            out_trees.append(out_tree)
            return out

        try:
            exported = jax.export.export(jax.jit(flat))(*leaves)
            data = pickle.dumps((exported.serialize(), out_trees[-1]), protocol=4)
        except Exception:  # a program jax.export cannot store: the plain call
            return jitted(*args, **kwargs)
        _write_program(path, data, stem, folder)
        program = _program(exported, out_trees[-1])
        out = program(*leaves)
    if len(_LOADED) >= _LOADED_MAX:
        _LOADED.pop(next(iter(_LOADED)))
    _LOADED[digest] = program
    return out


def _not_stored(x, jax):
    """A traced value (the caller's trace holds the program) or an array spread over several devices."""
    if isinstance(x, jax.core.Tracer):
        return True
    sharding = getattr(x, "sharding", None)
    return sharding is not None and len(sharding.device_set) > 1


#: The stored programs' file ending (JAX's own cache files end in ``-cache`` and ``-atime``).
PROGRAM_SUFFIX = ".jaxexport"


def _program(exported, out_tree):
    """The exported program as a function of the arguments' leaves, returning the original structure."""
    import jax

    call = jax.jit(exported.call)
    return lambda *leaves: jax.tree_util.tree_unflatten(out_tree, call(*leaves))


def _read_program(path):
    import jax

    try:
        with open(path, "rb") as f:
            data, out_tree = pickle.load(f)
        return _program(jax.export.deserialize(bytearray(data)), out_tree)
    except Exception:  # absent, cut short, or written by a jax that reads it differently: trace again
        return None


def _write_program(path, data, stem, folder):
    with contextlib.suppress(OSError):  # a read-only cache: the next run traces again
        os.makedirs(folder, exist_ok=True)
        partial = f"{path}.{os.getpid()}.tmp"
        with open(partial, "wb") as f:
            f.write(data)
        os.replace(partial, path)  # atomic: a reader beside sees no file or the whole new one
        prefix = stem.rsplit("-", 1)[0] + "-"
        for old in os.listdir(folder):  # the same program from an older jaxime source: never read again
            if old.startswith(prefix) and old.endswith(PROGRAM_SUFFIX) and not old.startswith(stem):
                with contextlib.suppress(OSError):
                    os.remove(os.path.join(folder, old))


def program_folder():
    """Where :class:`stored_jit` keeps programs: ``<compilation cache>/programs``, or ``None`` with no cache."""
    import jax

    folder = jax.config.jax_compilation_cache_dir
    return os.path.join(folder, "programs") if folder else None


@functools.cache
def _environment():
    """What a stored program was traced for: jax and jaxlib, x64, the backend and its devices."""
    import jax
    import jaxlib

    devices = jax.devices()
    return repr(
        (
            jax.__version__,
            jaxlib.__version__,
            bool(jax.config.jax_enable_x64),
            jax.default_backend(),
            devices[0].client.platform_version,
            [d.device_kind for d in devices],
        )
    )


@functools.cache
def _source_digest():
    """A digest of jaxime's own source files: a stored program is only reused by the code that traced it."""
    h = hashlib.sha256()
    root = pathlib.Path(__file__).parent
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return h.hexdigest()
