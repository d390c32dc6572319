"""Host side (numpy, one posture, for figures): vertices of large slices and triangles for drawing.

- :func:`slice_vertices_host` (any ``N``, ``M``): Z's facets from the SVD null vectors of every
  ``(N - 1)``-subset of generators, pulled back through ``Q``, then
  :func:`halfspace_vertices_host`; seconds for ``N = 7, M = 12``.
- :func:`halfspace_vertices_host` (any bounded H-representation): a cube clipped by each
  half-space in turn, ``O(H V)``.
- :func:`triangles_host`: the facets of a :class:`~._polytope3_common.Polytope3` fanned into
  triangles, counter-clockwise seen from outside.

Imports nothing from jax: these run on numpy float64 arrays.
"""

import itertools

import numpy as np


def _np_slice_halfspaces(Q, b, A, lo, hi):
    """Unit normals and offsets of ``{F : Q F + b in A box(lo, hi)}`` (one posture, numpy float64).

    Facet normals of ``Z`` from the null vectors (SVD) of every ``(N - 1)``-subset of generators.
    Returns ``(normals (H, 3), offsets (H,), empty)``.
    """
    Q, b, A, lo, hi = (np.asarray(x, np.float64) for x in (Q, b, A, lo, hi))
    N, M = A.shape
    G = A * (0.5 * (hi - lo))[None]
    tc = A @ (0.5 * (hi + lo))
    scale = max(np.abs(G).max(), np.finfo(float).tiny)
    normals, offsets = [], []
    empty = False
    for T in itertools.combinations(range(M), N - 1):
        sub = G[:, list(T)] / scale
        _, s, vt = np.linalg.svd(sub.T, full_matrices=True)
        if N - 1 > 0 and (len(s) < N - 1 or s[-1] <= 1e-12 * max(s[0], 1e-300)):
            continue  # dependent subset: no facet
        m = vt[-1]
        h = np.sum(np.abs(m @ G))
        mid = m @ (tc - b)
        row = Q.T @ m
        rn = np.linalg.norm(row)
        if rn <= 1e-12 * np.linalg.norm(Q):
            if abs(mid) > h * (1 + 1e-12) + 1e-300:
                empty = True
            continue
        normals += [row / rn, -row / rn]
        offsets += [(mid + h) / rn, (h - mid) / rn]
    return np.array(normals).reshape(-1, 3), np.array(offsets), empty


def halfspace_vertices_host(normals, offsets, bound):
    """Vertices and faces of the bounded set ``{F : normals @ F <= offsets}`` (numpy, one posture).

    Algorithm: start from the cube ``|F_i| <= bound`` (which must contain the set) as a list of
    faces, each a counter-clockwise loop of points, and clip it by each half-space in turn
    (Sutherland-Hodgman on every face, and the cut closed by a new face): ``O(H V)`` for ``H``
    half-spaces and ``V`` vertices, robust to redundant and repeated half-spaces.

    Args:
      normals: ``(H, 3)``; offsets: ``(H,)`` (``+inf`` rows are ignored); bound: a half-width.

    Returns:
      ``(vertices (V, 3), faces)``: ``faces`` a list of index lists, counter-clockwise seen from
      outside. Empty arrays for an empty set.

    Raises:
      ValueError: a face of the starting cube survives (the set is unbounded or ``bound`` too small).
    """
    normals = np.asarray(normals, np.float64)
    offsets = np.asarray(offsets, np.float64)
    keep = np.isfinite(offsets) & (np.linalg.norm(normals, axis=1) > 0)
    normals, offsets = normals[keep], offsets[keep]
    R = float(bound)
    tol = 1e-10 * R
    cube = np.array(list(itertools.product([-R, R], repeat=3)))
    box = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    box_n = [(-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1)]
    faces = [(np.array(n, float), True, [cube[i] for i in f]) for n, f in zip(box_n, box, strict=True)]
    for n, r in zip(normals, offsets, strict=True):
        pts = np.concatenate([np.array(f[2]) for f in faces])
        if np.all(pts @ n <= r + tol):
            continue
        new_faces, cut = [], []
        for fn, is_box, loop in faces:
            out = []
            for k in range(len(loop)):
                p, q = loop[k], loop[(k + 1) % len(loop)]
                dp, dq = p @ n - r, q @ n - r
                if dp <= tol:
                    out.append(p)
                if (dp < -tol and dq > tol) or (dp > tol and dq < -tol):
                    x = p + (q - p) * (dp / (dp - dq))
                    out.append(x)
                    cut.append(x)
                elif abs(dp) <= tol:
                    cut.append(p)
            if len(out) >= 3:
                new_faces.append((fn, is_box, out))
        faces = new_faces
        if not faces:
            return np.zeros((0, 3)), []
        if len(cut) >= 3:
            cut = np.array(cut)
            c = cut.mean(0)
            e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.6 else [0, 1.0, 0])
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(n, e1)
            ang = np.arctan2((cut - c) @ e2, (cut - c) @ e1)
            loop = list(cut[np.argsort(ang)])
            faces.append((n, False, loop))
    if any(f[1] for f in faces):
        raise ValueError(f"the set is unbounded, or larger than the starting cube |F_i| <= {R:g}; give a larger bound")
    # Merge points within tol into vertices; faces as index loops without repeats.
    allp = np.concatenate([np.array(f[2]) for f in faces])
    verts, index = [], []
    for p in allp:
        for i, v in enumerate(verts):
            if np.max(np.abs(p - v)) <= 1e3 * tol:
                index.append(i)
                break
        else:
            verts.append(p)
            index.append(len(verts) - 1)
    out_faces, pos = [], 0
    for f in faces:
        ids = index[pos : pos + len(f[2])]
        pos += len(f[2])
        loop = [i for k, i in enumerate(ids) if i != ids[k - 1]]
        if len(set(loop)) >= 3:
            out_faces.append(loop)
    return np.array(verts), out_faces


def slice_vertices_host(Q, b, lo, hi, A=None):
    """Vertices and faces of ``{F : Q F + b in A box(lo, hi)}`` for one posture, any ``N, M`` (numpy).

    For the sizes the jitted kernels refuse (``N >= 5``, or many actuators): the facets of ``Z`` from
    the SVD null vectors of all ``(N - 1)``-subsets of generators, pulled back through ``Q``, then
    :func:`halfspace_vertices_host` inside the cube of half-width
    ``(|b - tc| + sum_k |G_k|) / sigma_min(Q)``, which contains the set. For figures: seconds for
    ``N = 7, M = 12`` (924 facet pairs).

    Args:
      Q: ``(N, 3)``; b: ``(N,)``; lo, hi: ``(M,)``; A: ``(N, M)`` (``None``: ``I``). No batch axes.

    Returns:
      ``(vertices (V, 3), faces)``, faces as counter-clockwise index loops (fan them into
      triangles to draw); empty for an empty set.

    Raises:
      ValueError: batch axes, or a singular ``Q`` (the set is unbounded).
    """
    if A is None:
        A = np.eye(np.shape(Q)[0])
    Q, b, A, lo, hi = (np.asarray(x, np.float64) for x in (Q, b, A, lo, hi))
    if Q.ndim != 2 or Q.shape[1] != 3 or A.ndim != 2 or A.shape[0] != Q.shape[0]:
        raise ValueError(f"Q, A: expected one posture, Q (N, 3) and A (N, M), got {Q.shape} and {A.shape}")
    s = np.linalg.svd(Q, compute_uv=False)
    if s[-1] <= 1e-12 * s[0]:
        raise ValueError(
            "Q: the map is singular, so the set is unbounded along its null direction; "
            "use slice_polytope3 for the cross-section"
        )
    normals, offsets, empty = _np_slice_halfspaces(Q, b, A, lo, hi)
    if empty:
        return np.zeros((0, 3)), []
    G = A * (0.5 * (hi - lo))[None]
    tc = A @ (0.5 * (hi + lo))
    bound = 1.01 * (np.linalg.norm(b - tc) + np.sum(np.linalg.norm(G, axis=0))) / s[-1] + 1e-12
    return halfspace_vertices_host(normals, offsets, bound)


def triangles_host(poly, index=()):
    """Triangles for drawing one posture of a :class:`Polytope3`, from its facet structure (numpy).

    For each touching facet (duplicates of one plane once), the vertices on its plane are ordered
    counter-clockwise seen from outside and fanned. An unbounded set gives its cross-section
    polygon (one face), an empty one nothing.

    Args:
      poly: a :class:`Polytope3`.
      index: the posture's batch index (a tuple; ``()`` for an unbatched polytope).

    Returns:
      ``(vertices (V, 3), triangles (T, 3) int)``: the masked vertices and index triples into them.
    """
    at = lambda x: np.asarray(x)[tuple(index)]
    mask = at(poly.vertex_mask)
    v = np.asarray(at(poly.vertices), np.float64)[mask]
    if len(v) < 3 or bool(at(poly.empty)):
        return v, np.zeros((0, 3), int)
    scale = np.max(np.abs(v)) + 1e-300
    tol = 1e-6 * scale if at(poly.vertices).dtype == np.float32 else 1e-9 * scale
    planes = []
    if bool(at(poly.unbounded)):
        lin = at(poly.lineality)
        w, vec = np.linalg.eigh(lin)
        if np.sum(w > 0.5) != 1:
            return v, np.zeros((0, 3), int)
        planes.append(vec[:, -1])
    else:
        n, o, fm = at(poly.normals), at(poly.offsets), at(poly.facet_mask)
        for k in np.flatnonzero(fm):
            if any(np.allclose(n[k], p) and abs(o[k] - q) <= tol for p, q in planes if q is not None):
                continue
            planes.append((n[k], o[k]))
    tris = []
    for pl in planes:
        if isinstance(pl, tuple):
            nk, ok = pl
            on = np.flatnonzero(np.abs(v @ nk - ok) <= tol)
        else:
            nk, on = pl, np.arange(len(v))
        if len(on) < 3:
            continue
        c = v[on].mean(0)
        e1 = np.cross(nk, [1.0, 0, 0] if abs(nk[0]) < 0.6 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nk, e1)
        ang = np.arctan2((v[on] - c) @ e2, (v[on] - c) @ e1)
        loop = on[np.argsort(ang)]
        tris += [(loop[0], loop[i], loop[i + 1]) for i in range(1, len(loop) - 1)]
    return v, np.array(tris, int).reshape(-1, 3)
