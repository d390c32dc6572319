"""Compiled programs per alignment: the commands' facet structure is built from the alignment in numpy.

Every function here that builds commands or predictions for an actuation runs
as one jit-compiled program per alignment (its bounds are traced), cached (and
kept on disk with the compilation cache on: ``stored_jit``), so that actuator
sets with the same alignment, and arms with the same number of links, share
programs.
"""

import functools

import jax
import numpy as np

from .._cache import stored_jit


def _alignment(actuation):
    """The alignment as a numpy array; raises for a traced one."""
    try:
        return np.asarray(actuation.alignment)
    except jax.errors.TracerArrayConversionError:
        raise TypeError(
            "actuation: the commands need a concrete alignment (the zonotope's facet structure is built from it in "
            "numpy, and each alignment gets its own compiled programs); its bounds may be traced"
        ) from None


def _key(actuation):
    a = _alignment(actuation)
    return (a.shape, str(a.dtype), a.tobytes())


_COMPILED = {}
_CACHE_SIZE = 64


def compiled(fn, actuation, **static):
    """A jit-compiled ``(arm, lower, upper, *args) -> fn(arm, act, *args, **static)``, cached per alignment.

    ``act`` is ``actuation`` with the bounds ``lower, upper`` (traced): the
    alignment is a constant of the program (the zonotope's facet structure is
    built from it in numpy at trace time), so each alignment compiles once per
    shape of the other arguments, whatever its bounds, and other arms of the
    same number of links (another gravity, other masses) reuse the program.
    Call it as ``compiled(fn, act, ...)(arm, act.lower, act.upper, *args)``.
    """
    key = (fn.__module__, fn.__qualname__, _key(actuation), tuple(sorted(static.items())))
    f = _COMPILED.get(key)
    if f is None:
        if len(_COMPILED) >= _CACHE_SIZE:
            _COMPILED.pop(next(iter(_COMPILED)))

        def run(arm, lower, upper, *args):
            return fn(arm, actuation.replace(lower=lower, upper=upper), *args, **static)

        # The program closes over the alignment and the actuator names: both name it on disk.
        f = _COMPILED[key] = functools.partial(stored_jit(run).call, (key, jax.tree_util.tree_structure(actuation)))
    return f


def _run(fn, actuation, arm, *args, **static):
    """``fn(arm, actuation, *args, **static)``, compiled (:func:`compiled`)."""
    return compiled(fn, actuation, **static)(arm, actuation.lower, actuation.upper, *args)
