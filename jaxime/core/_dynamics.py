"""The seam between models and measures: what a measure needs of an arm at one posture.

Every model (:class:`~jaxime.PlanarArm`, a MuJoCo model, a user's own) produces a
:class:`Dynamics`; every measure consumes one. Leading axes ``...`` are a batch.
"""

import jax.numpy as jnp

from ._actuation import Actuation
from ._pytree import pytree_dataclass
from ._validate import as_float_array, check_finite, check_nonnegative

#: How a redundant arm (more joints than task axes) moves; see :func:`~jaxime.extended_ime_from_dynamics`.
READINGS = ("min-norm", "dynamic")


@pytree_dataclass
class Dynamics:
    """What the manipulability measures need of an arm at one posture.

    Any source can provide it (the planar model, MuJoCo, a user's own model);
    arrays may carry leading batch axes ``...``.

    Attributes:
      jacobian: ``J``, ``(..., m, N)``: task velocity per joint velocity.
      jdot_qd: ``Jd qd``, ``(..., m)``: task acceleration at zero joint acceleration.
      mass_matrix: ``M``, ``(..., N, N)``, symmetric positive definite.
      bias: ``h = C(q, qd) + G(q)``, ``(..., N)``: joint torque at zero acceleration.
      gravity: gravity acceleration in task space, ``(..., m)``.
    """

    jacobian: jnp.ndarray
    jdot_qd: jnp.ndarray
    mass_matrix: jnp.ndarray
    bias: jnp.ndarray
    gravity: jnp.ndarray

    @classmethod
    def create(cls, jacobian, mass_matrix=None, bias=None, *, jdot_qd=None, gravity=None, dtype=None):
        """Dynamics from bare matrices, for a model of your own; missing terms default to rest.

        The force set of an arm whose end point is held (``inv_mass = 0``) in the
        min-norm reading needs only ``J`` and the bias torque: this is
        pycapacity's ``force_polytope(J, t_max, t_min, t_bias)``, as
        ``force_polytope_from_dynamics(Dynamics.create(J, bias=t_bias),
        Actuation.create(np.eye(N), lower=t_min, upper=t_max))``.
        Vertices come as ``(K, m)`` rows here, where pycapacity returns ``(m, K)`` columns.

        Args:
          jacobian: ``(..., m, N)``.
          mass_matrix: ``(..., N, N)`` symmetric positive definite. Default: the
            identity, which only the held end point's min-norm measures ignore; give
            the real one for finite loads, the acceleration space and the dynamic reading.
          bias: ``(..., N)`` joint torque at zero acceleration, ``C + G`` (default 0).
          jdot_qd: ``(..., m)``, ``Jd qd`` (default 0: at rest).
          gravity: ``(..., m)`` gravity acceleration in task space (default 0).
          dtype: float dtype (default: that of ``jacobian``).

        Returns:
          A :class:`Dynamics` with the broadcast batch shape.

        Example:
          >>> J = jnp.array([[-0.5, -0.2, -0.1], [0.6, 0.4, 0.2]])
          >>> dyn = jaxime.Dynamics.create(J, bias=jnp.array([1.0, 0.5, 0.1]))
          >>> dyn.mass_matrix.shape
          (3, 3)
        """
        jac = as_float_array("jacobian", jacobian, dtype)
        dtype = jac.dtype
        if jac.ndim < 2:
            raise ValueError(f"jacobian: expected shape (..., m, N), got {tuple(jac.shape)}")
        m, n = jac.shape[-2:]
        batch = jac.shape[:-2]
        fields = {
            "mass_matrix": (mass_matrix, (n, n), lambda: jnp.eye(n, dtype=dtype)),
            "bias": (bias, (n,), lambda: jnp.zeros(n, dtype)),
            "jdot_qd": (jdot_qd, (m,), lambda: jnp.zeros(m, dtype)),
            "gravity": (gravity, (m,), lambda: jnp.zeros(m, dtype)),
        }
        arrays = {}
        for name, (x, tail, default) in fields.items():
            x = default() if x is None else as_float_array(name, x, dtype)
            if x.ndim < len(tail) or tuple(x.shape[x.ndim - len(tail) :]) != tail:
                raise ValueError(
                    f"{name}: expected shape (..., {', '.join(map(str, tail))}) for J of shape (..., {m}, {n}), "
                    f"got {tuple(x.shape)}"
                )
            arrays[name] = x
        try:
            batch = jnp.broadcast_shapes(batch, *(x.shape[: x.ndim - len(fields[k][1])] for k, x in arrays.items()))
        except ValueError:
            shapes = ", ".join(f"{k} {tuple(x.shape)}" for k, x in arrays.items())
            raise ValueError(f"jacobian {tuple(jac.shape)}, {shapes}: batch shapes do not broadcast") from None
        grow = lambda x, tail: jnp.broadcast_to(x, batch + tail)
        return cls(
            grow(jac, (m, n)),
            grow(arrays["jdot_qd"], (m,)),
            grow(arrays["mass_matrix"], (n, n)),
            grow(arrays["bias"], (n,)),
            grow(arrays["gravity"], (m,)),
        )


def check_dynamics(dyn, actuation):
    """Raises, naming the field, unless ``dyn`` and ``actuation`` fit together (trace-time shapes)."""
    if not isinstance(dyn, Dynamics):
        raise TypeError(f"dynamics: expected a jaxime.Dynamics, got {type(dyn).__name__}")
    if not isinstance(actuation, Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if dyn.jacobian.ndim < 2:
        raise ValueError(f"dynamics.jacobian: expected shape (..., m, N), got {tuple(dyn.jacobian.shape)}")
    m, n = dyn.jacobian.shape[-2:]
    if n < m:
        raise ValueError(
            f"dynamics.jacobian: {n} joints cannot move {m} task axes independently (shape (..., {m}, {n})); "
            "keep at most as many task axes as joints"
        )
    checks = (
        ("mass_matrix", dyn.mass_matrix, (n, n)),
        ("jdot_qd", dyn.jdot_qd, (m,)),
        ("bias", dyn.bias, (n,)),
        ("gravity", dyn.gravity, (m,)),
    )
    for name, x, tail in checks:
        if tuple(x.shape[-len(tail) :]) != tail:
            raise ValueError(
                f"dynamics.{name}: expected shape (..., {', '.join(map(str, tail))}), got {tuple(x.shape)}"
            )
    if actuation.n_joints != n:
        raise ValueError(
            f"actuation: drives {actuation.n_joints} joints, the arm has {n} "
            f"(alignment shape {tuple(actuation.alignment.shape)})"
        )


def check_reading(redundancy):
    if redundancy not in READINGS:
        raise ValueError(f"redundancy: expected one of {READINGS}, got {redundancy!r}")


def load_parameter(name, x, dtype, check=False):
    """``inv_mass`` or ``mass`` as an array of ``dtype``, checked ``>= 0`` and finite (see :mod:`._validate`)."""
    x = as_float_array(name, x, dtype)
    check_nonnegative(name, x, check)
    check_finite(name, x, check)
    return x


def batch_shape(dyn, actuation, load):
    """The broadcast batch shape of a measure's inputs (posture, actuation and load axes)."""
    shapes = (
        dyn.jacobian.shape[:-2],
        dyn.jdot_qd.shape[:-1],
        dyn.mass_matrix.shape[:-2],
        dyn.bias.shape[:-1],
        dyn.gravity.shape[:-1],
    )
    shapes += (actuation.alignment.shape[:-2], actuation.lower.shape[:-1], actuation.upper.shape[:-1], jnp.shape(load))
    try:
        return jnp.broadcast_shapes(*shapes)
    except ValueError:
        raise ValueError(
            f"batch shapes do not broadcast: posture {dyn.jacobian.shape[:-2]}, "
            f"actuation {actuation.alignment.shape[:-2]}, load {jnp.shape(load)}"
        ) from None


def reading_for(dyn, redundancy):
    """``redundancy``, or ``"min-norm"`` for a square arm (the readings coincide): one compiled program for both."""
    m, n = dyn.jacobian.shape[-2:]
    return "min-norm" if n == m else redundancy


def held_end_point(dyn, inv_mass):
    """At ``inv_mass = 0`` the end point is held still (``xdd = 0``): the task-space gravity drops out.

    ``F = Mp (xdd - gravity)`` with ``Mp -> inf`` would be a load falling at
    gravity and dragging the arm with it; an immovable load, or a force sensor,
    holds the end point instead. The arm's own weight stays in ``dyn.bias``.
    """
    return dyn.replace(gravity=jnp.where((inv_mass == 0)[..., None], 0, dyn.gravity))
