"""Planar serial arms: kinematics and rigid-body dynamics in closed form."""

import jax.numpy as jnp
import numpy as np

from ..core import Dynamics
from ..core.internal import as_float_array, check_finite, check_positive, check_shape, is_concrete, pytree_dataclass


@pytree_dataclass
class PlanarArm:
    """A serial arm of revolute joints moving in a plane.

    Joint angles are relative (``q_1`` from the base x-axis, ``q_i`` from link
    ``i-1``). Link ``i`` has length ``lengths[i]``, mass ``masses[i]``, its centre
    of mass ``com[i]`` along the link from its proximal joint, and rotational
    inertia ``inertia[i]`` about that centre of mass. ``gravity`` is the gravity
    acceleration in the plane, e.g. ``(0, -9.81)`` for a vertical plane and zeros
    for the paper's horizontal one.

    Build one with :meth:`PlanarArm.create` (which checks its input), or a preset.
    ``replace`` changes only the fields it is given: to change the link lengths
    and scale the links with them, use :meth:`with_lengths`.
    """

    lengths: jnp.ndarray
    masses: jnp.ndarray
    com: jnp.ndarray
    inertia: jnp.ndarray
    gravity: jnp.ndarray

    @property
    def n_links(self) -> int:
        return self.lengths.shape[-1]

    @classmethod
    def create(cls, lengths, masses=None, com=None, inertia=None, gravity=(0.0, 0.0), dtype=None, *, check=False):
        """A checked arm; unset parameters default to uniform thin rods of 1 kg.

        Differentiable and jit-safe: inside ``jit`` (a design loop over lengths,
        say) the shapes are checked at trace time and the values only with
        ``check=True`` (through :mod:`jax.experimental.checkify`; wrap the
        jitted function in ``checkify.checkify``).

        Args:
          lengths: ``(N,)`` link lengths [m], positive.
          masses: ``(N,)`` link masses [kg], positive (default 1).
          com: ``(N,)`` centre-of-mass distance from the proximal joint [m]
            (default ``lengths / 2``).
          inertia: ``(N,)`` inertia about the centre of mass [kg m^2], positive
            (default ``masses * lengths**2 / 12``, a thin rod).
          gravity: ``(2,)`` gravity acceleration in the plane [m/s^2].
          dtype: float dtype of the arrays (default: that of ``lengths`` if it is a
            float array, else JAX's default float).
          check: check traced values too (positive lengths, masses and inertias).

        Example:
          >>> arm = jaxime.PlanarArm.create([0.4, 0.35, 0.25], masses=[1.0, 0.8, 0.5], gravity=(0.0, -9.81))
          >>> arm.n_links
          3
        """
        lengths = as_float_array("lengths", lengths, dtype)
        dtype = lengths.dtype
        check_shape("lengths", lengths, (None,))
        n = lengths.shape[0]
        if n < 1:
            raise ValueError("lengths: expected at least one link, got an empty array")
        check_finite("lengths", lengths, check)
        check_positive("lengths", lengths, check)
        masses = jnp.ones(n, dtype) if masses is None else as_float_array("masses", masses, dtype)
        check_shape("masses", masses, (n,))
        com = lengths / 2 if com is None else as_float_array("com", com, dtype)
        check_shape("com", com, (n,))
        if inertia is None:
            inertia = masses * lengths**2 / 12
            if is_concrete(inertia) and not np.all(np.isfinite(np.asarray(inertia))):
                raise ValueError(
                    f"lengths, masses: the thin-rod inertia m l^2 / 12 overflows {dtype} (lengths up to {float(np.max(np.asarray(lengths))):.3g} m); "
                    "give lengths and masses whose products the dtype can hold, or inertia="
                )
        else:
            inertia = as_float_array("inertia", inertia, dtype)
        check_shape("inertia", inertia, (n,))
        gravity = as_float_array("gravity", gravity, dtype)
        check_shape("gravity", gravity, (2,))
        for name, x in (("masses", masses), ("com", com), ("inertia", inertia), ("gravity", gravity)):
            check_finite(name, x, check)
        check_positive("masses", masses, check)
        check_positive("inertia", inertia, check)
        return cls(lengths, masses, com, inertia, gravity)

    def with_lengths(self, lengths):
        """The same arm with new link lengths, each link scaled as a similar body.

        ``replace(lengths=...)`` changes the lengths alone and keeps the old
        centres of mass and inertias; this scales them too: ``com`` in proportion
        and the inertia with the square of the ratio (so thin rods stay thin rods).
        Masses and gravity are kept. Differentiable in ``lengths``.

        Args:
          lengths: ``(N,)`` new link lengths [m].
        """
        lengths = as_float_array("lengths", lengths, self.lengths.dtype)
        check_shape("lengths", lengths, (self.n_links,))
        ratio = lengths / self.lengths
        return self.replace(lengths=lengths, com=self.com * ratio, inertia=self.inertia * ratio**2)

    @classmethod
    def paper_simulation(cls, gravity=(0.0, 0.0), dtype=None):
        """The simulation arm of the paper's Table I: two 1 m thin rods of 1.0 and 0.5 kg."""
        return cls.create([1.0, 1.0], [1.0, 0.5], gravity=gravity, dtype=dtype)

    @classmethod
    def paper_experiment(cls, gravity=(0.0, 0.0), dtype=None):
        """The experimental arm of the paper's Table IV.

        Link 1: 0.165 m, 0.72 kg; link 2 (joint 2 to the force sensor): 0.185 m,
        0.27 kg. The table's "moment of inertia of joint i" (0.034 and
        0.0058 kg m^2) is read as link i's inertia about its own proximal joint,
        with the centre of mass at mid-link, so the inertia about the centre of
        mass is that value less ``m r^2``. With the sensor holding the end point
        (the paper's case, infinite load mass) the inertias play no part.
        """
        lengths = np.array([0.165, 0.185])
        masses = np.array([0.72, 0.27])
        com = lengths / 2
        inertia = np.array([0.034, 0.0058]) - masses * com**2
        return cls.create(lengths, masses, com, inertia, gravity=gravity, dtype=dtype)


def _angles(arm, q):
    """Absolute link angles and their cosines/sines, as lists over links."""
    n = arm.n_links
    phi, acc = [], 0
    for i in range(n):
        acc = acc + q[..., i]
        phi.append(acc)
    return [jnp.cos(p) for p in phi], [jnp.sin(p) for p in phi]


def forward_kinematics(arm, q):
    """End-point position, ``(..., N) -> (..., 2)`` [m]."""
    c, s = _angles(arm, q)
    l = arm.lengths
    x = sum(l[..., i] * c[i] for i in range(arm.n_links))
    y = sum(l[..., i] * s[i] for i in range(arm.n_links))
    return jnp.stack([x, y], -1)


def joint_positions(arm, q):
    """Positions of the base, every joint and the end point, ``(..., N + 1, 2)``."""
    c, s = _angles(arm, q)
    l = arm.lengths
    pts, x, y = [jnp.zeros_like(jnp.stack([c[0], s[0]], -1))], 0, 0
    for i in range(arm.n_links):
        x, y = x + l[..., i] * c[i], y + l[..., i] * s[i]
        pts.append(jnp.stack([x + 0 * c[0], y + 0 * c[0]], -1))
    return jnp.stack(pts, -2)


def _point_jacobians(arm, c, s):
    """Columns of the Jacobians of every centre of mass and of the end point.

    Returns ``com_cols[i][j] = d c_i / d q_j`` (a pair of arrays, ``None`` where
    ``j > i``) and ``end_cols[j]``.
    """
    n, l, r = arm.n_links, arm.lengths, arm.com
    perp = [(-l[..., k] * s[k], l[..., k] * c[k]) for k in range(n)]
    com_cols = []
    for i in range(n):
        cols = []
        for j in range(n):
            if j > i:
                cols.append(None)
                continue
            x = -r[..., i] * s[i] + sum(perp[k][0] for k in range(j, i))
            y = r[..., i] * c[i] + sum(perp[k][1] for k in range(j, i))
            cols.append((x, y))
        com_cols.append(cols)
    end_cols = [(sum(perp[k][0] for k in range(j, n)), sum(perp[k][1] for k in range(j, n))) for j in range(n)]
    return com_cols, end_cols


def jacobian(arm, q):
    """End-point Jacobian ``J(q)``, ``(..., N) -> (..., 2, N)``."""
    c, s = _angles(arm, q)
    _, end_cols = _point_jacobians(arm, c, s)
    return jnp.stack([jnp.stack([col[0] for col in end_cols], -1), jnp.stack([col[1] for col in end_cols], -1)], -2)


def mass_matrix(arm, q):
    """Joint-space inertia ``M(q)``, ``(..., N) -> (..., N, N)``."""
    c, s = _angles(arm, q)
    com_cols, _ = _point_jacobians(arm, c, s)
    n, m, inertia = arm.n_links, arm.masses, arm.inertia
    rows = []
    for j in range(n):
        row = []
        for k in range(n):
            terms = []
            for i in range(max(j, k), n):
                a, b = com_cols[i][j], com_cols[i][k]
                terms.append(m[..., i] * (a[0] * b[0] + a[1] * b[1]) + inertia[..., i])
            row.append(sum(terms))
        rows.append(jnp.stack(row, -1))
    return jnp.stack(rows, -2)


def _velocity_terms(arm, q, qd):
    """Absolute link rates and the centripetal accelerations of every point."""
    c, s = _angles(arm, q)
    n, l, r = arm.n_links, arm.lengths, arm.com
    w, acc = [], 0
    for i in range(n):
        acc = acc + qd[..., i]
        w.append(acc)
    # Acceleration of a point at zero joint acceleration: -sum l_k w_k^2 e_k.
    link = [(-l[..., k] * w[k] ** 2 * c[k], -l[..., k] * w[k] ** 2 * s[k]) for k in range(n)]
    com_acc = [
        (
            -r[..., i] * w[i] ** 2 * c[i] + sum(link[k][0] for k in range(i)),
            -r[..., i] * w[i] ** 2 * s[i] + sum(link[k][1] for k in range(i)),
        )
        for i in range(n)
    ]
    end_acc = (sum(link[k][0] for k in range(n)), sum(link[k][1] for k in range(n)))
    return c, s, com_acc, end_acc


def jacobian_dot_qd(arm, q, qd):
    """``Jd(q, qd) qd``, ``(..., 2)``: end-point acceleration when ``qdd = 0``."""
    _, _, _, end_acc = _velocity_terms(arm, q, qd)
    return jnp.stack(end_acc, -1) + 0 * q[..., :1]


def coriolis(arm, q, qd):
    """Coriolis and centrifugal torque ``C(q, qd)``, ``(..., N)``.

    ``C = sum_i m_i Jc_i^T (Jcd_i qd)``: each link's centre-of-mass acceleration
    at zero joint acceleration, pulled back to the joints (rotations about the
    plane's normal add no gyroscopic term).
    """
    c, s, com_acc, _ = _velocity_terms(arm, q, qd)
    com_cols, _ = _point_jacobians(arm, c, s)
    n, m = arm.n_links, arm.masses
    tau = []
    for j in range(n):
        tau.append(
            sum(
                m[..., i] * (com_cols[i][j][0] * com_acc[i][0] + com_cols[i][j][1] * com_acc[i][1]) for i in range(j, n)
            )
        )
    return jnp.stack(tau, -1)


def gravity_torque(arm, q):
    """Gravity torque ``G(q)``, ``(..., N)``: the torque that holds the arm still."""
    c, s = _angles(arm, q)
    com_cols, _ = _point_jacobians(arm, c, s)
    n, m, g = arm.n_links, arm.masses, arm.gravity
    tau = []
    for j in range(n):
        tau.append(
            -sum(m[..., i] * (com_cols[i][j][0] * g[..., 0] + com_cols[i][j][1] * g[..., 1]) for i in range(j, n))
        )
    return jnp.stack(tau, -1) + 0 * q


def dynamics(arm, q, qd=None):
    """:class:`Dynamics` of a planar arm at postures ``q`` and velocities ``qd``.

    Args:
      arm: a :class:`PlanarArm`.
      q: ``(..., N)`` joint angles [rad].
      qd: ``(..., N)`` joint velocities [rad/s], or ``None`` for rest.
    """
    jac = jacobian(arm, q)
    mass = mass_matrix(arm, q)
    grav = gravity_torque(arm, q)
    if qd is None:
        jdqd = jnp.zeros(q.shape[:-1] + (2,), q.dtype)
        bias = grav
    else:
        jdqd = jacobian_dot_qd(arm, q, qd)
        bias = coriolis(arm, q, qd) + grav
    gravity = jnp.broadcast_to(arm.gravity, q.shape[:-1] + (2,)).astype(q.dtype)
    return Dynamics(jac, jdqd, mass, bias, gravity)
