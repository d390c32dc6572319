"""The exact force (acceleration) set at each posture, as the measures return it: :class:`Polytope`."""

import jax.numpy as jnp

from ._pytree import pytree_dataclass


@pytree_dataclass
class Polytope:
    """The exact set of task forces (accelerations) at each posture; leading axes ``...`` are the batch.

    The set is ``{x : normals @ x <= offsets}`` [N or m/s^2], in the plane (``m = 2``) or in
    space (``m = 3``).

    Attributes:
      vertices: ``(..., K, m)``. In the plane, counter-clockwise, and slots past ``count``
        repeat the first vertex, so the array always draws a closed polygon. In space,
        unordered (draw them with ``jaxime.core._polytope3.triangles_host``, or a hull); slots
        past ``count`` repeat the first vertex (zeros when there is none). An unbounded set
        (``unbounded``) has the vertices of its cross-section through the origin, perpendicular
        to the direction(s) along which it is unbounded; in the plane they are not finite.
      vertex_mask: ``(..., K)`` bool, the slots that hold a vertex (the first ``count``).
      count: ``(...)`` int32, the number of vertices.
      normals: ``(..., H, m)``, unit outward facet normals (zero for a facet that
        does not exist at this posture).
      offsets: ``(..., H)``, ``inf`` for a facet that does not exist. In space a facet may
        exist and not touch the set (a redundant half-space); the set is still exactly
        ``{x : normals @ x <= offsets}``.
      center: ``(..., m)``, the extended IME's centre (the image of the torque
        zonotope's centre).
      bias: ``(..., m)``, the force (acceleration) at zero joint torque, as
        :attr:`~jaxime.ExtendedIME.bias`.
      inradius: ``(...)``, the distance from ``center`` to the nearest facet (0 if
        outside or empty): the force guaranteed in every direction about the
        centre, which the ellipse's ``w_m`` approximates from below.
      zero_margin: ``(...)``, the distance from zero force (acceleration) to the
        boundary, 0 where zero lies outside: what the arm can push in every
        direction starting from rest (under gravity, while holding itself up).
      empty: ``(...)`` bool, no actuator command holds the posture (min-norm reading).
      unbounded: ``(...)`` bool, a singular posture at the held end point: the set is
        a strip (a prism in space), unbounded along the singular direction.
    """

    vertices: jnp.ndarray
    vertex_mask: jnp.ndarray
    count: jnp.ndarray
    normals: jnp.ndarray
    offsets: jnp.ndarray
    center: jnp.ndarray
    bias: jnp.ndarray
    inradius: jnp.ndarray
    zero_margin: jnp.ndarray
    empty: jnp.ndarray
    unbounded: jnp.ndarray


def polytope_result(verts, count, normals, offsets, center, bias, inradius, empty, unbounded):
    """A :class:`Polytope`: the mask from ``count``, ``inradius`` and ``zero_margin`` 0 where empty."""
    inradius = jnp.where(empty, 0, jnp.maximum(inradius, 0))
    zero_margin = jnp.where(empty, 0, jnp.maximum(jnp.min(offsets, -1), 0))
    count = count.astype(jnp.int32)
    mask = jnp.arange(verts.shape[-2], dtype=jnp.int32) < count[..., None]
    return Polytope(verts, mask, count, normals, offsets, center, bias, inradius, zero_margin, empty, unbounded)
