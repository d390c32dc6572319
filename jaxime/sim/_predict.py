"""The two readings of a redundant arm: torques to load force and back, and the theory's force for any command.

A command is a vector of actuator torques ``tau_act`` (``(..., M)``, within
``lower <= tau_act <= upper``); the joints get ``tau = A tau_act``. The force
the arm applies to a load on its end point (or to a sensor holding it) follows
from the two readings of MATH.md (``docs/`` in the repository):

- *dynamic*: the arm moves as its dynamics dictate, for every command:
  ``F = T tau + t0`` with ``T = S^-1 B``, ``t0 = -S^-1 c`` (``S F + c = B tau``,
  ``B = J M^-1``, ``S = inv_mass I + J M^-1 J^T``,
  ``c = B h - Jd qd + gravity`` with ``gravity = 0`` at the held end point).
  This is what MuJoCo simulates. Its force set is the zonogon ``T Z + t0``.
- *min-norm*: the joint acceleration is the minimum-norm one, so
  ``tau = Q F + b`` (``Q = J^T + inv_mass M J^+``, the whole bias torque
  ``b = h + M J^+ (gravity - Jd qd)``); its force set is the slice
  ``{F : Q F + b in Z}``. A command whose torque lies on that plane gives the
  same force in both readings (the arm's motion is then the minimum-norm one),
  which is how a simulation reaches the min-norm set.

A square arm (``N = 2``) has one reading: ``T = Q^-1``, ``t0 = -Q^-1 b``.

The commands that hit the polytopes and ellipses of either reading are in
``_commands`` (:func:`~jaxime.sim.polytope_vertex_commands`, ...), and one
command in the bounds for any joint torque in the zonotope in ``_zonotope``
(:func:`~jaxime.sim.torque_commands`, exact: no linear program).
"""

import jax
import jax.numpy as jnp

from ..core import Actuation, torque_ellipse
from ..core.internal import held_end_point, pytree_dataclass
from ..core.internal import linalg as la
from ..planar import PlanarArm, dynamics
from ._compile import _run

#: The two readings of a redundant arm (MATH.md, "Two readings of a redundant arm").
READINGS = ("min-norm", "dynamic")


def check_reading(redundancy: str) -> None:
    if redundancy not in READINGS:
        raise ValueError(f"redundancy: expected one of {READINGS}, got {redundancy!r}")


def _check(arm, actuation):
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    if not isinstance(actuation, Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if actuation.n_joints != arm.n_links:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has {arm.n_links} links")


def _joints(name, x, arm):
    x = jnp.asarray(x, arm.lengths.dtype)
    if x.ndim < 1 or x.shape[-1] != arm.n_links:
        raise ValueError(
            f"{name}: expected shape (..., {arm.n_links}) for a {arm.n_links}-link arm, got {tuple(x.shape)}"
        )
    return x


# ---------------------------------------------------------------- the task-space maps


@pytree_dataclass
class LoadMaps:
    """Both readings' maps between joint torques and the load force at each posture.

    Attributes:
      Q: ``(..., N, 2)``, ``J^T + inv_mass M J^+`` (min-norm: ``tau = Q F + b``).
      b: ``(..., N)``, the whole bias torque of the min-norm reading.
      T: ``(..., 2, N)``, ``S^-1 J M^-1`` (dynamic: ``F = T tau + t0``).
      t0: ``(..., 2)``, the dynamic reading's force at zero joint torque.
    """

    Q: jax.Array
    b: jax.Array
    T: jax.Array
    t0: jax.Array


def load_maps(arm: PlanarArm, q: jax.Array, qd: jax.Array | None = None, inv_mass: jax.Array | float = 0.0) -> LoadMaps:
    """:class:`LoadMaps` of a planar arm at postures ``q``, velocities ``qd`` and loads ``inv_mass``.

    ``inv_mass = 0`` is the held end point (``xdd = 0``: the task-space gravity
    drops out, the arm's own weight stays in ``h``). Regular postures only (``J``
    of full rank). All arguments broadcast over their batch axes ``...``:
    ``q``, ``qd`` ``(..., N)`` [rad, rad/s], ``inv_mass`` ``(...)`` [1/kg].
    """
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    q = _joints("q", q, arm)
    qd = None if qd is None else _joints("qd", qd, arm)
    return _load_maps_jit(arm, q, qd, jnp.asarray(inv_mass, arm.lengths.dtype))


def _load_maps(arm, q, qd, inv_mass):
    dtype = arm.lengths.dtype
    beta = inv_mass
    dyn = held_end_point(dynamics(arm, q, qd), beta)
    J, M, h = dyn.jacobian, dyn.mass_matrix, dyn.bias
    JT = la.mT(J)
    j_pinv = la.mm(JT, la.inv(la.mm(J, JT)))  # J^+ = J^T (J J^T)^-1, J of full rank
    b2 = beta[..., None, None]
    Q = JT + b2 * la.mm(M, j_pinv)
    b = h + la.mv(la.mm(M, j_pinv), dyn.gravity - dyn.jdot_qd)
    B = la.mT(la.solve_spd(M, JT))  # J M^-1
    S = b2 * jnp.eye(2, dtype=dtype) + la.mm(B, JT)
    s_inv = la.inv(S)
    c = la.mv(B, h) - dyn.jdot_qd + dyn.gravity
    T = la.mm(s_inv, B)
    t0 = -la.mv(s_inv, c)
    shape = jnp.broadcast_shapes(Q.shape[:-2], T.shape[:-2], t0.shape[:-1], b.shape[:-1])
    return LoadMaps(
        jnp.broadcast_to(Q, shape + Q.shape[-2:]),
        jnp.broadcast_to(b, shape + b.shape[-1:]),
        jnp.broadcast_to(T, shape + T.shape[-2:]),
        jnp.broadcast_to(t0, shape + t0.shape[-1:]),
    )


_load_maps_jit = jax.jit(_load_maps)


def _dynamic_b(arm, q):
    """``B = J M^-1`` (``(..., 2, N)``), whose image of the generators the dynamic polygon orders its vertices by."""
    dyn = dynamics(arm, q)
    return la.mT(la.solve_spd(dyn.mass_matrix, la.mT(dyn.jacobian)))


# ---------------------------------------------------------------- predictions


@pytree_dataclass
class ForcePrediction:
    """The theory's load force for given commands.

    Attributes:
      force: ``(..., 2)`` [N], the predicted force.
      bias: ``(..., 2)`` [N], the reading's force at zero joint torque (the
        scale of :func:`relative_error`).
      residual: ``(...)`` [N m], ``|A tau_act - Q F - b|``: how far the command's
        joint torque lies from the min-norm reading's plane (0 in the dynamic
        reading and for square arms). Where it is not 0, the simulated arm gives
        the dynamic reading's force instead.
    """

    force: jax.Array
    bias: jax.Array
    residual: jax.Array


def predicted_forces(
    arm: PlanarArm,
    actuation: Actuation,
    q: jax.Array,
    ctrl: jax.Array,
    qd: jax.Array | None = None,
    inv_mass: jax.Array | float = 0.0,
    *,
    redundancy: str = "min-norm",
) -> ForcePrediction:
    """The theory's end-point force for commands ``ctrl`` (clipped to the bounds, as MuJoCo does).

    - dynamic reading, and any square arm: ``F = T A tau_act + t0``
      (:func:`load_maps`), what the arm does for every command;
    - min-norm reading of a redundant arm: the ``F`` with ``Q F + b = A tau_act``,
      as the least-squares fit in the torque ellipse's metric
      ``F = (Q^T E Q)^-1 Q^T E (A tau_act - b)`` (exact where the torque lies on
      the plane; :attr:`ForcePrediction.residual` says how far it is from it).

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links.
      actuation: an :class:`~jaxime.Actuation` on its ``N`` joints (concrete; one
        compiled program per actuation and shapes).
      q: ``(..., N)`` postures [rad]; qd: the same or ``None`` (rest).
      ctrl: ``(..., M)`` commands [N m].
      inv_mass: ``(...)`` ``1 / Mp`` [1/kg]; 0 is the held end point (the sensor).
      redundancy: ``"min-norm"`` (default) or ``"dynamic"``; the same for ``N = 2``.

    Returns:
      A :class:`ForcePrediction` over the broadcast batch.
    """
    _check(arm, actuation)
    check_reading(redundancy)
    dtype = arm.lengths.dtype
    q = _joints("q", q, arm)
    qd = None if qd is None else _joints("qd", qd, arm)
    ctrl = jnp.asarray(ctrl, dtype)
    if ctrl.ndim < 1 or ctrl.shape[-1] != actuation.n_actuators:
        raise ValueError(f"ctrl: expected shape (..., {actuation.n_actuators}), got {tuple(ctrl.shape)}")
    dynamic = redundancy == "dynamic" or arm.n_links == 2
    return _run(_predict, actuation, arm, q, ctrl, qd, jnp.asarray(inv_mass, dtype), dynamic=dynamic)


def _predict(arm, actuation, q, ctrl, qd, inv_mass, *, dynamic):
    maps = _load_maps(arm, q, qd, inv_mass)
    pred = _predict_from(maps, actuation, ctrl[..., None, :], dynamic)
    return ForcePrediction(pred.force[..., 0, :], pred.bias[..., 0, :], pred.residual[..., 0])


def _predict_from(maps, actuation, ctrl, dynamic, weight=None):
    """:func:`predicted_forces` for commands ``(..., C, M)`` and maps of batch ``(...)``.

    ``weight``: the torque ellipse's ``E`` (the min-norm fit's metric), if already at hand.
    """
    ctrl = jnp.clip(ctrl, actuation.lower, actuation.upper)
    tau = la.mv(actuation.alignment, ctrl)
    if dynamic:
        force = la.mv(maps.T[..., None, :, :], tau) + maps.t0[..., None, :]
        return ForcePrediction(
            force, jnp.broadcast_to(maps.t0[..., None, :], force.shape), jnp.zeros(force.shape[:-1], force.dtype)
        )
    E = torque_ellipse(actuation).weight if weight is None else weight
    qte = la.mm(la.mT(maps.Q), E)
    fit = la.mm(la.inv(la.mm(qte, maps.Q)), qte)[..., None, :, :]  # (Q^T E Q)^-1 Q^T E
    b = maps.b[..., None, :]
    force = la.mv(fit, tau - b)
    bias = jnp.broadcast_to(-la.mv(fit, b), force.shape)
    residual = la.safe_norm(tau - la.mv(maps.Q[..., None, :, :], force) - b)
    return ForcePrediction(force, bias, residual)
