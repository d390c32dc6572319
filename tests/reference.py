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
"""

import dataclasses
import itertools

import numpy as np

import helpers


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
    facet search for N = 3).
    """
    pts = corners(A, lo, hi)
    if A.shape[0] == 2:
        return helpers.hull_hrep_2d(helpers.convex_hull_2d(pts))
    if A.shape[0] == 3:
        return helpers.hull_hrep_3d(pts)
    raise NotImplementedError("reference zonotope facets for N = 2 or 3 only")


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


def force_polytope(dyn, A, lo, hi, inv_mass):
    """Exact polytope ``F_bias + Q^-1 Z`` (square Q), by brute force over the corners.

    Returns ``(vertices ccw, normals, offsets, inradius)``; the inradius is the
    distance from ``F_bias`` to the nearest edge line, 0 if ``F_bias`` is outside.
    """
    Q = q_matrix(dyn, inv_mass)
    fb = f_bias(dyn, inv_mass)
    pts = corners(A, lo, hi) @ np.linalg.inv(Q).T + fb
    hull = helpers.convex_hull_2d(pts)
    normals, offsets = helpers.hull_hrep_2d(hull)
    inradius = max(0.0, float(np.min(offsets - normals @ fb)))
    return hull, normals, offsets, inradius


def force_polytope_slice(dyn, A, lo, hi, inv_mass):
    """``{F : Q (F - F_bias) in Z}`` for any N, as MATH.md writes it (``F_bias = Q^+ b``).

    Brute force: Z's facets from the hull of its corners, each pulled back to a
    half-plane in F, the polygon as the hull of every pairwise intersection that
    satisfies all of them. For a square Q this is ``F_bias + Q^-1 Z``.
    """
    Q = q_matrix(dyn, inv_mass)
    b = Q @ f_bias(dyn, inv_mass)
    zn, zo = zonotope_hrep(A, lo, hi)
    u = zn @ Q  # rows (Q^T n)^T
    size = np.linalg.norm(u, axis=1)
    keep = size > 1e-12 * np.max(size)
    u, off = u[keep] / size[keep, None], (zo[keep] + zn[keep] @ b) / size[keep]
    pts = []
    for i, j in itertools.combinations(range(len(u)), 2):
        m = np.array([u[i], u[j]])
        if abs(np.linalg.det(m)) > 1e-10:
            pts.append(np.linalg.solve(m, [off[i], off[j]]))
    pts = np.array(pts)
    scale = np.max(np.abs(pts))
    pts = pts[np.all(pts @ u.T <= off + 1e-9 * scale, axis=1)]
    hull = helpers.convex_hull_2d(pts, tol=1e-10)
    normals, offsets = helpers.hull_hrep_2d(hull)
    fb = f_bias(dyn, inv_mass)
    inradius = max(0.0, float(np.min(offsets - normals @ fb)))
    return hull, normals, offsets, inradius
