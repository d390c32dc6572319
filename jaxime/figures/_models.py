"""Figures and numbers for MuJoCo models written by others: heat maps, force polygons, a peer's view.

Models (the ``models`` extra): the musculoskeletal elbow of ``myo-sim`` (two
joints, six muscles, three of them bi-articular), and two robot arms of
``gymnasium`` (the planar 2-link reacher, the 7-joint pusher). Where
``pycapacity`` (the ``peers`` extra) is installed, its ellipsoids and polytopes
are computed from the same ``J``, ``A`` and bounds and compared.
"""

import os
import time

import numpy as np

from . import _plot

#: Packaged models: name -> (package, path inside it, end point, options).
MODELS = {
    "myoelbow": ("myo_sim", "models/legacy/elbow/myoelbow_2dof6muscles.xml"),
    "reacher": ("gymnasium", "envs/mujoco/assets/reacher.xml"),
    "pusher": ("gymnasium", "envs/mujoco/assets/pusher.xml"),
}

#: The myo-sim elbow's muscles that span both joints.
MYOELBOW_BIARTICULAR = ("TRIlong", "BIClong", "BICshort")


def packaged_model(name):
    """Path of a model shipped in a PyPI package (``myoelbow``, ``reacher``, ``pusher``).

    Raises:
      ImportError: the package is not installed (``pip install jaxime[models]``).
    """
    import importlib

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


def index_grid(arm, names, n, inv_mass=0.0, weighting="min-norm", extra=None):
    """Indices over a grid of two joints (rows: the second joint, columns: the first).

    Args:
      arm: a :class:`~jaxime.MujocoArm`.
      names: the two joints to sweep.
      n: grid points per joint.
      extra: ``(K, N)`` more postures evaluated in the same call (one compilation).

    Returns:
      A dict: ``x, y`` (the joints' values), ``names``, ``w_m, w_v, w_r, c_omp``
      ``(n, n)``, and ``q (n n + K, N)`` with its ``dynamics``, ``actuation`` and
      ``ime``, flat: the grid row by row, then ``extra``.
    """
    from ..core import extended_ime_from_dynamics

    q, xs, ys = grid_postures(arm, names, n)
    flat = q.reshape(-1, arm.n_joints)
    if extra is not None:
        flat = np.concatenate([flat, np.asarray(extra, float).reshape(-1, arm.n_joints)])
    dyn, act = arm.evaluate(flat)
    ime = extended_ime_from_dynamics(dyn, act, inv_mass, weighting=weighting)
    out = {
        "x": xs,
        "y": ys,
        "names": tuple(names),
        "axes": arm.axes,
        "q": flat,
        "dynamics": dyn,
        "actuation": act,
        "ime": ime,
    }
    for key in ("w_m", "w_v", "w_r", "c_omp"):
        out[key] = np.asarray(getattr(ime, key))[: n * n].reshape(n, n)
    return out


def take(tree, index):
    """``tree``'s arrays at ``index`` along their first axis (a slice of a flat batch)."""
    import jax

    return jax.tree_util.tree_map(lambda x: x[index], tree)


_LABELS = {"w_m": "w_m (shortest semi-axis)", "w_v": "w_v (product of semi-axes)", "w_r": "w_r (isotropy)"}


def _draw_map(fig, ax, grid, index, units, marks=None):
    values = np.asarray(grid[index], float)
    xs, ys = grid["x"], grid["y"]
    dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    extent = (xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy)
    im = _plot.heatmap(
        ax, values, extent, cmap="viridis", vmin=0 if index == "w_r" else None, vmax=1 if index == "w_r" else None
    )
    ax.set_aspect("auto")
    label = _LABELS[index] + (f" [{units}]" if units else "")
    fig.colorbar(im, ax=ax, label=label, shrink=0.9)
    _joint_axes(ax, grid)
    _marks(ax, marks)
    return im


def _joint_axes(ax, grid):
    ax.set_xlabel(f"{grid['names'][0]} [rad]")
    ax.set_ylabel(f"{grid['names'][1]} [rad]")
    for axis, v in ((ax.xaxis, grid["x"]), (ax.yaxis, grid["y"])):
        if np.isclose(v[0], -np.pi) and np.isclose(v[-1], np.pi):
            _plot.pi_ticks(axis)


def _marks(ax, marks):
    for k, (x, y) in enumerate(marks or []):
        ax.plot(x, y, "o", ms=7, mfc="white", mec="k", mew=1.2)
        ax.annotate(
            "abcdefgh"[k],
            (x, y),
            xytext=(7, 5),
            textcoords="offset points",
            fontsize=10,
            weight="bold",
            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.85},
        )


def heatmap_figure(path, grid, index, title="", units="N"):
    """Writes a heat map of ``grid[index]`` (from :func:`index_grid`) with a labelled colour bar."""
    with _plot.style():
        fig = _plot.figure(5.6, 4.4)
        ax = fig.add_subplot()
        _draw_map(fig, ax, grid, index, units)
        ax.set_title(title)
        _plot.save_figure(fig, path)


def _chain_points(arm, q, frame_rows):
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


def _axis_label(row, name):
    """``task x (world -y)`` where the task axis is (nearly) a world axis."""
    row = np.asarray(row, float)
    k = int(np.argmax(np.abs(row)))
    if abs(row[k]) > 0.98:
        return f"task {name} (world {'+' if row[k] > 0 else '−'}{'xyz'[k]})"
    return f"task {name}"


def handle_dynamics(dyn):
    """Dynamics of an end point held by a handle fixed in the world (a force sensor).

    The end point does not accelerate, so the load's gravity term is dropped
    (the arm's own weight stays in the bias). With ``inv_mass = 0`` the
    library's load model is the limit of a load that falls with gravity
    (``xdd = gravity``); the two agree where gravity is normal to the task plane.
    """
    import jax.numpy as jnp

    return dyn.replace(gravity=jnp.zeros_like(dyn.gravity))


def clean_jacobian(dyn):
    """Sets Jacobian entries at round-off level (``<= 64 eps max|J|``) to exact zeros.

    The redundant-arm polygon merges all its vertices when a column is ~1e-17
    instead of 0 (its offsets become ~1e17); exact zeros avoid that.
    """
    import jax.numpy as jnp

    J = dyn.jacobian
    tol = 64 * jnp.finfo(J.dtype).eps * jnp.max(jnp.abs(J), (-1, -2), keepdims=True)
    return dyn.replace(jacobian=jnp.where(jnp.abs(J) <= tol, 0, J))


def _polygon(poly, k):
    return np.asarray(poly.vertices[k], float)[: int(poly.count[k])]


def margin_about(poly, k, point):
    """Distance from ``point`` to the nearest edge of polygon ``k``: the force available in every
    direction from there (negative: ``point`` lies outside)."""
    n, b = np.asarray(poly.normals[k], float), np.asarray(poly.offsets[k], float)
    ok = np.isfinite(b) & (np.linalg.norm(n, axis=1) > 0)
    return float(np.min(b[ok] - n[ok] @ np.asarray(point, float)))


# ------------------------------------------------------------------ the peer


def _have_pycapacity():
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


# ------------------------------------------------------------------ figures


def _polytope_panels(path, arm, qs, ime, poly, title, peers=None, extra=None, gravity=None):
    """Per posture: the arm in the task plane (top) and its exact force polygon, ellipse and centre (bottom)."""
    frame = np.asarray(arm.frame, float)
    xl, yl = _axis_label(frame[0], "x"), _axis_label(frame[1], "y")
    with _plot.style():
        fig = _plot.figure(3.7 * len(qs) + 0.3, 7.0)
        axs = fig.subplots(2, len(qs), squeeze=False, height_ratios=[1, 2.1])
        sketches = [_chain_points(arm, q, frame) for q in qs]
        allp = np.concatenate(sketches)
        span = np.max(allp.max(0) - allp.min(0))
        for k in range(len(qs)):
            top, ax = axs[0, k], axs[1, k]
            pts = sketches[k]
            _plot.draw_arm(top, pts)
            top.plot(*pts[-1], "o", color=_plot.BIARTICULAR, ms=6, zorder=5, label="end point")
            if gravity is not None and np.linalg.norm(gravity[:2]) > 1e-9:
                gdir = np.asarray(gravity[:2]) / np.linalg.norm(gravity[:2])
                o = allp.min(0) + 0.1 * span
                top.annotate("", xy=o + 0.18 * span * gdir, xytext=o, arrowprops={"arrowstyle": "->", "color": "0.4"})
                top.text(*(o + 0.05 * span * np.array([1, 0])), "g", color="0.4", fontsize=9)
            pad = 0.08 * span
            top.set_xlim(allp[:, 0].min() - pad, allp[:, 0].max() + pad)
            top.set_ylim(allp[:, 1].min() - pad, allp[:, 1].max() + pad)
            top.set_aspect("equal")
            qtext = ", ".join(f"{x:.2g}" for x in qs[k])
            top.set_title(f"({'abcdefgh'[k]}) q = ({qtext}) rad", fontsize=10 if len(qs[k]) <= 3 else 8.5)
            top.set_xlabel("task x [m]", fontsize=9)
            top.tick_params(labelsize=8)

            v = _polygon(poly, k)
            _plot.draw_polygon(
                ax, v, fill=_plot.BIARTICULAR, color=_plot.BIARTICULAR, lw=1.8, label="exact force polygon"
            )
            _plot.draw_ellipse(
                ax,
                np.asarray(ime.center[k]),
                np.asarray(ime.shape_matrix[k]),
                color="k",
                lw=1.4,
                label="extended IME (ellipse)",
            )
            ax.plot(*np.asarray(ime.center[k]), "k+", ms=9, mew=1.5, label="ellipse centre")
            ax.plot(0, 0, "x", color="0.45", ms=6, mew=1.2, label="zero force")
            if extra is not None:
                _plot.draw_polygon(
                    ax, _polygon(extra["poly"], k), color=_plot.CONVENTIONAL, lw=1.3, ls="--", label=extra["label"]
                )
            if peers is not None and peers[k] is not None:
                pv = peers[k]
                ax.plot(pv[:, 0], pv[:, 1], "o", ms=5.5, mfc="none", mec="0.15", mew=1.0, label="pycapacity vertices")
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{xl} force [N]")
            ax.set_ylabel(f"{yl} force [N]")
            ax.grid(alpha=0.25)
        axs[0, 0].set_ylabel("task y [m]", fontsize=9)
        handles, labels = axs[1, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 6), fontsize=9)
        fig.suptitle(title)
        _plot.save_figure(fig, path)


def _maps_figure(path, grid, title, marks, units="N", ratio=None):
    panels = [("w_m", units), ("w_r", "")]
    with _plot.style():
        fig = _plot.figure(5.0 * (len(panels) + (ratio is not None)) + 0.3, 4.2)
        axs = fig.subplots(1, len(panels) + (ratio is not None), squeeze=False)[0]
        for ax, (index, u) in zip(axs, panels):
            _draw_map(fig, ax, grid, index, u, marks)
        if ratio is not None:
            ax = axs[-1]
            values, label = ratio
            xs, ys = grid["x"], grid["y"]
            dx, dy = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
            norm = _plot.ratio_norm(values)
            im = _plot.heatmap(ax, values, (xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy), cmap="RdBu_r", norm=norm)
            ax.set_aspect("auto")
            cb = fig.colorbar(im, ax=ax, label=label, shrink=0.9)
            ticks = _plot.ratio_ticks(norm)
            cb.set_ticks(ticks, labels=[f"{t:.3g}" for t in ticks])
            cb.minorticks_off()
            _joint_axes(ax, grid)
            _marks(ax, marks)
        fig.suptitle(title)
        _plot.save_figure(fig, path)


def decoupled(act, columns):
    """The actuation with each listed column split into one actuator per joint (same moment arms and bounds).

    Args:
      act: an :class:`~jaxime.Actuation` with batch axes allowed.
      columns: indices of the multi-joint actuators to split.
    """
    from ..core import Actuation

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
    import jax.numpy as jnp

    return Actuation(*(jnp.asarray(np.concatenate(x, -1)) for x in (cols, los, his)), None)


def _stats(x):
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}


def _peer_check(peer_fn, dyn, act, ime, poly, picks):
    """pycapacity's ellipse radii and polygons at postures ``picks``; our radii are ``1 / sigma``, theirs lack ``1 / c_omp``."""
    ell, pol, verts = [], [], {}
    for k in picks:
        J, A = np.asarray(dyn.jacobian[k]), np.asarray(act.alignment[k])
        lo, hi, h = np.asarray(act.lower[k]), np.asarray(act.upper[k]), np.asarray(dyn.bias[k])
        radii, pv = peer_fn(J, A, lo, hi, h)
        with np.errstate(divide="ignore"):
            ours = np.sort(1 / np.asarray(ime.sigma[k])) * float(ime.c_omp[k])
        fin = np.isfinite(ours)
        # At a singular posture both say the ellipse is unbounded along one axis.
        ell.append(
            float(np.max(np.abs(radii[fin] - ours[fin]) / ours[fin]))
            if np.array_equal(fin, np.isfinite(radii))
            else np.inf
        )
        if pv is not None and poly is not None:
            verts[k] = pv
            pol.append(polygon_deviation(_polygon(poly, k), pv))
    return ell, pol, verts


def _human_peer(J, A, lo, hi, h):
    return pycapacity_human(J, A, lo, hi, torque_bias=h)


def _robot_peer(J, A, lo, hi, h):
    # Joint motors: A is diagonal (gear), the joint-torque box is A [lo, hi].
    d = np.diag(A)
    tl, tu = np.minimum(d * lo, d * hi), np.maximum(d * lo, d * hi)
    return pycapacity_robot(J, tl, tu, torque_bias=h)


def _myoelbow(out, quick, peer):
    from ..core import extended_ime_from_dynamics, force_polytope_from_dynamics
    from ..models import MujocoArm

    t0 = time.perf_counter()
    arm = MujocoArm.from_mjcf(packaged_model("myoelbow"), site="wrist", axes="xy", frame="plane")
    t_build = time.perf_counter() - t0
    n = 21 if quick else 41
    qs = np.array([[0.0, 0.4], [0.6, 1.2], [1.2, 2.0]])
    names = ("r_shoulder_elev", "r_elbow_flex")
    t0 = time.perf_counter()
    grid = index_grid(arm, names, n, extra=qs)
    t_eval = time.perf_counter() - t0
    dyn_all = handle_dynamics(grid["dynamics"])
    act_all = grid["actuation"]
    ime_all = extended_ime_from_dynamics(dyn_all, act_all)
    poly_all = force_polytope_from_dynamics(dyn_all, act_all)
    tail = np.arange(n * n, n * n + len(qs))
    ime, poly = take(ime_all, tail), take(poly_all, tail)

    # The same muscles with each bi-articular one split into two mono-articular ones.
    bi = [arm.actuators.index(s) for s in MYOELBOW_BIARTICULAR]
    act_split = decoupled(act_all, bi)
    ime_split = extended_ime_from_dynamics(dyn_all, act_split)
    poly_split = force_polytope_from_dynamics(dyn_all, act_split)
    mono = [i for i in range(arm.n_actuators) if i not in bi]
    shoulder_mono = float(np.max(np.abs(np.asarray(act_all.alignment)[..., 0, mono])))

    centers = np.asarray(ime_all.center)
    m_center = np.array([margin_about(poly_all, k, centers[k]) for k in range(len(centers))])
    m_zero = np.array([margin_about(poly_all, k, np.zeros(2)) for k in range(len(centers))])
    centers_s = np.asarray(ime_split.center)
    m_center_s = np.array([margin_about(poly_split, k, centers_s[k]) for k in range(len(centers_s))])
    m_zero_s = np.array([margin_about(poly_split, k, np.zeros(2)) for k in range(len(centers_s))])

    peers = None
    if peer:
        t0 = time.perf_counter()
        picks = list(np.arange(0, n * n, max(1, (n * n) // 9))) + list(tail)
        ell, pol, verts = _peer_check(_human_peer, dyn_all, act_all, ime_all, poly_all, picks)
        t_peer = (time.perf_counter() - t0) / len(picks)
        peers = [verts[k] for k in tail]

    g = np.asarray(grid["w_m"])
    head = slice(0, n * n)
    ratio = (np.asarray(ime_all.w_m)[head] / np.asarray(ime_split.w_m)[head]).reshape(n, n)
    marks = [tuple(q) for q in qs]
    _maps_figure(
        os.path.join(out, "models_myoelbow_maps.png"),
        grid,
        "myo-sim elbow (6 muscles): wrist force in the arm's plane",
        marks,
        ratio=(ratio, "w_m as modelled / w_m, bi-articulars split"),
    )
    _polytope_panels(
        os.path.join(out, "models_myoelbow_polytopes.png"),
        arm,
        qs,
        ime,
        poly,
        "myo-sim elbow: force on a fixed handle at the wrist (weight and passive muscle force shift the centre)",
        peers=peers,
        extra={"poly": take(poly_split, tail), "label": "bi-articulars split"},
        gravity=np.asarray(arm.frame) @ np.asarray(arm.model.opt.gravity),
    )
    post = {}
    for j, k in enumerate(tail):
        post["abc"[j]] = {
            "q": qs[j].tolist(),
            "c_omp": float(ime_all.c_omp[k]),
            "w_m_N": float(ime_all.w_m[k]),
            "w_r": float(ime_all.w_r[k]),
            "margin_about_centre_N": float(m_center[k]),
            "margin_about_zero_N": float(m_zero[k]),
            "split_w_m_N": float(ime_split.w_m[k]),
            "split_w_r": float(ime_split.w_r[k]),
            "split_margin_about_centre_N": float(m_center_s[k]),
            "center_N": centers[k].round(2).tolist(),
        }
    with np.errstate(divide="ignore", invalid="ignore"):
        nums = {
            "joints": ", ".join(arm.joints),
            "actuators": ", ".join(arm.actuators),
            "plane_normal_world": np.asarray(arm.frame)[2].round(4).tolist(),
            "grid": n,
            "build_s": t_build,
            "grid_eval_s": t_eval,
            "c_omp": _stats(ime_all.c_omp[head]),
            "w_m_N": _stats(g),
            "w_r": _stats(ime_all.w_r[head]),
            "margin_about_centre_N": _stats(m_center[head]),
            "split_w_m_N": _stats(ime_split.w_m[head]),
            "split_w_r": _stats(ime_split.w_r[head]),
            "split_margin_about_centre_N": _stats(m_center_s[head]),
            "w_m_modelled_over_split": _stats(ratio),
            "w_r_modelled_minus_split": _stats(np.asarray(ime_all.w_r)[head] - np.asarray(ime_split.w_r)[head]),
            "margin_modelled_over_split": _stats(m_center[head] / m_center_s[head]),
            "postures_where_zero_force_is_reachable": int(np.sum(m_zero[head] >= 0)),
            "split_postures_where_zero_force_is_reachable": int(np.sum(m_zero_s[head] >= 0)),
            "largest_shoulder_moment_arm_of_mono_muscles_m": shoulder_mono,
            "postures": post,
        }
    if peer:
        nums["pycapacity_postures"] = len(picks)
        nums["pycapacity_s_per_posture"] = t_peer
        nums["pycapacity_ellipse_radii_max_rel_dev"] = max(ell)
        nums["pycapacity_polygon_max_rel_dev"] = max(pol)
    return nums


def _robot(out, quick, peer, name, body, map_joints, map_axes, poly_axes, qs, title):
    from ..core import extended_ime_from_dynamics, force_polytope_from_dynamics
    from ..models import MujocoArm

    path = packaged_model(name)
    t0 = time.perf_counter()
    arm = MujocoArm.from_mjcf(path, body=body, axes=map_axes)
    t_build = time.perf_counter() - t0
    n = 21 if quick else 41
    t0 = time.perf_counter()
    grid = index_grid(arm, map_joints, n)
    t_eval = time.perf_counter() - t0
    parm = arm if poly_axes == map_axes else MujocoArm.from_mjcf(path, body=body, axes=poly_axes)
    qs_full = np.tile(np.asarray(parm.default_q, float), (len(qs), 1))
    for k, q in enumerate(qs):
        for jn, v in q.items():
            qs_full[k, parm.joints.index(jn)] = v
    dyn, act = parm.evaluate(qs_full)
    dyn = clean_jacobian(handle_dynamics(dyn))
    ime = extended_ime_from_dynamics(dyn, act)
    poly = force_polytope_from_dynamics(dyn, act)

    peers = None
    if peer:
        t0 = time.perf_counter()
        picks = list(np.arange(0, n * n, max(1, (n * n) // 9)))
        dg = handle_dynamics(grid["dynamics"])
        ell, _, _ = _peer_check(_robot_peer, dg, grid["actuation"], grid["ime"], None, picks)
        ell2, pol, verts = _peer_check(_robot_peer, dyn, act, ime, poly, range(len(qs)))
        t_peer = (time.perf_counter() - t0) / (len(picks) + len(qs))
        peers = [verts[k] for k in range(len(qs))]

    marks = [(q.get(map_joints[0], 0.0), q.get(map_joints[1], 0.0)) for q in qs] if poly_axes == map_axes else None
    _maps_figure(
        os.path.join(out, f"models_{name}_maps.png"), grid, f"{title}: end-point force ({''.join(map_axes)})", marks
    )
    _polytope_panels(
        os.path.join(out, f"models_{name}_polytopes.png"),
        parm,
        qs_full,
        ime,
        poly,
        f"{title}: end-point force in the {''.join(poly_axes)} plane, fixed handle",
        peers=peers,
    )
    nums = {
        "joints": ", ".join(arm.joints),
        "map_axes": "".join(map_axes),
        "grid": n,
        "build_s": t_build,
        "grid_eval_s": t_eval,
        "c_omp": _stats(grid["c_omp"]),
        "w_m_N": _stats(grid["w_m"]),
        "w_r": _stats(grid["w_r"]),
        "postures": {
            "abcdefgh"[k]: {
                "q": qs_full[k].round(4).tolist(),
                "w_m_N": float(ime.w_m[k]),
                "w_r": float(ime.w_r[k]),
                "margin_about_centre_N": margin_about(poly, k, np.asarray(ime.center[k])),
            }
            for k in range(len(qs))
        },
    }
    if peer:
        nums["pycapacity_postures"] = len(picks) + len(qs)
        nums["pycapacity_s_per_posture"] = t_peer
        nums["pycapacity_ellipsoid_radii_max_rel_dev"] = max(ell + ell2)
        nums["pycapacity_polygon_max_rel_dev"] = max(pol)
    return nums


CAPTIONS = {
    "models_myoelbow_maps.png": "myo-sim elbow, wrist force in the plane normal to the mean of its two hinge axes: w_m and w_r over shoulder x elbow, and w_m as modelled over w_m with each bi-articular muscle split into two independent mono-articular ones (same moment arms and force ranges).",
    "models_myoelbow_polytopes.png": "myo-sim elbow at postures a-c (marked on the maps): the arm in its plane, the exact force polygon on a fixed handle (filled), the extended IME, pycapacity's polygon vertices (circles) and the polygon with the bi-articulars split (dashed). Where zero force (x) lies outside the polygon the muscles cannot hold the arm still against its weight and their passive forces.",
    "models_reacher_maps.png": "gymnasium reacher (2 joint motors, gear 200, |ctrl| <= 1): fingertip force indices over both joints in its horizontal xy plane; w_m depends on joint1 only.",
    "models_reacher_polytopes.png": "gymnasium reacher: fingertip force polygons and ellipses, with pycapacity's polygon vertices (circles).",
    "models_pusher_maps.png": "gymnasium pusher (7 joint motors, |tau| <= 2 N m): w_m and w_r of the 3-D force ellipsoid (xyz) over shoulder lift x elbow flex, the other joints at zero.",
    "models_pusher_polytopes.png": "gymnasium pusher: force polygons in the horizontal xy plane (7 joints, redundant), with pycapacity's vertices (circles).",
}


def mujoco_model_figures(out_dir, quick=False):
    """Writes the models' figures into ``out_dir`` and returns their key numbers.

    Raises:
      ImportError: ``myo-sim`` or ``gymnasium`` (the ``models`` extra) is missing.
    """
    for name in MODELS:
        packaged_model(name)
    os.makedirs(out_dir, exist_ok=True)
    peer = _have_pycapacity()
    numbers = {"pycapacity": "compared" if peer else "not installed (pip install 'jaxime[peers]')"}
    runs = (
        ("myoelbow", lambda: _myoelbow(out_dir, quick, peer)),
        (
            "reacher",
            lambda: _robot(
                out_dir,
                quick,
                peer,
                "reacher",
                "fingertip",
                ("joint0", "joint1"),
                ("x", "y"),
                ("x", "y"),
                [{"joint0": 0.0, "joint1": 0.3}, {"joint0": 0.5, "joint1": 1.5}, {"joint0": 1.0, "joint1": 2.6}],
                "gymnasium reacher",
            ),
        ),
        (
            "pusher",
            lambda: _robot(
                out_dir,
                quick,
                peer,
                "pusher",
                "tips_arm",
                ("r_shoulder_lift_joint", "r_elbow_flex_joint"),
                ("x", "y", "z"),
                ("x", "y"),
                [
                    {"r_shoulder_lift_joint": 0.0, "r_elbow_flex_joint": -0.5},
                    {"r_shoulder_lift_joint": 0.5, "r_elbow_flex_joint": -1.2},
                    {"r_shoulder_pan_joint": 0.6, "r_shoulder_lift_joint": 0.2, "r_elbow_flex_joint": -2.0},
                ],
                "gymnasium pusher",
            ),
        ),
    )
    for name, run in runs:
        t = time.perf_counter()
        numbers[name] = run()
        numbers[name]["total_s"] = time.perf_counter() - t
    numbers["captions"] = dict(CAPTIONS)
    return numbers
