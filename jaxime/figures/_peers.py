"""pycapacity's view of the same arms (the ``peers`` extra): its ellipsoids and polytopes, and how far ours are.

Its ellipsoids and polytopes are computed from the same ``J``, ``A``, bounds and bias torque.
"""

import numpy as np

from ._mujoco import polygon


def have_pycapacity():
    """Whether pycapacity is installed."""
    try:
        import pycapacity  # noqa: F401
    except ImportError:
        return False
    return True


def polygon_deviation(ours, theirs, directions=3600):
    """``max_u |h_ours(u) - h_theirs(u)| / max_u |h_ours(u)|`` over unit directions ``u``.

    ``h`` is the support function ``max_v u . v`` of a vertex set, so repeated,
    collinear or differently ordered vertices do not count as differences.
    """
    t = np.linspace(0, 2 * np.pi, directions, endpoint=False)
    u = np.stack([np.cos(t), np.sin(t)], 1)
    h1 = np.max(np.asarray(ours, float) @ u.T, 0)
    h2 = np.max(np.asarray(theirs, float) @ u.T, 0)
    return float(np.max(np.abs(h1 - h2)) / np.max(np.abs(h1)))


def pycapacity_robot(jac, torque_lower, torque_upper, torque_bias=None):
    """pycapacity's force ellipsoid radii (ascending), and for a planar task its polygon vertices ``(K, 2)``.

    Its polygon is ``{f : J^T f = tau - torque_bias, lower <= tau <= upper}``.
    """
    from pycapacity import robot

    radii = np.sort(np.asarray(robot.force_ellipsoid(jac, torque_upper).radii, float))
    poly = None
    if jac.shape[0] == 2:
        p = robot.force_polytope(jac, torque_upper, torque_lower, torque_bias)
        poly = np.asarray(p.vertices, float).T
    return radii, poly


def pycapacity_human(jac, moment, lower, upper, torque_bias=None, tol=1e-6):
    """pycapacity's musculoskeletal force ellipsoid radii (ascending) and polygon vertices.

    The ellipsoid is fed ``N = A L`` and unit bounds (its ``||F|| <= 1`` then
    matches the min-norm weighting, before the compensation factor). Its polygon
    is ``{f : J^T f = A F - torque_bias, lower <= F <= upper}``: pycapacity 2.1.9
    documents ``+ torque_bias`` but subtracts it (checked against the corners).
    """
    from pycapacity import human

    half = (np.asarray(upper) - np.asarray(lower)) / 2
    radii = np.sort(np.asarray(human.force_ellipsoid(jac, moment * half[None, :], np.ones_like(half)).radii, float))
    poly = None
    if jac.shape[0] == 2:
        p = human.force_polytope(jac, moment, lower, upper, tol, torque_bias=torque_bias)
        poly = np.asarray(p.vertices, float).T
    return radii, poly


def human_peer(J, A, lo, hi, h):
    """:func:`pycapacity_human` of one posture (muscles: ``A`` their moment arms)."""
    return pycapacity_human(J, A, lo, hi, torque_bias=h)


def robot_peer(J, A, lo, hi, h):
    """:func:`pycapacity_robot` of one posture; joint motors: ``A`` is diagonal (gear), the torque box ``A [lo, hi]``."""
    d = np.diag(A)
    tl, tu = np.minimum(d * lo, d * hi), np.maximum(d * lo, d * hi)
    return pycapacity_robot(J, tl, tu, torque_bias=h)


def _bounded(radii):
    """Which of the ascending ``radii`` are bounded: finite and within ``1 / sqrt(eps)`` of the smallest."""
    radii = np.asarray(radii, float)
    return np.isfinite(radii) & (radii <= radii[0] / np.sqrt(np.finfo(float).eps))


def peer_check(peer_fn, dyn, act, ime, poly, picks):
    """pycapacity's ellipse radii and polygons at postures ``picks`` against ours.

    Our radii are ``1 / sigma``; theirs lack ``1 / c_omp``, and pycapacity's ellipsoid ignores
    the bias torque, so it is compared with ours before the shrink by ``sqrt(1 - holding)``
    (a redundant arm's share spent holding itself). Postures whose ellipse is empty have no
    such radii and are left out of that comparison; at a singular posture the radius along the
    singular direction is left out (it is infinite, or set by round-off, in both).

    Returns:
      ``(ellipse deviations, polygon deviations, {posture: their vertices})``.
    """
    ell, pol, verts = [], [], {}
    for k in picks:
        J, A = np.asarray(dyn.jacobian[k]), np.asarray(act.alignment[k])
        lo, hi, h = np.asarray(act.lower[k]), np.asarray(act.upper[k]), np.asarray(dyn.bias[k])
        radii, pv = peer_fn(J, A, lo, hi, h)
        if not bool(ime.empty[k]):
            root = np.sqrt(1 - float(ime.holding[k]))
            with np.errstate(divide="ignore"):
                ours = np.sort(1 / (np.asarray(ime.sigma[k], float) * root)) * float(ime.c_omp[k])
            fin, theirs_fin = _bounded(ours), _bounded(radii)
            # At a singular posture both say the ellipse is unbounded along one axis (as inf, or as a
            # round-off-sized singular value): compare the bounded axes.
            ell.append(
                float(np.max(np.abs(radii[fin] - ours[fin]) / ours[fin])) if np.array_equal(fin, theirs_fin) else np.inf
            )
        if pv is not None and poly is not None:
            verts[k] = pv
            pol.append(polygon_deviation(polygon(poly, k), pv))
    return ell, pol, verts
