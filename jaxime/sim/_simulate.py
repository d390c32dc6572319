"""Batch simulation of planar arms in MJX, to check the force polytope and the extended IME.

Two set-ups (the paper's sections III and IV):

1. Load on the end point: a point load of mass ``Mp`` rides on the end point;
   one ``mjx.forward`` per command gives the load's acceleration, and the
   force the arm applies to it is ``F_e = Mp (xdd - gravity)``. Theory:
   ``F_e = F_bias + Q^-1 A tau_act`` with ``Q = J^T + M J^-1 / Mp``.
2. Force sensor: the end point is held by the world (``Mp = inf``); the arm
   settles under a command (``mjx.step`` in a ``lax.scan``) and the holding
   constraint's force is read. Theory: the same with ``Q = J^T``.

Sign conventions. MuJoCo's ``connect`` force ``f = efc_force[0:3]`` (world
frame) acts on the first site's body (the last link, at the end point), and
``qfrc_constraint = J^T f``; the force the arm applies to the sensor is
``F_e = -f``. The ``framelinacc`` sensor reads ``xdd - gravity`` in the world
frame (MuJoCo starts the acceleration recursion at ``-gravity``), so
``F_e = Mp * framelinacc``.

Everything here is exact in float64 for square (2-link) arms: turn on
``jax_enable_x64`` for the checks; the comparisons need ``N = 2`` joints, as
a redundant simulated arm picks its own joint accelerations, not the
minimum-norm ones the theory assumes.
"""

import dataclasses
import functools

import numpy as np

import jax
import jax.numpy as jnp

from ..core import Actuation
from ..core.internal import pytree_dataclass
from ..models import mjx_compat
from ..planar import PlanarArm, forward_kinematics
from ._mjcf import mjcf

SETTLE_STEPS = 400


@dataclasses.dataclass(frozen=True)
class MjxArm:
    """A planar arm compiled for MuJoCo and MJX (a plain object, not a pytree: close over it).

    Attributes:
      arm, actuation: what the model was built from.
      xml: the MJCF text.
      model: the ``mujoco.MjModel``.
      mjx_model: the ``mjx.Model`` on the default device.
      load_mass: ``Mp`` [kg] of the load on the end point, or ``None``.
      sensor: whether the end point is held by the world.
    """

    arm: PlanarArm
    actuation: Actuation
    xml: str
    model: object
    mjx_model: object
    load_mass: float | None
    sensor: bool

    @property
    def n_joints(self) -> int:
        return self.arm.n_links

    @property
    def n_actuators(self) -> int:
        return self.actuation.n_actuators


def mjx_arm(arm, actuation, *, load_mass=None, sensor=False, posture=None, **mjcf_options):
    """Builds the MuJoCo model of :func:`~jaxime.mjcf` and puts it on the device.

    Args:
      arm: a :class:`~jaxime.PlanarArm` (one arm).
      actuation: an :class:`~jaxime.Actuation` with a constant alignment.
      load_mass: ``Mp`` [kg] for set-up 1 (simulations may override it per sample).
      sensor: ``True`` for set-up 2 (the end point held by the world).
      posture: ``(N,)`` where the sensor sits by default.
      **mjcf_options: passed on to :func:`~jaxime.mjcf` (``solref``, ``solimp``,
        ``timestep``, ``load_inertia``).

    Returns:
      An :class:`MjxArm`. Float64 throughout when ``jax_enable_x64`` is on.
    """
    mujoco, mjx = mjx_compat.mujoco(), mjx_compat.mjx()
    xml = mjcf(arm, actuation, load_mass=load_mass, sensor=sensor, posture=posture, **mjcf_options)
    model = mujoco.MjModel.from_xml_string(xml)
    with jax.numpy_dtype_promotion("standard"):
        mx = mjx.put_model(model)
    return MjxArm(arm, actuation, xml, model, mx, None if load_mass is None else float(load_mass), bool(sensor))


@pytree_dataclass
class LoadForces:
    """Set-up 1 results, batch axes ``...``.

    Attributes:
      force: ``(..., 2)`` [N], ``F_e = Mp (xdd - gravity)``: the force the arm applies to the load.
      acceleration: ``(..., 2)`` [m/s^2], the load's ``xdd``.
      qacc: ``(..., N)`` [rad/s^2], the arm's joint accelerations.
      clipped: ``(...)`` bool, whether MuJoCo clipped any actuator command to its range.
    """

    force: jnp.ndarray
    acceleration: jnp.ndarray
    qacc: jnp.ndarray
    clipped: jnp.ndarray


@pytree_dataclass
class SensorForces:
    """Set-up 2 results, batch axes ``...``.

    Attributes:
      force: ``(..., 2)`` [N], the force the arm applies to the sensor, ``-efc_force[0:2]``.
      qfrc_constraint: ``(..., N)`` [N m], the constraint's joint torques ``J^T f``.
      drift: ``(...)`` [m], how far the end point has moved from the sensor site.
      speed: ``(...)`` [rad/s], the largest joint speed left at the end.
      clipped: ``(...)`` bool, whether MuJoCo clipped any actuator command to its range.
    """

    force: jnp.ndarray
    qfrc_constraint: jnp.ndarray
    drift: jnp.ndarray
    speed: jnp.ndarray
    clipped: jnp.ndarray


def _clip_flags(ctrl, lo, hi):
    tol = 16 * jnp.finfo(ctrl.dtype).eps * jnp.maximum(jnp.abs(lo), jnp.abs(hi))
    return jnp.any((ctrl < lo - tol) | (ctrl > hi + tol), -1)


@functools.partial(jax.jit, static_argnames=("n", "load_body", "acc_adr"))
def _load_kernel(mx, q, qd, ctrl, mass, *, n, load_body, acc_adr):
    mjx = mjx_compat.mjx()

    with jax.numpy_dtype_promotion("standard"):
        d0 = mjx.make_data(mx)
    m0 = mx.body_mass[load_body]

    def one(q, qd, ctrl, mass):
        # A per-sample load: its inertia scales with it (any positive value is exact).
        m = mx.replace(
            body_mass=mx.body_mass.at[load_body].set(mass),
            body_subtreemass=mx.body_subtreemass.at[: load_body + 1].add(mass - m0),
            body_inertia=mx.body_inertia.at[load_body].multiply(mass / m0),
        )
        # The load does not spin: its hinge turns back the arm's rotation.
        qpos = jnp.concatenate([q, jnp.zeros(1, q.dtype)])
        qvel = jnp.concatenate([qd, -jnp.sum(qd, keepdims=True)])
        d = d0.replace(qpos=qpos, qvel=qvel, ctrl=ctrl)
        d = mjx.forward(m, d)
        # mjx.forward skips the acceleration sensors when there are no constraints.
        d = mjx.sensor_acc(m, d)
        proper = d.sensordata[acc_adr : acc_adr + 2]
        return mass * proper, d.qacc[:n]

    # MJX relies on implicit dtype promotion (bool * float in its tendon code),
    # which a caller's strict promotion would refuse.
    with jax.numpy_dtype_promotion("standard"):
        return jax.vmap(one)(q, qd, ctrl, mass)


def _flat_batch(*pairs):
    """Broadcasts ``(array, core_ndim)`` pairs to one batch, flattens it and pads it.

    The flat batch is padded (repeating its last sample) to a power of two, at
    least 128, so that batches of nearby sizes share one compilation (a sample
    costs microseconds; a compilation seconds).
    """
    shapes = [x.shape[: x.ndim - k] for x, k in pairs]
    batch = jnp.broadcast_shapes(*shapes)
    size = int(np.prod(batch, dtype=int))
    padded = max(128, 1 << max(size - 1, 0).bit_length())
    out = []
    for x, k in pairs:
        flat = jnp.broadcast_to(x, batch + x.shape[x.ndim - k :]).reshape((size,) + x.shape[x.ndim - k :])
        out.append(jnp.concatenate([flat, jnp.repeat(flat[-1:], padded - size, axis=0)]))
    return batch, size, out


def _unflatten(x, batch, size):
    return x[:size].reshape(batch + x.shape[1:])


def _as_array(name, x, dtype, tail):
    x = jnp.asarray(x, dtype)
    if x.ndim < len(tail) or tuple(x.shape[x.ndim - len(tail) :]) != tail:
        raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, tail))}), got {tuple(x.shape)}")
    return x


def simulate_load_forces(sim, q, qd, ctrl, load_mass=None):
    """Set-up 1: the force the arm applies to a point load on its end point, by ``mjx.forward``.

    One compiled, vmapped call over the whole batch; no time integration (the
    acceleration of one instant gives the force).

    Args:
      sim: an :class:`MjxArm` built with a ``load_mass``.
      q: ``(..., N)`` joint angles [rad].
      qd: ``(..., N)`` joint velocities [rad/s].
      ctrl: ``(..., M)`` actuator commands [N m]; MuJoCo clips them to the bounds.
      load_mass: ``(...)`` load masses [kg] (default: the model's).

    Returns:
      :class:`LoadForces` over the broadcast batch of the arguments.

    Example:
      >>> sim = jaxime.mjx_arm(arm, act, load_mass=0.5)
      >>> out = jaxime.simulate_load_forces(sim, q, jnp.zeros_like(q), ctrl)
      >>> out.force   # (..., 2) [N]
    """
    if sim.load_mass is None:
        raise ValueError("sim: expected a model with a load on the end point; build it with mjx_arm(..., load_mass=Mp)")
    mx, model = sim.mjx_model, sim.model
    dtype = mx.body_mass.dtype
    n, m = sim.n_joints, sim.n_actuators
    q = _as_array("q", q, dtype, (n,))
    qd = _as_array("qd", qd, dtype, (n,))
    ctrl = _as_array("ctrl", ctrl, dtype, (m,))
    mass = jnp.asarray(sim.load_mass if load_mass is None else load_mass, dtype)
    if not isinstance(mass, jax.core.Tracer) and not bool(jnp.all(mass > 0)):
        raise ValueError(f"load_mass: expected positive values, got {np.asarray(mass)}")
    batch, size, (qf, qdf, cf, mf) = _flat_batch((q, 1), (qd, 1), (ctrl, 1), (mass, 0))
    load_body = model.body("load").id
    acc_adr = int(model.sensor_adr[model.sensor("load_acc").id])
    force, qacc = _load_kernel(mx, qf, qdf, cf, mf, n=n, load_body=load_body, acc_adr=acc_adr)
    lo, hi = mx.actuator_ctrlrange[:, 0], mx.actuator_ctrlrange[:, 1]
    clipped = _clip_flags(cf, lo, hi)
    acc = force / mf[:, None] + jnp.asarray(sim.arm.gravity, dtype)
    return LoadForces(*(_unflatten(x, batch, size) for x in (force, acc, qacc, clipped)))


@functools.partial(jax.jit, static_argnames=("n", "site", "end", "steps"))
def _sensor_kernel(mx, q, ctrl, lower, upper, anchor, *, n, site, end, steps):
    mjx = mjx_compat.mjx()

    with jax.numpy_dtype_promotion("standard"):
        d0 = mjx.make_data(mx)

    def one(q, ctrl, lo, hi, p):
        m = mx.replace(
            site_pos=mx.site_pos.at[site].set(p),
            actuator_ctrlrange=jnp.stack([lo, hi], -1),
        )
        # A first forward fixes the dtypes of the carry (MJX returns int64 tendon
        # wrap indices under x64 where make_data gave int32).
        d = mjx.forward(m, d0.replace(qpos=q, ctrl=ctrl))
        d, _ = jax.lax.scan(lambda d, _: (mjx.step(m, d), None), d, None, length=steps)
        d = mjx.forward(m, d)
        f = mjx_compat.efc_force(d)[0:3]
        return -f[:2], d.qfrc_constraint[:n], jnp.linalg.norm(d.site_xpos[end] - p), jnp.max(jnp.abs(d.qvel))

    with jax.numpy_dtype_promotion("standard"):
        return jax.vmap(one)(q, ctrl, lower, upper, anchor)


def simulate_sensor_forces(sim, q, ctrl, *, lower=None, upper=None, steps=SETTLE_STEPS):
    """Set-up 2: the force the arm applies to a sensor holding its end point, once settled.

    For each sample, the sensor site is put at the end point of posture ``q``,
    the command is applied from rest and ``steps`` time steps of ``mjx.step``
    (``SENSOR_TIMESTEP`` each) let the stiff holding constraint settle; a final
    ``mjx.forward`` reads its force. One compiled, vmapped call.

    Args:
      sim: an :class:`MjxArm` built with ``sensor=True``.
      q: ``(..., N)`` postures [rad].
      ctrl: ``(..., M)`` actuator commands [N m].
      lower, upper: ``(..., M)`` per-sample actuator bounds (default: the model's);
        lets one model serve actuator sets that share an alignment.
      steps: number of settling steps.

    Returns:
      :class:`SensorForces` over the broadcast batch.
    """
    if not sim.sensor:
        raise ValueError("sim: expected a model whose end point is held; build it with mjx_arm(..., sensor=True)")
    mx, model = sim.mjx_model, sim.model
    dtype = mx.body_mass.dtype
    n, m = sim.n_joints, sim.n_actuators
    q = _as_array("q", q, dtype, (n,))
    ctrl = _as_array("ctrl", ctrl, dtype, (m,))
    lower = mx.actuator_ctrlrange[:, 0] if lower is None else _as_array("lower", lower, dtype, (m,))
    upper = mx.actuator_ctrlrange[:, 1] if upper is None else _as_array("upper", upper, dtype, (m,))
    p = forward_kinematics(jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), sim.arm), q)
    anchor = jnp.concatenate([p, jnp.zeros_like(p[..., :1])], -1).astype(dtype)
    batch, size, (qf, cf, lf, uf, af) = _flat_batch((q, 1), (ctrl, 1), (lower, 1), (upper, 1), (anchor, 1))
    site, end = model.site("sensor").id, model.site("end").id
    force, qfrc, drift, speed = _sensor_kernel(mx, qf, cf, lf, uf, af, n=n, site=site, end=end, steps=int(steps))
    clipped = _clip_flags(cf, lf, uf)
    return SensorForces(*(_unflatten(x, batch, size) for x in (force, qfrc, drift, speed, clipped)))
