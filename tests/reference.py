"""An independent numpy float64 reference for jaxime, written from shared/MATH.md.

Nothing here imports jaxime. Every formula is derived from its definition and,
where possible, computed by a different algorithm from the library's:

- arm dynamics by the recursive Newton-Euler algorithm (M column by column,
  C + G at zero acceleration), not by centre-of-mass Jacobians;
- pseudo-inverses by ``np.linalg.pinv`` and singular values by ``np.linalg.svd``;
- the compensation factor from the facets of the convex hull of all ``2^M``
  zonotope corners (a brute-force hull, not the generator subsets), and by a
  bisection on the containment of sampled ellipse points;
- the exact force polytope as the hull of the mapped corners.

Conventions (MATH.md): ``tau = M qdd + C + G + J^T F_e`` with
``F_e = Mp (xdd - gravity)``, ``xdd = J qdd + Jd qd`` and the minimum-norm joint
acceleration ``qdd = J^+ (xdd - Jd qd)``. Eliminating ``qdd`` and ``xdd``:

    tau = Q F_e - b,  Q = J^T + inv_mass M J^+,  b = M J^+ (Jd qd - gravity) - C - G,

so ``tau = Q (F_e - F_bias)`` with ``F_bias = Q^+ b``. In acceleration space
``tau = R xdd - b_a`` with ``R = mass J^T + M J^+`` and
``b_a = M J^+ Jd qd + mass J^T gravity - C - G``.

That form is exact for square arms only. For redundant arms (MATH.md, "Corrected:
redundant arms") the section "redundant arms" at the end keeps the whole bias torque, in
MATH.md's sign, ``tau = Q F_e + b``: the polytope ``{F : Q F + b in Z}`` by exact vertex
enumeration (and half-planes, and linear programming), the ellipse as the slice of the
torque ellipse, and the dynamic reading by solving the arm + load equations per command.
"""

import dataclasses
import itertools

import helpers
import numpy as np

# --------------------------------------------------------------------------- arm


@dataclasses.dataclass
class Arm:
    """A planar arm: link lengths, masses, centre-of-mass offsets, inertias about the com."""

    lengths: np.ndarray
    masses: np.ndarray
    com: np.ndarray
    inertia: np.ndarray
    gravity: np.ndarray

    @property
    def n(self):
        return len(self.lengths)


def absolute_angles(q):
    return np.cumsum(np.asarray(q, float))


def e(phi):
    return np.array([np.cos(phi), np.sin(phi)])


def perp(v):
    """Rotation by +90 degrees: ``z x v`` in the plane."""
    return np.array([-v[1], v[0]])


def cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def joint_points(arm, q):
    """Base, joints and end point, ``(N + 1, 2)``."""
    phi = absolute_angles(q)
    pts = [np.zeros(2)]
    for i in range(arm.n):
        pts.append(pts[-1] + arm.lengths[i] * e(phi[i]))
    return np.array(pts)


def fk(arm, q):
    return joint_points(arm, q)[-1]


def jacobian(arm, q):
    """``J[:, j] = z x (x_end - p_j)``: joint j turns everything beyond it."""
    pts = joint_points(arm, q)
    return np.stack([perp(pts[-1] - pts[j]) for j in range(arm.n)], 1)


def jdot_qd(arm, q, qd):
    """``Jd qd``: end-point acceleration at ``qdd = 0``, ``-sum_k w_k^2 l_k e_k``."""
    phi = absolute_angles(q)
    w = np.cumsum(np.asarray(qd, float))
    return -sum(arm.lengths[k] * w[k] ** 2 * e(phi[k]) for k in range(arm.n))


def rnea(arm, q, qd, qdd, gravity):
    """Joint torques ``M qdd + C + G`` by recursive Newton-Euler (planar, z-axis joints).

    Gravity enters as an upward base acceleration ``-gravity``.
    """
    n = arm.n
    phi = absolute_angles(q)
    w = np.cumsum(np.asarray(qd, float))
    al = np.cumsum(np.asarray(qdd, float))
    pts = joint_points(arm, q)
    a_joint = -np.asarray(gravity, float)  # linear acceleration of joint i's location
    a_com, rel_com = [], []
    for i in range(n):
        r = arm.com[i] * e(phi[i])
        l = arm.lengths[i] * e(phi[i])
        a_com.append(a_joint + al[i] * perp(r) - w[i] ** 2 * r)
        rel_com.append(r)
        a_joint = a_joint + al[i] * perp(l) - w[i] ** 2 * l
    tau = np.zeros(n)
    f_next, n_next = np.zeros(2), 0.0
    for i in reversed(range(n)):
        f_i = arm.masses[i] * a_com[i] + f_next
        # Moment balance about joint i.
        n_i = arm.inertia[i] * al[i] + cross2(rel_com[i], arm.masses[i] * a_com[i]) + n_next
        n_i = n_i + cross2(pts[i + 1] - pts[i], f_next)
        tau[i] = n_i
        f_next, n_next = f_i, n_i
    return tau


def mass_matrix(arm, q):
    n = arm.n
    z = np.zeros(n)
    return np.stack([rnea(arm, q, z, np.eye(n)[j], np.zeros(2)) for j in range(n)], 1)


def gravity_torque(arm, q):
    z = np.zeros(arm.n)
    return rnea(arm, q, z, z, arm.gravity)


def coriolis(arm, q, qd):
    z = np.zeros(arm.n)
    return rnea(arm, q, qd, z, np.zeros(2))


def mass_matrix_energy(arm, q):
    """``M`` from the kinetic energy ``sum 1/2 (m |v_c|^2 + I w^2)`` (a second, algebraic check)."""
    n = arm.n
    phi = absolute_angles(q)
    pts = joint_points(arm, q)
    M = np.zeros((n, n))
    for i in range(n):
        c = pts[i] + arm.com[i] * e(phi[i])
        jc = np.zeros((2, n))
        for j in range(i + 1):
            jc[:, j] = perp(c - pts[j])
        jw = np.array([1.0 if j <= i else 0.0 for j in range(n)])
        M += arm.masses[i] * jc.T @ jc + arm.inertia[i] * np.outer(jw, jw)
    return M


@dataclasses.dataclass
class Dyn:
    J: np.ndarray
    jdqd: np.ndarray
    M: np.ndarray
    h: np.ndarray  # C + G
    gravity: np.ndarray


def dynamics(arm, q, qd=None):
    qd = np.zeros(arm.n) if qd is None else np.asarray(qd, float)
    h = rnea(arm, q, qd, np.zeros(arm.n), arm.gravity)
    return Dyn(jacobian(arm, q), jdot_qd(arm, q, qd), mass_matrix(arm, q), h, np.asarray(arm.gravity, float))


# --------------------------------------------------------------------- actuation


def half_range(lo, hi):
    return (np.asarray(hi, float) - np.asarray(lo, float)) / 2


def p_matrix(A, lo, hi, weighting="min-norm"):
    """``P``: joint torque -> normalised actuator command. ``(A L)^+`` or the paper's ``L^-1 A^+``."""
    L = np.diag(half_range(lo, hi))
    if weighting == "min-norm":
        return np.linalg.pinv(A @ L)
    if weighting == "paper":
        return np.linalg.inv(L) @ np.linalg.pinv(A)
    raise ValueError(weighting)


def torque_center(A, lo, hi):
    return A @ ((np.asarray(lo, float) + np.asarray(hi, float)) / 2)


def corners(A, lo, hi):
    """All ``2^M`` points ``A tau_act`` with ``tau_act`` at a corner of the box."""
    m = A.shape[1]
    pts = [A @ np.where(np.array(s) > 0, hi, lo) for s in itertools.product([0, 1], repeat=m)]
    return np.array(pts)


def zonotope_hrep(A, lo, hi):
    """``(normals, offsets)`` of the zonotope ``A box(lo, hi)``: unit outward normals, ``n . tau <= b``.

    From the convex hull of all corners (monotone chain for N = 2, brute-force
    facet search for N = 3, qhull for N >= 4).
    """
    pts = corners(A, lo, hi)
    if A.shape[0] == 2:
        return helpers.hull_hrep_2d(helpers.convex_hull_2d(pts))
    if A.shape[0] == 3:
        return helpers.hull_hrep_3d(pts)
    return zonotope_hrep_qhull(A, lo, hi)


def c_omp_hull(A, lo, hi, weighting="min-norm"):
    """Smallest ``c`` with ``{tau : c^2 |P (tau - tc)|^2 <= 1}`` inside the zonotope.

    The ellipse ``tc + K^(1/2) u / c`` (``K = (P^T P)^-1``) lies in the
    half-space ``n . tau <= b`` iff ``n . tc + sqrt(n^T K n) / c <= b``.
    """
    P = p_matrix(A, lo, hi, weighting)
    K = np.linalg.inv(P.T @ P)
    tc = torque_center(A, lo, hi)
    normals, offsets = zonotope_hrep(A, lo, hi)
    support = np.sqrt(np.einsum("fi,ij,fj->f", normals, K, normals))
    return float(np.max(support / (offsets - normals @ tc)))


def ellipse_boundary_2d(K, center, c, n_points):
    """Points ``center + K^(1/2) u / c`` on the boundary, ``u`` on the unit circle."""
    w, V = np.linalg.eigh(K)
    root = V @ np.diag(np.sqrt(w)) @ V.T
    t = np.linspace(0, 2 * np.pi, n_points, endpoint=False)
    u = np.stack([np.cos(t), np.sin(t)], 1)
    return center + (u @ root.T) / c


def c_omp_bisection(A, lo, hi, weighting="min-norm", n_points=20000, iters=60):
    """``c_omp`` by bisection on whether sampled ellipse boundary points lie in the hull (N = 2).

    Sampling makes it a lower bound, accurate to about ``(2 pi / n_points)^2``.
    """
    P = p_matrix(A, lo, hi, weighting)
    K = np.linalg.inv(P.T @ P)
    tc = torque_center(A, lo, hi)
    normals, offsets = zonotope_hrep(A, lo, hi)

    def inside(c):
        pts = ellipse_boundary_2d(K, tc, c, n_points)
        return np.all(pts @ normals.T <= offsets + 1e-15)

    lo_c, hi_c = 1e-6, 1e6
    for _ in range(iters * 2):
        mid = np.sqrt(lo_c * hi_c)
        if inside(mid):
            hi_c = mid
        else:
            lo_c = mid
        if hi_c / lo_c - 1 < 1e-13:
            break
    return hi_c


def c_omp_support_sampling(A, lo, hi, weighting="min-norm", n_dirs=200000):
    """``max_n h_ellipse(n) / h_Z(n)`` over sampled unit directions (N = 2; a lower bound)."""
    P = p_matrix(A, lo, hi, weighting)
    K = np.linalg.inv(P.T @ P)
    L = half_range(lo, hi)
    G = A * L[None, :]
    t = np.linspace(0, 2 * np.pi, n_dirs, endpoint=False)
    n = np.stack([np.cos(t), np.sin(t)], 1)
    h_e = np.sqrt(np.einsum("fi,ij,fj->f", n, K, n))
    h_z = np.sum(np.abs(n @ G), 1)
    return float(np.max(h_e / h_z))


def _paper_e(lims, weighting):
    A = np.array([[1.0, 0, 1], [0, 1, 1]])
    lims = np.asarray(lims, float)
    E = p_matrix(A, -lims, lims, weighting)
    E = E.T @ E
    # (24) labels the matrix [[e11, e21], [e12, e22]].
    return E[0, 0], E[0, 1], E[1, 0], E[1, 1]


def c_omp_paper_2x3(lims, weighting="min-norm"):
    """The paper's eqs. (20)-(23) for ``A = [[1, 0, 1], [0, 1, 1]]``, exactly as printed.

    Returns ``(c_A, c_B, c_C, max)``.
    """
    t1, t2, t3 = lims
    e11, e21, e12, e22 = _paper_e(lims, weighting)
    d = 4 * e11 * e22 - (e21 + e12) ** 2
    ca = 1 / (t2 + t3) * np.sqrt(4 * e11 / d)
    cb = 1 / (t1 + t3) * np.sqrt(4 * e22 / d)
    cc = 4 * (e11 + e12 + e21 + e22) / ((t1 + t2) ** 2 * d)
    return ca, cb, cc, max(ca, cb, cc)


def c_omp_paper_2x3_derived(lims, weighting="min-norm"):
    """The same three touching conditions derived here from the support function.

    The hexagon's edge pairs have normals ``(0, 1)``, ``(1, 0)`` and ``(1, -1)``
    with offsets ``t2 + t3``, ``t1 + t3`` and ``t1 + t2``; the ellipse
    ``{tau : c^2 tau^T E0 tau <= 1}`` has support ``sqrt(n^T E0^-1 n) / c``, and
    ``E0^-1 = [[e22, -e12], [-e12, e11]] / det``. So
    ``c_C = sqrt((e11 + e12 + e21 + e22) / det) / (t1 + t2)``: (23) as printed is
    ``c_C^2`` (its square root is missing).
    """
    t1, t2, t3 = lims
    e11, e21, e12, e22 = _paper_e(lims, weighting)
    det = e11 * e22 - e12 * e21
    ca = np.sqrt(e11 / det) / (t2 + t3)
    cb = np.sqrt(e22 / det) / (t1 + t3)
    cc = np.sqrt((e11 + e12 + e21 + e22) / det) / (t1 + t2)
    return ca, cb, cc, max(ca, cb, cc)


# --------------------------------------------------------------------------- IME


def q_matrix(dyn, inv_mass):
    return dyn.J.T + inv_mass * dyn.M @ np.linalg.pinv(dyn.J)


def f_bias(dyn, inv_mass):
    """``Q^+ b``; at ``inv_mass = 0`` the end point is held (``xdd = 0``), not falling at gravity."""
    Jp = np.linalg.pinv(dyn.J)
    xdd = dyn.gravity if inv_mass > 0 else np.zeros_like(dyn.gravity)
    b = dyn.M @ Jp @ (dyn.jdqd - xdd) - dyn.h
    return np.linalg.pinv(q_matrix(dyn, inv_mass)) @ b


def r_matrix(dyn, mass):
    return mass * dyn.J.T + dyn.M @ np.linalg.pinv(dyn.J)


def xdd_bias(dyn, mass):
    Jp = np.linalg.pinv(dyn.J)
    b = dyn.M @ Jp @ dyn.jdqd + mass * dyn.J.T @ dyn.gravity - dyn.h
    return np.linalg.pinv(r_matrix(dyn, mass)) @ b


@dataclasses.dataclass
class IME:
    matrix: np.ndarray
    center: np.ndarray
    bias: np.ndarray
    c_omp: float
    sigma: np.ndarray
    w_v: float
    w_m: float
    w_r: float


def _ime_from(Q, bias, A, lo, hi, weighting, c):
    P = p_matrix(A, lo, hi, weighting)
    E = c**2 * P.T @ P
    sigma = np.linalg.svd(c * P @ Q, compute_uv=False)
    # The ellipse's centre: the force whose torque is nearest (in the E metric) to the
    # torque zonotope's centre; Q^-1 tc for a square Q, a weighted least-squares fit otherwise.
    tc = torque_center(A, lo, hi)
    center = bias + np.linalg.lstsq(np.linalg.cholesky(E).T @ Q, np.linalg.cholesky(E).T @ tc, rcond=None)[0]
    w_v, w_m, w_r = float(np.prod(1 / sigma)), float(1 / sigma[0]), float(sigma[-1] / sigma[0])
    return IME(Q.T @ E @ Q, center, bias, c, sigma, w_v, w_m, w_r)


def ime(dyn, A, lo, hi, inv_mass, weighting="min-norm", c=None):
    """Force-space extended IME: ``(F - center)^T Q^T E Q (F - center) <= 1``."""
    c = c_omp(A, lo, hi, weighting) if c is None else c
    Q = q_matrix(dyn, inv_mass)
    return _ime_from(Q, f_bias(dyn, inv_mass), A, lo, hi, weighting, c)


def ime_acceleration(dyn, A, lo, hi, mass, weighting="min-norm", c=None):
    """Acceleration-space extended IME with ``R = mass J^T + M J^+``."""
    c = c_omp(A, lo, hi, weighting) if c is None else c
    R = r_matrix(dyn, mass)
    return _ime_from(R, xdd_bias(dyn, mass), A, lo, hi, weighting, c)


def c_omp(A, lo, hi, weighting="min-norm"):
    return c_omp_hull(np.asarray(A, float), np.asarray(lo, float), np.asarray(hi, float), weighting)


# ---------------------------------------------------------------------- polytope


def square_center(dyn, A, lo, hi, inv_mass):
    """The ellipse's (and polygon's) centre for a square ``Q``: the image ``F_bias + Q^-1 tc`` of the
    torque zonotope's centre; ``F_bias`` itself for symmetric bounds."""
    return f_bias(dyn, inv_mass) + np.linalg.solve(q_matrix(dyn, inv_mass), torque_center(A, lo, hi))


def force_polytope(dyn, A, lo, hi, inv_mass):
    """Exact polytope ``F_bias + Q^-1 Z`` (square Q), by brute force over the corners.

    Returns ``(vertices ccw, normals, offsets, inradius)``; the inradius is the
    distance from the centre (:func:`square_center`, the image of the zonotope's
    centre) to the nearest edge line. The centre of a zonogon is inside it, so the
    inradius is positive; for symmetric bounds the centre is ``F_bias``.
    """
    Q = q_matrix(dyn, inv_mass)
    fb = f_bias(dyn, inv_mass)
    pts = corners(A, lo, hi) @ np.linalg.inv(Q).T + fb
    hull = helpers.convex_hull_2d(pts)
    normals, offsets = helpers.hull_hrep_2d(hull)
    center = square_center(dyn, A, lo, hi, inv_mass)
    inradius = max(0.0, float(np.min(offsets - normals @ center)))
    return hull, normals, offsets, inradius


def force_polytope_slice(dyn, A, lo, hi, inv_mass):
    """``{F : Q F + b in Z}`` for any N, with the whole bias torque ``b`` (MATH.md, corrected).

    Brute force: Z's facets from the hull of its corners, each pulled back to a
    half-plane in F (``n . (Q F + b) <= o``), the polygon as the hull of every pairwise
    intersection that satisfies all of them. For a square Q this is
    ``F_bias + Q^-1 Z``. (Before the redundant-arm correction this used
    ``Q (F - Q^+ b')``, which drops the part of ``b`` outside the range of ``Q``.)

    Returns ``(vertices ccw, normals, offsets, inradius)``; the inradius is the
    distance from the min-norm ellipse's centre ``F0`` (:func:`slice_ellipse`, the
    library's ``Polytope.center``) to the nearest edge, 0 if outside or empty.
    For a square Q, ``F0 = Q^-1 (tc - b)``, which is ``F_bias`` for symmetric bounds.
    """
    Q = q_matrix(dyn, inv_mass)
    b = bias_torque(dyn, inv_mass)
    zn, zo = zonotope_hrep(A, lo, hi)
    u = zn @ Q  # rows (Q^T n)^T
    size = np.linalg.norm(u, axis=1)
    keep = size > 1e-12 * np.max(size)
    u, off = u[keep] / size[keep, None], (zo[keep] - zn[keep] @ b) / size[keep]
    pts = []
    for i, j in itertools.combinations(range(len(u)), 2):
        m = np.array([u[i], u[j]])
        if abs(np.linalg.det(m)) > 1e-10:
            pts.append(np.linalg.solve(m, [off[i], off[j]]))
    pts = np.array(pts).reshape(-1, 2)
    scale = np.max(np.abs(pts)) if len(pts) else 1.0
    pts = pts[np.all(pts @ u.T <= off + 1e-9 * scale, axis=1)]
    if len(pts) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), 0.0
    hull = helpers.convex_hull_2d(pts, tol=1e-10)
    normals, offsets = helpers.hull_hrep_2d(hull)
    f0 = slice_ellipse(Q, b, A, lo, hi).center
    inradius = max(0.0, float(np.min(offsets - normals @ f0)))
    return hull, normals, offsets, inradius


# ================================================================ redundant arms
#
# MATH.md, "Corrected: redundant arms" and "Two readings of a redundant arm". The
# sign convention here is MATH.md's (``tau = Q F_e + b``), the opposite of the
# ``b`` of the older functions above (``tau = Q F_e - b``). Everything below is
# built from a definition, by an algorithm the library does not use:
#
# - the bias torque ``b`` from the Newton-Euler torques of the minimum-norm motion,
#   checked against the closed form (``min_norm_torque``);
# - the min-norm polytope ``{F : Q F + b in Z}`` by vertex enumeration of the lifted
#   polytope ``{(F, u) : A u = Q F + b, lo <= u <= hi}`` (and, for ``A = I``, from the
#   2N half-planes ``lo <= Q F + b <= hi``; and by linear programming);
# - the min-norm ellipse as a least-squares slice of the torque ellipse;
# - the dynamic reading by solving the coupled arm + load equations for each command.


def bias_torque(dyn, inv_mass):
    """``b`` of ``tau = Q F_e + b``: ``M J^+ (gravity - Jd qd) + C + G``, or ``C + G - M J^+ Jd qd`` held.

    ``inv_mass = 0`` is the held end point (``xdd = 0``); any ``inv_mass > 0`` a
    load of mass ``1 / inv_mass`` whose weight is part of ``F_e``.
    """
    Jp = np.linalg.pinv(dyn.J)
    xdd0 = dyn.gravity if inv_mass > 0 else np.zeros_like(dyn.gravity)
    return dyn.h + dyn.M @ Jp @ (xdd0 - dyn.jdqd)


def bias_torque_acceleration(dyn, mass):
    """``b`` of ``tau = R xdd + b``: ``C + G - M J^+ Jd qd - mass J^T gravity``."""
    return dyn.h - dyn.M @ np.linalg.pinv(dyn.J) @ dyn.jdqd - mass * dyn.J.T @ dyn.gravity


def min_norm_torque(arm, q, qd, force, inv_mass):
    """The joint torque that applies ``force`` to the load with the minimum-norm joint acceleration.

    Straight from the equations of motion, by Newton-Euler: the load's
    acceleration ``xdd = inv_mass F + gravity`` (held: ``xdd = 0``),
    ``qdd = J^+ (xdd - Jd qd)``, ``tau = rnea(q, qd, qdd) + J^T F``. It must equal
    ``Q F + b`` (a check of ``q_matrix`` and ``bias_torque``).
    """
    qd = np.zeros(arm.n) if qd is None else np.asarray(qd, float)
    J = jacobian(arm, q)
    xdd = inv_mass * np.asarray(force) + arm.gravity if inv_mass > 0 else np.zeros(2)
    qdd = np.linalg.pinv(J) @ (xdd - jdot_qd(arm, q, qd))
    return rnea(arm, q, qd, qdd, arm.gravity) + J.T @ force


def min_norm_torque_acceleration(arm, q, qd, xdd, mass):
    """The torque for end-point acceleration ``xdd`` carrying a load ``mass``, min-norm ``qdd``."""
    qd = np.zeros(arm.n) if qd is None else np.asarray(qd, float)
    J = jacobian(arm, q)
    qdd = np.linalg.pinv(J) @ (np.asarray(xdd) - jdot_qd(arm, q, qd))
    return rnea(arm, q, qd, qdd, arm.gravity) + mass * J.T @ (np.asarray(xdd) - arm.gravity)


# ------------------------------------------------------------ the dynamic reading


def dynamic_response(dyn, tau, inv_mass):
    """``(qdd, F_e)`` of the arm and its load under commands ``tau`` (``(K, N)`` or ``(N,)``).

    One linear solve of the coupled equations ``M qdd + C + G = tau - J^T F_e``,
    ``xdd = J qdd + Jd qd`` and ``inv_mass F_e = xdd - gravity`` (held end point:
    ``xdd = 0``)::

        [[M, J^T], [J, -inv_mass I]] [qdd; F_e] = [tau - C - G; gravity [finite] - Jd qd]

    Not the library's ``Phi`` formula: no ``Lambda``, no push-through identity.
    """
    tau = np.atleast_2d(np.asarray(tau, float))
    n, m = dyn.M.shape[0], dyn.J.shape[0]
    kkt = np.block([[dyn.M, dyn.J.T], [dyn.J, -inv_mass * np.eye(m)]])
    g = dyn.gravity if inv_mass > 0 else np.zeros(m)
    rhs = np.concatenate([tau - dyn.h, np.broadcast_to(g - dyn.jdqd, (len(tau), m))], 1)
    sol = np.linalg.solve(kkt, rhs.T).T
    return sol[:, :n], sol[:, n:]


def dynamic_response_acceleration(dyn, tau, mass):
    """``xdd`` of the end point carrying a load ``mass`` under commands ``tau``, ``(K, m)``.

    ``M qdd + C + G = tau - mass J^T (xdd - gravity)`` and ``xdd - J qdd = Jd qd``,
    solved together; at ``mass = 0`` Yoshikawa's ``J M^-1 (tau - C - G) + Jd qd``.
    """
    tau = np.atleast_2d(np.asarray(tau, float))
    n, m = dyn.M.shape[0], dyn.J.shape[0]
    kkt = np.block([[dyn.M, mass * dyn.J.T], [-dyn.J, np.eye(m)]])
    rhs = np.concatenate([tau - dyn.h + mass * dyn.J.T @ dyn.gravity, np.broadcast_to(dyn.jdqd, (len(tau), m))], 1)
    return np.linalg.solve(kkt, rhs.T).T[:, n:]


def _affine(response, n):
    """``(T, t0)`` with ``response(tau) = T tau + t0``, from the zero and the unit commands."""
    out = response(np.vstack([np.zeros(n), np.eye(n)]))
    return (out[1:] - out[0]).T, out[0]


def dynamic_affine(dyn, inv_mass):
    """``(T, t0)``: the dynamic reading's load force ``F_e = T tau + t0`` (``Phi`` and ``phi0 - Phi h``)."""
    return _affine(lambda t: dynamic_response(dyn, t, inv_mass)[1], dyn.M.shape[0])


def dynamic_affine_acceleration(dyn, mass):
    """``(T, t0)``: the dynamic reading's end-point acceleration ``xdd = T tau + t0``."""
    return _affine(lambda t: dynamic_response_acceleration(dyn, t, mass), dyn.M.shape[0])


# ------------------------------------------------------------------ polygons


@dataclasses.dataclass
class Polygon:
    """A convex polygon: ccw ``vertices`` ``(K, 2)`` and unit outward edges ``normals . x <= offsets``.

    ``empty``: the set has no point (then ``vertices`` is ``(0, 2)``).
    """

    vertices: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    empty: bool

    @property
    def area(self):
        return 0.0 if len(self.vertices) < 3 else float(helpers.signed_area(self.vertices))

    @property
    def scale(self):
        return float(np.max(np.abs(self.vertices))) if len(self.vertices) else 1.0

    def support(self, d):
        """``max_v d . v`` for directions ``d`` ``(D, 2)``; ``-inf`` if empty."""
        d = np.atleast_2d(d)
        if self.empty:
            return np.full(len(d), -np.inf)
        return np.max(d @ self.vertices.T, 1)

    def margin(self, x):
        """Signed distance from ``x`` to the boundary, positive inside (``-inf`` if empty)."""
        if self.empty or len(self.vertices) < 3:
            return -np.inf
        return float(np.min(self.offsets - self.normals @ np.asarray(x)))


def polygon_from_points(points, tol=1e-10):
    """The convex hull of ``points`` as a :class:`Polygon` (empty for no points)."""
    pts = np.asarray(points, float).reshape(-1, 2)
    if len(pts) == 0:
        return Polygon(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), True)
    hull = helpers.convex_hull_2d(pts, tol=tol)
    if len(hull) < 3:
        return Polygon(hull, np.zeros((0, 2)), np.zeros(0), False)
    normals, offsets = helpers.hull_hrep_2d(hull)
    return Polygon(hull, normals, offsets, False)


def slice_polygon(Qm, b, A, lo, hi):
    """``{x : Qm x + b in A box(lo, hi)}`` (``Qm`` ``(N, 2)``, ``A`` ``(N, M)``) by exact vertex enumeration.

    The set is the projection onto ``x`` of the lifted polytope
    ``{(x, u) : A u - Qm x = b, lo <= u <= hi}`` of dimension ``2 + M - N``. Each of its
    vertices has ``k = M - N + 2`` coordinates of ``u`` at a bound; fixing every
    choice of ``k`` bounds leaves a square ``N x N`` system for ``x`` and the other
    ``u``. The hull of the feasible solutions is the polygon (every vertex of a
    projection is the image of a vertex).
    """
    Qm, b, A = np.asarray(Qm, float), np.asarray(b, float), np.asarray(A, float)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n, m_act = A.shape
    k = m_act - n + 2
    tol = 1e-10 * max(1.0, float(np.max(hi - lo)))
    pts = []
    for fixed in itertools.combinations(range(m_act), k):
        free = [i for i in range(m_act) if i not in fixed]
        lhs = np.concatenate([-Qm, A[:, free]], 1)
        if np.linalg.cond(lhs) > 1e12:
            continue
        lhs_inv = np.linalg.inv(lhs)
        for side in itertools.product([0, 1], repeat=k):
            u_fixed = np.where(np.array(side) > 0, hi[list(fixed)], lo[list(fixed)])
            sol = lhs_inv @ (b - A[:, list(fixed)] @ u_fixed)
            u_free = sol[2:]
            if np.all(u_free >= lo[free] - tol) and np.all(u_free <= hi[free] + tol):
                pts.append(sol[:2])
    return polygon_from_points(pts)


def box_slice_polygon(Qm, b, lo, hi):
    """``{x : lo <= Qm x + b <= hi}`` (``A = I``) from its 2N half-planes, by brute force.

    Every pair of half-plane boundaries meets in a candidate point; the polygon is
    the hull of the candidates that satisfy all 2N inequalities.
    """
    Qm, b = np.asarray(Qm, float), np.asarray(b, float)
    normals = np.concatenate([Qm, -Qm])
    offsets = np.concatenate([np.asarray(hi) - b, b - np.asarray(lo)])
    tol = 1e-10 * max(1.0, float(np.max(np.abs(offsets))))
    pts = []
    for i, j in itertools.combinations(range(len(normals)), 2):
        mat = normals[[i, j]]
        if abs(np.linalg.det(mat)) <= 1e-12 * np.linalg.norm(mat[0]) * np.linalg.norm(mat[1]):
            continue
        x = np.linalg.solve(mat, offsets[[i, j]])
        if np.all(normals @ x <= offsets + tol * (1 + np.linalg.norm(normals, axis=1) * np.linalg.norm(x))):
            pts.append(x)
    return polygon_from_points(pts)


_LP_OPTIONS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def _lp(cost, Qm, b, A, lo, hi):
    from scipy.optimize import linprog

    m = Qm.shape[1]
    a_eq = np.concatenate([-Qm, A], 1)  # A u - Qm x = b
    bounds = [(None, None)] * m + list(zip(lo, hi, strict=False))
    return linprog(
        np.concatenate([cost, np.zeros(A.shape[1])]),
        A_eq=a_eq,
        b_eq=b,
        bounds=bounds,
        method="highs",
        options=_LP_OPTIONS,
    )


def lp_feasible(Qm, b, A, lo, hi):
    """Whether some command ``u`` in the box gives ``A u = Qm x + b`` for some ``x`` (an LP)."""
    Qm = np.asarray(Qm, float)
    res = _lp(np.zeros(Qm.shape[1]), Qm, np.asarray(b, float), np.asarray(A, float), lo, hi)
    return res.status == 0


def lp_support(Qm, b, A, lo, hi, directions):
    """``h(d) = max d . x  s.t.  A u = Qm x + b, lo <= u <= hi`` by linear programming (variables ``(x, u)``).

    Returns ``(D,)`` supports (``-inf`` where the set is empty) and the maximisers ``(D, 2)``.
    """
    Qm, b, A = np.asarray(Qm, float), np.asarray(b, float), np.asarray(A, float)
    h, arg = [], []
    for d in np.atleast_2d(directions):
        res = _lp(-np.asarray(d, float), Qm, b, A, lo, hi)
        if res.status == 2:  # infeasible
            h.append(-np.inf)
            arg.append(np.full(Qm.shape[1], np.nan))
            continue
        assert res.status == 0, res.message
        h.append(-res.fun)
        arg.append(res.x[: Qm.shape[1]])
    return np.array(h), np.array(arg)


def unit_directions(n):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False) + 0.1234
    return np.stack([np.cos(t), np.sin(t)], 1)


# ------------------------------------------------------------------ ellipses


def zonotope_hrep_qhull(A, lo, hi):
    """Facets of ``A box(lo, hi)`` in any dimension, from qhull's hull of all ``2^M`` corners."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(corners(A, lo, hi))
    return hull.equations[:, :-1], -hull.equations[:, -1]


def torque_ellipse_weight(A, lo, hi, weighting="min-norm", c=None):
    """``(E, tc, c)``: the torque ellipse ``(tau - tc)^T E (tau - tc) <= 1``, ``E = c^2 P^T P``."""
    c = c_omp(A, lo, hi, weighting) if c is None else c
    P = p_matrix(np.asarray(A, float), lo, hi, weighting)
    return c**2 * P.T @ P, torque_center(np.asarray(A, float), lo, hi), c


@dataclasses.dataclass
class Ellipse:
    """``{x : (x - center)^T matrix (x - center) <= 1}``; ``shape_matrix = matrix^-1``.

    ``holding``: ``r^2`` (0 in the dynamic reading); ``empty``: ``r^2 >= 1`` (then
    ``matrix`` and ``shape_matrix`` are NaN and the indices 0). The indices are those
    of ``matrix``: ``sigma = sqrt(eig(matrix))`` descending, ``w_v = prod 1/sigma``,
    ``w_m = 1/sigma_1``, ``w_r = sigma_m/sigma_1``.
    """

    matrix: np.ndarray
    shape_matrix: np.ndarray
    center: np.ndarray
    holding: float
    empty: bool
    c_omp: float
    sigma: np.ndarray
    w_v: float
    w_m: float
    w_r: float

    def support(self, d):
        d = np.atleast_2d(d)
        return d @ self.center + np.sqrt(np.einsum("di,ij,dj->d", d, self.shape_matrix, d))

    def boundary(self, n_points):
        w, v = np.linalg.eigh(self.shape_matrix)
        t = np.linspace(0, 2 * np.pi, n_points, endpoint=False)
        u = np.stack([np.cos(t), np.sin(t)], 1)
        return self.center + u @ (v @ np.diag(np.sqrt(w)) @ v.T).T


def _ellipse(shape_matrix, center, holding, empty, c):
    m = len(center)
    if empty:
        nan = np.full((m, m), np.nan)
        return Ellipse(nan, nan, center, holding, True, c, np.full(m, np.nan), 0.0, 0.0, 0.0)
    semi = np.sqrt(np.linalg.eigvalsh(shape_matrix))  # ascending semi-axes
    sigma = 1 / semi
    return Ellipse(
        np.linalg.inv(shape_matrix),
        shape_matrix,
        center,
        holding,
        False,
        c,
        sigma,
        float(np.prod(semi)),
        float(semi[0]),
        float(semi[0] / semi[-1]),
    )


def slice_ellipse(Qm, b, A, lo, hi, weighting="min-norm", c=None):
    """The exact slice of the torque ellipse by ``tau = Qm x + b``.

    By least squares, not the closed form: with ``E = W^T W``, the centre
    ``x0 = argmin |W (Qm x + b - tc)|`` and ``r^2 = |W (Qm x0 + b - tc)|^2``; then
    ``(x - x0)^T Qm^T E Qm (x - x0) <= 1 - r^2`` (Pythagoras in the E metric, since
    ``W (Qm x0 + b - tc)`` is orthogonal to the range of ``W Qm``).
    """
    E, tc, c = torque_ellipse_weight(A, lo, hi, weighting, c)
    W = np.linalg.cholesky(E).T
    d = np.asarray(b, float) - tc
    x0 = np.linalg.lstsq(W @ Qm, -W @ d, rcond=None)[0]
    r2 = float(np.sum((W @ (Qm @ x0 + d)) ** 2))
    K = Qm.T @ E @ Qm
    empty = r2 >= 1
    if not empty and np.linalg.matrix_rank(W @ Qm) == Qm.shape[1]:
        # The indices from the singular values of W Qm: accurate to eps relative where the
        # eigenvalues of K (or of its inverse) lose eps / s_min^2 near a singular posture.
        sv = np.linalg.svd(W @ Qm, compute_uv=False)  # descending
        sigma = sv / np.sqrt(1 - r2)
        semi = 1 / sigma  # ascending
        shape = np.linalg.inv(K) * (1 - r2)
        return Ellipse(
            K / (1 - r2),
            shape,
            x0,
            r2,
            False,
            c,
            sigma,
            float(np.prod(semi)),
            float(semi[0]),
            float(semi[0] / semi[-1]),
        )
    if not empty and np.linalg.matrix_rank(W @ Qm) < Qm.shape[1]:
        # A rank-deficient Qm (a singular held posture): a strip, unbounded along Qm's null space.
        lam, vec = np.linalg.eigh(K)
        semi = np.sqrt((1 - r2) / lam[-1])
        inf = np.full((len(x0),) * 2, np.inf)
        m = len(x0)
        return Ellipse(
            K / (1 - r2),
            inf,
            x0,
            r2,
            False,
            c,
            np.array([np.sqrt(lam[-1] / (1 - r2))] + [0.0] * (m - 1)),
            np.inf,
            semi,
            0.0,
        )
    return _ellipse(None if empty else np.linalg.inv(K) * (1 - r2), x0, r2, empty, c)


def image_ellipse(T, t0, A, lo, hi, weighting="min-norm", c=None):
    """The image ``x = T tau + t0`` of the torque ellipse: centre ``T tc + t0``, shape ``T E^-1 T^T``."""
    E, tc, c = torque_ellipse_weight(A, lo, hi, weighting, c)
    return _ellipse(T @ np.linalg.inv(E) @ T.T, T @ tc + t0, 0.0, False, c)


def image_polygon(T, t0, A, lo, hi):
    """The image ``T Z + t0`` of the torque zonotope: the hull of its ``2^M`` mapped corners."""
    return polygon_from_points(corners(np.asarray(A, float), lo, hi) @ T.T + t0)


# ----------------------------------------------------- the two readings, both spaces


def task_map(dyn, load, space="force"):
    """``(Qm, b)`` of ``tau = Qm x + b``: ``(Q, b)`` in force space (``load = inv_mass``),
    ``(R, b)`` in acceleration space (``load = mass``)."""
    if space == "force":
        return q_matrix(dyn, load), bias_torque(dyn, load)
    return r_matrix(dyn, load), bias_torque_acceleration(dyn, load)


def dynamic_map(dyn, load, space="force"):
    """``(T, t0)`` of the dynamic reading ``x = T tau + t0`` in ``space``."""
    return dynamic_affine(dyn, load) if space == "force" else dynamic_affine_acceleration(dyn, load)


def polytope(dyn, A, lo, hi, load, space="force", redundancy="min-norm"):
    """The exact set of forces (accelerations) in either reading, as a :class:`Polygon`.

    ``"min-norm"``: ``{x : Qm x + b in Z}`` (:func:`slice_polygon`); ``"dynamic"``:
    the image ``T Z + t0`` of the box's corners through the solved dynamics.
    """
    if redundancy == "min-norm":
        return slice_polygon(*task_map(dyn, load, space), A, lo, hi)
    return image_polygon(*dynamic_map(dyn, load, space), A, lo, hi)


def ellipse(dyn, A, lo, hi, load, space="force", redundancy="min-norm", weighting="min-norm", c=None):
    """The extended IME in either reading, as an :class:`Ellipse`."""
    if redundancy == "min-norm":
        return slice_ellipse(*task_map(dyn, load, space), A, lo, hi, weighting, c)
    return image_ellipse(*dynamic_map(dyn, load, space), A, lo, hi, weighting, c)


def dme_polygon(dyn, A, lo, hi):
    """Yoshikawa's ``xdd = J M^-1 (tau - C - G) + Jd qd`` image of ``Z`` (the acceleration polytope at mass 0)."""
    B = dyn.J @ np.linalg.inv(dyn.M)
    return polygon_from_points((corners(np.asarray(A, float), lo, hi) - dyn.h) @ B.T + dyn.jdqd)


# ------------------------------------------------------------ the load's end points


def slice_bias(Qm, b, A, lo, hi, weighting="min-norm", c=None):
    """The min-norm reading's ``bias``: the ``x`` whose torque ``Qm x + b`` comes nearest to zero
    torque in the torque ellipse's metric (least squares); ``-Qm^-1 b`` (``F_bias``) for a square ``Qm``."""
    E, _, _ = torque_ellipse_weight(A, lo, hi, weighting, c)
    W = np.linalg.cholesky(E).T
    return np.linalg.lstsq(W @ Qm, -W @ np.asarray(b, float), rcond=None)[0]


def held_continuation(dyn):
    """``dyn`` without task-space gravity: every finite-load formula above then continues the held
    end point (``inv_mass = 0``) to ``inv_mass > 0``, the load's weight not counted (the arm's own
    weight stays in ``h``). Under gravity, its one-sided derivative at 0 is the library's
    derivative at the held end point; without gravity it is ``dyn`` itself."""
    return dataclasses.replace(dyn, gravity=np.zeros_like(dyn.gravity))
