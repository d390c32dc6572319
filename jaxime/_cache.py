"""JAX's persistent compilation cache, pointed at jaxime's folder: compiled programs kept between runs.

The command line turns it on for every run; in Python it is one call,
:func:`enable_compilation_cache`, and nothing in the library turns it on by itself.
"""

import os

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
