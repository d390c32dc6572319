"""How far an ellipse or a polytope reaches along a direction."""

import jax.numpy as jnp

from . import _linalg as la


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
    var = jnp.where(ok, var_a, var_b)
    center = la.sum_last(jnp.where(d == 0, 0, ime.center * d))
    return jnp.where(ime.empty, -jnp.inf, center + la.safe_sqrt(var))


def polytope_support(poly, direction):
    """The polytope's support along unit ``direction``: ``max_k vertex_k . d``, ``(...)``.

    A vertex at infinity (an unbounded set) counts as ``inf``; an empty set gives ``-inf``.

    Args:
      poly: a :class:`~jaxime.Polytope`.
      direction: ``(..., m)`` unit vectors, broadcasting with the batch.
    """
    v = poly.vertices
    fin = jnp.all(jnp.isfinite(v), -1)
    vd = la.sum_last(jnp.where(fin[..., None], v, 0) * direction[..., None, :])
    vd = jnp.where(fin, vd, jnp.inf)
    return jnp.max(jnp.where(poly.vertex_mask, vd, -jnp.inf), -1)

