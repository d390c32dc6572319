"""The verification runs: the paper's arms, the redundant arm in a vertical plane, or a custom arm, in both set-ups."""

from collections.abc import Mapping

import numpy as np

from ..core import Actuation
from ..planar import PAPER_POSTURES, PlanarArm, experiment_actuations, simulation_actuations
from ._checks import CUSTOM_ARM, SENSOR_DIRECTIONS, check_loads, check_sensor
from ._predict import READINGS
from ._results import LoadCase, LoadFigure, LoadRow, LoadVerification, SensorCheck

#: Section III's arm is drawn at this posture (the paper does not give one) [rad].
FIG5_POSTURE = (np.pi / 6, 2 * np.pi / 3)
#: Identifiers of the arms the verification runs.
PAPER_SIMULATION_ARM, PAPER_EXPERIMENT_ARM, REDUNDANT_ARM = "paper-sim", "paper-exp", "3-link-vertical"


def redundant_arm() -> PlanarArm:
    """The verification's redundant arm: links of 0.4, 0.35, 0.25 m and 1, 0.8, 0.5 kg, thin rods, vertical plane."""
    return PlanarArm.create([0.4, 0.35, 0.25], masses=[1.0, 0.8, 0.5], gravity=(0.0, -9.81))


def redundant_actuations() -> dict[str, Actuation]:
    """The redundant arm's two actuator sets: a motor per joint (6/4/2 N m), and those with a bi-articular one.

    The bi-articular actuator drives joints 1 and 2 (3 N m); its column lies in the plane of the first two
    motors', so three generators share a facet of the torque zonotope.
    """
    return {
        "motors 6/4/2": Actuation.create(np.eye(3), [6.0, 4.0, 2.0]),
        "motors 6/4/2 + bi-articular 3": Actuation.create(
            np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 0.0]]), [6.0, 4.0, 2.0, 3.0]
        ),
    }


def _redundant_sets(quick):
    """Both sets, or with ``quick`` the general one (its commands exercise every step; ``A = I``'s are the torques)."""
    sets = redundant_actuations()
    return {k: v for k, v in sets.items() if "bi-articular" in k} if quick else sets


#: The redundant arm's postures [rad] (those of the redundant-arm issue).
REDUNDANT_POSTURES = {"q_a": (0.3, 0.9, 0.7), "q_b": (1.2, -0.5, 1.0), "q_c": (-0.4, 1.4, -0.8)}
#: The redundant arm's joint velocities [rad/s]: at rest, and two motions.
REDUNDANT_VELOCITIES = ((0.0, 0.0, 0.0), (1.0, -1.5, 2.0), (-0.8, 1.2, -1.0))
#: The load masses of set-up 1 [kg]: the paper's 0.5 kg, and 0.1 to 10 kg.
LOAD_MASSES = (0.5, 0.1, 2.0, 10.0)


def _load_row(check, sel, arm, case):
    """Summary of the velocities ``sel`` of a :class:`LoadCheck`."""
    ell = check.of_kind("ellipse")
    valid = check.valid[:, sel]
    level = check.level[:, sel]
    boundary = np.where(valid[..., ~ell], level[..., ~ell], np.inf)
    return LoadRow(
        samples=int(valid.sum()),
        max_rel_error=float(check.rel_error[:, sel].max()),
        max_vertex_error=float(check.vertex_error[:, sel].max()),
        max_ellipse_error=float(np.abs(level[..., ell] - 1).max()) if ell.any() else 0.0,
        min_boundary_level=float(boundary.min()),
        max_residual=float(check.residual[:, sel].max()),
        clipped=int((check.clipped[:, sel] & valid).sum()),
        arm=arm,
        case=case,
        actuation=check.actuation,
        reading=check.reading,
    )


def _load_rows(check, arm, plane):
    rest = np.all(check.qd == 0, axis=1)
    rows = []
    for sel, motion in ((np.nonzero(rest)[0], "at rest"), (np.nonzero(~rest)[0], "moving")):
        if sel.size:
            rows.append(_load_row(check, sel, arm, f"{plane}, {motion}"))
    return rows


def verify_load(
    quick: bool = False,
    *,
    arm: PlanarArm | None = None,
    actuations: Mapping[str, Actuation] | Actuation | None = None,
    q: np.ndarray | None = None,
    qd: np.ndarray | None = None,
    load_mass: np.ndarray | None = None,
    readings: tuple[str, ...] = READINGS,
    per_edge: int | None = None,
    ellipse_count: int | None = None,
) -> LoadVerification:
    """Set-up 1: the paper's simulation arm and the redundant arm, or a custom arm.

    Without ``arm``:

    - the simulation arm (Table I), conventional 1/1 and bi-articular 2/3 each,
      in a horizontal plane (the paper's) and a vertical one, at rest and moving
      (postures: ``FIG5_POSTURE`` and random regular ones); one model, one
      simulation per plane;
    - the redundant arm (:func:`redundant_arm`) in a vertical plane, at rest and
      moving, with :func:`redundant_actuations`, in both readings; one simulation.

    Load masses :data:`LOAD_MASSES` (0.1 to 10 kg). ``quick``: one posture, fewer
    commands (the redundant arm: its set with the bi-articular actuator, its
    first posture, at rest and in one motion, 0.1 and 10 kg).

    With ``arm`` (any planar arm): ``actuations``, postures ``q`` ``(P, N)`` and
    optionally ``qd`` ``(V, N)`` (default rest), ``load_mass`` (default
    :data:`LOAD_MASSES`) and ``readings`` (redundant arms).

    Returns:
      A :class:`LoadVerification`.
    """
    pe = per_edge if per_edge is not None else (2 if quick else 4)
    ec = ellipse_count if ellipse_count is not None else (12 if quick else 36)
    if arm is not None:
        if actuations is None or q is None:
            raise ValueError("actuations, q: a custom arm's check needs its actuator sets and postures")
        n = arm.n_links
        qd = np.zeros((1, n)) if qd is None else qd
        masses = LOAD_MASSES if load_mass is None else load_mass
        checks = check_loads(arm, actuations, q, qd, masses, readings=readings, per_edge=pe, ellipse_count=ec)
        cases = tuple(LoadCase(check=c, arm=CUSTOM_ARM, plane="custom") for c in checks)
        rows = tuple(r for c in cases for r in _load_rows(c.check, CUSTOM_ARM, "custom"))
        return LoadVerification(rows=rows, max_rel_error=max(r.max_rel_error for r in rows), figure=(), cases=cases)
    cases = []
    q2 = _regular_postures(1 if quick else 6)
    qd2 = np.array([[0.0, 0.0], [1.5, -2.0], [-0.7, 3.0]])
    for plane, gravity in (("horizontal", (0.0, 0.0)), ("vertical", (0.0, -9.81))):
        paper = PlanarArm.paper_simulation(gravity=gravity)
        for c in check_loads(paper, simulation_actuations(), q2, qd2, LOAD_MASSES, per_edge=pe, ellipse_count=ec):
            cases.append(LoadCase(check=c, arm=PAPER_SIMULATION_ARM, plane=plane))
    q3 = np.array(list(REDUNDANT_POSTURES.values()))[: 1 if quick else None]
    qd3 = np.array(REDUNDANT_VELOCITIES)[: 2 if quick else None]
    m3 = (0.1, 10.0) if quick else LOAD_MASSES
    for c in check_loads(
        redundant_arm(),
        _redundant_sets(quick),
        q3,
        qd3,
        m3,
        readings=readings,
        per_edge=1 if quick else 3,
        ellipse_count=8 if quick else 24,
    ):
        cases.append(LoadCase(check=c, arm=REDUNDANT_ARM, plane="vertical"))
    rows = [r for c in cases for r in _load_rows(c.check, c.arm, c.plane)]
    order = {
        c: i
        for i, c in enumerate(["horizontal, at rest", "horizontal, moving", "vertical, at rest", "vertical, moving"])
    }
    rows.sort(key=lambda r: (r.arm != PAPER_SIMULATION_ARM, order[r.case]))
    figure = []
    for c in cases:
        if c.arm == PAPER_SIMULATION_ARM and c.plane == "horizontal":
            k = c.check
            figure.append(
                LoadFigure(
                    force=k.force[0, 0, 0],
                    vertices=k.polytope.vertices[0, 0, 0],
                    count=int(k.polytope.count[0, 0, 0]),
                    center=k.ime.center[0, 0, 0],
                    shape_matrix=k.ime.shape_matrix[0, 0, 0],
                    kind=k.kind,
                    actuation=k.actuation,
                )
            )
    return LoadVerification(
        rows=tuple(rows), max_rel_error=max(r.max_rel_error for r in rows), figure=tuple(figure), cases=tuple(cases)
    )


def _regular_postures(count, seed=0):
    """Postures away from the singular q2 = 0, pi: the Fig. 5 posture and random ones."""
    rng = np.random.default_rng(seed)
    q = np.stack(
        [rng.uniform(-np.pi, np.pi, count), rng.choice([-1, 1], count) * rng.uniform(0.4, np.pi - 0.4, count)], 1
    )
    return np.concatenate([np.asarray([FIG5_POSTURE]), q])


def verify_sensor(
    quick: bool = False,
    steps: int | None = None,
    *,
    arm: PlanarArm | None = None,
    actuations: Mapping[str, Actuation] | Actuation | None = None,
    postures: Mapping[str, np.ndarray] | np.ndarray | None = None,
    directions: int | None = None,
) -> SensorCheck:
    """Set-up 2: the paper's experimental arm and the redundant arm, or a custom arm.

    Without ``arm``: the experimental arm (Table IV) with its three actuator sets
    at its three postures (one model, one batch), and the redundant arm
    (:func:`redundant_arm`, vertical plane) with :func:`redundant_actuations` at
    :data:`REDUNDANT_POSTURES` through the min-norm reading (with ``quick``: the
    set with the bi-articular actuator at the first posture). ``directions`` defaults to 40 (the paper's), 12 with
    ``quick``.

    With ``arm``: its ``actuations`` at ``postures``.

    Returns:
      A :class:`SensorCheck`; rows and cases name their arm
      (:data:`PAPER_EXPERIMENT_ARM`, :data:`REDUNDANT_ARM` or :data:`CUSTOM_ARM`).
    """
    d = directions if directions is not None else (12 if quick else SENSOR_DIRECTIONS)
    if arm is not None:
        if actuations is None or postures is None:
            raise ValueError("actuations, postures: a custom arm's check needs its actuator sets and postures")
        return check_sensor(arm, actuations, postures, directions=d, steps=steps, name=CUSTOM_ARM)
    paper = check_sensor(
        PlanarArm.paper_experiment(),
        experiment_actuations(),
        PAPER_POSTURES,
        directions=d,
        steps=steps,
        name=PAPER_EXPERIMENT_ARM,
    )
    three = dict(list(REDUNDANT_POSTURES.items())[: 1 if quick else None])
    redundant = check_sensor(
        redundant_arm(), _redundant_sets(quick), three, directions=d, steps=steps, name=REDUNDANT_ARM
    )
    return SensorCheck(
        paper.rows + redundant.rows, paper.cases + redundant.cases, max(paper.max_rel_error, redundant.max_rel_error)
    )
