"""MuJoCo models written by others, for the figures: where they ship, grids of postures, and the data drawn.

Models (the ``models`` extra): the musculoskeletal elbow of ``myo-sim`` (two joints, six
muscles, three of them bi-articular), and two robot arms of ``gymnasium`` (the planar
2-link reacher, the 7-joint pusher).
"""

import importlib
import os

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation, ExtendedIME, extended_ime_from_dynamics
from ..core.internal import pytree_dataclass, static_field

#: Packaged models: name -> (package, path inside it).
MODELS = {
    "myoelbow": ("myo_sim", "models/legacy/elbow/myoelbow_2dof6muscles.xml"),
    "myofinger": ("myo_sim", "models/legacy/finger/myofinger_v0.xml"),
    "reacher": ("gymnasium", "envs/mujoco/assets/reacher.xml"),
    "pusher": ("gymnasium", "envs/mujoco/assets/pusher.xml"),
}

#: The myo-sim elbow's muscles that span both joints.
MYOELBOW_BIARTICULAR = ("TRIlong", "BIClong", "BICshort")


def packaged_model(name):
    """Path of a model shipped in a PyPI package (``myoelbow``, ``myofinger``, ``reacher``, ``pusher``).

    Raises:
      ImportError: the package is not installed (``pip install jaxime[models]``).
    """
    package, rel = MODELS[name]
    try:
        mod = importlib.import_module(package)
    except ImportError as e:
        raise ImportError(
            f"the {name} model ships in {package.replace('_', '-')}: pip install 'jaxime[models]' ({e})"
        ) from None
    return os.path.join(os.path.dirname(mod.__file__), rel)


def grid_postures(arm, names, n):
    """``(n, n, N)`` postures sweeping joints ``names`` (x, y) over their ranges, the others at ``qpos0``; and the axes."""
    ranges = arm.joint_ranges
    ix, iy = (arm.joints.index(s) for s in names)
    xs = np.linspace(*ranges[ix], n)
    ys = np.linspace(*ranges[iy], n)
    q = np.tile(np.asarray(arm.default_q, float), (n, n, 1))
    q[..., ix] = xs[None, :]
    q[..., iy] = ys[:, None]
    return q, xs, ys


@pytree_dataclass
class IndexGrid:
    """Indices over a grid of two joints (rows: the second joint, columns: the first).

    Attributes:
      x, y: ``(n,)`` the two joints' values [rad].
      w_m, w_v, w_r, c_omp: ``(n, n)``.
      q: ``(n n + K, N)`` every posture evaluated, flat: the grid row by row, then the extra ones.
      dynamics: their :class:`~jaxime.Dynamics`; actuation: their :class:`~jaxime.Actuation`.
      ime: their :class:`~jaxime.ExtendedIME`.
      names: the two joints' names; axes: the task axes.
    """

    x: np.ndarray
    y: np.ndarray
    w_m: np.ndarray
    w_v: np.ndarray
    w_r: np.ndarray
    c_omp: np.ndarray
    q: np.ndarray
    dynamics: object
    actuation: Actuation
    ime: ExtendedIME
    names: tuple = static_field(default=())
    axes: tuple = static_field(default=())


def index_grid(arm, names, n, inv_mass=0.0, weighting="min-norm", extra=None):
    """:class:`IndexGrid` of a :class:`~jaxime.models.MujocoArm` over joints ``names``, ``n`` points each.

    Args:
      arm: a :class:`~jaxime.models.MujocoArm`.
      names: the two joints to sweep.
      n: grid points per joint.
      inv_mass: ``1 / Mp`` [1/kg] (0: the end point held).
      weighting: as :func:`~jaxime.extended_ime_from_dynamics`.
      extra: ``(K, N)`` more postures evaluated in the same call (one compilation).
    """
    q, xs, ys = grid_postures(arm, names, n)
    flat = q.reshape(-1, arm.n_joints)
    if extra is not None:
        flat = np.concatenate([flat, np.asarray(extra, float).reshape(-1, arm.n_joints)])
    dyn, act = arm.evaluate(flat)
    ime = extended_ime_from_dynamics(dyn, act, inv_mass, weighting=weighting)

    def head(key):
        return np.asarray(getattr(ime, key))[: n * n].reshape(n, n)

    return IndexGrid(
        xs, ys, head("w_m"), head("w_v"), head("w_r"), head("c_omp"), flat, dyn, act, ime, tuple(names), tuple(arm.axes)
    )


def take(tree, index):
    """``tree``'s arrays at ``index`` along their first axis (a slice of a flat batch)."""
    return jax.tree_util.tree_map(lambda x: x[index], tree)


def chain_points(arm, q, frame_rows):
    """The chain's joint anchors and the end point, projected on the task plane, ``(K, 2)`` [m]."""
    import mujoco

    m = arm.model
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(arm.qpos0)
    d.qpos[list(arm.qpos_ids)] = q
    mujoco.mj_kinematics(m, d)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in arm.joints]
    pts = [np.array(d.xanchor[j]) for j in ids]
    if arm.site_id >= 0:
        end = d.site_xpos[arm.site_id] + d.site_xmat[arm.site_id].reshape(3, 3) @ np.asarray(arm.point)
    else:
        end = d.xpos[arm.body_id] + d.xmat[arm.body_id].reshape(3, 3) @ np.asarray(arm.point)
    pts.append(np.array(end))
    out = [pts[0]]
    for p in pts[1:]:  # several joints at one point draw as one
        if np.linalg.norm(p - out[-1]) > 1e-6:
            out.append(p)
    return np.array(out) @ np.asarray(frame_rows, float)[:2].T


def clean_jacobian(dyn):
    """Sets Jacobian entries at round-off level (``<= 64 eps max|J|``) to exact zeros.

    A task axis that a joint cannot move shows as ~1e-17 rather than 0 in MuJoCo's Jacobian;
    the redundant arm's polygon then has half-planes with offsets of ~1e17 that merge its
    vertices. Exact zeros avoid that.
    """
    J = dyn.jacobian
    tol = 64 * jnp.finfo(J.dtype).eps * jnp.max(jnp.abs(J), (-1, -2), keepdims=True)
    return dyn.replace(jacobian=jnp.where(jnp.abs(J) <= tol, 0, J))


def decoupled(act, columns):
    """The actuation with each listed column split into one actuator per joint (same moment arms and bounds).

    Args:
      act: an :class:`~jaxime.Actuation` with batch axes allowed.
      columns: indices of the multi-joint actuators to split.
    """
    a, lo, hi = np.asarray(act.alignment), np.asarray(act.lower), np.asarray(act.upper)
    keep = [i for i in range(a.shape[-1]) if i not in columns]
    cols, los, his = [a[..., :, keep]], [lo[..., keep]], [hi[..., keep]]
    n = a.shape[-2]
    for i in columns:
        for j in range(n):
            c = np.zeros_like(a[..., :, i])
            c[..., j] = a[..., j, i]
            cols.append(c[..., :, None])
            los.append(lo[..., i : i + 1])
            his.append(hi[..., i : i + 1])
    return Actuation(*(jnp.asarray(np.concatenate(x, -1)) for x in (cols, los, his)), None)


def polygon(poly, k):
    """The vertices ``(count, 2)`` of the ``k``-th polygon of a flat batch."""
    return np.asarray(poly.vertices[k], float)[: int(poly.count[k])]
