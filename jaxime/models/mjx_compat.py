"""The one place where jaxime reaches past MJX's public API (``mujoco.mjx``).

MuJoCo 3.17's MJX keeps three things jaxime needs out of its public names:

- ``jac_dot``: the time derivative of a point's Jacobian (``mujoco.mjx._src.support``);
- the dense actuator moment arms, which live on ``Data._impl`` for the JAX backend;
- the constraint forces ``efc_force``, likewise on ``Data._impl``.

Everything else goes through ``mujoco.mjx``. ``tests/test_models.py`` checks
these three against MuJoCo's C engine, so an MJX release that moves them fails
there, loudly, rather than inside a measure.
"""

import contextlib
import functools
import io


@functools.cache
def mujoco():
    """The ``mujoco`` module, imported on first use."""
    import mujoco as mj

    return mj


@functools.cache
def mjx():
    """The ``mujoco.mjx`` module, imported on first use without its optional-backend notices."""
    # MJX reports the absence of the optional Warp backend on stdout and stderr at import.
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        from mujoco import mjx as module
    return module


def jac_dot(m, d, point, body_id):
    """``(jacp_dot, jacr_dot)``, each ``(nv, 3)``: the time derivative of :func:`mujoco.mjx.jac`."""
    from mujoco.mjx._src import support

    return support.jac_dot(m, d, point, body_id)


def _impl_field(d, name):
    impl = getattr(d, "_impl", None)
    if impl is not None and hasattr(impl, name):
        return getattr(impl, name)
    if hasattr(d, name):
        return getattr(d, name)
    raise AttributeError(f"MJX Data has no {name!r} (looked in Data._impl and Data): this MJX release moved it")


def actuator_moment(d):
    """``(nu, nv)``: the actuators' moment arms (``tau = moment^T force``), gear included."""
    return _impl_field(d, "actuator_moment")


def efc_force(d):
    """``(nefc,)``: the constraint forces of the last step."""
    return _impl_field(d, "efc_force")
