"""Numpy-only helpers for the tests: convex hulls, random inputs, MuJoCo models, comparisons."""

import itertools

import numpy as np

# ------------------------------------------------------------------------ hulls


def convex_hull_2d(points, tol=1e-12):
    """Andrew's monotone chain: hull vertices counter-clockwise, collinear points dropped.

    Starts at the lexicographically smallest point.
    """
    pts = np.unique(np.asarray(points, float), axis=0)
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]
    if len(pts) < 3:
        return pts
    scale = np.max(np.abs(pts)) + 1.0

    def turn(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    def chain(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and turn(out[-2], out[-1], p) <= tol * scale**2:
                out.pop()
            out.append(p)
        return out

    lower, upper = chain(pts), chain(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def hull_hrep_2d(hull):
    """``(normals, offsets)``, unit outward normals of a ccw polygon's edges: ``n . x <= b`` inside."""
    nxt = np.roll(hull, -1, axis=0)
    edge = nxt - hull
    normals = np.stack([edge[:, 1], -edge[:, 0]], 1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.sum(normals * hull, 1)


def hull_hrep_3d(points, tol=1e-9):
    """Facets of the hull of 3-D points by brute force over all point triples.

    A triple spans a facet plane iff every point lies on one side of it. Returns
    unique ``(normals, offsets)``, unit outward.
    """
    pts = np.asarray(points, float)
    centroid = pts.mean(0)
    scale = np.max(np.linalg.norm(pts - centroid, axis=1))
    tri = np.array(list(itertools.combinations(range(len(pts)), 3)))
    a, b, c = pts[tri[:, 0]], pts[tri[:, 1]], pts[tri[:, 2]]
    n = np.cross(b - a, c - a)
    norm = np.linalg.norm(n, axis=1)
    keep = norm > 1e-9 * scale**2
    n, a = n[keep] / norm[keep, None], a[keep]
    side = np.einsum("fpi,fi->fp", pts[None, :, :] - a[:, None, :], n)
    below, above = np.all(side <= tol * scale, 1), np.all(side >= -tol * scale, 1)
    n = np.concatenate([n[below], -n[above]])
    a = np.concatenate([a[below], a[above]])
    off = np.sum(n * a, 1)
    # Deduplicate planes.
    key = np.round(np.concatenate([n, off[:, None] / scale], 1), 7)
    _, idx = np.unique(key, axis=0, return_index=True)
    return n[idx], off[idx]


def polygon_contains(normals, offsets, x, tol=0.0):
    """Whether points ``x`` (``(K, d)``) satisfy every ``n . x <= b + tol``."""
    return np.all(np.asarray(x) @ normals.T <= offsets + tol, axis=-1)


def same_cyclic_polygon(a, b, atol):
    """Whether two vertex lists are the same polygon in the same cyclic order."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    for k in range(len(a)):
        if np.allclose(np.roll(a, -k, axis=0), b, rtol=0, atol=atol):
            return True
    return False


def drop_collinear(vertices, atol):
    """Drops repeated vertices and those on the segment between their neighbours (cyclic)."""
    v = dedupe_consecutive(np.asarray(vertices, float), atol)
    keep = []
    for i in range(len(v)):
        a, b, c = v[i - 1], v[i], v[(i + 1) % len(v)]
        if abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) > atol * (1 + np.max(np.abs(v))) ** 2:
            keep.append(b)
    return np.array(keep)


def dedupe_consecutive(vertices, atol):
    """Drops vertices equal to their predecessor (and a last one equal to the first)."""
    out = [vertices[0]]
    for v in vertices[1:]:
        if np.max(np.abs(v - out[-1])) > atol:
            out.append(v)
    if len(out) > 1 and np.max(np.abs(out[-1] - out[0])) <= atol:
        out.pop()
    return np.array(out)


def signed_area(poly):
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


# ---------------------------------------------------------------- random inputs


def random_arm_params(rng, n, gravity=True):
    """Random link lengths, masses, com offsets, inertias and (optionally) in-plane gravity."""
    lengths = rng.uniform(0.3, 1.5, n)
    masses = rng.uniform(0.2, 3.0, n)
    com = lengths * rng.uniform(0.2, 0.8, n)
    inertia = masses * lengths**2 * rng.uniform(0.02, 0.15, n)
    g = rng.normal(size=2) * 5 if gravity else np.zeros(2)
    return dict(lengths=lengths, masses=masses, com=com, inertia=inertia, gravity=g)


def random_regular_posture(rng, n, margin=0.3):
    """Angles whose relative joint angles keep away from 0 and pi (J full rank)."""
    q = rng.uniform(-np.pi, np.pi, n)
    for i in range(1, n):
        q[i] = rng.choice([-1, 1]) * rng.uniform(margin, np.pi - margin)
    return q


def random_alignment(rng, n, m):
    """A random ``(n, m)`` alignment of full rank, well conditioned."""
    while True:
        a = rng.normal(size=(n, m))
        if n == 2 and m >= 3:
            a[:, :2] = np.eye(2) + 0.3 * rng.normal(size=(2, 2))
        s = np.linalg.svd(a, compute_uv=False)
        if s[-1] / s[0] > 0.1:
            return a


def random_limits(rng, m, kind):
    """``(lower, upper)``: ``symmetric``, ``asymmetric`` (both signs) or ``one-sided`` (muscles)."""
    if kind == "symmetric":
        lim = rng.uniform(0.3, 2.0, m)
        return -lim, lim
    if kind == "asymmetric":
        return -rng.uniform(0.1, 2.0, m), rng.uniform(0.1, 2.0, m)
    if kind == "one-sided":
        hi = rng.uniform(0.3, 2.0, m)
        pull = rng.random(m) < 0.5
        return np.where(pull, 0.0, -hi), np.where(pull, hi, 0.0)
    raise ValueError(kind)


# --------------------------------------------------------------------- MuJoCo


def planar_arm_mjcf(lengths, masses, com, inertia, gravity):
    """MJCF of a planar arm: hinges about z, links along x, explicit com inertials, end site."""
    f = lambda x: repr(float(x))  # noqa: E731  (full precision)
    body = f'<site name="end" pos="{f(lengths[-1])} 0 0"/>'
    for i in reversed(range(len(lengths))):
        pos = "0 0 0" if i == 0 else f"{f(lengths[i - 1])} 0 0"
        inertia_i = f(inertia[i])
        body = (
            f'<body name="link{i}" pos="{pos}">'
            f'<joint name="j{i}" type="hinge" axis="0 0 1"/>'
            f'<inertial pos="{f(com[i])} 0 0" mass="{f(masses[i])}" diaginertia="{inertia_i} {inertia_i} {inertia_i}"/>'
            f"{body}</body>"
        )
    return (
        '<mujoco><compiler angle="radian"/>'
        f'<option gravity="{f(gravity[0])} {f(gravity[1])} 0" timestep="0.001"/>'
        f"<worldbody>{body}</worldbody></mujoco>"
    )


# ------------------------------------------------------------------ comparisons


def assert_close(actual, expected, rtol=1e-9, atol=0.0, err_msg=""):
    """``|actual - expected| <= rtol * max|expected| + atol`` elementwise (a scale-aware relative test).

    Infinities must match exactly.
    """
    actual = np.asarray(actual, float)
    expected = np.asarray(expected, float)
    assert actual.shape == expected.shape, f"shape {actual.shape} != {expected.shape} {err_msg}"
    assert not np.any(np.isnan(actual)), f"NaN in result {err_msg}: {actual}"
    inf = np.isinf(expected)
    np.testing.assert_array_equal(actual[inf], expected[inf], err_msg=err_msg)
    fin = ~inf
    if not np.any(fin):
        return
    scale = np.max(np.abs(expected[fin]))
    np.testing.assert_allclose(actual[fin], expected[fin], rtol=0, atol=rtol * scale + atol, err_msg=err_msg)


def central_difference(f, x, h=1e-6):
    """Gradient of scalar ``f`` at ``x`` by central differences."""
    x = np.asarray(x, float)
    g = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        d = np.zeros_like(x)
        d[i] = h
        g[i] = (f(x + d) - f(x - d)) / (2 * h)
    return g


def one_sided_difference(f, x0, h):
    """``f'(x0+)`` by the second-order one-sided difference ``(-3 f(x0) + 4 f(x0 + h) - f(x0 + 2h)) / (2h)``."""
    return (-3 * f(x0) + 4 * f(x0 + h) - f(x0 + 2 * h)) / (2 * h)
