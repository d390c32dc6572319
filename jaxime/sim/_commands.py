"""Commands that hit the force polytope and the extended IME where it matters, in either reading.

At the polytope's vertices (in its vertex order), along its edges, on the
extended IME's boundary, and at its support point in a direction; the readings
and the maps between torques and forces are :mod:`jaxime.sim`'s ``_predict``.
"""

import jax
import jax.numpy as jnp

from ..core import Actuation, generators, torque_ellipse, zonogon_vertex_signs, zonotope_vertex_signs
from ..core.internal import linalg as la
from ..planar import PlanarArm, dynamics, extended_ime, force_polytope
from ._compile import _run
from ._predict import _check, _dynamic_b, _joints, _load_maps, check_reading
from ._zonotope import torque_commands


def _corner(actuation, s):
    """The corner of the bounds with signs ``s``: ``upper`` where ``s > 0``, else ``lower``."""
    return jnp.where(s > 0, actuation.upper[..., None, :], actuation.lower[..., None, :])


# ---------------------------------------------------------------- commands at the vertices


def vertex_commands(actuation: Actuation) -> jax.Array:
    """Corners of the bounds whose joint torques are the planar zonotope's vertices, in its order.

    Row ``k`` drives the joints with ``zonotope_vertices(actuation)[..., k, :]``
    (``A @ row_k``); consecutive rows differ in one actuator, the one whose
    generator is the edge between the two vertices. For a 2-link arm the force
    polygon's vertices are their images; :func:`polytope_vertex_commands` gives
    them in the polygon's order, for any number of joints.

    Args:
      actuation: an :class:`~jaxime.Actuation` on 2 joints.

    Returns:
      ``(..., 2M, M)`` commands [N m].
    """
    if actuation.n_joints != 2:
        raise ValueError(
            f"actuation: vertex commands of the torque zonotope need N = 2 joints, got {actuation.n_joints}; "
            "use polytope_vertex_commands"
        )
    return _corner(actuation, zonotope_vertex_signs(actuation))


def polytope_vertex_commands(
    arm: PlanarArm,
    actuation: Actuation,
    q: jax.Array,
    qd: jax.Array | None = None,
    inv_mass: jax.Array | float = 0.0,
    *,
    redundancy: str = "min-norm",
) -> jax.Array:
    """Commands whose forces are the force polytope's vertices, slot for slot.

    Row ``k`` gives ``force_polytope(arm, actuation, q, qd, inv_mass,
    redundancy=redundancy).vertices[..., k, :]``:

    - square arm: the corners of ``zonotope_vertex_signs(actuation)``, reversed
      (and rotated by one) where ``det J < 0``, as the polygon is;
    - dynamic reading: the corners of ``zonogon_vertex_signs(B A L)``
      (``B = J M^-1``), the torque zonotope's vertices that the dynamics map to
      the zonogon's vertices, in its order; consecutive rows differ in one actuator;
    - min-norm reading: :func:`torque_commands` of ``Q F_k + b`` for the
      polygon's vertices ``F_k`` (slots past ``count`` repeat vertex 0, as the
      polygon does; where the polygon is empty the rows mean nothing).

    Args:
      arm, actuation, q, qd, inv_mass, redundancy: as :func:`predicted_forces`
        (regular postures).

    Returns:
      ``(..., K, M)`` commands [N m], ``K`` the polytope's vertex slots
      (``2M`` for square arms and the dynamic reading).
    """
    q, qd, inv_mass = _arguments(arm, actuation, redundancy, q, qd, inv_mass)
    reading = "square" if arm.n_links == 2 else redundancy
    return _run(_vertex_commands, actuation, arm, q, qd, inv_mass, reading=reading)


def _arguments(arm, actuation, redundancy, q, qd, inv_mass):
    _check(arm, actuation)
    check_reading(redundancy)
    q = _joints("q", q, arm)
    qd = None if qd is None else _joints("qd", qd, arm)
    return q, qd, jnp.asarray(inv_mass, arm.lengths.dtype)


def _vertex_commands(arm, actuation, q, qd, inv_mass, *, reading):
    poly = force_polytope(arm, actuation, q, qd, inv_mass, redundancy="min-norm") if reading == "min-norm" else None
    maps = _load_maps(arm, q, qd, inv_mass)
    return _vertex_from(arm, actuation, q, maps, poly, reading)


def _vertex_from(arm, actuation, q, maps, poly, reading):
    """:func:`polytope_vertex_commands` given the maps (and, for the min-norm reading, its polytope)."""
    if reading == "min-norm":
        tau = la.mv(maps.Q[..., None, :, :], poly.vertices) + maps.b[..., None, :]
        return torque_commands(actuation, tau)
    if reading == "square":
        s = zonotope_vertex_signs(actuation)  # (2M, M)
        flip = la.det(dynamics(arm, q).jacobian) < 0
        s = jnp.where(flip[..., None, None], jnp.roll(s[::-1], 1, axis=0), s)
    else:
        s = zonogon_vertex_signs(la.mm(_dynamic_b(arm, q), generators(actuation)))
    shape = jnp.broadcast_shapes(s.shape[:-2], maps.t0.shape[:-1])
    return jnp.broadcast_to(jnp.where(s > 0, actuation.upper, actuation.lower), shape + s.shape[-2:])


def interpolate_edges(ctrl: jax.Array, per_edge: int = 3, count: jax.Array | None = None) -> jax.Array:
    """Commands evenly between consecutive vertex commands (vertices excluded), ``(..., K * per_edge, M)``.

    Row ``k * per_edge + i`` lies ``(i + 1) / (per_edge + 1)`` of the way from
    vertex command ``k`` to ``k + 1`` (cyclically over the first ``count``,
    default all ``K``; rows of slots past ``count`` are vertex 0's command). The
    force is affine in the command along an edge in either reading (in the
    min-norm reading both ends' torques lie on the plane), and the bounds are
    convex, so these commands stay in the bounds and give forces on the
    polygon's edges.

    Args:
      ctrl: ``(..., K, M)`` vertex commands, in the polygon's order.
      per_edge: points per edge.
      count: ``(...)`` the number of vertices, or ``None`` for ``K``.
    """
    ctrl = jnp.asarray(ctrl)
    k = ctrl.shape[-2]
    idx = jnp.arange(k, dtype=jnp.int32)
    count = (
        jnp.full(ctrl.shape[:-2], k, jnp.int32)
        if count is None
        else jnp.broadcast_to(jnp.asarray(count, jnp.int32), ctrl.shape[:-2])
    )
    live = idx < count[..., None]
    nxt = jnp.where(live & (idx + 1 < count[..., None]), idx + 1, 0)
    start = jnp.where(live[..., None], ctrl, ctrl[..., :1, :])
    end = jnp.take_along_axis(ctrl, nxt[..., None], -2)
    t = (jnp.arange(1, per_edge + 1, dtype=ctrl.dtype) / (per_edge + 1))[:, None, None]
    pts = start[..., None, :, :] + t * (end - start)[..., None, :, :]  # (..., per_edge, K, M)
    pts = jnp.swapaxes(pts, -3, -2)
    return pts.reshape(pts.shape[:-3] + (-1, pts.shape[-1]))


def edge_commands(actuation: Actuation, per_edge: int = 3) -> jax.Array:
    """:func:`interpolate_edges` of :func:`vertex_commands`, ``(..., 2M * per_edge, M)`` (2 joints).

    Along an edge only the actuator of that edge's generator changes, so the
    commands stay within the bounds and their forces on the polygon's edge.
    """
    return interpolate_edges(vertex_commands(actuation), per_edge)


# ---------------------------------------------------------------- commands on the ellipses


def ellipse_commands(actuation: Actuation, count: int = 24, weighting: str = "min-norm") -> jax.Array:
    """Commands whose joint torques lie on the inscribed torque ellipse's boundary, evenly in angle (2 joints).

    ``tau_k = center + shape^(1/2) (cos t_k, sin t_k)``, ``t_k = 2 pi k / count``
    (the symmetric square root); the command is :func:`torque_commands` of it
    (the ellipse is inscribed in the zonotope, so one in the bounds exists). A
    square arm maps them onto the extended IME's boundary.

    Args:
      actuation: an :class:`~jaxime.Actuation` on 2 joints (no batch axes).
      count: number of points.
      weighting: the torque ellipse's, as :func:`~jaxime.torque_ellipse`.

    Returns:
      ``(count, M)`` commands [N m]; ``A @ row`` is the torque.
    """
    if actuation.n_joints != 2:
        raise ValueError(
            f"actuation: torque-ellipse commands evenly in angle need N = 2 joints, got {actuation.n_joints}; "
            "use ime_commands"
        )
    return _run(_ellipse_commands, actuation, None, count=int(count), weighting=weighting)


def _ellipse_commands(_, actuation, *, count, weighting):
    return torque_commands(actuation, _ellipse_torques(torque_ellipse(actuation, weighting), count))


def _ellipse_torques(ell, count):
    """``(count, N)`` points of the torque ellipse ``ell`` (2 joints), evenly in angle."""
    t = 2 * jnp.pi * jnp.arange(count, dtype=ell.center.dtype) / count
    u = jnp.stack([jnp.cos(t), jnp.sin(t)], -1)
    return ell.center + la.mv(_sqrt_psd2(ell.shape_matrix), u)


def _sqrt_psd2(s):
    """The symmetric square root of symmetric positive semi-definite 2x2 matrices, closed form.

    ``sqrt(S) = (S + sqrt(det S) I) / sqrt(tr S + 2 sqrt(det S))``.
    """
    d = la.safe_sqrt(jnp.maximum(la.det(s), 0))
    tr = s[..., 0, 0] + s[..., 1, 1]
    return (s + d[..., None, None] * jnp.eye(2, dtype=s.dtype)) / la.safe_sqrt(tr + 2 * d)[..., None, None]


def ime_commands(
    arm: PlanarArm,
    actuation: Actuation,
    q: jax.Array,
    qd: jax.Array | None = None,
    inv_mass: jax.Array | float = 0.0,
    *,
    count: int = 24,
    redundancy: str = "min-norm",
) -> jax.Array:
    """Commands whose forces lie on the extended IME's boundary, evenly in angle about its centre.

    ``F_k = center + shape^(1/2) (cos t_k, sin t_k)`` on the ellipse of
    :func:`~jaxime.extended_ime` (the same reading), and a command for a joint
    torque on the torque ellipse that gives it:

    - min-norm reading: ``tau_k = Q F_k + b``, on the torque ellipse because the
      extended IME is its slice by that plane;
    - dynamic reading (and square arms): the ellipse is the image
      ``T (torque ellipse) + t0``, and ``tau_k = tau_c + E^-1 T^T Sigma^-1 (F_k - center)``
      (``Sigma = T E^-1 T^T`` its shape matrix) is the torque ellipse's point that
      maps to ``F_k``.

    The command is :func:`torque_commands` of ``tau_k``. Where the min-norm ellipse
    is empty (``ExtendedIME.empty``) the rows mean nothing.

    Args:
      arm, actuation, q, qd, inv_mass, redundancy: as :func:`predicted_forces`.
      count: number of points.

    Returns:
      ``(..., count, M)`` commands [N m].
    """
    q, qd, inv_mass = _arguments(arm, actuation, redundancy, q, qd, inv_mass)
    dynamic = redundancy == "dynamic" or arm.n_links == 2
    return _run(_ime_commands, actuation, arm, q, qd, inv_mass, count=int(count), dynamic=dynamic)


def _ime_commands(arm, actuation, q, qd, inv_mass, *, count, dynamic):
    ime = extended_ime(arm, actuation, q, qd, inv_mass, redundancy="dynamic" if dynamic else "min-norm")
    return _ime_from(actuation, _load_maps(arm, q, qd, inv_mass), ime, count, dynamic)


def _ime_from(actuation, maps, ime, count, dynamic):
    """:func:`ime_commands` given the maps and the extended IME of the reading."""
    return torque_commands(actuation, _ime_torques(maps, ime, torque_ellipse(actuation), count, dynamic))


def _ime_torques(maps, ime, ell, count, dynamic):
    """``(..., count, N)`` torques on the torque ellipse ``ell`` whose forces lie on the extended IME."""
    dtype = ime.center.dtype
    t = 2 * jnp.pi * jnp.arange(count, dtype=dtype) / count
    u = jnp.stack([jnp.cos(t), jnp.sin(t)], -1)  # (count, 2)
    shape = jnp.where(ime.empty[..., None, None], jnp.eye(2, dtype=dtype), ime.shape_matrix)
    offset = la.mv(_sqrt_psd2(shape)[..., None, :, :], u)  # (..., count, 2)
    if dynamic:
        e_inv = ell.shape_matrix
        sigma = la.quad(maps.T, e_inv)
        back = la.mm(la.mm(e_inv, la.mT(maps.T)), la.inv(sigma))  # (..., N, 2)
        return ell.center + la.mv(back[..., None, :, :], offset)
    force = ime.center[..., None, :] + offset
    return la.mv(maps.Q[..., None, :, :], force) + maps.b[..., None, :]


# ---------------------------------------------------------------- support points


def support_commands(
    arm: PlanarArm,
    actuation: Actuation,
    q: jax.Array,
    directions: jax.Array,
    qd: jax.Array | None = None,
    inv_mass: jax.Array | float = 0.0,
    *,
    redundancy: str = "min-norm",
) -> jax.Array:
    """The commands that maximise the force along each direction: the polytope's support points.

    - square arm and dynamic reading: ``u . F`` is largest where
      ``(T^T u) . A tau_act`` is, so each actuator goes to ``upper`` where
      ``A^T T^T u > 0`` and to ``lower`` elsewhere (a corner of the bounds);
    - min-norm reading of a redundant arm: the polygon's vertex ``F_k`` of largest
      ``u . F_k`` and :func:`torque_commands` of ``Q F_k + b``.

    Args:
      arm, actuation, qd, inv_mass, redundancy: as :func:`predicted_forces`.
      q: ``(..., N)`` postures [rad].
      directions: ``(..., D, 2)`` directions (any length), or ``(D,)`` angles [rad].

    Returns:
      ``(..., D, M)`` commands [N m].
    """
    q, qd, inv_mass = _arguments(arm, actuation, redundancy, q, qd, inv_mass)
    u = jnp.asarray(directions, arm.lengths.dtype)
    if u.ndim == 1:
        u = jnp.stack([jnp.cos(u), jnp.sin(u)], -1)
    if u.shape[-1] != 2:
        raise ValueError(
            f"directions: expected (..., D, 2) directions or (D,) angles, got {tuple(jnp.shape(directions))}"
        )
    dynamic = redundancy == "dynamic" or arm.n_links == 2
    return _run(_support_commands, actuation, arm, q, u, qd, inv_mass, dynamic=dynamic)


def _support_commands(arm, actuation, q, u, qd, inv_mass, *, dynamic):
    poly = None if dynamic else force_polytope(arm, actuation, q, qd, inv_mass, redundancy="min-norm")
    return _support_from(actuation, _load_maps(arm, q, qd, inv_mass), poly, u, dynamic)


def _support_from(actuation, maps, poly, u, dynamic):
    """:func:`support_commands` given the maps (and, for the min-norm reading, its polytope)."""
    if dynamic:
        w = la.mv(la.mT(maps.T)[..., None, :, :], u)  # T^T u, (..., D, N)
        proj = la.mv(la.mT(actuation.alignment), w)  # (..., D, M)
        return jnp.where(proj > 0, actuation.upper, actuation.lower)
    score = jnp.einsum("...dj,...kj->...dk", u, poly.vertices)
    score = jnp.where(poly.vertex_mask[..., None, :], score, -jnp.inf)
    best = jnp.argmax(score, -1)  # (..., D)
    verts = jnp.broadcast_to(poly.vertices, best.shape[:-1] + poly.vertices.shape[-2:])
    force = jnp.take_along_axis(verts, best[..., None], -2)  # (..., D, 2)
    tau = la.mv(maps.Q[..., None, :, :], force) + maps.b[..., None, :]
    return torque_commands(actuation, tau)
