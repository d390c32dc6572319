"""Simulated forces against the theory: commands, predictions, errors, and the paper's two set-ups.

A command is a vector of actuator torques ``tau_act`` (``(..., M)``). The
theory predicts the end-point force ``F = F_bias + Q^-1 A tau_act`` (``F_bias``
from :func:`~jaxime.extended_ime`, ``Q = J^T + M J^-1 / Mp``), whose extreme
values form :func:`~jaxime.force_polytope`. The commands here hit that polygon
where it matters: at its vertices (the corners of the actuator bounds that
generate the torque zonotope's vertices), along its edges, at its support
point in a given direction, and on the inscribed torque ellipse (whose image
is the extended IME's boundary).
"""

import numpy as np

import jax.numpy as jnp

from ..core import Actuation, torque_ellipse, zonotope_vertex_signs
from ..core.internal import linalg as la
from ..planar import PAPER_POSTURES, PlanarArm, dynamics, experiment_actuations, extended_ime, force_polytope, simulation_actuations
from ._simulate import mjx_arm, simulate_load_forces, simulate_sensor_forces

#: Section III's arm is drawn at this posture (the paper does not give one) [rad].
FIG5_POSTURE = (np.pi / 6, 2 * np.pi / 3)
#: The 40 force directions of the paper's Section IV (theta_msl evenly in [0, 2 pi)).
SENSOR_DIRECTIONS = 40


def _corner(actuation, s):
    """The corner of the bounds with signs ``s``: ``upper`` where ``s > 0``, else ``lower``."""
    return jnp.where(s > 0, actuation.upper[..., None, :], actuation.lower[..., None, :])


def vertex_commands(actuation):
    """Corners of the actuator bounds whose joint torques are the zonotope's vertices, in order.

    Row ``k`` drives the joints with ``zonotope_vertices(actuation)[..., k, :]``
    (``A @ row_k``); consecutive rows differ in one actuator, the one whose
    generator is the edge between the two vertices. The force polygon's vertex
    for row ``k`` is ``F_bias + Q^-1 A row_k``.

    Args:
      actuation: an :class:`~jaxime.Actuation` on 2 joints.

    Returns:
      ``(..., 2M, M)`` commands [N m].
    """
    if actuation.n_joints != 2:
        raise ValueError(f"actuation: vertex commands need N = 2 joints, got {actuation.n_joints}")
    return _corner(actuation, zonotope_vertex_signs(actuation))


def edge_commands(actuation, per_edge=3):
    """Commands evenly along each edge of the polygon (vertices excluded), ``(..., 2M * per_edge, M)``.

    Along an edge only the actuator of that edge's generator changes, so the
    interpolated commands stay within the bounds and their forces on the edge.
    """
    c = vertex_commands(actuation)
    nxt = jnp.roll(c, -1, axis=-2)
    t = (jnp.arange(1, per_edge + 1, dtype=c.dtype) / (per_edge + 1))[:, None, None]
    pts = c[..., None, :, :] + t * (nxt - c)[..., None, :, :]  # (..., per_edge, 2M, M)
    pts = jnp.swapaxes(pts, -3, -2)
    return pts.reshape(pts.shape[:-3] + (-1, pts.shape[-1]))


def _force_map(arm, q, qd, inv_mass):
    """``Q^-1 = J K^-1`` at each posture, ``K = J^T J + inv_mass M`` (``J^-T`` at ``inv_mass = 0``)."""
    dyn = dynamics(arm, q, qd)
    J, M = dyn.jacobian, dyn.mass_matrix
    b = jnp.asarray(inv_mass, J.dtype)[..., None, None]
    K = la.mm(la.mT(J), J) + b * M
    return la.mm(J, la.inv(K))


def support_commands(arm, actuation, q, directions, qd=None, inv_mass=0.0):
    """The commands that maximise the force along each direction: the polygon's support points.

    ``u . F`` over the polygon is largest where ``(Q^-T u) . A tau_act`` is, so
    each actuator goes to ``upper`` where ``A^T Q^-T u > 0`` and to ``lower``
    elsewhere: a corner of the bounds, and the polygon's vertex in direction ``u``.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`.
      actuation: an :class:`~jaxime.Actuation`.
      q: ``(..., 2)`` postures [rad].
      directions: ``(..., D, 2)`` directions (any length), or ``(D,)`` angles [rad].
      qd: ``(..., 2)`` velocities or ``None``.
      inv_mass: ``1 / Mp`` (0: the force sensor).

    Returns:
      ``(..., D, M)`` commands [N m].
    """
    dtype = arm.lengths.dtype
    q = jnp.asarray(q, dtype)
    qd = None if qd is None else jnp.asarray(qd, dtype)
    u = jnp.asarray(directions, dtype)
    if u.ndim == 1:
        u = jnp.stack([jnp.cos(u), jnp.sin(u)], -1)
    t = _force_map(arm, q, qd, inv_mass)  # (..., 2, 2)
    w = la.mv(la.mT(t)[..., None, :, :], u)  # Q^-T u, (..., D, 2)
    proj = la.mv(la.mT(actuation.alignment)[..., None, :, :], w)  # (..., D, M)
    return _corner(actuation, jnp.sign(proj))


def predicted_forces(arm, actuation, q, ctrl, qd=None, inv_mass=0.0):
    """The theory's end-point force ``F_bias + Q^-1 A tau_act``, with ``tau_act`` clipped to the bounds.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`.
      actuation: an :class:`~jaxime.Actuation`.
      q: ``(..., 2)`` postures; ``qd`` the same or ``None``.
      ctrl: ``(..., M)`` commands [N m] (clipped, as MuJoCo does).
      inv_mass: ``(...)`` ``1 / Mp`` [1/kg], 0 for the force sensor.

    Returns:
      ``(F (..., 2), F_bias (..., 2))`` [N] over the broadcast batch; not finite
      at a singular posture with ``inv_mass = 0`` (no finite force there).
    """
    if arm.n_links != 2:
        raise ValueError(f"arm: the comparison needs a 2-link arm (a redundant simulated arm picks its own qdd), got {arm.n_links} links")
    dtype = arm.lengths.dtype
    q = jnp.asarray(q, dtype)
    qd = None if qd is None else jnp.asarray(qd, dtype)
    ctrl = jnp.clip(jnp.asarray(ctrl, dtype), actuation.lower, actuation.upper)
    inv_mass = jnp.asarray(inv_mass, dtype)
    bias = extended_ime(arm, actuation, q, qd, inv_mass).bias
    tau = la.mv(actuation.alignment, ctrl)
    force = bias + la.mv(_force_map(arm, q, qd, inv_mass), tau)
    return force, jnp.broadcast_to(bias, force.shape)


def ellipse_commands(actuation, count=24, weighting="min-norm"):
    """Commands whose joint torques lie on the inscribed torque ellipse's boundary.

    ``tau_k = center + shape^(1/2) (cos t_k, sin t_k)``; with more actuators
    than joints the command is not unique, and the one taken is the feasible
    command of smallest largest normalised torque (a small linear program):
    the ellipse is inscribed, so one within the bounds always exists.

    Args:
      actuation: an :class:`~jaxime.Actuation` on 2 joints (no batch axes).
      count: number of points, evenly in angle.

    Returns:
      ``(ctrl (count, M), tau (count, 2))`` as numpy float64 arrays.

    Raises:
      ValueError: if a point needs a command outside the bounds (the ellipse is not inscribed).
    """
    from scipy.optimize import linprog

    ell = torque_ellipse(actuation, weighting)
    shape = np.asarray(ell.shape_matrix, float)
    w, v = np.linalg.eigh(0.5 * (shape + shape.T))
    root = v * np.sqrt(np.clip(w, 0, None))
    t = 2 * np.pi * np.arange(count) / count
    tau = np.asarray(ell.center, float) + np.stack([np.cos(t), np.sin(t)], 1) @ root.T
    a = np.asarray(actuation.alignment, float)
    lo, hi = np.asarray(actuation.lower, float), np.asarray(actuation.upper, float)
    mid, half = (lo + hi) / 2, (hi - lo) / 2
    m = a.shape[1]
    # Variables (v, s): tau_act = mid + half v, |v_i| <= s, minimise s.
    c = np.zeros(m + 1)
    c[-1] = 1
    a_eq = np.concatenate([a * half, np.zeros((a.shape[0], 1))], 1)
    eye = np.eye(m)
    a_ub = np.block([[eye, -np.ones((m, 1))], [-eye, -np.ones((m, 1))]])
    ctrl = np.empty((count, m))
    for k in range(count):
        res = linprog(c, A_ub=a_ub, b_ub=np.zeros(2 * m), A_eq=a_eq, b_eq=tau[k] - a @ mid, bounds=[(None, None)] * (m + 1))
        if not res.success or res.x[-1] > 1 + 1e-9:
            level = f" (level {res.x[-1]:.6g} > 1)" if res.success else ""
            raise ValueError(f"actuation: torque-ellipse point {k} needs a command outside the bounds{level}")
        ctrl[k] = np.clip(mid + half * res.x[:m], lo, hi)
    return ctrl, tau


def relative_error(force, expected, bias):
    """``|F - F_expected| / max(|F_expected|, |F_expected - F_bias|)``, ``(...)``.

    The larger of the force and its actuated part, so that a small total force
    (a bias cancelling the actuators) does not inflate the error.
    """
    f, e, b = (np.asarray(x, float) for x in (force, expected, bias))
    scale = np.maximum(np.linalg.norm(e, axis=-1), np.linalg.norm(e - b, axis=-1))
    return np.linalg.norm(f - e, axis=-1) / np.where(scale > 0, scale, 1)


def _ellipse_level(center, matrix, force):
    """``(F - c)^T G (F - c)``: 1 on the extended IME's boundary, ``(...)``."""
    d = force - center
    return np.einsum("...i,...ij,...j->...", d, matrix, d)


# ---------------------------------------------------------------- set-up 1


def check_load(arm, actuation, q, qd, load_mass, *, per_edge=3, ellipse_count=24):
    """Set-up 1 for one arm and actuation over postures x velocities x load masses x commands.

    The commands are the polygon's vertices, ``per_edge`` points along each
    edge and ``ellipse_count`` points on the inscribed torque ellipse; all of
    them run in one :func:`~jaxime.simulate_load_forces` call.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`; actuation: an :class:`~jaxime.Actuation`.
      q: ``(P, 2)`` postures; qd: ``(V, 2)`` velocities; load_mass: ``(L,)`` [kg].

    Returns:
      A dict of ``(P, V, L, C)``-shaped numpy arrays: ``force`` (simulated),
      ``acceleration`` (the load's ``xdd``), ``qacc``, ``expected``, ``bias``, ``rel_error``, ``level`` (the ellipse's quadratic
      form at each force), ``kind`` (``(C,)``: 0 vertex, 1 edge, 2 ellipse),
      ``clipped``; and ``vertex_error`` ``(P, V, L)``: the largest distance from a
      :func:`~jaxime.force_polytope` vertex to the simulated vertex forces,
      relative to the polygon's size.
    """
    dtype = arm.lengths.dtype
    q, qd, mp = (np.asarray(x, float) for x in (q, qd, load_mass))
    cv = np.asarray(vertex_commands(actuation))
    ce = np.asarray(edge_commands(actuation, per_edge))
    cl, _ = ellipse_commands(actuation, ellipse_count)
    ctrl = np.concatenate([cv, ce, cl])
    kind = np.repeat([0, 1, 2], [len(cv), len(ce), len(cl)])
    qb = q[:, None, None, None, :]
    qdb = qd[None, :, None, None, :]
    mb = mp[None, None, :, None]
    sim = mjx_arm(arm, actuation, load_mass=float(mp[0]))
    out = simulate_load_forces(sim, jnp.asarray(qb, dtype), jnp.asarray(qdb, dtype), jnp.asarray(ctrl, dtype), jnp.asarray(mb, dtype))
    expected, bias = predicted_forces(arm, actuation, qb, ctrl, qdb, 1.0 / mb)
    ime = extended_ime(arm, actuation, jnp.asarray(q[:, None, None, :]), jnp.asarray(qd[None, :, None, :]), jnp.asarray(1.0 / mp[None, None, :]))
    poly = force_polytope(arm, actuation, jnp.asarray(q[:, None, None, :]), jnp.asarray(qd[None, :, None, :]), jnp.asarray(1.0 / mp[None, None, :]))
    force = np.asarray(out.force)
    level = _ellipse_level(np.asarray(ime.center)[..., None, :], np.asarray(ime.matrix)[..., None, :, :], force)
    # Every polygon vertex must be reached by a simulated vertex force.
    pv, fv = np.asarray(poly.vertices), force[..., kind == 0, :]
    dist = np.min(np.linalg.norm(pv[..., :, None, :] - fv[..., None, :, :], axis=-1), axis=-1)
    size = np.max(np.linalg.norm(np.asarray(poly.vertices) - np.asarray(poly.center)[..., None, :], axis=-1), -1)
    return {
        "force": force,
        "acceleration": np.asarray(out.acceleration),
        "qacc": np.asarray(out.qacc),
        "expected": np.asarray(expected),
        "bias": np.asarray(bias),
        "rel_error": relative_error(force, expected, bias),
        "level": level,
        "kind": kind,
        "clipped": np.asarray(out.clipped),
        "vertex_error": np.max(dist, -1) / size,
        "polygon": (np.asarray(poly.vertices), np.asarray(poly.count)),
        "ellipse": (np.asarray(ime.center), np.asarray(ime.shape_matrix)),
    }


# ---------------------------------------------------------------- set-up 2


def _union(actuations):
    """One actuation whose columns are all the distinct columns of ``actuations``, and the maps to it.

    Returns ``(union, index)``: ``index[name][i]`` is the union column of that
    actuation's column ``i``. The union's bounds only need to be a valid range
    (per-sample bounds replace them in the simulation).
    """
    cols, index = [], {}
    for name, act in actuations.items():
        a = np.asarray(act.alignment, float)
        idx = []
        for i in range(a.shape[1]):
            hit = [j for j, c in enumerate(cols) if np.array_equal(c, a[:, i])]
            if not hit:
                cols.append(a[:, i])
                hit = [len(cols) - 1]
            idx.append(hit[0])
        index[name] = idx
    m = len(cols)
    lo, hi = np.zeros(m), np.zeros(m)
    for name, act in actuations.items():
        lo[index[name]] = np.minimum(lo[index[name]], np.asarray(act.lower, float))
        hi[index[name]] = np.maximum(hi[index[name]], np.asarray(act.upper, float))
    hi = np.where(hi > lo, hi, lo + 1)
    return Actuation.create(np.stack(cols, 1), lower=lo, upper=hi), index


def check_sensor(arm, actuations, postures, *, directions=SENSOR_DIRECTIONS, steps=None):
    """Set-up 2 for several actuator sets (sharing one model) and postures, in one batch.

    For each actuator set, posture and each of ``directions`` angles evenly in
    ``[0, 2 pi)``, the command is :func:`support_commands`; the sensor reading
    after settling is compared with the polygon vertex that command generates.

    Args:
      arm: a 2-link :class:`~jaxime.PlanarArm`.
      actuations: ``{name: Actuation}``; their columns are merged into one model.
      postures: ``{name: (2,)}`` [rad].
      steps: settling steps (default 400, 0.2 s).

    Returns:
      A dict: ``rows`` (one per set and posture: ``max_rel_error``,
      ``mean_rel_error``, ``max_drift`` [m], ``clipped``), and per
      ``(set, posture)`` the arrays ``force``, ``expected``, ``rel_error``,
      ``qfrc_constraint``, ``ctrl`` (the set's commands), ``polygon`` and
      ``ellipse`` for the figures.
    """
    union, index = _union(actuations)
    m = union.n_actuators
    dtype = arm.lengths.dtype
    angles = 2 * np.pi * np.arange(directions) / directions
    keys, qs, ctrls, los, his, expected = [], [], [], [], [], []
    for aname, act in actuations.items():
        idx = index[aname]
        for pname, q in postures.items():
            q = np.asarray(q, float)
            c = np.asarray(support_commands(arm, act, jnp.asarray(q, dtype), jnp.asarray(angles, dtype)))
            full = np.zeros((directions, m))
            full[:, idx] = c
            lo, hi = np.zeros(m), np.zeros(m)
            lo[idx], hi[idx] = np.asarray(act.lower), np.asarray(act.upper)
            f, _ = predicted_forces(arm, act, q, c)
            keys.append((aname, pname))
            qs.append(np.broadcast_to(q, (directions, 2)))
            ctrls.append(full)
            los.append(np.broadcast_to(lo, (directions, m)))
            his.append(np.broadcast_to(hi, (directions, m)))
            expected.append(np.asarray(f))
    sim = mjx_arm(arm, union, sensor=True)
    kw = {} if steps is None else {"steps": steps}
    out = simulate_sensor_forces(
        sim, jnp.asarray(np.stack(qs), dtype), jnp.asarray(np.stack(ctrls), dtype),
        lower=jnp.asarray(np.stack(los), dtype), upper=jnp.asarray(np.stack(his), dtype), **kw,
    )
    force, expected = np.asarray(out.force), np.stack(expected)
    err = relative_error(force, expected, np.zeros_like(expected))
    rows, cases = [], {}
    for i, (aname, pname) in enumerate(keys):
        act, q = actuations[aname], np.asarray(postures[pname], float)
        poly = force_polytope(arm, act, jnp.asarray(q, dtype))
        ime = extended_ime(arm, act, jnp.asarray(q, dtype))
        rows.append({
            "actuation": aname, "posture": pname, "q": q.tolist(), "readings": directions,
            "max_rel_error": float(err[i].max()), "mean_rel_error": float(err[i].mean()),
            "max_drift": float(np.asarray(out.drift)[i].max()), "clipped": int(np.asarray(out.clipped)[i].sum()),
        })
        cases[(aname, pname)] = {
            "force": force[i], "expected": expected[i], "rel_error": err[i],
            "qfrc_constraint": np.asarray(out.qfrc_constraint)[i], "ctrl": ctrls[i][:, index[aname]],
            "polygon": (np.asarray(poly.vertices), int(poly.count)),
            "ellipse": (np.asarray(ime.center), np.asarray(ime.shape_matrix)),
        }
    return {"rows": rows, "cases": cases, "max_rel_error": float(err.max())}


# ---------------------------------------------------------------- the paper's arms


def _regular_postures(count, seed=0):
    """Postures away from the singular q2 = 0, pi: the Fig. 5 posture and random ones."""
    rng = np.random.default_rng(seed)
    q = np.stack([rng.uniform(-np.pi, np.pi, count), rng.choice([-1, 1], count) * rng.uniform(0.4, np.pi - 0.4, count)], 1)
    return np.concatenate([np.asarray([FIG5_POSTURE]), q])


def _load_row(r, sel, case, aname):
    """Summary of the ``sel`` velocities of a :func:`check_load` result."""
    ell = r["kind"] == 2
    level = r["level"][:, sel]
    return {
        "case": case, "actuation": aname, "samples": int(r["rel_error"][:, sel].size),
        "max_rel_error": float(r["rel_error"][:, sel].max()),
        "max_vertex_error": float(r["vertex_error"][:, sel].max()),
        "max_ellipse_error": float(np.abs(level[..., ell] - 1).max()),
        "min_boundary_level": float(level[..., ~ell].min()),
        "clipped": int(r["clipped"][:, sel].sum()),
    }


def verify_load(quick=False):
    """Set-up 1 on the simulation arm (Table I), conventional 1/1 and bi-articular 2/3 each.

    Cases: horizontal plane at rest (the paper's), the same moving, and a
    vertical plane under gravity at rest and moving (``quick``: the horizontal plane only); load masses 0.5 kg (the
    paper's), 0.1, 2 and 10 kg; commands at the polygon's vertices, along its
    edges and on the torque ellipse. One simulation call per plane and actuation.

    Returns:
      A dict: ``rows`` (one per case and actuation: the largest relative error
      against ``F_bias + Q^-1 A tau_act``, against the polygon's vertices, and of
      the ellipse's quadratic form on the torque-ellipse commands), ``max_rel_error``,
      and ``figure`` (the Fig. 5 data: horizontal, at rest, 0.5 kg, ``FIG5_POSTURE``).
    """
    q = _regular_postures(1 if quick else 6)
    qd = np.array([[0.0, 0.0], [1.5, -2.0], [-0.7, 3.0]])
    masses = np.array([0.5, 0.1, 2.0, 10.0])
    rows, figure = [], {}
    for aname, act in simulation_actuations().items():
        planes = (("horizontal", (0.0, 0.0)),) if quick else (("horizontal", (0.0, 0.0)), ("vertical", (0.0, -9.81)))
        for plane, gravity in planes:
            arm = PlanarArm.paper_simulation(gravity=gravity)
            r = check_load(arm, act, q, qd, masses, per_edge=2 if quick else 4, ellipse_count=12 if quick else 36)
            rows.append(_load_row(r, slice(0, 1), f"{plane}, at rest", aname))
            rows.append(_load_row(r, slice(1, None), f"{plane}, moving", aname))
            if plane == "horizontal":
                figure[aname] = {
                    "force": r["force"][0, 0, 0], "kind": r["kind"],
                    "polygon": (r["polygon"][0][0, 0, 0], r["polygon"][1][0, 0, 0]),
                    "ellipse": (r["ellipse"][0][0, 0, 0], r["ellipse"][1][0, 0, 0]),
                }
    order = {c: i for i, c in enumerate(["horizontal, at rest", "horizontal, moving", "vertical, at rest", "vertical, moving"])}
    rows.sort(key=lambda r: order[r["case"]])
    return {"rows": rows, "max_rel_error": max(r["max_rel_error"] for r in rows), "figure": figure}


def verify_sensor(quick=False, steps=None):
    """Set-up 2 on the experimental arm (Table IV): its three actuator sets at its three postures, one batch."""
    arm = PlanarArm.paper_experiment()
    return check_sensor(arm, experiment_actuations(), PAPER_POSTURES, directions=12 if quick else SENSOR_DIRECTIONS, steps=steps)
