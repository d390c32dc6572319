"""MuJoCo models (MJCF) of planar arms and their actuators.

The model is written as an XML template with every number at full precision
(``repr``), so that the printed file is the model: MuJoCo's own writer,
``MjSpec.to_xml()``, rounds to six significant digits, a relative error of
``1e-6`` that would show in the float64 checks.
"""

import numpy as np

from ..core import Actuation
from ..planar import PlanarArm, forward_kinematics

# Stiff, nearly hard holding constraint (set-up 2): a time constant of a few time
# steps, critically damped, and an impedance close to 1, so that the constraint
# gives way by ~1e-8 m under the paper's forces.
SENSOR_TIMESTEP = 5e-4
SENSOR_SOLREF = (2e-3, 1.0)
SENSOR_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)

# Inertias a planar motion never excites: a body turning about z only has no
# gyroscopic torque, so x/y inertias only need to be positive and satisfy the
# triangle inequality. A thin rod along x: I_xx small, I_yy = I_zz.
_ROD_XX = 1e-3


def _num(x):
    return repr(float(x))


def _vec(*xs):
    return " ".join(_num(x) for x in xs)


def _positive(name, x, why):
    x = np.asarray(x, dtype=float)
    bad = ~(np.isfinite(x) & (x > 0))
    if np.any(bad):
        i = int(np.nonzero(bad.reshape(-1))[0][0])
        where = f"[{i}]" if x.ndim else ""
        raise ValueError(f"{name}: expected positive finite values, got {name}{where} = {x.reshape(-1)[i]}; {why}")
    return x


def _check(arm, actuation, load_mass):
    if not isinstance(arm, PlanarArm):
        raise TypeError(f"arm: expected a jaxime.PlanarArm, got {type(arm).__name__}")
    if not isinstance(actuation, Actuation):
        raise TypeError(f"actuation: expected a jaxime.Actuation, got {type(actuation).__name__}")
    if arm.lengths.ndim != 1:
        raise ValueError(
            f"arm: expected one arm (lengths of shape (N,)), got lengths of shape {tuple(arm.lengths.shape)}"
        )
    n = arm.n_links
    if actuation.alignment.ndim != 2:
        raise ValueError(
            "actuation: a MuJoCo model needs a constant alignment of shape (N, M), "
            f"got {tuple(actuation.alignment.shape)}"
        )
    if actuation.n_joints != n:
        raise ValueError(f"actuation: drives {actuation.n_joints} joints, the arm has {n} links")
    _positive("lengths", arm.lengths, "every link needs a positive length")
    _positive("masses", arm.masses, "MuJoCo needs a positive mass for every moving body")
    _positive("inertia", arm.inertia, "MuJoCo needs a positive rotational inertia for every moving body")
    com = np.asarray(arm.com, dtype=float)
    if not np.all(np.isfinite(com)):
        raise ValueError(f"com: expected finite values, got {com}")
    if not np.all(np.isfinite(np.asarray(arm.gravity, dtype=float))):
        raise ValueError(f"gravity: expected finite values, got {np.asarray(arm.gravity)}")
    a = np.asarray(actuation.alignment, dtype=float)
    lo, hi = np.asarray(actuation.lower, dtype=float), np.asarray(actuation.upper, dtype=float)
    for i in range(a.shape[1]):
        if not np.any(a[:, i]):
            raise ValueError(f"alignment: column {i} is zero, so actuator {i} drives no joint; remove it")
        if not lo[i] < hi[i]:
            raise ValueError(
                f"lower, upper: MuJoCo needs lower < upper for every actuator, got [{lo[i]}, {hi[i]}] for actuator {i}"
            )
    if load_mass is not None:
        _positive("load_mass", load_mass, "give a positive load mass, or none for an arm without a load")


def actuator_names(actuation: Actuation) -> tuple[str, ...]:
    """MJCF names of the actuators: ``actuation.names`` made unique, else ``act1, act2, ...``."""
    m = actuation.n_actuators
    raw = actuation.names or tuple(f"act{i + 1}" for i in range(m))
    names = []
    for i, s in enumerate(raw):
        s = "_".join(str(s).split()) or f"act{i + 1}"
        names.append(s if s not in names else f"{s}_{i + 1}")
    return tuple(names)


def mjcf(
    arm: PlanarArm,
    actuation: Actuation,
    *,
    load_mass: float | None = None,
    sensor: bool = False,
    posture: np.ndarray | None = None,
    hold_joints: tuple[int, ...] = (),
    load_inertia: float | None = None,
    solref: tuple[float, float] = SENSOR_SOLREF,
    solimp: tuple[float, ...] = SENSOR_SOLIMP,
    timestep: float | None = None,
) -> str:
    """The MuJoCo model (MJCF XML) of a planar arm and its actuators.

    Joints are hinges about z (``joint1 ... jointN``, relative angles), links lie
    along their body's x axis with the arm's masses, centres of mass and
    inertias about the centre of mass (on z), gravity is the arm's, contacts are
    off, and joints have no armature, damping or friction. Actuator ``i`` is a
    ``motor`` with ``ctrlrange = [lower_i, upper_i]`` (MuJoCo clips commands
    outside it): on joint ``j`` directly when alignment column ``i`` is the unit
    vector ``e_j``, otherwise on a fixed tendon whose coefficients are that
    column, so that its moment arms are ``A[:, i]``. A site ``end`` marks the end
    point.

    Args:
      arm: a :class:`~jaxime.PlanarArm` (one arm, no batch axes).
      actuation: an :class:`~jaxime.Actuation` with a constant ``(N, M)`` alignment.
      load_mass: ``Mp`` [kg] for set-up 1: a body ``load`` on the end point, on
        its own frictionless hinge with its centre of mass on the hinge axis.
        The hinge carries no torque, so the load adds only the force
        ``Mp (xdd - gravity)`` at the end point, for any positive
        ``load_inertia``: its rotation obeys ``I_p phi_dd = 0`` alone. (Welding
        the load to the last link instead would add ``I_p`` to that link.) A
        ``framelinacc`` sensor ``load_acc`` on it reads ``xdd - gravity``.
      sensor: set-up 2: the end point is held at a world site ``sensor`` by a
        stiff ``connect`` equality.
      posture: ``(N,)`` joint angles at which to place ``sensor`` (default zeros).
      hold_joints: with ``sensor``, joints (0-based) held at ``posture`` by stiff
        ``joint`` equalities named ``hold<j+1>``, with the sensor's ``solref`` and
        ``solimp``. A redundant arm whose end point is held still has ``N - 2``
        degrees of freedom of self-motion, which a constant command may drive
        away from a static reading (the equilibrium can be unstable); holding
        ``N - 2`` joints keeps the arm static, and the torque those holds carry
        says how far the command is from one that holds the posture by itself.
      load_inertia: the load's rotational inertia [kg m^2] (default
        ``1e-2 Mp l_N^2``); any positive value gives the same forces.
      solref, solimp: the holding constraint's MuJoCo parameters (default
        ``SENSOR_SOLREF``, ``SENSOR_SOLIMP``: a 2 ms time constant, impedance 0.9999).
      timestep: [s] (default ``SENSOR_TIMESTEP`` with a sensor, else 2 ms).

    Returns:
      The XML text; ``mujoco.MjModel.from_xml_string`` compiles it.

    Raises:
      ValueError: a zero or negative length, mass, inertia or load mass (named),
        a zero alignment column, an empty control range, or both a load and a sensor.
    """
    _check(arm, actuation, load_mass)
    if sensor and load_mass is not None:
        raise ValueError("load_mass, sensor: choose a load on the end point or a sensor holding it, not both")
    n = arm.n_links
    hold_joints = tuple(int(j) for j in hold_joints)
    if hold_joints and not sensor:
        raise ValueError("hold_joints: holds joints of an arm whose end point a sensor holds; give sensor=True")
    if any(not 0 <= j < n for j in hold_joints) or len(set(hold_joints)) != len(hold_joints):
        raise ValueError(f"hold_joints: expected distinct joint indices in [0, {n}), got {hold_joints}")
    lengths = np.asarray(arm.lengths, dtype=float)
    masses = np.asarray(arm.masses, dtype=float)
    com = np.asarray(arm.com, dtype=float)
    inertia = np.asarray(arm.inertia, dtype=float)
    gx, gy = np.asarray(arm.gravity, dtype=float)
    width = 0.02 * float(lengths.max())

    out = [
        '<mujoco model="jaxime planar arm">',
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        (
            f'  <option gravity="{_vec(gx, gy, 0.0)}" '
            f'timestep="{_num(timestep or (SENSOR_TIMESTEP if sensor else 2e-3))}">'
        ),
        '    <flag contact="disable"/>',
        "  </option>",
        "  <default>",
        '    <joint type="hinge" axis="0 0 1" armature="0" damping="0" frictionloss="0"/>',
        '    <geom contype="0" conaffinity="0" rgba="0.5 0.6 0.8 1"/>',
        "  </default>",
        "  <worldbody>",
    ]
    indent = "    "
    for i in range(n):
        pos = 0.0 if i == 0 else lengths[i - 1]
        izz = inertia[i]
        out += [
            f'{indent}<body name="link{i + 1}" pos="{_vec(pos, 0.0, 0.0)}">',
            f'{indent}  <joint name="joint{i + 1}"/>',
            (
                f'{indent}  <inertial pos="{_vec(com[i], 0.0, 0.0)}" mass="{_num(masses[i])}" '
                f'diaginertia="{_vec(_ROD_XX * izz, izz, izz)}"/>'
            ),
            (
                f'{indent}  <geom type="capsule" fromto="{_vec(0.0, 0.0, 0.0, lengths[i], 0.0, 0.0)}" '
                f'size="{_num(width)}"/>'
            ),
        ]
        indent += "  "
    end = lengths[-1]
    out.append(f'{indent}<site name="end" pos="{_vec(end, 0.0, 0.0)}"/>')
    if load_mass is not None:
        mp = float(load_mass)
        ip = _positive(
            "load_inertia", 1e-2 * mp * end**2 if load_inertia is None else load_inertia, "give a positive value"
        )
        ip = float(ip)
        out += [
            f'{indent}<body name="load" pos="{_vec(end, 0.0, 0.0)}">',
            f'{indent}  <joint name="load"/>',
            f'{indent}  <inertial pos="0 0 0" mass="{_num(mp)}" diaginertia="{_vec(ip, ip, ip)}"/>',
            f'{indent}  <geom type="sphere" size="{_num(2 * width)}" rgba="0.9 0.4 0.2 1"/>',
            f'{indent}  <site name="load"/>',
            f"{indent}</body>",
        ]
    for _ in range(n):
        indent = indent[:-2]
        out.append(f"{indent}</body>")
    q0 = np.zeros(n) if posture is None else np.asarray(posture, dtype=float).reshape(n)
    if sensor:
        p = np.asarray(forward_kinematics(arm, q0), dtype=float)
        out.append(f'    <site name="sensor" pos="{_vec(p[0], p[1], 0.0)}" size="{_num(width)}"/>')
    out.append("  </worldbody>")

    a = np.asarray(actuation.alignment, dtype=float)
    lo, hi = np.asarray(actuation.lower, dtype=float), np.asarray(actuation.upper, dtype=float)
    names = actuator_names(actuation)
    tendons, motors = [], []
    for i, name in enumerate(names):
        col = a[:, i]
        nz = np.nonzero(col)[0]
        rng = f'ctrlrange="{_vec(lo[i], hi[i])}" ctrllimited="true"'
        if nz.size == 1 and col[nz[0]] == 1.0:
            motors.append(f'    <motor name="{name}" joint="joint{nz[0] + 1}" {rng}/>')
        else:
            tendons.append(f'    <fixed name="{name}">')
            tendons += [f'      <joint joint="joint{j + 1}" coef="{_num(col[j])}"/>' for j in nz]
            tendons.append("    </fixed>")
            motors.append(f'    <motor name="{name}" tendon="{name}" {rng}/>')
    if tendons:
        out += ["  <tendon>"] + tendons + ["  </tendon>"]
    out += ["  <actuator>"] + motors + ["  </actuator>"]
    if sensor:
        out += [
            "  <equality>",
            (
                f'    <connect name="sensor" site1="end" site2="sensor" solref="{_vec(*solref)}" '
                f'solimp="{_vec(*solimp)}"/>'
            ),
        ]
        out += [
            f'    <joint name="hold{j + 1}" joint1="joint{j + 1}" polycoef="{_vec(q0[j], 0.0, 0.0, 0.0, 0.0)}" '
            f'solref="{_vec(*solref)}" solimp="{_vec(*solimp)}"/>'
            for j in hold_joints
        ]
        out += [
            "  </equality>",
        ]
    if load_mass is not None:
        out += ["  <sensor>", '    <framelinacc name="load_acc" objtype="site" objname="load"/>', "  </sensor>"]
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def mjcf_spec(arm: PlanarArm, actuation: Actuation, **kwargs):
    """:func:`mjcf` as a ``mujoco.MjSpec``, to edit further before compiling."""
    import mujoco

    return mujoco.MjSpec.from_string(mjcf(arm, actuation, **kwargs))
