"""How far an ellipse or a polytope reaches along a direction."""

import jax
import jax.numpy as jnp

from . import _linalg as la
from ._polygon import _top_direction


def ellipse_support(ime, direction):
    """The extended IME's support along unit ``direction``: ``d . center + sqrt(d^T S d)``, ``(...)``.

    ``S`` is the ellipse's ``shape_matrix``. Where the ellipse is unbounded (the
    held end point at a singular posture) the support is ``inf``, except exactly
    across the unbounded axis, where it is that of the strip. Where it is empty,
    ``-inf``.

    Args:
      ime: an :class:`~jaxime.ExtendedIME`.
      direction: ``(..., m)`` unit vectors, broadcasting with the batch.

    Returns:
      ``(...)`` [N or m/s^2].
    """
    d = direction
    ok = jnp.all(jnp.isfinite(ime.shape_matrix), (-1, -2))
    shape = jnp.where(ok[..., None, None], ime.shape_matrix, 0)
    var_a = la.sum_last(d * la.mv(shape, d))
    # Unbounded ellipse: shape = adj(matrix) / det(matrix) with det = 0, matrix finite.
    eye = jnp.eye(d.shape[-1], dtype=d.dtype)
    g = jnp.where(ok[..., None, None], eye, ime.matrix)
    num = la.sum_last(d * la.mv(la.adj(g), d))
    den = la.det(g)
    gd = la.sum_last(d * la.mv(g, d))
    strip = la.safe_div(jnp.ones_like(gd), gd)
    var_b = jnp.where(den > 0, num / jnp.where(den > 0, den, 1), jnp.where(num > 0, jnp.inf, strip))
    if d.shape[-1] == 2:
        # A planar ellipse unbounded along one axis is a strip: finite exactly across it. det and
        # adj(matrix) are both round-off there, so decide by the direction itself.
        e, _ = _top_direction(g)
        across = jnp.abs(d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]) <= 64 * jnp.finfo(d.dtype).eps
        var_b = jnp.where(across, strip, jnp.inf)
    var = jnp.where(ok, var_a, var_b)
    center = la.sum_last(jnp.where(d == 0, 0, ime.center * d))
    return jnp.where(ime.empty, -jnp.inf, center + la.safe_sqrt(var))


def polytope_support(poly, direction):
    """The polytope's support along unit ``direction``: ``max_k vertex_k . d``, ``(...)``.

    A vertex at infinity (an unbounded set in the plane) counts as ``inf``. In space an
    unbounded set (``poly.unbounded``, a prism) holds the vertices of its cross-section: the
    support is ``inf`` along a direction with a component orthogonal to every facet normal,
    and exact otherwise. An empty set gives ``-inf``.

    Args:
      poly: a :class:`~jaxime.Polytope`.
      direction: ``(..., m)`` unit vectors, broadcasting with the batch.

    Raises:
      ValueError: ``poly`` has no vertex slots (a spatial slice with ``N >= 5`` joints and a
        general alignment): its vertices come from the host.
    """
    v = poly.vertices
    if v.shape[-2] == 0:
        raise ValueError(
            "poly: the support needs vertices, and this polytope has none inside jit (m = 3, N >= 5, a general "
            "alignment); use jaxime.core._polytope3.slice_vertices_host for its vertices"
        )
    fin = jnp.all(jnp.isfinite(v), -1)
    vd = la.sum_last(jnp.where(fin[..., None], v, 0) * direction[..., None, :])
    vd = jnp.where(fin, vd, jnp.inf)
    best = jnp.max(jnp.where(poly.vertex_mask, vd, -jnp.inf), -1)
    if v.shape[-1] == 3:
        best = jnp.where(poly.unbounded & _off_the_facets(poly.normals, poly.offsets, direction), jnp.inf, best)
    return best


def _off_the_facets(normals, offsets, direction):
    """``(...)`` bool: ``direction`` has a component orthogonal to every existing facet normal.

    The null space of ``sum_k n_k n_k^T`` over the existing facets is the set's lineality space;
    only a boolean leaves here, so nothing is differentiated through ``eigh``.
    """
    live = jnp.isfinite(offsets)[..., None]
    n = jnp.where(live, normals, 0)
    gram = jnp.einsum("...ki,...kj->...ij", n, n)
    w, vec = jnp.linalg.eigh(jax.lax.stop_gradient(gram))
    eps = jnp.finfo(gram.dtype).eps
    null = w <= 64 * eps * jnp.maximum(w[..., -1:], eps)
    comp = jnp.einsum("...ij,...i->...j", vec, jax.lax.stop_gradient(direction))
    along = jnp.sqrt(la.sum_last(jnp.where(null, comp * comp, 0)))
    return along > 64 * eps * la.safe_norm(jax.lax.stop_gradient(direction))
