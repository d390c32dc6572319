"""Batch simulation of planar arms in MJX, to check the force polytope and the extended IME.

Two set-ups (the paper's sections III and IV):

1. Load on the end point: a point load of mass ``Mp`` rides on the end point;
   one ``mjx.forward`` per command gives the load's acceleration, and the
   force the arm applies to it is ``F_e = Mp (xdd - gravity)``.
2. Force sensor: the end point is held by the world (``Mp = inf``); the arm
   settles under a command (``mjx.step`` in a ``lax.scan``) and the holding
   constraint's force is read.

MuJoCo integrates the arm's own dynamics, so for every command it gives the
*dynamic* reading of MATH.md, ``F = Phi (tau - h) + phi0``; for a square arm
(``N = 2``) that is the only reading, ``F = F_bias + Q^-1 A tau_act``. A
redundant arm (``N > 2``) reaches the *min-norm* reading's set with the
commands whose torques are ``tau = Q F + b`` (its motion is then the
minimum-norm one); :mod:`jaxime.sim` builds both kinds of command
(:func:`~jaxime.sim.polytope_vertex_commands`, :func:`~jaxime.sim.torque_commands`).
At the held end point a redundant arm settles only where the command holds
its null-space motion still, which the min-norm commands do.

Sign conventions. MuJoCo's ``connect`` force ``f = efc_force[0:3]`` (world
frame) acts on the first site's body (the last link, at the end point), and
``qfrc_constraint = J^T f``; the force the arm applies to the sensor is
``F_e = -f``. The ``framelinacc`` sensor reads ``xdd - gravity`` in the world
frame (MuJoCo starts the acceleration recursion at ``-gravity``), so
``F_e = Mp * framelinacc``.

Everything here is exact in float64 (turn on ``jax_enable_x64``): the load
set-up to round-off, the sensor set-up to the soft holding constraint's give.
Batches are padded to a power of two (at least :data:`MIN_LOAD_BATCH` or
:data:`MIN_SENSOR_BATCH` samples), so that calls of nearby sizes on models of
the same structure share one compilation.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .._cache import stored_jit
from ..core import Actuation
from ..core.internal import pytree_dataclass
from ..models import mjx_compat
from ..planar import PlanarArm, forward_kinematics, jacobian
from ._mjcf import SENSOR_SOLREF, SENSOR_TIMESTEP, mjcf

SETTLE_STEPS = 400
#: Smallest padded batch of :func:`simulate_load_forces` (a sample costs microseconds, a compilation seconds).
MIN_LOAD_BATCH = 2048
#: Smallest padded batch of :func:`simulate_sensor_forces` (a sample runs ``steps`` time steps).
MIN_SENSOR_BATCH = 128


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
      hold_joints: joints held still at the sensor's posture (see :func:`~jaxime.sim.mjcf`).
      refine: how many time steps of the model make one of ``SENSOR_TIMESTEP`` (see :func:`mjx_arm`).
    """

    arm: PlanarArm
    actuation: Actuation
    xml: str
    model: object
    mjx_model: object
    load_mass: float | None
    sensor: bool
    hold_joints: tuple[int, ...] = ()
    refine: int = 1

    @property
    def n_joints(self) -> int:
        return self.arm.n_links

    @property
    def n_actuators(self) -> int:
        return self.actuation.n_actuators


def mjx_arm(
    arm: PlanarArm,
    actuation: Actuation,
    *,
    load_mass: float | None = None,
    sensor: bool = False,
    posture: np.ndarray | None = None,
    refine: int = 1,
    **mjcf_options,
) -> MjxArm:
    """Builds the MuJoCo model of :func:`~jaxime.sim.mjcf` and puts it on the device.

    The actuators get generic names (``act1, act2, ...``) whatever the
    actuation's names, so that models of the same structure share compiled
    simulations (MJX keeps names in a model's static structure).

    Args:
      arm: a :class:`~jaxime.PlanarArm` (one arm).
      actuation: an :class:`~jaxime.Actuation` with a constant alignment.
      load_mass: ``Mp`` [kg] for set-up 1 (simulations may override it per sample).
      sensor: ``True`` for set-up 2 (the end point held by the world).
      posture: ``(N,)`` where the sensor sits by default.
      refine: with ``sensor``, divides the time step and the holding constraint's
        time constant (``solref[0]``) by this factor: a stiffer hold, which gives
        way ``refine^2`` times less; :func:`simulate_sensor_forces` then takes
        ``refine`` times as many steps for the same settling time.
      **mjcf_options: passed on to :func:`~jaxime.sim.mjcf` (``hold_joints``,
        ``solref``, ``solimp``, ``timestep``, ``load_inertia``).

    Returns:
      An :class:`MjxArm`. Float64 throughout when ``jax_enable_x64`` is on.
    """
    mujoco, mjx = mjx_compat.mujoco(), mjx_compat.mjx()
    refine = int(refine)
    if refine < 1 or (refine > 1 and not sensor):
        raise ValueError(f"refine: expected an integer >= 1, and 1 without a sensor, got {refine}")
    if refine > 1:
        solref = mjcf_options.get("solref", SENSOR_SOLREF)
        mjcf_options["solref"] = (solref[0] / refine, *solref[1:])
        mjcf_options["timestep"] = (mjcf_options.get("timestep") or SENSOR_TIMESTEP) / refine
    # Generic actuator names: MJX keeps the names in the model's structure, so models that
    # differ only in names would not share a compiled simulation.
    xml = mjcf(arm, actuation.replace(names=None), load_mass=load_mass, sensor=sensor, posture=posture, **mjcf_options)
    model = mujoco.MjModel.from_xml_string(xml)
    with jax.numpy_dtype_promotion("standard"):
        mx = mjx.put_model(model)
    hold = tuple(int(j) for j in mjcf_options.get("hold_joints", ()))
    return MjxArm(
        arm, actuation, xml, model, mx, None if load_mass is None else float(load_mass), bool(sensor), hold, refine
    )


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
      qfrc_constraint: ``(..., N)`` [N m], the constraints' joint torques (``J^T f``
        plus the joint holds' torques).
      holding: ``(..., N)`` [N m], ``qfrc_constraint - J^T f``: the torque the joint
        holds apply (:attr:`MjxArm.hold_joints`; 0 without them). Near 0 where the
        command holds the posture by itself.
      drift: ``(...)`` [m], how far the end point has moved from the sensor site.
      speed: ``(...)`` [rad/s], the largest joint speed left at the end.
      clipped: ``(...)`` bool, whether MuJoCo clipped any actuator command to its range.
    """

    force: jnp.ndarray
    qfrc_constraint: jnp.ndarray
    holding: jnp.ndarray
    drift: jnp.ndarray
    speed: jnp.ndarray
    clipped: jnp.ndarray


def _xp(*arrays):
    """numpy for concrete arrays (no compilation of small eager operations), ``jax.numpy`` under a trace."""
    return jnp if any(isinstance(x, jax.core.Tracer) for x in arrays) else np


def _clip_flags(ctrl, lo, hi):
    xp = _xp(ctrl, lo, hi)
    tol = 16 * np.finfo(ctrl.dtype).eps * xp.maximum(xp.abs(lo), xp.abs(hi))
    return xp.any((ctrl < lo - tol) | (ctrl > hi + tol), -1)


@functools.partial(stored_jit, static_argnames=("n", "load_body", "acc_adr"))
def _load_kernel(mx, q, qd, ctrl, mass, lower, upper, *, n, load_body, acc_adr):
    mjx = mjx_compat.mjx()

    with jax.numpy_dtype_promotion("standard"):
        d0 = mjx.make_data(mx)
    m0 = mx.body_mass[load_body]

    def one(q, qd, ctrl, mass, lo, hi):
        # A per-sample load: its inertia scales with it (any positive value is exact).
        m = mx.replace(
            body_mass=mx.body_mass.at[load_body].set(mass),
            body_subtreemass=mx.body_subtreemass.at[: load_body + 1].add(mass - m0),
            body_inertia=mx.body_inertia.at[load_body].multiply(mass / m0),
            actuator_ctrlrange=jnp.stack([lo, hi], -1),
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
        return jax.vmap(one)(q, qd, ctrl, mass, lower, upper)


def _flat_batch(*pairs, minimum):
    """Broadcasts ``(array, core_ndim)`` pairs to one batch, flattens it and pads it.

    The flat batch is padded (repeating its last sample) to a power of two, at
    least ``minimum``, so that batches of nearby sizes share one compilation.
    """
    xp = _xp(*(x for x, _ in pairs))
    shapes = [x.shape[: x.ndim - k] for x, k in pairs]
    batch = np.broadcast_shapes(*shapes)
    size = int(np.prod(batch, dtype=int))
    padded = max(minimum, 1 << max(size - 1, 0).bit_length())
    out = []
    for x, k in pairs:
        x = xp.asarray(x)
        flat = xp.broadcast_to(x, batch + x.shape[x.ndim - k :]).reshape((size,) + x.shape[x.ndim - k :])
        out.append(xp.concatenate([flat, xp.repeat(flat[-1:], padded - size, axis=0)]))
    return batch, size, out


def _unflatten(x, batch, size):
    """The first ``size`` samples with the batch shape back, as JAX arrays."""
    x = x if isinstance(x, jax.core.Tracer) else np.asarray(x)
    return jnp.asarray(x[:size].reshape(batch + x.shape[1:]))


def _bounds(model, lower, upper, dtype, m):
    # The defaults from the C model's numpy arrays: arrays derived from the device model are
    # committed to its device, and a committed argument would not share the compiled program.
    lower = model.actuator_ctrlrange[:, 0] if lower is None else lower
    upper = model.actuator_ctrlrange[:, 1] if upper is None else upper
    return _as_array("lower", lower, dtype, (m,)), _as_array("upper", upper, dtype, (m,))


def _as_array(name, x, dtype, tail):
    x = jnp.asarray(x, dtype)
    if x.ndim < len(tail) or tuple(x.shape[x.ndim - len(tail) :]) != tail:
        raise ValueError(f"{name}: expected shape (..., {', '.join(map(str, tail))}), got {tuple(x.shape)}")
    return x


def simulate_load_forces(
    sim: MjxArm,
    q: jax.Array,
    qd: jax.Array,
    ctrl: jax.Array,
    load_mass: jax.Array | float | None = None,
    *,
    lower: jax.Array | None = None,
    upper: jax.Array | None = None,
) -> LoadForces:
    """Set-up 1: the force the arm applies to a point load on its end point, by ``mjx.forward``.

    One compiled, vmapped call over the whole batch; no time integration (the
    acceleration of one instant gives the force).

    Args:
      sim: an :class:`MjxArm` built with a ``load_mass``.
      q: ``(..., N)`` joint angles [rad].
      qd: ``(..., N)`` joint velocities [rad/s].
      ctrl: ``(..., M)`` actuator commands [N m]; MuJoCo clips them to the bounds.
      load_mass: ``(...)`` load masses [kg] (default: the model's).
      lower, upper: ``(..., M)`` per-sample actuator bounds (default: the model's);
        lets one model serve actuator sets whose columns it holds (an actuator
        a set does not have gets ``[0, 0]``).

    Returns:
      :class:`LoadForces` over the broadcast batch of the arguments.

    Example:
      >>> arm, act = jaxime.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
      >>> sim = jaxime.sim.mjx_arm(arm, act, load_mass=0.5)  # compiles an MJX model, ~15 s  # doctest: +SKIP
      >>> q = jnp.array([0.765, 1.567])
      >>> out = jaxime.sim.simulate_load_forces(sim, q, jnp.zeros_like(q), jnp.array([0.1, 0.0, 0.0]))  # doctest: +SKIP
      >>> out.force.shape  # doctest: +SKIP
      (2,)
    """
    if sim.load_mass is None:
        raise ValueError("sim: expected a model with a load on the end point; build it with mjx_arm(..., load_mass=Mp)")
    mx, model = sim.mjx_model, sim.model
    dtype = mx.body_mass.dtype
    n, m = sim.n_joints, sim.n_actuators
    q = _as_array("q", q, dtype, (n,))
    qd = _as_array("qd", qd, dtype, (n,))
    ctrl = _as_array("ctrl", ctrl, dtype, (m,))
    lower, upper = _bounds(model, lower, upper, dtype, m)
    mass = jnp.asarray(sim.load_mass if load_mass is None else load_mass, dtype)
    if not isinstance(mass, jax.core.Tracer) and not bool(jnp.all(mass > 0)):
        raise ValueError(f"load_mass: expected positive values, got {np.asarray(mass)}")
    batch, size, (qf, qdf, cf, mf, lf, uf) = _flat_batch(
        (q, 1), (qd, 1), (ctrl, 1), (mass, 0), (lower, 1), (upper, 1), minimum=MIN_LOAD_BATCH
    )
    load_body = model.body("load").id
    acc_adr = int(model.sensor_adr[model.sensor("load_acc").id])
    force, qacc = _load_kernel(mx, qf, qdf, cf, mf, lf, uf, n=n, load_body=load_body, acc_adr=acc_adr)
    clipped = _clip_flags(cf, lf, uf)
    xp = _xp(force, mf)
    force, qacc = (x if xp is jnp else np.asarray(x) for x in (force, qacc))
    acc = force / mf[:, None] + xp.asarray(sim.arm.gravity, dtype)
    return LoadForces(*(_unflatten(x, batch, size) for x in (force, acc, qacc, clipped)))


@functools.partial(stored_jit, static_argnames=("n", "site", "end", "steps", "holds"))
def _sensor_kernel(mx, q, ctrl, lower, upper, anchor, *, n, site, end, steps, holds):
    mjx = mjx_compat.mjx()

    with jax.numpy_dtype_promotion("standard"):
        d0 = mjx.make_data(mx)
        # The carry's dtypes as mjx.step returns them (under x64 it gives int64 tendon wrap
        # indices where make_data gave int32), found without compiling a forward pass for it.
        out = jax.eval_shape(mjx.step, mx, d0)
    d0 = jax.tree_util.tree_map(lambda x, o: x.astype(o.dtype), d0, out)

    def one(q, ctrl, lo, hi, p):
        m = mx.replace(
            site_pos=mx.site_pos.at[site].set(p),
            actuator_ctrlrange=jnp.stack([lo, hi], -1),
        )
        if holds:
            eq, joint = (np.array(x) for x in zip(*holds, strict=True))
            m = m.replace(eq_data=m.eq_data.at[eq, 0].set(q[joint]))
        d = d0.replace(qpos=q, ctrl=ctrl)
        d, _ = jax.lax.scan(lambda d, _: (mjx.step(m, d), None), d, None, length=steps)
        # The forces, positions and constraint torques of the last step's forward pass (one
        # step before the final state; the arm has settled): no extra forward pass to compile.
        f = mjx_compat.efc_force(d)[0:3]
        return (
            -f[:2],
            d.qfrc_constraint[:n],
            d.qpos[:n],
            jnp.linalg.norm(d.site_xpos[end] - p),
            jnp.max(jnp.abs(d.qvel)),
        )

    with jax.numpy_dtype_promotion("standard"):
        return jax.vmap(one)(q, ctrl, lower, upper, anchor)


@jax.jit
def _anchor(arm, q):
    """The sensor sites: the end points of ``q``, in 3-D."""
    p = forward_kinematics(arm, q)
    return jnp.concatenate([p, jnp.zeros_like(p[..., :1])], -1)


@jax.jit
def _holding(arm, qpos, qfrc, force):
    """``qfrc_constraint - J^T f`` with ``f = -force``: the joint holds' torques."""
    return qfrc + jnp.einsum("...ji,...j->...i", jacobian(arm, qpos), force)


def simulate_sensor_forces(
    sim: MjxArm,
    q: jax.Array,
    ctrl: jax.Array,
    *,
    lower: jax.Array | None = None,
    upper: jax.Array | None = None,
    steps: int = SETTLE_STEPS,
) -> SensorForces:
    """Set-up 2: the force the arm applies to a sensor holding its end point, once settled.

    For each sample, the sensor site is put at the end point of posture ``q``
    (and the model's joint holds at ``q``), the command is applied from rest and
    ``steps`` time steps of ``mjx.step`` (``SENSOR_TIMESTEP`` each) let the stiff
    holding constraint settle; the last step's forward pass gives the reading
    (its force, constraint torques and end point; speeds and positions are the
    final state's). One compiled, vmapped call.

    Args:
      sim: an :class:`MjxArm` built with ``sensor=True``.
      q: ``(..., N)`` postures [rad].
      ctrl: ``(..., M)`` actuator commands [N m].
      lower, upper: ``(..., M)`` per-sample actuator bounds (default: the model's);
        lets one model serve actuator sets that share an alignment.
      steps: the settling time, in time steps of ``SENSOR_TIMESTEP`` (the model
        takes ``sim.refine`` times as many of its own).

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
    lower, upper = _bounds(model, lower, upper, dtype, m)
    anchor = _anchor(jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), sim.arm), q)
    batch, size, (qf, cf, lf, uf, af) = _flat_batch(
        (q, 1), (ctrl, 1), (lower, 1), (upper, 1), (anchor, 1), minimum=MIN_SENSOR_BATCH
    )
    site, end = model.site("sensor").id, model.site("end").id
    holds = tuple((model.equality(f"hold{j + 1}").id, j) for j in sim.hold_joints)
    force, qfrc, qpos, drift, speed = _sensor_kernel(
        mx, qf, cf, lf, uf, af, n=n, site=site, end=end, steps=int(steps) * sim.refine, holds=holds
    )
    holding = _holding(jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype), sim.arm), qpos, qfrc, force)
    clipped = _clip_flags(cf, lf, uf)
    return SensorForces(*(_unflatten(x, batch, size) for x in (force, qfrc, holding, drift, speed, clipped)))
