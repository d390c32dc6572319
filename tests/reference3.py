"""An independent numpy float64 reference for the exact 3-D polytopes (imports nothing from jaxime).

Every set is computed by brute force from its definition, by algorithms the library does not use:

- the box polytope ``{F : lo <= Q F + b <= hi}``: every triple of the ``2N`` planes solved with
  ``np.linalg.solve``, kept if it satisfies all constraints, then the convex hull (scipy's qhull);
- the set ``{F : Q F + b in A box(lo, hi)}`` for any ``N``: the slice ``{u in [-1, 1]^M :
  P^T (tc + G u - b) = 0}`` of the actuator cube (``P`` a basis of the left null space of ``Q``),
  whose vertices lie on the cube's ``(N - 3)``-faces: every such face is solved for its free
  coordinates, and the hull of the images ``F = Q^+ (tc + G u - b)`` is taken;
- zonotopes from all ``2^M`` corners;
- supports by linear programming (scipy's HiGHS), facets and inradii from qhull's hull equations.
"""

import itertools

import numpy as np


def hull(points, tol=1e-9):
    """``(vertices (V, 3), normals (F, 3), offsets (F,), volume)`` of the convex hull of 3-D points.

    Points closer than ``tol`` (relative) are merged first; a flat or degenerate point set raises
    ``scipy.spatial.QhullError``.
    """
    from scipy.spatial import ConvexHull

    pts = unique_rows(points, tol)
    h = ConvexHull(pts)
    eq = h.equations
    return pts[h.vertices], eq[:, :3], -eq[:, 3], h.volume


def unique_rows(points, tol=1e-9):
    """The points with near-duplicates (within ``tol`` relative, max-norm) dropped, first kept."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(pts) == 0:
        return pts
    scale = np.max(np.abs(pts)) + 1.0
    close = np.max(np.abs(pts[:, None] - pts[None]), -1) <= tol * scale
    dup = np.any(np.tril(close, -1), 1)
    return pts[~dup]


def box_points(Q, b, lo, hi, tol=1e-10):
    """All feasible intersections of three of the planes ``Q_i . F + b_i = lo_i or hi_i``."""
    Q, b, lo, hi = (np.asarray(x, float) for x in (Q, b, lo, hi))
    A = np.concatenate([Q, -Q])
    r = np.concatenate([hi - b, b - lo])
    pts = []
    for t in itertools.combinations(range(len(A)), 3):
        Mt = A[list(t)]
        if abs(np.linalg.det(Mt)) <= 1e-12 * np.prod(np.linalg.norm(Mt, axis=1)):
            continue
        x = np.linalg.solve(Mt, r[list(t)])
        if np.all(A @ x <= r + tol * (1 + np.abs(r) + np.linalg.norm(A, axis=1) * np.linalg.norm(x))):
            pts.append(x)
    return np.array(pts).reshape(-1, 3)


def generators(A, lo, hi):
    A, lo, hi = (np.asarray(x, float) for x in (A, lo, hi))
    return A * (0.5 * (hi - lo))[None], A @ (0.5 * (hi + lo))


def zonotope_corners(c, G):
    """All ``2^M`` corners ``c + G s``, ``s in {-1, 1}^M``."""
    G = np.asarray(G, float)
    s = np.array(list(itertools.product([-1.0, 1.0], repeat=G.shape[1])))
    return np.asarray(c, float) + s @ G.T


def slice_points(Q, b, lo, hi, A=None):
    """Points of ``{F : Q F + b in A box(lo, hi)}`` that include all its vertices (any N >= 3).

    The cube ``u in [-1, 1]^M`` cut by ``P^T (tc + G u - b) = 0`` (``N - 3`` equations): its
    vertices have at most ``N - 3`` coordinates strictly inside ``(-1, 1)``. Returns the images
    ``F = Q^+ (tc + G u - b)`` of all such solutions.
    """
    Q, b = np.asarray(Q, float), np.asarray(b, float)
    N = Q.shape[0]
    A = np.eye(N) if A is None else np.asarray(A, float)
    G, tc = generators(A, lo, hi)
    M = G.shape[1]
    u_ = np.linalg.svd(Q, full_matrices=True)[0]
    P = u_[:, 3:]  # (N, N - 3) left null space
    k = N - 3
    Qp = np.linalg.pinv(Q)
    out = []
    for free in itertools.combinations(range(M), k):
        fixed = [j for j in range(M) if j not in free]
        Gf = P.T @ G[:, list(free)]  # (k, k)
        if k and abs(np.linalg.det(Gf)) <= 1e-12 * max(1.0, np.abs(Gf).max()) ** k:
            continue
        signs = np.array(list(itertools.product([-1.0, 1.0], repeat=len(fixed))))
        rhs = -(P.T @ (tc - b))[None] - signs @ (P.T @ G[:, fixed]).T  # (S, k)
        uf = np.linalg.solve(Gf, rhs.T).T if k else np.zeros((len(signs), 0))
        ok = np.all(np.abs(uf) <= 1 + 1e-10, 1)
        u = np.zeros((len(signs), M))
        u[:, fixed] = signs
        u[:, list(free)] = uf
        x = tc[None] + u[ok] @ G.T
        out.append((x - b[None]) @ Qp.T)
    return np.concatenate(out).reshape(-1, 3) if out else np.zeros((0, 3))


def lp_support(Q, b, lo, hi, directions, A=None):
    """``max d . F  s.t.  Q F + b = A u, lo <= u <= hi`` by linear programming; ``-inf`` if
    infeasible, ``inf`` if unbounded."""
    from scipy.optimize import linprog

    Q, b = np.asarray(Q, float), np.asarray(b, float)
    N = Q.shape[0]
    A = np.eye(N) if A is None else np.asarray(A, float)
    M = A.shape[1]
    out = []
    for d in np.atleast_2d(directions):
        res = linprog(
            np.concatenate([-np.asarray(d, float), np.zeros(M)]),
            A_eq=np.concatenate([-Q, A], 1),
            b_eq=b,
            bounds=[(None, None)] * 3 + list(zip(lo, hi, strict=False)),
            method="highs",
            options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
        )
        out.append(-res.fun if res.status == 0 else (-np.inf if res.status == 2 else np.inf))
    return np.array(out)


def inradius(normals, offsets, p):
    """``max(0, min_k (offsets_k - normals_k . p))`` for an H-representation."""
    return max(0.0, float(np.min(np.asarray(offsets) - np.asarray(normals) @ np.asarray(p))))
