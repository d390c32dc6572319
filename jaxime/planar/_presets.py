"""The paper's arms, actuator sets and postures, and the 3-link arm of the extended studies."""

import numpy as np

from ..core import Actuation
from ._arm import PlanarArm

#: The experimental arm's postures of Figs. 12-14 [rad].
PAPER_POSTURES = {"Fig. 12": (0.765, 1.567), "Fig. 13 (extended)": (1.013, 1.115), "Fig. 14 (flexed)": (0.460, 2.213)}
#: The paper's Section III load, 0.5 kg, as ``inv_mass`` [1/kg].
PAPER_INV_MASS = 2.0


def experiment_actuations():
    """The experimental arm's three actuator sets (Table IV, Section IV), the same torque sum 0.6 N m."""
    return {
        "conventional 0.3/0.3": Actuation.conventional((0.3, 0.3)),
        "bi-articular 0.2/0.2/0.2": Actuation.biarticular((0.2, 0.2, 0.2)),
        "big bi-articular 0.15/0.15/0.3": Actuation.biarticular((0.15, 0.15, 0.3)),
    }


def simulation_actuations():
    """Section III's two arms with the same torque sum: conventional 1/1 (eq. 29), bi-articular 2/3 each (eq. 28)."""
    return {
        "conventional 1/1": Actuation.conventional((1.0, 1.0)),
        "bi-articular 2/3, 2/3, 2/3": Actuation.biarticular((2 / 3,) * 3),
    }


def three_link_arm(gravity=(0.0, 0.0)):
    """The 3-link arm of the extended studies: links 0.5, 0.4, 0.3 m, thin rods of 1 kg/m."""
    return PlanarArm.create([0.5, 0.4, 0.3], masses=[0.5, 0.4, 0.3], gravity=gravity)


def animal_actuation(limit=0.5):
    """A 3-joint arm's 6 actuators: one mono-articular per joint, bi-articular on joints 1-2 and 2-3,
    and one tri-articular, each bounded by ``|tau_act| <= limit`` [N m]."""
    a = [[1, 0, 0, 1, 0, 1], [0, 1, 0, 1, 1, 1], [0, 0, 1, 0, 1, 1]]
    names = ("mono 1", "mono 2", "mono 3", "bi 1-2", "bi 2-3", "tri")
    return Actuation.create(np.array(a, float), limit, names=names)
