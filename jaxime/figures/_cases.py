"""What the figures compare, by identifier: actuator cases, index names, and their display labels.

Figures look labels up by identifiers (``"w_m"``, a case's ``key``), never by display
strings, so renaming a label cannot break a lookup.
"""

import dataclasses
import re

import numpy as np

from ..core import Actuation
from ..planar import simulation_actuations
from . import _plot as plot

#: Colour-bar labels and short names of the indices, by identifier.
INDEX_LABELS = {"w_v": r"$w_v$ [N$^2$]", "w_m": r"$w_m$ [N]", "w_r": r"$w_r$ [–]", "inradius": "polygon inradius [N]"}
INDEX_NAMES = {"w_v": r"$w_v$", "w_m": r"$w_m$", "w_r": r"$w_r$", "inradius": "polygon inradius"}


@dataclasses.dataclass(frozen=True)
class Case:
    """One actuator set a figure draws.

    Attributes:
      key: identifier, used for keys in the numbers and the ``.npz`` files (``"conventional"``).
      label: what the figure prints (``"conventional (1, 1 N m)"``).
      actuation: the :class:`~jaxime.Actuation`.
      colour: a matplotlib colour.
    """

    key: str
    label: str
    actuation: Actuation
    colour: str


def _fraction(x):
    """``x`` as ``'2/3'`` where it is a small fraction of thirds (to float32's precision), else as ``'%g'``."""
    return f"{x:g}" if abs(3 * x - round(3 * x)) > 1e-6 or abs(x - round(x)) < 1e-6 else f"{round(3 * x):d}/3"


def paper_cases(scale=1.0):
    """The paper's two actuations (:func:`~jaxime.planar.simulation_actuations`), their limits times ``scale``.

    The same torque budget ``2 * scale`` N m for both (eqs. 28-29).

    Returns:
      ``(conventional, bi-articular)`` :class:`Case` s: motors ``(scale, scale)`` and three
      actuators of ``2 scale / 3`` each.
    """
    s = float(scale)
    paper = list(simulation_actuations().values())
    conventional = next(a for a in paper if not has_multi_joint_actuator(a))
    biarticular = next(a for a in paper if has_multi_joint_actuator(a))
    conventional, biarticular = (a.replace(lower=a.lower * s, upper=a.upper * s) for a in (conventional, biarticular))
    conv, bi = (np.asarray(a.upper, float) for a in (conventional, biarticular))
    return (
        Case("conventional", f"conventional ({conv[0]:g}, {conv[1]:g} N m)", conventional, plot.CONVENTIONAL),
        Case("bi-articular", f"bi-articular (3 × {_fraction(bi[0])} N m)", biarticular, plot.BIARTICULAR),
    )


def _key(labels, label):
    """A key for a user's label: its first word where that is unique, else the label with ``_`` for spaces."""
    first = [c.split()[0] for c in labels]
    word = label.split()[0]
    return word if first.count(word) == 1 else re.sub(r"\W+", "_", label).strip("_")


def as_cases(cases, default):
    """``cases`` as two :class:`Case` s: ``None`` (``default``), a sequence of them, or ``{label: Actuation}``.

    The ratio panels divide the second case by the first.
    """
    if cases is None:
        return tuple(default)
    if isinstance(cases, dict):
        colours = (plot.CONVENTIONAL, plot.BIARTICULAR)
        cases = tuple(
            v if isinstance(v, Case) else Case(_key(cases, k), k, v, colours[i % 2])
            for i, (k, v) in enumerate(cases.items())
        )
    cases = tuple(cases)
    if len(cases) != 2 or not all(isinstance(c, Case) for c in cases):
        raise ValueError(
            f"cases: expected two Case (or {{label: Actuation}} with two entries; the ratio is the second over the first), got {cases!r}"
        )
    if cases[0].key == cases[1].key:
        raise ValueError(f"cases: the two keys must differ, got {cases[0].key!r} twice")
    return cases


def budget_text(cases):
    """The torque budget of the cases, ``'2 N m'`` if they share it."""
    b = [float(np.sum(np.asarray(c.actuation.upper, float))) for c in cases]
    return f"{b[0]:g} N m" if np.allclose(b, b[0]) else " and ".join(f"{v:g}" for v in b) + " N m"


def has_multi_joint_actuator(actuation):
    """Whether some actuator drives more than one joint (a bi-articular one, a muscle across two joints)."""
    a = np.asarray(actuation.alignment, float)
    return bool(np.any(np.count_nonzero(a, axis=-2) > 1))


def describe_alignment(actuation):
    """``'A = I, limits 1, 1 N m'`` or ``'A = [[1, 0, 1], [0, 1, 1]], limits 2/3 N m each'``, from the data."""
    a = np.asarray(actuation.alignment, float)
    lo, hi = np.asarray(actuation.lower, float), np.asarray(actuation.upper, float)
    mat = (
        "I"
        if a.shape[0] == a.shape[1] and np.array_equal(a, np.eye(a.shape[0]))
        else ("[" + ", ".join("[" + ", ".join(f"{v:g}" for v in row) + "]" for row in a) + "]")
    )
    if np.allclose(lo, -hi):
        lim = [_fraction(v) for v in hi]
        limits = f"limits {lim[0]} N m each" if len(set(lim)) == 1 and len(lim) > 2 else f"limits {', '.join(lim)} N m"
    else:
        limits = "bounds " + ", ".join(f"[{a_:g}, {b_:g}]" for a_, b_ in zip(lo, hi, strict=False)) + " N m"
    return f"A = {mat}, {limits}"


def arm_kind(actuation):
    """``'bi-articular arm'`` where an actuator spans two joints, else ``'conventional arm'``."""
    return "bi-articular arm" if has_multi_joint_actuator(actuation) else "conventional arm"
