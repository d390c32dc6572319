"""A serial chain of rigid links read from a URDF, in pure JAX: ``J``, ``Jd qd``, ``M``, ``h``, gravity.

MJX evaluates a Panda posture in about 8.6 ms on a CPU and compiles in tens of
seconds (longer the deeper the body tree); a 7-joint chain needs a few
thousand multiply-adds. :class:`ChainArm` holds the chain's parameters as
arrays and computes :class:`~jaxime.Dynamics` with small unrolled products,
batched by ``vmap`` and jit-compiled, differentiable in the posture, the
velocity and the parameters (masses, inertias, origins: identification).

The recursions are in ``_chain_dynamics``, the reading of the URDF in ``_chain_read``.
"""

import jax.numpy as jnp
import numpy as np

from ..core import Actuation, extended_ime_from_dynamics, force_polytope_from_dynamics
from ..core.internal import as_float_array, pytree_dataclass, static_field
from ._chain_dynamics import batched, dynamics_jit, position_jit
from ._chain_read import read_chain, task_frame
from ._setup import parse_axes

#: Standard gravity, as URDF tools (pinocchio, MuJoCo) assume it: ``(0, 0, -9.81)`` m/s^2.
GRAVITY = (0.0, 0.0, -9.81)


@pytree_dataclass
class ChainArm:
    """A serial chain of rigid links, seen from a point on its tip link.

    Build one with :meth:`from_urdf`. Its postures ``q`` are the values of
    :attr:`joints` (revolute, continuous [rad] or prismatic [m]), from the base
    to the tip; every other joint of the URDF is locked. Methods take ``q`` with
    any leading batch axes ``(..., N)`` and are jit-compiled once per arm
    structure and batch size (concrete batches are padded to a size with three
    significant bits, so any batch reuses a few programs, at most 25% more
    work); they trace under ``jit``, ``vmap`` and ``grad``. NaN postures give
    NaN results (no error). A ``ChainArm`` is itself a pytree: ``jax.grad``
    with respect to it gives the derivatives in its masses, inertias, origins.

    Example:
      >>> from jaxime.models import ChainArm, example_robot
      >>> path = example_robot("panda")  # needs example-robot-data, jaxime[robots]  # doctest: +SKIP
      >>> arm = ChainArm.from_urdf(path, link="panda_hand_tcp", axes="xyz")  # doctest: +SKIP
      >>> q, qd = jnp.zeros(7), jnp.zeros(7)                       # (..., 7)
      >>> dyn = arm.dynamics(q, qd)  # doctest: +SKIP
      >>> poly = jaxime.force_polytope_from_dynamics(dyn, arm.actuation())  # doctest: +SKIP

    Attributes:
      origin_rotation: ``(N, 3, 3)`` joint ``k``'s frame at ``q_k = 0`` in its
        parent body's frame (the world's for the first joint): rotation...
      origin_position: ``(N, 3)`` ...and position [m].
      axis: ``(N, 3)`` unit joint axes in the joint frames.
      mass: ``(N,)`` body masses [kg] (each the child link of a joint, with the links fixed to it).
      com: ``(N, 3)`` centres of mass in the body frames [m].
      inertia: ``(N, 3, 3)`` inertias about the centres of mass, in body axes [kg m^2].
      tip: ``(3,)`` the end point in the frame of the last body [m].
      frame: ``(3, 3)`` task frame: its rows are the task x, y, z axes in world coordinates.
      gravity: ``(3,)`` gravity acceleration in the world [m/s^2].
      effort: ``(N,)`` effort limits of the joints' motors [N m or N].
      joint_range: ``(N, 2)`` joint ranges (limits, else ``[-pi, pi]`` or ``[-1, 1]`` m).
      joints: names of the ``N`` joints, base to tip.
      kinds: ``"revolute"`` (revolute or continuous) or ``"prismatic"``, per joint.
      parents: each joint's parent joint index (``-1``: attached to the world).
      link: the tip link's name.
      axes: task axes kept, e.g. ``("x", "y", "z")``.
    """

    origin_rotation: jnp.ndarray
    origin_position: jnp.ndarray
    axis: jnp.ndarray
    mass: jnp.ndarray
    com: jnp.ndarray
    inertia: jnp.ndarray
    tip: jnp.ndarray
    frame: jnp.ndarray
    gravity: jnp.ndarray
    effort: jnp.ndarray
    joint_range: jnp.ndarray
    joints: tuple = static_field()
    kinds: tuple = static_field()
    parents: tuple = static_field()
    link: str = static_field()
    axes: tuple = static_field()

    @classmethod
    def from_urdf(
        cls,
        path,
        *,
        link=None,
        site=None,
        body=None,
        point=None,
        axes="xyz",
        joints=None,
        locked=None,
        efforts=None,
        default_effort=None,
        frame="world",
        gravity=GRAVITY,
        dtype=None,
    ):
        """A chain from a URDF file, ending at a point on one of its links.

        Links hung on ``fixed`` joints, and on joints left out of ``joints``
        (locked like :func:`~jaxime.models.load_urdf` locks them), are fused into
        the moving link before them: exact for the dynamics.

        Args:
          path: the ``.urdf`` file.
          link: the tip link's name (``site`` and ``body`` are synonyms, as in
            :meth:`MujocoArm.from_urdf`, where every link has a site of its name).
          point: ``(3,)`` offset of the end point in the link's frame [m] (default its origin).
          axes: task axes to keep, from ``x, y, z`` (position, m) and ``rx, ry, rz``
            (rotation, rad): ``"xyz"`` (default), ``"xy"``, ``"xyzrxryrz"``, ...
          joints: names of the joints that ``q`` sets (revolute, continuous or
            prismatic, each between the root and ``link``); default: every such
            joint on that path. They are ordered from the base to the tip.
            Every other joint is locked.
          locked: ``{name: value}`` positions of the locked joints (default 0,
            which must lie within a joint's URDF limits).
          efforts: ``{name: value}`` effort limits overriding the URDF's ``<limit effort>``.
          default_effort: the limit for kept joints whose ``<limit effort>`` is missing or 0.
          frame: ``"world"`` (default) or a ``(3, 3)`` rotation whose rows are the task axes.
          gravity: ``(3,)`` gravity in the world [m/s^2] (default ``(0, 0, -9.81)``).
          dtype: float dtype of the arrays (default: JAX's default float).

        Raises:
          FileNotFoundError: ``path`` does not exist.
          ValueError: the file is not a URDF or not a tree; it has no actuated
            joint; an unknown link (the message lists the links), or one fixed to
            the world; a joint in ``joints`` that is unknown, not actuated, off
            the path to ``link`` or drives a mimic follower; a kept joint
            without an effort limit (the message says how to give one); a lock
            position outside a joint's limits; a bad ``point``, ``frame`` or ``gravity``.
        """
        names = [n for n in (link, site, body) if n is not None]
        if len(names) != 1:
            raise ValueError("link: give exactly one tip link (link=, or its synonyms site= or body=)")
        axes = parse_axes(axes)
        pt = np.zeros(3) if point is None else np.asarray(point, float)
        if pt.shape != (3,) or not np.all(np.isfinite(pt)):
            raise ValueError(f"point: expected 3 finite numbers (an offset in the link's frame, m), got {point!r}")
        g = np.asarray(gravity, float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity: expected 3 finite numbers (m/s^2, world frame), got {gravity!r}")
        rot = task_frame(frame)
        chain = read_chain(path, str(names[0]), pt, joints, locked, efforts, default_effort)
        dtype = jnp.asarray(0.0).dtype if dtype is None else jnp.dtype(dtype)
        arrays = {k: jnp.asarray(v, dtype) for k, v in chain["arrays"].items()}
        return cls(
            **arrays,
            frame=jnp.asarray(rot, dtype),
            gravity=jnp.asarray(g, dtype),
            joints=chain["joints"],
            kinds=chain["kinds"],
            parents=chain["parents"],
            link=str(names[0]),
            axes=axes,
        )

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def n_actuators(self) -> int:
        return len(self.joints)

    @property
    def actuators(self):
        """Names of the motors: one per joint, named as the joint."""
        return self.joints

    @property
    def input_lower(self):
        """``(N,)`` the motors' lower bounds, ``-effort`` (as :attr:`MujocoArm.input_lower`)."""
        return -self.effort

    @property
    def input_upper(self):
        """``(N,)`` the motors' upper bounds, ``effort``."""
        return self.effort

    @property
    def joint_ranges(self):
        """``(N, 2)`` numpy ranges of :attr:`joints`."""
        return np.asarray(self.joint_range)

    @property
    def default_q(self):
        """``(N,)`` zero, clipped into the joint ranges (the Panda's joint 4 has no 0)."""
        return jnp.clip(jnp.zeros_like(self.effort), self.joint_range[:, 0], self.joint_range[:, 1])

    def actuation(self, q=None):
        """The joints' motors as a box: ``A = I``, ``|tau| <= effort``.

        Args:
          q: optional ``(..., N)`` postures; the result is then broadcast to their batch shape.

        Returns:
          An :class:`~jaxime.Actuation` with ``alignment (N, N)`` (or ``(..., N, N)``).
        """
        n = self.n_joints
        eye = jnp.eye(n, dtype=self.effort.dtype)
        act = Actuation(eye, -self.effort, self.effort, self.joints)
        if q is None:
            return act
        batch = jnp.shape(q)[:-1]
        return Actuation(
            jnp.broadcast_to(eye, batch + (n, n)),
            jnp.broadcast_to(-self.effort, batch + (n,)),
            jnp.broadcast_to(self.effort, batch + (n,)),
            self.joints,
        )

    def dynamics(self, q, qd=None):
        """:class:`~jaxime.Dynamics` at postures ``q``.

        Args:
          q: ``(..., N)`` values of :attr:`joints` [rad or m].
          qd: ``(..., N)`` their velocities, or ``None`` (rest); broadcasts with ``q``.

        Returns:
          ``Dynamics`` with batch axes ``...``: ``jacobian (..., m, N)`` (rows: the
          task axes in :attr:`frame`; rotational rows are the angular velocity's),
          ``jdot_qd (..., m)``, ``mass_matrix (..., N, N)``, ``bias (..., N)``
          (``C(q, qd) qd + G(q)``), ``gravity (..., m)`` (0 on rotational axes).
        """
        q, qd = self._check_q(q, qd)
        return batched(dynamics_jit, self, q, qd)

    def evaluate(self, q, qd=None):
        """``(Dynamics, Actuation)`` at postures ``q``, as :meth:`MujocoArm.evaluate` gives them."""
        return self.dynamics(q, qd), self.actuation(q)

    def point_position(self, q):
        """``(..., 3)`` world position of the end point [m]."""
        q, _ = self._check_q(q, None)
        return batched(position_jit, self, q)

    def ime(self, q, qd=None, inv_mass=0.0, *, weighting="min-norm", redundancy="min-norm"):
        """:func:`~jaxime.extended_ime_from_dynamics` at postures ``q`` ``(..., N)``."""
        return extended_ime_from_dynamics(
            self.dynamics(q, qd), self.actuation(), inv_mass, weighting=weighting, redundancy=redundancy
        )

    def force_polytope(self, q, qd=None, inv_mass=0.0, *, redundancy="min-norm"):
        """:func:`~jaxime.force_polytope_from_dynamics` at postures ``q`` ``(..., N)``."""
        return force_polytope_from_dynamics(self.dynamics(q, qd), self.actuation(), inv_mass, redundancy=redundancy)

    def _check_q(self, q, qd):
        dtype = self.effort.dtype
        n = self.n_joints
        q = as_float_array("q", q, dtype)
        if q.ndim < 1 or q.shape[-1] != n:
            raise ValueError(
                f"q: expected shape (..., {n}), the values of the joints {', '.join(self.joints)}, got {tuple(q.shape)}"
            )
        if qd is None:
            return q, jnp.zeros_like(q)
        qd = as_float_array("qd", qd, dtype)
        if qd.ndim < 1 or qd.shape[-1] != n:
            raise ValueError(
                f"qd: expected shape (..., {n}), the velocities of {', '.join(self.joints)}, got {tuple(qd.shape)}"
            )
        try:
            shape = jnp.broadcast_shapes(q.shape, qd.shape)
        except ValueError:
            raise ValueError(f"qd: shape {tuple(qd.shape)} does not broadcast against q's {tuple(q.shape)}") from None
        return jnp.broadcast_to(q, shape), jnp.broadcast_to(qd, shape)
