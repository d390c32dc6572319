"""Actuators that drive joints through an alignment matrix, and their torque zonotope."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np

from . import _linalg as la
from ._pytree import pytree_dataclass, static_field
from ._validate import as_float_array, check_finite, check_nonnegative, check_shape, is_concrete

WEIGHTINGS = ("min-norm", "paper")


def check_weighting(weighting):
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {WEIGHTINGS}, got {weighting!r}")


@pytree_dataclass
class Actuation:
    """Actuators ``tau = A tau_act`` with bounds ``lower <= tau_act <= upper``.

    Column ``i`` of the alignment matrix ``A`` (``(N, M)``) is what actuator ``i``
    does to each of the ``N`` joints: ``(1, 0)`` a mono-articular motor on joint 1,
    ``(1, 1)`` a bi-articular actuator, ``(r1, -r2)`` a tendon with moment arms.
    Arrays may carry leading batch axes (a posture-dependent ``A``, from a
    muscle model, say).

    Build one with :meth:`Actuation.create` (which checks its input) or a preset.
    """

    alignment: jnp.ndarray
    lower: jnp.ndarray
    upper: jnp.ndarray
    names: tuple = static_field(default=None)

    @property
    def n_joints(self) -> int:
        return self.alignment.shape[-2]

    @property
    def n_actuators(self) -> int:
        return self.alignment.shape[-1]

    @classmethod
    def create(cls, alignment, limits=None, *, lower=None, upper=None, names=None, dtype=None, check=False):
        """A checked actuation.

        Args:
          alignment: ``(N, M)`` matrix of rank ``N`` (rows: joints, columns: actuators).
          limits: ``(M,)`` or scalar symmetric bounds ``|tau_act| <= limits``.
          lower, upper: ``(M,)`` bounds instead of ``limits`` (e.g. ``lower = 0`` for
            a muscle that only pulls).
          names: optional actuator names.
          check: inside ``jit``, check the traced bounds too (finite,
            ``lower <= upper``) through :mod:`jax.experimental.checkify`; concrete
            values are always checked, and the rank only where concrete.

        Raises:
          ValueError: shapes that don't fit, non-finite values, ``lower > upper``,
            or an alignment whose rank is below the number of joints (its torque
            set is flat, so no force ellipse exists).

        Example:
          >>> # Two motors and a bi-articular muscle that only pulls (its lower bound 0).
          >>> act = jaxime.Actuation.create([[1, 0, 1], [0, 1, 1]], lower=[-1.0, -1.0, 0.0], upper=1.0)
          >>> act.n_joints, act.n_actuators
          (2, 3)
          >>> [float(x) for x in act.lower], [float(x) for x in act.upper]
          ([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0])
        """
        a = as_float_array("alignment", alignment, dtype)
        dtype = a.dtype
        check_shape("alignment", a, (None, None))
        n, m = a.shape
        if limits is not None:
            if lower is not None or upper is not None:
                raise ValueError("limits: give either limits or lower/upper, not both")
            lim = as_float_array("limits", limits, dtype)
            lim = jnp.broadcast_to(lim, (m,)) if lim.ndim == 0 else lim
            check_shape("limits", lim, (m,))
            check_finite("limits", lim, check)
            check_nonnegative("limits", lim, check)
            lower, upper = -lim, lim
        elif lower is None or upper is None:
            raise ValueError("limits: give limits (symmetric bounds) or both lower and upper")
        else:
            lower = as_float_array("lower", lower, dtype)
            upper = as_float_array("upper", upper, dtype)
            lower = jnp.broadcast_to(lower, (m,)) if lower.ndim == 0 else lower
            upper = jnp.broadcast_to(upper, (m,)) if upper.ndim == 0 else upper
            check_shape("lower", lower, (m,))
            check_shape("upper", upper, (m,))
        for name, x in (("alignment", a), ("lower", lower), ("upper", upper)):
            check_finite(name, x, check)
        if check and not (is_concrete(lower) and is_concrete(upper)):
            from jax.experimental import checkify

            checkify.check(jnp.all(lower <= upper), "lower, upper: expected lower <= upper for every actuator")
        if is_concrete(lower) and is_concrete(upper):
            lo, hi = np.asarray(lower), np.asarray(upper)
            bad = np.nonzero(lo > hi)[0]
            if bad.size:
                i = int(bad[0])
                raise ValueError(
                    "lower, upper: expected lower <= upper for every actuator, "
                    f"got lower[{i}] = {lo[i]} > upper[{i}] = {hi[i]}"
                )
        if names is not None:
            names = tuple(str(s) for s in names)
            if len(names) != m:
                raise ValueError(f"names: expected {m} names, got {len(names)}")
        act = cls(a, lower, upper, names)
        check_rank(act)
        return act

    @classmethod
    def conventional(cls, limits=(1.0, 1.0), dtype=None):
        """One motor per joint (``A = I``) with symmetric ``limits``, ``(N,)``."""
        lim = np.atleast_1d(np.asarray(limits, dtype=float))
        return cls.create(np.eye(lim.size), lim, dtype=dtype)

    @classmethod
    def biarticular(cls, limits=(2 / 3, 2 / 3, 2 / 3), dtype=None):
        """The paper's 2-joint arm: two mono-articular motors and one bi-articular.

        ``A = [[1, 0, 1], [0, 1, 1]]`` (eq. 18), ``limits = (tau1, tau2, tau3)``.
        """
        return cls.create([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], limits, dtype=dtype, names=("mono 1", "mono 2", "bi"))


def check_rank(act):
    """Raises if the scaled alignment ``A diag((upper - lower) / 2)`` is rank deficient."""
    if not (is_concrete(act.alignment) and is_concrete(act.lower) and is_concrete(act.upper)):
        return
    a, lo, hi = (np.asarray(x, dtype=float) for x in (act.alignment, act.lower, act.upper))
    gens = (a * ((hi - lo) / 2)[..., None, :]).reshape((-1,) + a.shape[-2:])  # on the host: no eager device ops
    n = act.n_joints
    for g in gens:
        r = np.linalg.matrix_rank(g)
        if r < n:
            raise ValueError(
                f"alignment: expected rank {n} (one per joint) after scaling by the actuator ranges, got rank {r}: "
                "the joint torques reachable form a flat set, so no force ellipse exists. "
                "Add actuators that reach the missing joint directions or widen zero-width bounds."
            )


def half_range(act):
    """``(upper - lower) / 2``, ``(..., M)``: the diagonal of ``L``."""
    return (act.upper - act.lower) / 2


def generators(act):
    """Zonotope generators ``A diag(half_range)``, ``(..., N, M)``."""
    return act.alignment * half_range(act)[..., None, :]


def generator_scale(act):
    """``(...)``: the generators' largest entry (1 where all vanish): the unit of the torque set.

    A unit, not a quantity: every use computes in it and multiplies back, a result the same for
    any constant unit, so its gradient is stopped and the derivative stays exact. Through the max
    it would be ``sum(indicator * t) / count(entries equal to the max)``, and the entries of an
    already normalised set (``in_units_of_generators`` twice) that ``jit`` rounds apart from the
    max gave ``0 / 0``: NaN in ``jit(grad)`` of a box's limits.
    """
    return jax.lax.stop_gradient(la.scale_of(generators(act), (-1, -2)))


def in_units_of_generators(act):
    """``act`` with its bounds divided by :func:`generator_scale`: the same shapes, of order one.

    Scale-free quantities (``c_omp``, facet directions) are computed from it, so
    that no product of ``N`` generators overflows or underflows whatever the
    units of the limits.
    """
    s = generator_scale(act)[..., None]
    return act.replace(lower=act.lower / s, upper=act.upper / s)


def torque_center(act):
    """Centre of the joint-torque zonotope, ``A (lower + upper) / 2``, ``(..., N)``."""
    return la.mv(act.alignment, (act.lower + act.upper) / 2)


def _facet_subsets(n, m):
    return list(itertools.combinations(range(m), n - 1))


def facet_normals(act):
    """Normals of the zonotope's facets, one per set of ``N - 1`` generators, ``(..., F, N)``.

    A normal is orthogonal to its ``N - 1`` generators (the generalised cross
    product of their cofactors, computed from the generators divided by their
    largest entry); it is not normalised and is zero where those generators are
    dependent (no facet). Each normal stands for the facet pair ``+-n``.
    """
    g = generators(in_units_of_generators(act))
    n, m = act.n_joints, act.n_actuators
    if n == 1:
        return jnp.ones(g.shape[:-2] + (1, 1), g.dtype)
    subsets = _facet_subsets(n, m)
    if len(subsets) > 20000:
        raise ValueError(
            f"alignment: {m} actuators on {n} joints give {len(subsets)} candidate facets; "
            "the exact compensation factor is limited to 20000"
        )
    idx = np.array(subsets)  # (F, N - 1)
    sub = jnp.moveaxis(g[..., :, idx], -2, -3)  # (..., F, N, N - 1)
    if n == 2:
        v = sub[..., 0]
        return jnp.stack([-v[..., 1], v[..., 0]], -1)
    if n == 3:
        return jnp.cross(sub[..., 0], sub[..., 1])
    if n <= 9:  # a polynomial with exact gradients at singular minors (a box's generators)
        return la.maximal_minors(sub)
    cof = []
    for i in range(n):
        rows = [r for r in range(n) if r != i]
        cof.append((-1) ** i * la.det(sub[..., rows, :]))
    return jnp.stack(cof, -1)


def support_offsets(act, normals):
    """``h(n) = sum_i |n . g_i|``: the zonotope's support about its centre, ``(..., F)``."""
    return jnp.sum(jnp.abs(la.mm(normals, generators(act))), -1)


def torque_shape(act, weighting="min-norm"):
    """Shape ``K0 = (P^T P)^-1`` of the normalised-torque ellipse before scaling, ``(..., N, N)``.

    ``min-norm`` (default): ``P = (A L)^+``, so ``K0 = A L^2 A^T``: the image of
    the unit ball of normalised actuator commands. ``paper``: the paper's eq.
    (12), ``P = L^-1 A^+``, so ``K0 = (A^+T L^-2 A^+)^-1``. With equal limits the
    two agree.
    """
    check_weighting(weighting)
    a, h = act.alignment, half_range(act)
    if weighting == "min-norm":
        g = generators(act)
        return la.mm(g, la.mT(g))
    # A^+ = A^T (A A^T)^-1, so P^T P = (A A^T)^-1 A L^-2 A^T (A A^T)^-1.
    aat_inv = la.inv(la.mm(a, la.mT(a)))
    inner = la.mm(a / (h * h)[..., None, :], la.mT(a))
    return la.inv(la.mm(la.mm(aat_inv, inner), aat_inv))


def compensation_factor(act, weighting="min-norm"):
    """``c_omp``: the smallest ``c`` that puts ``{tau : c^2 tau^T K0^-1 tau <= 1}`` inside the zonotope.

    The ellipse lies inside iff, for every facet normal ``n``, its support
    ``sqrt(n^T K0 n) / c`` is at most the zonotope's ``h(n)``, so
    ``c_omp = max_n sqrt(n^T K0 n) / h(n)``: the scaled ellipse is inscribed and
    touches the facets that attain the max. This holds for any ``A`` and bounds;
    the paper's eqs. (20)-(23) are a 2x3 special case.

    Returns:
      ``(...)`` array; for the min-norm weighting it lies in ``(0, 1]``.
    """
    act = in_units_of_generators(act)  # c_omp is free of units
    k0 = torque_shape(act, weighting)
    normals = facet_normals(act)
    support = la.safe_sqrt(jnp.sum(normals * la.mv(k0[..., None, :, :], normals), -1))
    h = support_offsets(act, normals)
    # h == 0: no facet (dependent generators). NaN bounds stay NaN, so bad input shows.
    ratio = jnp.where(h == 0, 0, support / jnp.where(h == 0, 1, h))
    return jnp.max(ratio, -1)


def zonogon_vertex_signs(gens):
    """Sign patterns of a zonogon's vertices, counter-clockwise, ``(..., 2M, M)``.

    Args:
      gens: ``(..., 2, M)`` generators (columns).

    Vertex ``k`` is ``center + gens @ s_k``. Generators are turned into the upper
    half-plane and sorted by angle; the boundary starts at the lowest vertex (all
    signs negative) and switches one generator at a time to positive, then back.
    Consecutive vertices differ in one sign, whose generator is the edge between
    them. Parallel generators give extra (collinear) points along an edge.
    """
    g = la.mT(gens)  # (..., M, 2)
    flip = (g[..., 1] < 0) | ((g[..., 1] == 0) & (g[..., 0] < 0))
    g = jnp.where(flip[..., None], -g, g)
    rank = jnp.argsort(jnp.argsort(jnp.arctan2(g[..., 1], g[..., 0]), axis=-1), axis=-1)[..., None, :]
    m = gens.shape[-1]
    k = jnp.arange(2 * m)[:, None]
    one = jnp.ones((), g.dtype)
    s = jnp.where(k < m, jnp.where(rank < k, one, -one), jnp.where(rank < k - m, -one, one))
    return jnp.where(flip[..., None, :], -s, s)


def zonogon_facets(gens):
    """A zonogon's facet normals (one per generator, rotated a quarter turn) and support offsets.

    Args:
      gens: ``(..., 2, M)`` generators.

    Returns:
      ``(normals (..., M, 2), offsets (..., M))``: the zonogon about its centre
      is ``{x : |normals_i . x| <= offsets_i}``. Normals are not normalised; a
      zero generator gives a zero normal (no facet).
    """
    g = la.mT(gens)
    normals = jnp.stack([-g[..., 1], g[..., 0]], -1)
    return normals, jnp.sum(jnp.abs(la.mm(normals, gens)), -1)


def zonotope_vertex_signs(act):
    """Sign patterns of the planar torque zonotope's vertices, counter-clockwise, ``(..., 2M, M)``.

    Vertex ``k`` is ``torque_center + A diag(half_range) s_k``, and the actuator
    command that produces it is ``upper`` where ``s_k > 0``, ``lower`` elsewhere.
    See :func:`zonogon_vertex_signs` for the order.
    """
    if act.n_joints != 2:
        raise ValueError(
            f"alignment: ordered zonotope vertices need N = 2 joints, got N = {act.n_joints}; use zonotope_corners"
        )
    return zonogon_vertex_signs(generators(act))


def zonotope_vertices(act):
    """Vertices of a planar (``N = 2``) torque zonotope, counter-clockwise, ``(..., 2M, 2)``.

    See :func:`zonogon_vertex_signs` for the order. Parallel generators give
    extra (collinear) points along an edge.
    """
    s = zonotope_vertex_signs(act)
    return torque_center(act)[..., None, :] + la.mm(s, la.mT(generators(act)))


def zonotope_corners(act):
    """All ``2^M`` points ``center + A L s`` for sign vectors ``s``, ``(..., 2^M, N)``."""
    m = act.n_actuators
    signs = jnp.asarray(np.array(list(itertools.product([-1.0, 1.0], repeat=m))), act.alignment.dtype)
    return torque_center(act)[..., None, :] + la.mm(signs, la.mT(generators(act)))
