"""The verification's results: frozen pytree dataclasses with named fields, and the names of the command kinds."""

import numpy as np

from ..core import ExtendedIME, Polytope
from ..core.internal import pytree_dataclass, static_field

#: The kinds of command in set-up 1: a polytope vertex, a point along an edge, a point on the extended IME.
KINDS = ("vertex", "edge", "ellipse")
#: The readings a result can name: a square arm's single one, or a redundant arm's two.
RESULT_READINGS = ("square", "min-norm", "dynamic")


# ---------------------------------------------------------------- set-up 1


@pytree_dataclass
class LoadCheck:
    """Set-up 1 for one arm, set and reading: postures ``P`` x velocities ``V`` x loads ``L`` x commands ``C``.

    Attributes:
      q: ``(P, N)`` postures [rad]; qd: ``(V, N)`` velocities [rad/s]; load_mass: ``(L,)`` [kg].
      ctrl: ``(P, V, L, C, M)`` the commands [N m].
      force: ``(P, V, L, C, 2)`` [N], simulated ``F_e = Mp (xdd - gravity)``.
      acceleration: ``(P, V, L, C, 2)`` [m/s^2], the load's ``xdd``.
      qacc: ``(P, V, L, C, N)`` [rad/s^2], MJX's joint accelerations.
      expected: ``(P, V, L, C, 2)`` [N], :func:`~jaxime.sim.predicted_forces` in this reading.
      bias: ``(P, V, L, C, 2)`` [N], the reading's force at zero joint torque.
      residual: ``(P, V, L, C)`` [N m], the command's torque off the min-norm plane (0 for the others).
      rel_error: ``(P, V, L, C)``, :func:`relative_error` of ``force`` (0 where not ``valid``).
      level: ``(P, V, L, C)``, ``(F - c)^T G (F - c)`` of the extended IME (this
        reading) at each simulated force: 1 on its boundary (1 where not ``valid``).
      valid: ``(P, V, L, C)`` bool, the slots that hold a command (a min-norm
        polygon has fewer vertices than slots; an empty polygon or ellipse none).
      clipped: ``(P, V, L, C)`` bool, MuJoCo clipped the command to the bounds.
      vertex_error: ``(P, V, L)``, the largest distance from a polytope vertex to
        the force of its own vertex command (slot ``k`` to slot ``k``), over the
        polygon's size (its largest distance from ``center``).
      polytope: the :class:`~jaxime.Polytope` of this reading, batch ``(P, V, L)``.
      ime: the :class:`~jaxime.ExtendedIME` of this reading, batch ``(P, V, L)``.
      kind: ``C`` names from :data:`KINDS`.
      actuation: the actuator set's name.
      reading: ``"square"`` (``N = 2``), ``"min-norm"`` or ``"dynamic"``.
    """

    q: np.ndarray
    qd: np.ndarray
    load_mass: np.ndarray
    ctrl: np.ndarray
    force: np.ndarray
    acceleration: np.ndarray
    qacc: np.ndarray
    expected: np.ndarray
    bias: np.ndarray
    residual: np.ndarray
    rel_error: np.ndarray
    level: np.ndarray
    valid: np.ndarray
    clipped: np.ndarray
    vertex_error: np.ndarray
    polytope: Polytope
    ime: ExtendedIME
    kind: tuple[str, ...] = static_field()
    actuation: str = static_field()
    reading: str = static_field()

    def of_kind(self, kind: str) -> np.ndarray:
        """``(C,)`` bool: the commands of ``kind`` (one of :data:`KINDS`)."""
        if kind not in KINDS:
            raise ValueError(f"kind: expected one of {KINDS}, got {kind!r}")
        return np.asarray(self.kind) == kind


@pytree_dataclass
class SensorCase:
    """Set-up 2 for one actuator set at one posture, ``D`` directions.

    Attributes:
      q: ``(N,)`` the posture [rad].
      angle: ``(D,)`` the directions [rad], ``theta_msl`` of the paper's Figs. 10-14.
      ctrl: ``(D, M)`` the commands [N m] (:func:`~jaxime.sim.support_commands`): the
        actuator torques of the paper's Figs. 10 and 11.
      force: ``(D, 2)`` [N], the sensor's readings.
      expected: ``(D, 2)`` [N], the polytope vertices the commands aim at.
      rel_error: ``(D,)``, ``|F - F_vertex| / |F_vertex|``.
      qfrc_constraint: ``(D, N)`` [N m], the constraints' joint torques.
      holding: ``(D, N)`` [N m], the torque of the joint holds (0 for a square arm).
      drift: ``(D,)`` [m], how far the held end point gave way.
      clipped: ``(D,)`` bool.
      polytope: the :class:`~jaxime.Polytope` at ``q`` (held end point, at rest).
      ime: the :class:`~jaxime.ExtendedIME` at ``q``.
      arm, actuation, posture: names; reading: ``"square"`` or ``"min-norm"``.
    """

    q: np.ndarray
    angle: np.ndarray
    ctrl: np.ndarray
    force: np.ndarray
    expected: np.ndarray
    rel_error: np.ndarray
    qfrc_constraint: np.ndarray
    holding: np.ndarray
    drift: np.ndarray
    clipped: np.ndarray
    polytope: Polytope
    ime: ExtendedIME
    arm: str = static_field()
    actuation: str = static_field()
    posture: str = static_field()
    reading: str = static_field()


@pytree_dataclass
class SensorRow:
    """Summary of one :class:`SensorCase`.

    Attributes:
      q: the posture [rad], as a tuple.
      readings: number of directions.
      max_rel_error, mean_rel_error: over the readings.
      max_drift: [m]; max_holding: [N m], the largest joint-hold torque.
      clipped: number of commands MuJoCo clipped.
      arm, actuation, posture, reading: names.
    """

    q: tuple[float, ...]
    readings: int
    max_rel_error: float
    mean_rel_error: float
    max_drift: float
    max_holding: float
    clipped: int
    arm: str = static_field()
    actuation: str = static_field()
    posture: str = static_field()
    reading: str = static_field()


@pytree_dataclass
class SensorCheck:
    """Set-up 2's results: one row and one case per arm, actuator set and posture.

    Attributes:
      rows: :class:`SensorRow` s; cases: the matching :class:`SensorCase` s.
      max_rel_error: the largest relative error over all readings.
    """

    rows: tuple[SensorRow, ...]
    cases: tuple[SensorCase, ...]
    max_rel_error: float

    def case(self, actuation: str, posture: str, arm: str | None = None) -> SensorCase:
        """The case of ``actuation`` at ``posture`` (of ``arm``, if several arms share names)."""
        for c in self.cases:
            if c.actuation == actuation and c.posture == posture and (arm is None or c.arm == arm):
                return c
        raise KeyError(f"no sensor case ({actuation!r}, {posture!r}" + (f", {arm!r})" if arm else ")"))


# ---------------------------------------------------------------- the verification runs


@pytree_dataclass
class LoadRow:
    """Summary of one set-up 1 case, actuator set and reading over some velocities.

    Attributes:
      samples: number of commands simulated (valid ones).
      max_rel_error: the largest :attr:`LoadCheck.rel_error`.
      max_vertex_error: the largest :attr:`LoadCheck.vertex_error`.
      max_ellipse_error: the largest ``|level - 1|`` over the ellipse commands.
      min_boundary_level: the smallest ``level`` over the vertex and edge
        commands (``>= 1``: the ellipse lies inside the polygon).
      max_residual: [N m] the largest torque off the min-norm plane.
      clipped: number of commands MuJoCo clipped.
      arm, case, actuation, reading: names (``case``: plane and motion, e.g. ``"vertical, moving"``).
    """

    samples: int
    max_rel_error: float
    max_vertex_error: float
    max_ellipse_error: float
    min_boundary_level: float
    max_residual: float
    clipped: int
    arm: str = static_field()
    case: str = static_field()
    actuation: str = static_field()
    reading: str = static_field()


@pytree_dataclass
class LoadCase:
    """One :class:`LoadCheck` of a verification run, with the arm and plane it belongs to."""

    check: LoadCheck
    arm: str = static_field()
    plane: str = static_field()


@pytree_dataclass
class LoadFigure:
    """The paper's Fig. 5 data for one actuator set (horizontal plane, at rest, 0.5 kg, :data:`FIG5_POSTURE`).

    Attributes:
      force: ``(C, 2)`` [N] simulated forces; kind: their ``C`` names (:data:`KINDS`).
      vertices: ``(K, 2)`` the exact polygon; count: its number of vertices.
      center: ``(2,)``, shape_matrix: ``(2, 2)``: the extended IME.
      actuation: the set's name.
    """

    force: np.ndarray
    vertices: np.ndarray
    count: int
    center: np.ndarray
    shape_matrix: np.ndarray
    kind: tuple[str, ...] = static_field()
    actuation: str = static_field()

    def of_kind(self, kind: str) -> np.ndarray:
        """``(C,)`` bool: the commands of ``kind``."""
        return np.asarray(self.kind) == kind


@pytree_dataclass
class LoadVerification:
    """:func:`verify_load`'s results.

    Attributes:
      rows: :class:`LoadRow` s, the paper's arm first, then the redundant arm.
      max_rel_error: the largest relative error over all rows.
      figure: :class:`LoadFigure` s for the paper's Fig. 5 (empty for a custom arm).
      cases: every :class:`LoadCase`.
    """

    rows: tuple[LoadRow, ...]
    max_rel_error: float
    figure: tuple[LoadFigure, ...]
    cases: tuple[LoadCase, ...]
