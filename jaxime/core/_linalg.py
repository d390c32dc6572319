"""Small-matrix linear algebra written as fused elementwise arithmetic.

Batched LAPACK calls on 2x2 or 3x3 matrices are thousands of times slower on a
GPU than the closed forms below, and ``jnp.matmul`` on tiny dimensions lowers to
batched GEMM calls that XLA does not fuse. Everything here takes arrays whose
last one or two axes are the (small) matrix axes and broadcasts over the rest.
"""

import functools
import itertools

import jax.numpy as jnp
import numpy as np


def mm(a, b):
    """Matrix product ``a @ b`` over the last two axes, as unrolled multiply-adds.

    A Python-unrolled sum keeps the product elementwise, so XLA fuses it with its
    neighbours; a reduction over a tiny axis becomes a kernel of its own.
    """
    out = a[..., :, 0:1] * b[..., 0:1, :]
    for k in range(1, a.shape[-1]):
        out = out + a[..., :, k : k + 1] * b[..., k : k + 1, :]
    return out


def mv(a, x):
    """Matrix-vector product ``a @ x`` over the last axes, unrolled like :func:`mm`."""
    out = a[..., 0] * x[..., None, 0]
    for k in range(1, a.shape[-1]):
        out = out + a[..., k] * x[..., None, k]
    return out


def sum_last(x):
    """``x.sum(-1)`` over a small last axis, unrolled."""
    out = x[..., 0]
    for k in range(1, x.shape[-1]):
        out = out + x[..., k]
    return out


def reduce_small(op, x, axes=(-1,), large=None):
    """``x`` reduced by the elementwise binary ``op`` over small trailing ``axes`` (``(-1,)``,
    ``(-1, -2)``, or ``()`` for none), as an unrolled chain like :func:`sum_last`.

    A reduction over a tiny axis is a kernel of its own on a GPU; a chain of elementwise ``op``
    fuses. Over more than 16 entries it is ``large(x, -1)`` (``jnp.max``, ``jnp.any``, ...).
    """
    if not axes:
        return x
    if len(axes) == 2:
        x = x.reshape(x.shape[:-2] + (x.shape[-2] * x.shape[-1],))
    if x.shape[-1] > 16 and large is not None:
        return large(x, -1)
    return functools.reduce(op, (x[..., k] for k in range(x.shape[-1])))


def max_abs(x, axes=(-1,)):
    """``max |x|`` over small trailing ``axes`` (``(-1,)`` or ``(-1, -2)``), unrolled."""
    return reduce_small(jnp.maximum, jnp.abs(x), axes, jnp.max)


def scale_of(x, axes=(-1,)):
    """``max |x|`` over small trailing ``axes``, 1 where every entry vanishes: a unit to divide by."""
    s = max_abs(x, axes)
    return jnp.where(s > 0, s, 1)


def any_nan(x, axes=(-1,)):
    """``(...)`` bool: a NaN among the small trailing ``axes`` of ``x``, unrolled."""
    return reduce_small(jnp.logical_or, jnp.isnan(x), axes, jnp.any)


def mT(a):
    """Transpose of the last two axes."""
    return jnp.swapaxes(a, -1, -2)


def quad(a, s):
    """``a @ s @ a.T`` (the congruence that maps a shape matrix)."""
    return mm(mm(a, s), mT(a))


def det2(a):
    return a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]


def adj2(a):
    """Adjugate of a 2x2 matrix: ``adj(a) @ a = det(a) I``."""
    return jnp.stack(
        [
            jnp.stack([a[..., 1, 1], -a[..., 0, 1]], -1),
            jnp.stack([-a[..., 1, 0], a[..., 0, 0]], -1),
        ],
        -2,
    )


def det3(a):
    return (
        a[..., 0, 0] * (a[..., 1, 1] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 1])
        - a[..., 0, 1] * (a[..., 1, 0] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 0])
        + a[..., 0, 2] * (a[..., 1, 0] * a[..., 2, 1] - a[..., 1, 1] * a[..., 2, 0])
    )


def adj3(a):
    """Adjugate of a 3x3 matrix (transposed cofactors)."""

    def c(i, j):
        r = [k for k in range(3) if k != i]
        s = [k for k in range(3) if k != j]
        minor = a[..., r[0], s[0]] * a[..., r[1], s[1]] - a[..., r[0], s[1]] * a[..., r[1], s[0]]
        return minor if (i + j) % 2 == 0 else -minor

    return jnp.stack([jnp.stack([c(j, i) for j in range(3)], -1) for i in range(3)], -2)


def det(a):
    n = a.shape[-1]
    if n == 1:
        return a[..., 0, 0]
    if n == 2:
        return det2(a)
    if n == 3:
        return det3(a)
    return jnp.linalg.det(a)


def adj(a):
    """Adjugate, closed form up to 3x3 (``det(a) inv(a)`` beyond)."""
    n = a.shape[-1]
    if n == 1:
        return jnp.ones_like(a)
    if n == 2:
        return adj2(a)
    if n == 3:
        return adj3(a)
    return jnp.linalg.det(a)[..., None, None] * jnp.linalg.inv(a)


def inv(a):
    """Inverse of a small nonsingular matrix (closed form up to 3x3).

    Computed for ``a`` over its largest entry, so that its determinant neither
    overflows nor underflows whatever the units.
    """
    n = a.shape[-1]
    s = scale_of(a, (-1, -2))[..., None, None]
    a = a / s
    if n <= 3:
        return adj(a) / det(a)[..., None, None] / s
    return jnp.linalg.inv(a) / s


def safe_sqrt(x):
    """``sqrt(max(x, 0))`` whose gradient is 0, not inf or NaN, at 0 (NaN stays NaN)."""
    zero = x <= 0
    return jnp.where(zero, 0, jnp.sqrt(jnp.where(zero, 1, x)))


def safe_norm(x):
    """Euclidean norm over the last axis, with a zero (sub)gradient at the origin."""
    return safe_sqrt(sum_last(x * x))


def eigh2(s):
    """Eigenvalues ``(largest, smallest)`` of symmetric 2x2 matrices, closed form.

    The smallest comes from ``det / largest``, which is free of the cancellation
    in ``(tr - disc) / 2``; callers pass the determinant separately when they
    know a more accurate product form of it.
    """
    a, b, d = s[..., 0, 0], 0.5 * (s[..., 0, 1] + s[..., 1, 0]), s[..., 1, 1]
    disc = safe_sqrt((a - d) ** 2 + 4 * b * b)
    return 0.5 * (a + d + disc)


def eigvalsh_desc(s, det_s=None):
    """Eigenvalues of symmetric PSD matrices ``(..., m, m)``, descending, clipped at 0."""
    m = s.shape[-1]
    if m == 1:
        return s[..., 0, :]
    if m == 2:
        big = eigh2(s)
        det_s = det2(s) if det_s is None else det_s
        small = jnp.where(big == 0, 0, jnp.maximum(det_s, 0) / jnp.where(big == 0, 1, big))
        return jnp.stack([big, small], -1)
    sym = 0.5 * (s + mT(s))
    lam = jnp.maximum(jnp.linalg.eigvalsh(sym)[..., ::-1], 0)
    if det_s is None:
        return lam
    # A determinant known to be 0 (a singular posture) makes the smallest eigenvalue exactly 0,
    # not the round-off eigvalsh leaves there.
    return jnp.concatenate([lam[..., :-1], jnp.where(det_s == 0, 0, lam[..., -1:][..., 0])[..., None]], -1)


def safe_div(num, den, zero_den=jnp.inf):
    """``num / den`` where ``den != 0``; ``sign(num) * zero_den`` (0 for num == 0) where it is."""
    ok = den != 0
    q = num / jnp.where(ok, den, 1)
    return jnp.where(ok, q, jnp.where(num == 0, 0, jnp.sign(num) * zero_den))


def _pairs(n):
    return [(i, j) for i in range(n) for j in range(i + 1, n)]


def row_minors2(q):
    """The ``2x2`` minors of an ``(..., N, 2)`` matrix over row pairs ``i < j``, ``(..., N(N-1)/2)``."""
    n = q.shape[-2]
    return jnp.stack([q[..., i, 0] * q[..., j, 1] - q[..., j, 0] * q[..., i, 1] for i, j in _pairs(n)], -1)


def row_minors3(q):
    """The ``3x3`` minors of an ``(..., N, 3)`` matrix over row triples ``i < j < k``, ``(..., C(N, 3))``."""
    n = q.shape[-2]
    trip = [(i, j, k) for i in range(n) for j in range(i + 1, n) for k in range(j + 1, n)]
    return jnp.stack([det3(q[..., list(t), :]) for t in trip], -1)


@functools.cache
def _minor_tables(n, k):
    """Per column ``j < k``: the row subsets of size ``j + 1`` and, for each member, the index of the
    subset without it in the previous level; and the final level's index of each ``n - 1``-subset."""
    levels, prev = [], {(): 0}
    for j in range(k):
        subsets = list(itertools.combinations(range(n), j + 1))
        rows = np.array(subsets, np.int32).reshape(len(subsets), j + 1)
        drop = np.array([[prev[r[:t] + r[t + 1 :]] for t in range(j + 1)] for r in subsets], np.int32)
        levels.append((rows, drop.reshape(len(subsets), j + 1)))
        prev = {r: i for i, r in enumerate(subsets)}
    last = np.array([prev[tuple(r for r in range(n) if r != i)] for i in range(n)], np.int32)
    return levels, last


def maximal_minors(a):
    """``n_i = (-1)^i det(a without row i)`` for ``a (..., N, N - 1)``, ``(..., N)``: the generalised cross product.

    By Laplace expansion over growing column prefixes (the minors of the first ``j`` columns over
    every ``j``-subset of rows, one gather and one reduction per column), ``sum_j j C(N, j)``
    multiply-adds (441 for ``N = 7``): a polynomial in the entries, so its gradient is exact
    everywhere. ``jnp.linalg.det``'s is not at singular matrices (its LU-based rule gives 0 for
    the cofactor of a minor with a zero row and a zero column, as a diagonal generator matrix's
    minors are), which is where the facet normals of a box live.
    """
    n, k = a.shape[-2:]
    levels, last = _minor_tables(n, k)
    minors = jnp.ones(a.shape[:-2] + (1,), a.dtype)
    for j, (rows, drop) in enumerate(levels):
        sign = np.array([(-1) ** (t + j) for t in range(j + 1)], np.int8).astype(a.dtype)
        minors = jnp.sum(sign * a[..., rows, j] * minors[..., drop], -1)
    return minors[..., last] * np.array([(-1) ** i for i in range(n)], np.int8).astype(a.dtype)


def compound2(a):
    """Second compound matrix of ``(..., N, N)``: its ``2x2`` minors over row and column pairs."""
    p = _pairs(a.shape[-1])
    return jnp.stack(
        [jnp.stack([a[..., i, k] * a[..., j, l] - a[..., i, l] * a[..., j, k] for k, l in p], -1) for i, j in p], -2
    )


def det_congruence2(q, e):
    """``det(q^T e q)`` for ``q`` of shape ``(..., N, 2)``, by Cauchy-Binet.

    ``sum_{I,J} det(q_I) det(e_IJ) det(q_J)`` over row pairs: free of the
    cancellation in ``g11 g22 - g12^2`` when ``q`` is nearly rank one.
    """
    m = row_minors2(q)
    return sum_last(m * mv(compound2(e), m))


def _cholesky_lists(a):
    """Lower Cholesky factor of ``(..., N, N)`` as nested lists of ``(...)`` arrays (``None`` above the diagonal)."""
    n = a.shape[-1]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = a[..., j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = jnp.sqrt(s)
        for i in range(j + 1, n):
            t = a[..., i, j]
            for k in range(j):
                t = t - L[i][k] * L[j][k]
            L[i][j] = t / L[j][j]
    return L


def solve_spd(a, b):
    """``a^-1 b`` for symmetric positive definite ``a (..., N, N)`` and ``b (..., N, K)``.

    Closed-form inverse up to 3x3, an unrolled Cholesky factorisation up to 8x8
    (elementwise, so XLA fuses it), LAPACK beyond.
    """
    n = a.shape[-1]
    if n <= 3:
        return mm(inv(a), b)
    s = scale_of(a, (-1, -2))[..., None, None]
    a, b = a / s, b / s
    if n > 8:
        return jnp.linalg.solve(a, b)
    L = _cholesky_lists(a)
    cols = []
    for c in range(b.shape[-1]):
        y = []
        for i in range(n):
            t = b[..., i, c]
            for k in range(i):
                t = t - L[i][k] * y[k]
            y.append(t / L[i][i])
        x = [None] * n
        for i in reversed(range(n)):
            t = y[i]
            for k in range(i + 1, n):
                t = t - L[k][i] * x[k]
            x[i] = t / L[i][i]
        cols.append(jnp.stack(x, -1))
    return jnp.stack(cols, -1)


def weighted_least_squares_many(x, zs, e, tol):
    """``min_c (x c - z)^T e (x c - z)`` for each ``z`` of ``zs``, by modified Gram-Schmidt in the ``e`` inner product.

    The factorisation of ``x`` is shared by the right-hand sides (one program, not one per ``z``).

    Accurate to ``eps`` times the condition of ``x``'s columns (not its square,
    as the normal equations are), and rank-revealing: a column whose part
    orthogonal to the earlier ones has an ``e``-norm below ``tol`` times its own
    counts as dependent and gets coefficient 0.

    Args:
      x: ``(..., N, m)`` columns; z: ``(..., N)``; e: ``(..., N, N)`` symmetric
        positive definite; tol: relative cut-off for dependent columns.

    Returns:
      A list of ``(c (..., m), r2 (...))``, one per ``z``: a minimiser and the minimum, ``r2 >= 0``.
    """
    m = x.shape[-1]
    # Columns and right-hand side in units of their largest entries: no square over- or underflows.
    col_scale = jnp.stack([scale_of(x[..., :, k]) for k in range(m)], -1)
    x = x / col_scale[..., None, :]
    dot = lambda u, v: sum_last(u * mv(e, v))
    qs, r = [], [[None] * m for _ in range(m)]
    for k in range(m):
        v = x[..., :, k]
        n0 = safe_sqrt(dot(v, v))
        coef = [jnp.zeros_like(n0) for _ in range(k)]
        for _ in range(2):  # twice is enough (Giraud et al.)
            for j in range(k):
                p = dot(qs[j], v)
                coef[j] = coef[j] + p
                v = v - p[..., None] * qs[j]
        n = safe_sqrt(dot(v, v))
        dep = n <= tol * n0
        qs.append(jnp.where(dep[..., None], 0, v / jnp.where(dep, 1, n)[..., None]))
        for j in range(k):
            r[j][k] = coef[j]
        r[k][k] = jnp.where(dep, 0, n)
    out = []
    for z in zs:
        z_scale = scale_of(z)
        t = z / z_scale[..., None]
        proj = [jnp.zeros_like(t[..., 0]) for _ in range(m)]
        for _ in range(2):
            for j in range(m):
                p = dot(qs[j], t)
                proj[j] = proj[j] + p
                t = t - p[..., None] * qs[j]
        r2 = jnp.maximum(dot(t, t), 0)
        c = [None] * m
        for k in reversed(range(m)):
            s_k = proj[k]
            for j in range(k + 1, m):
                s_k = s_k - r[k][j] * c[j]
            c[k] = safe_div(s_k, r[k][k], 0)
        out.append((jnp.stack(c, -1) * (z_scale[..., None] / col_scale), r2 * z_scale**2))
    return out


def weighted_least_squares(x, z, e, tol):
    """:func:`weighted_least_squares_many` for one right-hand side ``z``: ``(c (..., m), r2 (...))``."""
    return weighted_least_squares_many(x, (z,), e, tol)[0]


def orthonormal_columns(x, tol):
    """An orthonormal basis of the column space of ``x (..., N, m)`` by modified Gram-Schmidt, ``(..., N, m)``.

    A column whose part orthogonal to the earlier ones is below ``tol`` times its
    own norm is dependent and becomes zero, so the result spans the same space.
    """
    qs = []
    for k in range(x.shape[-1]):
        v = x[..., :, k]
        n0 = safe_norm(v)
        for _ in range(2):
            for q in qs:
                v = v - sum_last(q * v)[..., None] * q
        n = safe_norm(v)
        dep = n <= tol * n0
        qs.append(jnp.where(dep[..., None], 0, v / jnp.where(dep, 1, n)[..., None]))
    return jnp.stack(qs, -1)


def null_pinv3(w):
    """``(w^+, P, z)`` for symmetric PSD ``w (..., 3, 3)`` of rank 2: pseudo-inverse, null projector, unit null vector.

    For such ``w``, ``adj(w) = lambda_1 lambda_2 z z^T``, so ``P = adj(w) / tr adj(w)`` and
    ``w^+ = (w + P)^-1 - P``: closed form, finite at every ``w`` (where ``w`` is of full rank it is
    not the pseudo-inverse, and ``z`` is the column of ``adj(w)`` of largest diagonal, normalised).
    """
    a = adj(w)
    tr = jnp.trace(a, axis1=-2, axis2=-1)
    p = a / jnp.where(tr > 0, tr, 1)[..., None, None]
    col = jnp.argmax(jnp.diagonal(p, axis1=-2, axis2=-1), -1)
    z = jnp.take_along_axis(p, col[..., None, None], -1)[..., 0]
    n = safe_norm(z)
    z = z / jnp.where(n > 0, n, 1)[..., None]
    return inv(w + p) - p, p, z


def plane_basis3(z):
    """``(..., 3, 2)``: orthonormal columns spanning the plane normal to the unit ``z (..., 3)``.

    Built from the cross product with the coordinate axis least aligned with ``z`` (a zero ``z``
    gives zero columns).
    """
    ax = jnp.argmin(jnp.abs(z), -1)
    e = (jnp.arange(3) == ax[..., None]).astype(z.dtype)
    e1 = jnp.cross(z, e)
    n = safe_norm(e1)
    e1 = e1 / jnp.where(n > 0, n, 1)[..., None]
    return jnp.stack([e1, jnp.cross(z, e1)], -1)
