"""Figures and numbers for MuJoCo models written by others: heat maps, force polygons, a peer's view.

The myo-sim elbow (two joints, six muscles, three of them bi-articular) and gymnasium's
reacher (planar, two joint motors) and pusher (seven joint motors), through MJX; where
pycapacity is installed, its ellipsoids and polytopes of the same arms are compared. Every
polygon is at the held end point (``inv_mass = 0``: a handle fixed in the world), at rest.
"""

import os
import time

import numpy as np

from ..core import extended_ime_from_dynamics, force_polytope_from_dynamics
from ._model_plots import maps_figure, polytope_panels
from ._mujoco import MODELS, MYOELBOW_BIARTICULAR, clean_jacobian, decoupled, index_grid, packaged_model, take
from ._peers import have_pycapacity, human_peer, peer_check, robot_peer


def _stats(x):
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}


def _myoelbow(out, quick, peer):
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
    dyn_all, act_all = grid.dynamics, grid.actuation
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
    # The force in every direction about the ellipse's centre (the inradius) and about zero force.
    m_center, m_zero = np.asarray(poly_all.inradius), np.asarray(poly_all.zero_margin)
    m_center_s, m_zero_s = np.asarray(poly_split.inradius), np.asarray(poly_split.zero_margin)

    peers = None
    if peer:
        t0 = time.perf_counter()
        picks = list(np.arange(0, n * n, max(1, (n * n) // 9))) + list(tail)
        ell, pol, verts = peer_check(human_peer, dyn_all, act_all, ime_all, poly_all, picks)
        t_peer = (time.perf_counter() - t0) / len(picks)
        peers = [verts[k] for k in tail]

    g = np.asarray(grid.w_m)
    head = slice(0, n * n)
    ratio = (np.asarray(ime_all.w_m)[head] / np.asarray(ime_split.w_m)[head]).reshape(n, n)
    marks = [tuple(q) for q in qs]
    maps_figure(
        os.path.join(out, "models_myoelbow_maps.png"),
        grid,
        "myo-sim elbow (6 muscles): wrist force in the arm's plane",
        marks,
        ratio=(ratio, "w_m as modelled / w_m, bi-articulars split"),
    )
    polytope_panels(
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
            "postures_where_zero_force_is_reachable": int(np.sum(m_zero[head] > 0)),
            "split_postures_where_zero_force_is_reachable": int(np.sum(m_zero_s[head] > 0)),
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
    dyn = clean_jacobian(dyn)
    ime = extended_ime_from_dynamics(dyn, act)
    poly = force_polytope_from_dynamics(dyn, act)

    peers = None
    if peer:
        t0 = time.perf_counter()
        picks = list(np.arange(0, n * n, max(1, (n * n) // 9)))
        ell, _, _ = peer_check(robot_peer, grid.dynamics, grid.actuation, grid.ime, None, picks)
        ell2, pol, verts = peer_check(robot_peer, dyn, act, ime, poly, range(len(qs)))
        t_peer = (time.perf_counter() - t0) / (len(picks) + len(qs))
        peers = [verts[k] for k in range(len(qs))]

    marks = [(q.get(map_joints[0], 0.0), q.get(map_joints[1], 0.0)) for q in qs] if poly_axes == map_axes else None
    maps_figure(
        os.path.join(out, f"models_{name}_maps.png"), grid, f"{title}: end-point force ({''.join(map_axes)})", marks
    )
    polytope_panels(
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
        "c_omp": _stats(grid.c_omp),
        "w_m_N": _stats(grid.w_m),
        "w_r": _stats(grid.w_r),
        "postures": {
            "abcdefgh"[k]: {
                "q": qs_full[k].round(4).tolist(),
                "w_m_N": float(ime.w_m[k]),
                "w_r": float(ime.w_r[k]),
                "margin_about_centre_N": float(poly.inradius[k]),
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
    peer = have_pycapacity()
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
