"""The two set-ups for one arm: commands, one MJX simulation, the theory's forces and sets, the errors.

Set-up 1 (:func:`check_loads`): a load on the end point. For each actuator set
and reading the commands hit the force polytope at its vertices, along its
edges and on its extended IME; MJX's forces are compared with the theory's
(:func:`~jaxime.sim.predicted_forces`). Set-up 2 (:func:`check_sensor`): a force
sensor holds the end point, the arm is at rest, and each command maximises the
force in one direction (a polytope vertex); the sensor's reading after settling
is compared with that vertex. A redundant arm is read through the min-norm
reading there (static equilibrium), with ``N - 2`` joints held so that its
self-motion stays still; the torque those holds carry is reported (near 0: the
command holds the posture by itself).

The actuator sets of one call share one model (its actuators are all their
distinct columns, per-sample bounds fix the others at 0) and one simulation.
"""

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ..core import Actuation, torque_ellipse
from ..core.internal import linalg as la
from ..planar import PlanarArm, extended_ime, force_polytope
from ._commands import _ellipse_torques, _ime_torques, _support_from, _vertex_from, interpolate_edges
from ._compile import _run
from ._predict import _load_maps, _predict_from, check_reading
from ._results import LoadCheck, SensorCase, SensorCheck, SensorRow
from ._simulate import SETTLE_STEPS, mjx_arm, simulate_load_forces, simulate_sensor_forces
from ._zonotope import torque_commands

#: The 40 force directions of the paper's Section IV (theta_msl evenly in [0, 2 pi)).
SENSOR_DIRECTIONS = 40
#: A redundant arm's sensor model steps this many times finer than ``SENSOR_TIMESTEP``, and its
#: holding constraint's time constant is as many times shorter (``mjx_arm``'s ``refine``).
REDUNDANT_REFINE = 5
#: The name of an arm that is none of the verification's own.
CUSTOM_ARM = "custom"


def relative_error(force: np.ndarray, expected: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """``|F - F_expected| / max(|F_expected|, |F_expected - F_bias|)``, ``(...)``.

    The larger of the force and its actuated part, so that a small total force
    (a bias cancelling the actuators) does not inflate the error.
    """
    f, e, b = (np.asarray(x, float) for x in (force, expected, bias))
    scale = np.maximum(np.linalg.norm(e, axis=-1), np.linalg.norm(e - b, axis=-1))
    return np.linalg.norm(f - e, axis=-1) / np.where(scale > 0, scale, 1)


def _union(actuations):
    """One actuation whose columns are all the distinct columns of ``actuations``, and the maps to it.

    Returns ``(union, index)``: ``index[name][i]`` is the union column of that
    actuation's column ``i``. The union's bounds only need to be a valid range
    holding 0 (per-sample bounds replace them in the simulation).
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


def _embed(ctrl, lower, upper, idx, m):
    """A set's commands and bounds on the union's ``m`` actuators (others fixed at ``[0, 0]``)."""
    full = np.zeros(ctrl.shape[:-1] + (m,))
    full[..., idx] = ctrl
    lo, hi = np.zeros(m), np.zeros(m)
    lo[idx], hi[idx] = np.asarray(lower, float), np.asarray(upper, float)
    return full, lo, hi


def _actuation_map(actuations):
    if isinstance(actuations, Actuation):
        return {"actuation": actuations}
    if not isinstance(actuations, Mapping) or not actuations:
        raise TypeError(
            "actuations: expected an Actuation or a non-empty mapping name -> Actuation, "
            f"got {type(actuations).__name__}"
        )
    for name, act in actuations.items():
        if not isinstance(act, Actuation):
            raise TypeError(f"actuations[{name!r}]: expected a jaxime.Actuation, got {type(act).__name__}")
    return dict(actuations)


def _rows(name, x, n):
    x = np.asarray(x, float)
    x = x.reshape(1, -1) if x.ndim == 1 else x
    if x.ndim != 2 or x.shape[1] != n:
        raise ValueError(f"{name}: expected shape (K, {n}) or ({n},) for a {n}-link arm, got {np.shape(x)}")
    return x


def _load_block(arm, act, qb, qdb, ib, *, reading, per_edge, ellipse_count):
    """One set's and reading's commands, their validity, the theory's sets and predictions (traced, see ``compiled``).

    One :func:`~jaxime.sim.torque_commands` for all the torques that need it (its
    program is the largest part of this one's, after the polytope and the IME).
    """
    red = "min-norm" if reading == "square" else reading
    dynamic = reading != "min-norm"
    poly = force_polytope(arm, act, qb, qdb, ib, redundancy=red)
    ime = extended_ime(arm, act, qb, qdb, ib, redundancy=red)
    ell = torque_ellipse(act)
    maps = _load_maps(arm, qb, qdb, ib)
    batch = maps.t0.shape[:-1]
    k = poly.vertices.shape[-2]
    if reading == "square":
        tau_l = jnp.broadcast_to(_ellipse_torques(ell, ellipse_count), batch + (ellipse_count, act.n_joints))
    else:
        tau_l = _ime_torques(maps, ime, ell, ellipse_count, dynamic)
    if reading == "min-norm":
        tau_v = la.mv(maps.Q[..., None, :, :], poly.vertices) + maps.b[..., None, :]
        both = torque_commands(act, jnp.concatenate([tau_v, jnp.broadcast_to(tau_l, batch + tau_l.shape[-2:])], -2))
        cv, cl = both[..., :k, :], both[..., k:, :]
    else:
        cv, cl = _vertex_from(arm, act, qb, maps, poly, reading), torque_commands(act, tau_l)
    cv = jnp.broadcast_to(cv, batch + cv.shape[-2:])
    cl = jnp.broadcast_to(cl, batch + cl.shape[-2:])
    ce = interpolate_edges(cv, per_edge, jnp.broadcast_to(poly.count, batch))
    live = jnp.broadcast_to(poly.vertex_mask, batch + (k,)) & ~jnp.broadcast_to(poly.empty, batch)[..., None]
    on_ellipse = jnp.broadcast_to(~jnp.broadcast_to(ime.empty, batch)[..., None], batch + (ellipse_count,))
    valid = jnp.concatenate([live, jnp.repeat(live, per_edge, -1), on_ellipse], -1)
    ctrl = jnp.concatenate([cv, ce, cl], -2)
    return ctrl, valid, poly, ime, _predict_from(maps, act, ctrl, dynamic, ell.weight)


_CORE_NDIM = {
    "vertices": 2,
    "vertex_mask": 1,
    "normals": 2,
    "offsets": 1,
    "center": 1,
    "bias": 1,
    "matrix": 2,
    "shape_matrix": 2,
    "sigma": 1,
}


def _broadcast_tree(tree, batch):
    """A :class:`~jaxime.Polytope` or :class:`~jaxime.ExtendedIME` as numpy arrays over the full batch.

    Some fields depend on fewer inputs than others (the dynamic reading's vertex
    count does not depend on the velocity), so their batch is smaller.
    """
    return tree.replace(**{name: _full(x, batch, _CORE_NDIM.get(name, 0)) for name, x in vars(tree).items()})


def _full(x, batch, core):
    x = np.asarray(x)
    return np.broadcast_to(x, batch + x.shape[x.ndim - core :] if core else batch)


def check_loads(
    arm: PlanarArm,
    actuations: Mapping[str, Actuation] | Actuation,
    q: np.ndarray,
    qd: np.ndarray,
    load_mass: np.ndarray,
    *,
    readings: tuple[str, ...] = ("min-norm",),
    per_edge: int = 3,
    ellipse_count: int = 24,
) -> tuple[LoadCheck, ...]:
    """Set-up 1 for several actuator sets and readings of one arm, in one simulation.

    The model's actuators are all the sets' distinct columns; each command
    drives its own set's (per-sample bounds fix the others at 0). For each set
    and reading, the commands are the polytope's vertices
    (:func:`~jaxime.sim.polytope_vertex_commands`), ``per_edge`` points along
    each edge (:func:`~jaxime.sim.interpolate_edges`) and ``ellipse_count``
    points on the extended IME (2 links: the torque ellipse's points evenly in
    angle, :func:`~jaxime.sim.ellipse_commands`; more: the ellipse's own,
    :func:`~jaxime.sim.ime_commands`).

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links (one arm).
      actuations: ``{name: Actuation}`` (or one Actuation, named ``"actuation"``).
      q: ``(P, N)`` postures [rad] (regular); qd: ``(V, N)`` velocities [rad/s];
        load_mass: ``(L,)`` [kg], positive.
      readings: of ``"min-norm"``, ``"dynamic"``; a square arm has one, ``"square"``.
      per_edge, ellipse_count: commands per edge and on the ellipse.

    Returns:
      One :class:`LoadCheck` per set and reading, sets outermost.
    """
    actuations = _actuation_map(actuations)
    readings = tuple(readings)
    for r in readings:
        check_reading(r)
    if not readings:
        raise ValueError("readings: expected at least one of ('min-norm', 'dynamic')")
    n = arm.n_links
    readings = ("square",) if n == 2 else readings
    dtype = arm.lengths.dtype
    q, qd = _rows("q", q, n), _rows("qd", qd, n)
    mp = np.asarray(load_mass, float).reshape(-1)
    if not np.all(mp > 0):
        raise ValueError(f"load_mass: expected positive masses [kg], got {mp}")
    qb, qdb, ib = (jnp.asarray(x, dtype) for x in (q[:, None, None, :], qd[None, :, None, :], 1.0 / mp[None, None, :]))
    batch = (len(q), len(qd), len(mp))
    union, index = _union(actuations)
    m = union.n_actuators
    blocks, ctrls, los, his = [], [], [], []
    for aname, act in actuations.items():
        for reading in readings:
            out = _run(
                _load_block,
                act,
                arm,
                qb,
                qdb,
                ib,
                reading=reading,
                per_edge=int(per_edge),
                ellipse_count=int(ellipse_count),
            )
            ctrl, valid, poly, ime, pred = jax.tree_util.tree_map(np.asarray, out)
            k = poly.vertices.shape[-2]
            kind = ("vertex",) * k + ("edge",) * (k * per_edge) + ("ellipse",) * ellipse_count
            full, lo, hi = _embed(ctrl, act.lower, act.upper, index[aname], m)
            blocks.append((aname, reading, ctrl, valid, kind, poly, ime, pred))
            ctrls.append(full)
            los.append(np.broadcast_to(lo, (len(kind), m)))
            his.append(np.broadcast_to(hi, (len(kind), m)))
    sim = mjx_arm(arm, union, load_mass=float(mp[0]))
    out = simulate_load_forces(
        sim,
        jnp.asarray(q[:, None, None, None, :], dtype),
        jnp.asarray(qd[None, :, None, None, :], dtype),
        jnp.asarray(np.concatenate(ctrls, -2), dtype),
        jnp.asarray(mp[None, None, :, None], dtype),
        lower=jnp.asarray(np.concatenate(los), dtype),
        upper=jnp.asarray(np.concatenate(his), dtype),
    )
    force_all, acc_all, qacc_all, clip_all = (
        np.asarray(x) for x in (out.force, out.acceleration, out.qacc, out.clipped)
    )
    results, start = [], 0
    for aname, reading, ctrl, valid, kind, poly, ime, pred in blocks:
        poly, ime = _broadcast_tree(poly, batch), _broadcast_tree(ime, batch)
        sl = slice(start, start + len(kind))
        start += len(kind)
        force = force_all[..., sl, :]
        expected, bias = pred.force, pred.bias
        err = np.where(valid, relative_error(force, expected, bias), 0.0)
        center = ime.center[..., None, :]
        matrix = ime.matrix[..., None, :, :]
        d = force - center
        level = np.where(valid, np.einsum("...i,...ij,...j->...", d, np.where(np.isfinite(matrix), matrix, 0), d), 1.0)
        is_vertex = np.asarray(kind) == "vertex"
        verts = poly.vertices
        live = valid[..., is_vertex]
        dist = np.where(live, np.linalg.norm(force[..., is_vertex, :] - verts, axis=-1), 0.0)
        size = np.max(np.where(live, np.linalg.norm(verts - poly.center[..., None, :], axis=-1), 0.0), -1)
        vertex_error = np.max(dist, -1) / np.where(size > 0, size, 1)
        results.append(
            LoadCheck(
                q=q,
                qd=qd,
                load_mass=mp,
                ctrl=ctrl,
                force=force,
                acceleration=acc_all[..., sl, :],
                qacc=qacc_all[..., sl, :],
                expected=expected,
                bias=bias,
                residual=np.where(valid, pred.residual, 0.0),
                rel_error=err,
                level=level,
                valid=valid,
                clipped=clip_all[..., sl],
                vertex_error=vertex_error,
                polytope=poly,
                ime=ime,
                kind=kind,
                actuation=aname,
                reading=reading,
            )
        )
    return tuple(results)


def check_load(
    arm: PlanarArm,
    actuation: Actuation,
    q: np.ndarray,
    qd: np.ndarray,
    load_mass: np.ndarray,
    *,
    redundancy: str = "min-norm",
    per_edge: int = 3,
    ellipse_count: int = 24,
) -> LoadCheck:
    """Set-up 1 for one arm, one actuation and one reading: :func:`check_loads` of one set.

    Args:
      arm: a :class:`~jaxime.PlanarArm`; actuation: an :class:`~jaxime.Actuation`.
      q: ``(P, N)`` postures; qd: ``(V, N)`` velocities; load_mass: ``(L,)`` [kg].
      redundancy: the reading (``N > 2``): ``"min-norm"`` (default) or ``"dynamic"``.

    Returns:
      A :class:`LoadCheck` with ``(P, V, L, C)`` batches.
    """
    return check_loads(
        arm,
        {"actuation": actuation},
        q,
        qd,
        load_mass,
        readings=(redundancy,),
        per_edge=per_edge,
        ellipse_count=ellipse_count,
    )[0]


# ---------------------------------------------------------------- set-up 2


def _sensor_block(arm, act, q, angles, *, dynamic):
    """Support commands in each direction at each posture, their forces, polytope and IME (held end point, at rest)."""
    zero = jnp.zeros((), q.dtype)
    red = "dynamic" if dynamic else "min-norm"
    maps = _load_maps(arm, q, None, zero)
    poly = force_polytope(arm, act, q, None, zero, redundancy=red)
    ime = extended_ime(arm, act, q, None, zero, redundancy=red)
    u = jnp.stack([jnp.cos(angles), jnp.sin(angles)], -1)
    ctrl = _support_from(act, maps, None if dynamic else poly, u, dynamic)
    return ctrl, _predict_from(maps, act, ctrl, dynamic).force, poly, ime


def check_sensor(
    arm: PlanarArm,
    actuations: Mapping[str, Actuation] | Actuation,
    postures: Mapping[str, np.ndarray] | np.ndarray,
    *,
    directions: int = SENSOR_DIRECTIONS,
    steps: int | None = None,
    name: str = CUSTOM_ARM,
) -> SensorCheck:
    """Set-up 2 for several actuator sets (sharing one model) and postures, in one batch.

    For each set, posture and each of ``directions`` angles evenly in
    ``[0, 2 pi)``, the command is :func:`~jaxime.sim.support_commands` (the
    min-norm reading, static equilibrium at the held end point); the sensor's
    reading after settling is compared with the polygon vertex it aims at. A
    redundant arm's joints ``1 .. N - 2`` are held still (:func:`~jaxime.sim.mjcf`'s
    ``hold_joints``): the command holds the posture by itself, so the holds
    carry (nearly) nothing, and :attr:`SensorCase.holding` shows it.

    Args:
      arm: a :class:`~jaxime.PlanarArm` with ``N`` links.
      actuations: ``{name: Actuation}`` (or one Actuation); their columns are merged into one model.
      postures: ``{name: (N,)}`` [rad], or a ``(P, N)`` array (named ``q1, q2, ...``).
      directions: number of directions.
      steps: the settling time in time steps of ``SENSOR_TIMESTEP`` (default 400,
        0.2 s). A redundant arm's model steps ``REDUNDANT_REFINE = 5`` times finer,
        with a holding constraint as many times stiffer (``mjx_arm``'s ``refine``):
        its joint holds turn the constraint's give (the arm settles ~``1e-8 m``
        away from ``q``) into torque that the reading picks up.
      name: the arm's name in the results.

    Returns:
      A :class:`SensorCheck`.
    """
    actuations = _actuation_map(actuations)
    n = arm.n_links
    if not isinstance(postures, Mapping):
        postures = {f"q{i + 1}": p for i, p in enumerate(_rows("postures", postures, n))}
    postures = {k: _rows(f"postures[{k!r}]", v, n)[0] for k, v in postures.items()}
    union, index = _union(actuations)
    m = union.n_actuators
    dtype = arm.lengths.dtype
    reading = "square" if n == 2 else "min-norm"
    angles = jnp.asarray(2 * np.pi * np.arange(directions) / directions, dtype)
    names = list(postures)
    qp = np.stack([postures[k] for k in names])  # (P, N)
    keys, qs, ctrls, los, his, expected, own, theory = [], [], [], [], [], [], [], []
    for aname, act in actuations.items():
        out = _run(_sensor_block, act, arm, jnp.asarray(qp, dtype), angles, dynamic=n == 2)
        c, f, poly, ime = jax.tree_util.tree_map(np.asarray, out)
        full, lo, hi = _embed(c, act.lower, act.upper, index[aname], m)
        for i, pname in enumerate(names):
            keys.append((aname, pname))
            qs.append(np.broadcast_to(qp[i], (directions, n)))
            ctrls.append(full[i])
            own.append(c[i])
            los.append(np.broadcast_to(lo, (directions, m)))
            his.append(np.broadcast_to(hi, (directions, m)))
            expected.append(f[i])
            theory.append(jax.tree_util.tree_map(lambda x, i=i: x[i], (poly, ime)))
    # A redundant arm's joint holds turn the holding constraint's give (the arm settles a little
    # away from q) into torque they carry, which the reading picks up: hold it stiffer.
    hold = {"hold_joints": tuple(range(n - 2)), "refine": REDUNDANT_REFINE} if n > 2 else {}
    sim = mjx_arm(arm, union, sensor=True, **hold)
    kw = {"steps": SETTLE_STEPS if steps is None else int(steps)}
    out = simulate_sensor_forces(
        sim,
        jnp.asarray(np.stack(qs), dtype),
        jnp.asarray(np.stack(ctrls), dtype),
        lower=jnp.asarray(np.stack(los), dtype),
        upper=jnp.asarray(np.stack(his), dtype),
        **kw,
    )
    force, expected = np.asarray(out.force), np.stack(expected)
    err = relative_error(force, expected, np.zeros_like(expected))
    qfrc, holding, drift, clipped = (np.asarray(x) for x in (out.qfrc_constraint, out.holding, out.drift, out.clipped))
    rows, cases = [], []
    for i, (aname, pname) in enumerate(keys):
        q = postures[pname]
        poly, ime = theory[i]
        rows.append(
            SensorRow(
                q=tuple(float(x) for x in q),
                readings=int(directions),
                max_rel_error=float(err[i].max()),
                mean_rel_error=float(err[i].mean()),
                max_drift=float(drift[i].max()),
                max_holding=float(np.abs(holding[i]).max()),
                clipped=int(clipped[i].sum()),
                arm=name,
                actuation=aname,
                posture=pname,
                reading=reading,
            )
        )
        cases.append(
            SensorCase(
                q=q,
                angle=np.asarray(angles),
                ctrl=own[i],
                force=force[i],
                expected=expected[i],
                rel_error=err[i],
                qfrc_constraint=qfrc[i],
                holding=holding[i],
                drift=drift[i],
                clipped=clipped[i],
                polytope=poly,
                ime=ime,
                arm=name,
                actuation=aname,
                posture=pname,
                reading=reading,
            )
        )
    return SensorCheck(rows=tuple(rows), cases=tuple(cases), max_rel_error=float(err.max()))
