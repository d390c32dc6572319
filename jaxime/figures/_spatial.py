"""A spatial arm: the Panda's exact 3-D force polytopes, its guaranteed force over a workspace slice, and pycapacity.

The Franka Panda of ``example-robot-data`` (jaxime's ``robots`` extra) as a pure-JAX chain
(:class:`~jaxime.models.ChainArm`) to its hand's tool point ``panda_hand_tcp``, one motor per
joint with the URDF's effort limits (87 N m on joints 1-4, 12 N m on 5-7, ``A = I``), under
gravity, at rest, the end point held (``inv_mass = 0``), min-norm reading: the force set
``{F : -effort <= J^T F + g(q) <= effort}``. Each figure writes its numbers to a JSON file of
the same name and returns them as a typed result.
"""

import os

import jax
import jax.numpy as jnp
import numpy as np

from ..core import extended_ime_from_dynamics, force_polytope_from_dynamics
from ..core.internal import pytree_dataclass
from . import _files as files
from . import _grids as grids
from . import _plot as plot
from . import _plot3d as p3

PANDA_TIP = "panda_hand_tcp"
#: Postures of the polytope figure: joints 1, 3 and 5 at zero keep the arm in the x-z plane (y = 0).
POSTURES = {
    "a": (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785),
    "b": (0.0, 0.9, 0.0, -0.9, 0.0, 1.8, 0.785),
    "c": (0.0, -0.9, 0.0, -2.8, 0.0, 1.9, 0.785),
    "d": (0.0, -0.5, 0.0, -1.2, 0.0, 0.7, 0.785),
}
POLY_COLOR, ELL_COLOR, PEER_COLOR = "#0072B2", "#D55E00", "#009E73"


def panda_arm(dtype=None):
    """The Panda as a :class:`~jaxime.models.ChainArm` to ``panda_hand_tcp`` (task axes ``xyz``, world frame).

    Raises:
      ImportError: ``example-robot-data`` is not installed (``pip install 'jaxime[robots]'``).
    """
    from ..models import ChainArm, example_robot

    return ChainArm.from_urdf(example_robot("panda"), link=PANDA_TIP, axes="xyz", dtype=dtype)


def joint_margins(jacobian, bias, effort):
    """``(..., N)`` the force about zero that each joint's limit allows: ``min(e - g, e + g) / |J[:, i]|`` [N].

    Closed form of the box polytope's facets (slab ``i`` is ``|J[:, i] . F + g_i| <= e_i``): its
    minimum is :attr:`~jaxime.Polytope.zero_margin` where positive, and its argmin the limiting joint.
    """
    J, g, e = (np.asarray(x, float) for x in (jacobian, bias, effort))
    norm = np.linalg.norm(J, axis=-2)
    with np.errstate(divide="ignore"):
        return np.where(norm > 0, np.minimum(e - g, e + g) / np.where(norm > 0, norm, 1), np.inf)


@pytree_dataclass
class PandaPolytopes:
    """The polytope figure's postures (leading axis ``P``, numpy).

    Attributes:
      q: ``(P, 7)`` [rad]; end_point: ``(P, 3)`` [m].
      vertices: ``(P, K, 3)`` [N] with ``vertex_mask (P, K)``; normals ``(P, H, 3)``, offsets ``(P, H)`` [N].
      center: ``(P, 3)`` the ellipsoid's centre [N]; shape: ``(P, 3, 3)`` its shape matrix [N^2].
      zero_margin, inradius, w_m, c_omp: ``(P,)``.
      slack: ``(P,)`` the least ``support(polytope) - support(ellipsoid)`` over 2000 random
        directions [N] (``>= 0``: the ellipsoid is inside).
      limiting_joint: ``(P,)`` the joint (1-7) whose torque limit sets ``zero_margin`` (:func:`joint_margins`).
    """

    q: np.ndarray
    end_point: np.ndarray
    vertices: np.ndarray
    vertex_mask: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray
    center: np.ndarray
    shape: np.ndarray
    zero_margin: np.ndarray
    inradius: np.ndarray
    w_m: np.ndarray
    c_omp: np.ndarray
    slack: np.ndarray
    limiting_joint: np.ndarray


def support_gap(vertices, mask, center, shape, directions):
    """``(D,)`` ``max_k v_k . d - (c . d + sqrt(d^T S d))`` for unit ``directions (D, 3)`` (one posture)."""
    v = np.asarray(vertices, float)[np.asarray(mask, bool)]
    d = np.asarray(directions, float)
    ell = d @ np.asarray(center, float) + np.sqrt(np.einsum("di,ij,dj->d", d, np.asarray(shape, float), d))
    return np.max(d @ v.T, 1) - ell


@jax.jit
def _measures(arm, q):
    dyn = arm.dynamics(q)
    # The box actuation with a numpy identity: a concrete alignment picks the box kernel inside jit.
    act = arm.actuation().replace(alignment=np.eye(q.shape[-1], dtype=np.dtype(q.dtype)))
    poly, ime = force_polytope_from_dynamics(dyn, act, 0.0), extended_ime_from_dynamics(dyn, act, 0.0)
    return poly, ime, arm.point_position(q), dyn.jacobian, dyn.bias


def panda_polytopes(arm, postures):
    """:class:`PandaPolytopes` at ``postures (P, 7)`` (one compiled program for up to 4 postures)."""
    q = np.asarray(postures, float).reshape(-1, 7)
    count = len(q)
    pad = np.concatenate([q, np.repeat(q[:1], (-count) % 4, 0)])
    poly, ime, end, jac, bias = jax.tree_util.tree_map(
        lambda x: np.asarray(x)[:count], _measures(arm, jnp.asarray(pad, arm.effort.dtype))
    )
    limiting = np.argmin(joint_margins(jac, bias, arm.effort), -1) + 1
    d = np.random.default_rng(0).normal(size=(2000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    slack = [
        support_gap(poly.vertices[k], poly.vertex_mask[k], ime.center[k], ime.shape_matrix[k], d).min()
        for k in range(count)
    ]
    return PandaPolytopes(
        q,
        end,
        poly.vertices,
        poly.vertex_mask,
        poly.normals,
        poly.offsets,
        ime.center,
        ime.shape_matrix,
        poly.zero_margin,
        poly.inradius,
        ime.w_m,
        ime.c_omp,
        np.array(slack),
        limiting,
    )


def _draw_one(ax, r, k, color=POLY_COLOR):
    # Drawn in this order (translucent faces, the ellipsoid, zero force on top): mplot3d's depth sort
    # of whole collections would hide the zero-force dot inside the ellipsoid.
    ax.computed_zorder = False
    faces, fn = p3.polytope_faces(r.vertices[k], r.normals[k], r.offsets[k], r.vertex_mask[k])
    p3.draw_polytope3(ax, faces, fn, color)
    p3.draw_ellipsoid(ax, r.center[k], r.shape[k], ELL_COLOR)
    ax.scatter([0], [0], [0], color="k", s=22, depthshade=False, zorder=5)
    return faces


def polytopes_figure(path, arm=None, postures=None):
    """The Panda's 3-D force polytopes with their extended-IME ellipsoids at several postures.

    Args:
      path: the PNG path; the numbers go to the same name with ``.json``.
      arm: default :func:`panda_arm`; postures: ``{name: (7,)}`` (default ``POSTURES``).

    Returns:
      :class:`PandaPolytopes`.
    """
    arm = panda_arm() if arm is None else arm
    postures = POSTURES if postures is None else postures
    names = list(postures)
    r = panda_polytopes(arm, np.array([postures[k] for k in names]))
    allv = np.concatenate([r.vertices[k][r.vertex_mask[k]] for k in range(len(names))])
    with plot.style():
        fig = _figure3d(13.0, 11.4)
        for k, name in enumerate(names):
            ax = fig.add_subplot(2, 2, k + 1, projection="3d")
            _draw_one(ax, r, k)
            p3.cube_limits(ax, allv)
            p3.force_axes(ax)
            ax.view_init(elev=18, azim=-58)
            e = r.end_point[k]
            head = f"({name}) end point ({e[0]:.2f}, {e[1]:.2f}, {e[2]:.2f}) m\n"
            ax.set_title(
                head + f"about zero force {r.zero_margin[k]:.1f} N, about the centre {r.inradius[k]:.1f} N, "
                f"$w_m$ {r.w_m[k]:.1f} N",
                fontsize=10,
            )
        fig.suptitle(
            "Franka Panda: exact force polytopes (blue) and inscribed extended-IME ellipsoids (orange), end point held",
            fontweight="bold",
        )
        qs = "; ".join(f"({n}) " + ", ".join(f"{v:g}" for v in postures[n]) for n in names)
        limiting = sorted(set(r.limiting_joint.tolist()))
        text = (
            "Force on a fixed handle at the hand's tool point (panda_hand_tcp), at rest under gravity, min-norm "
            "reading: the set {F : |J^T F + g(q)| <= effort} with the URDF's limits (87 N m joints 1-4, 12 N m joints "
            f"5-7, A = I), same axes in every panel; black dot: zero force. q (rad) = {qs}. The ellipsoid lies inside "
            "each polytope: the least gap between their supports over 2000 random directions is "
            f"{r.slack.min():.2g} N. Gravity moves both centres below zero force (F_z < 0); the force guaranteed about "
            f"zero force is set by joint {', '.join(str(j) for j in limiting)} at these postures."
        )
        grids.caption(fig, text, width=170)
        _save(fig, path, _polytope_numbers(r, names))
    return r


def _polytope_numbers(r, names):
    return {
        name: {
            "q_rad": r.q[k],
            "end_point_m": r.end_point[k],
            "vertices": int(r.vertex_mask[k].sum()),
            "zero_margin_N": r.zero_margin[k],
            "inradius_N": r.inradius[k],
            "w_m_N": r.w_m[k],
            "c_omp": r.c_omp[k],
            "center_N": r.center[k],
            "shape_matrix_N2": r.shape[k],
            "limiting_joint": int(r.limiting_joint[k]),
            "ellipsoid_slack_N": r.slack[k],
        }
        for k, name in enumerate(names)
    }


def _figure3d(width, height):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    fig.subplots_adjust(left=0.02, right=0.96, bottom=0.1, top=0.9, wspace=0.12, hspace=0.16)
    return fig


def _save(fig, path, numbers):
    png, _ = grids.npz_path(path)
    files.write_json(os.path.splitext(png)[0] + ".json", numbers)
    files.save_figure(fig, png)


@pytree_dataclass
class PeerComparison:
    """Our polytope and pycapacity's at one posture (numpy).

    Attributes:
      q: ``(7,)`` [rad].
      ours: ``(K, 3)`` our vertices [N]; theirs: ``(L, 3)`` pycapacity's [N].
      worst_vertex_difference: the largest distance from a vertex of either set to the nearest of
        the other [N]; relative: that over ``max |v|``.
      volume_ours, volume_theirs: [N^3] (``nan`` without scipy).
    """

    q: np.ndarray
    ours: np.ndarray
    theirs: np.ndarray
    worst_vertex_difference: float
    relative: float
    volume_ours: float
    volume_theirs: float


def _volume(points):
    try:
        from scipy.spatial import ConvexHull
    except ImportError:
        return float("nan")
    return float(ConvexHull(points).volume)


def peer_figure(path, arm=None, q=None):
    """One posture: our exact polytope beside pycapacity's ``force_polytope`` (same ``J``, limits, gravity torque).

    Raises:
      ImportError: pycapacity is not installed (``pip install 'jaxime[peers]'``).
    """
    import pycapacity.robot as capacity

    arm = panda_arm() if arm is None else arm
    q = np.asarray(POSTURES["a"] if q is None else q, float)
    r = panda_polytopes(arm, q[None])
    dyn = arm.dynamics(jnp.asarray(q[None], arm.effort.dtype))
    J, g, e = np.asarray(dyn.jacobian[0], float), np.asarray(dyn.bias[0], float), np.asarray(arm.effort, float)
    peer = capacity.force_polytope(J, e, -e, g)
    theirs = np.asarray(peer.vertices, float).T
    ours = r.vertices[0][r.vertex_mask[0]]
    dist = np.linalg.norm(ours[:, None] - theirs[None], axis=-1)
    worst = float(max(dist.min(1).max(), dist.min(0).max()))
    res = PeerComparison(q, ours, theirs, worst, worst / float(np.abs(theirs).max()), _volume(ours), _volume(theirs))
    peer.find_faces()
    their_faces = [theirs[np.asarray(f, int)] for f in peer.face_indices]
    their_normals = []
    for f in their_faces:
        n = np.cross(f[1] - f[0], f[2] - f[0])
        n = n / (np.linalg.norm(n) + 1e-300)
        their_normals.append(n if n @ (f.mean(0) - theirs.mean(0)) >= 0 else -n)
    with plot.style():
        fig = _figure3d(13.0, 6.6)
        fig.subplots_adjust(bottom=0.17, top=0.86)
        allv = np.concatenate([ours, theirs])
        facets = len(p3.polytope_faces(r.vertices[0], r.normals[0], r.offsets[0], r.vertex_mask[0])[0])
        titles = (
            f"jaxime: {len(ours)} vertices, {facets} facets",
            f"pycapacity {_peer_version()}: {len(theirs)} vertices, {len(their_faces)} triangles",
        )
        for k, title in enumerate(titles):
            ax = fig.add_subplot(1, 2, k + 1, projection="3d")
            if k == 0:
                _draw_one(ax, r, 0)
            else:
                p3.draw_polytope3(ax, their_faces, np.array(their_normals), PEER_COLOR, lw=0.5)
                ax.scatter(*theirs.T, color=PEER_COLOR, s=10, depthshade=False)
                ax.scatter(*ours.T, marker="+", color="k", s=40, depthshade=False, label="jaxime's vertices")
                ax.legend(loc="upper left", fontsize=9)
                ax.scatter([0], [0], [0], color="k", s=18, depthshade=False)
            p3.cube_limits(ax, allv)
            p3.force_axes(ax)
            ax.view_init(elev=18, azim=-58)
            ax.set_title(title, fontsize=10.5)
        fig.suptitle(
            "The same Panda posture (a): jaxime's exact polytope and pycapacity's, same axes", fontweight="bold"
        )
        text = (
            f"Posture (a), q = ({', '.join(f'{v:g}' for v in q)}) rad, end point held, gravity on, |tau| <= the URDF's "
            "efforts; both from the same J and gravity torque g (jaxime's ChainArm): "
            "pycapacity.robot.force_polytope(J, effort, -effort, g). Worst vertex difference (either set to the "
            f"nearest vertex of the other): {worst:.2g} N ({res.relative:.1e} relative; pycapacity rounds its torque "
            f"vertices to 7 decimals); volumes {res.volume_ours:.6g} and {res.volume_theirs:.6g} N³. Left also: the "
            "extended-IME ellipsoid (orange)."
        )
        grids.caption(fig, text, width=150)
        _save(
            fig,
            path,
            {
                "q_rad": q,
                "vertices_ours": len(ours),
                "vertices_pycapacity": len(theirs),
                "worst_vertex_difference_N": worst,
                "worst_vertex_difference_relative": res.relative,
                "volume_ours_N3": res.volume_ours,
                "volume_pycapacity_N3": res.volume_theirs,
            },
        )
    return res


def _peer_version():
    import importlib.metadata

    try:
        return importlib.metadata.version("pycapacity")
    except importlib.metadata.PackageNotFoundError:
        return ""
