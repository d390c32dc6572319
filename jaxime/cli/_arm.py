"""The planar arm, its actuation and the load, as options shared by several subcommands.

Checked in plain Python (``check_planar``, ``check_load``) before anything heavy
is imported; built into library objects afterwards (``build_planar``).

The load scheme, the same on every subcommand where a load applies:

- ``--held`` (the default): the end point is held still, by a force sensor or
  an immovable object (``inv_mass = 0`` in Python);
- ``--mass KG``: a point load of ``KG`` kg rides on the end point (``inv_mass = 1 / KG``);
- ``--inv-mass X``: the same load given as ``X = 1 / KG`` [1/kg]; ``0`` is ``--held``.

In acceleration space (``eval --space acceleration``) the end point moves, so
``--held`` does not apply; ``--mass`` is the load (default 0: none, the
dynamic-manipulability ellipsoid).
"""

import dataclasses
import math
import re

from ._args import CommandError, float_type, parse_floats, parse_rows, reject

ARMS = ("paper-sim", "paper-exp")
ACTUATIONS = ("conventional", "biarticular", "big-biarticular")
#: The actuator limits [N m] each preset arm gives each preset actuation, as the help states them.
#: The values themselves come from ``jaxime.planar.simulation_actuations()`` and ``experiment_actuations()``.
PRESET_LIMITS = {
    "paper-sim": {"conventional": "1/1", "biarticular": "2/3 each"},
    "paper-exp": {"conventional": "0.3/0.3", "biarticular": "0.2/0.2/0.2", "big-biarticular": "0.15/0.15/0.3"},
}
DEFAULT_ARM, DEFAULT_ACTUATION = "paper-sim", "biarticular"

# Ranges of the values the command line takes (documented in each --help).
LENGTH_RANGE = (1e-6, 1e6)  # m
MASS_RANGE = (1e-6, 1e6)  # kg, link masses
GRAVITY_MAX = 1e3  # m/s^2 per component
ALIGNMENT_MAX = 1e6
TORQUE_MAX = 1e9  # N m
LOAD_RANGE = (1e-9, 1e9)  # kg, and 1/kg for --inv-mass
ANGLE_MAX = 1e3  # rad (or m for a slide joint)
VELOCITY_MAX = 1e4  # rad/s

PLANAR_OPTIONS = ("arm", "lengths", "masses", "gravity", "actuation", "alignment", "limits", "lower", "upper")


def _preset_help():
    rows = []
    for arm, sets in PRESET_LIMITS.items():
        rows.append(f"{arm}: " + ", ".join(f"{k} {v}" for k, v in sets.items()))
    return "; ".join(rows)


def add_planar_arguments(parser, limits=True):
    """Options that choose a planar arm and its actuation."""
    g = parser.add_argument_group(
        "planar arm and actuation",
        f"Default: --arm {DEFAULT_ARM} --actuation {DEFAULT_ACTUATION}, with the limits the arm gives that set "
        f"[N m]: {_preset_help()} (jaxime.planar.simulation_actuations() and experiment_actuations()). "
        "A custom arm (--lengths) takes the Python defaults: conventional 1 each, biarticular 2/3 each.",
    )
    g.add_argument(
        "--arm",
        choices=ARMS,
        help=f"preset arm: the paper's simulation arm (Table I) or experimental arm (Table IV) (default {DEFAULT_ARM})",
    )
    g.add_argument(
        "--lengths",
        metavar="L1,L2,...",
        help="custom arm instead of --arm: link lengths [m], 1e-6 to 1e6 (uniform thin rods unless --masses)",
    )
    g.add_argument("--masses", metavar="M1,M2,...", help="custom arm: link masses [kg], 1e-6 to 1e6 (default 1 each)")
    g.add_argument(
        "--gravity",
        metavar="GX,GY",
        help="gravity in the arm's plane [m/s^2], e.g. 0,-9.81 (default 0,0: a horizontal plane)",
    )
    g.add_argument(
        "--actuation",
        choices=ACTUATIONS,
        help="preset actuation: one motor per joint, two mono- and one bi-articular, or the experimental arm's "
        f"big bi-articular set (default {DEFAULT_ACTUATION})",
    )
    g.add_argument(
        "--alignment",
        metavar='"A11,A12,...;A21,..."',
        help="custom alignment matrix instead of --actuation: rows = joints, columns = actuators "
        "(needs --limits or --lower/--upper)",
    )
    if limits:
        g.add_argument(
            "--limits",
            metavar="T1,T2,...",
            help="symmetric actuator bounds |tau_i| <= T_i [N m], one per actuator (default: the preset's, above)",
        )
        g.add_argument(
            "--lower", metavar="LO1,...", help="lower actuator bounds [N m] (with --upper, instead of --limits)"
        )
        g.add_argument("--upper", metavar="HI1,...", help="upper actuator bounds [N m]")


@dataclasses.dataclass(frozen=True)
class PlanarSpec:
    """A planar arm and actuation as the options give them, checked, before any library object exists."""

    preset: str | None  # "paper-sim", "paper-exp", or None for a custom arm
    lengths: tuple | None
    masses: tuple | None
    gravity: tuple
    actuation: str | None  # a preset actuation, or None for a custom alignment
    alignment: tuple | None
    limits: tuple | None
    lower: tuple | None
    upper: tuple | None

    @property
    def n_links(self):
        return 2 if self.lengths is None else len(self.lengths)

    @property
    def n_actuators(self):
        return _n_actuators(self.actuation, self.alignment, self.n_links)


def _n_actuators(actuation, alignment, n):
    if alignment is not None:
        return len(alignment[0])
    return n if actuation == "conventional" else 3


def check_planar(args, limits=True):
    """A :class:`PlanarSpec` from the options of :func:`add_planar_arguments`, or a :class:`CommandError`."""
    if args.lengths is not None:
        if args.arm is not None:
            raise CommandError("--lengths: describes a custom arm and --arm chooses a preset; give one or the other")
        lengths = tuple(
            parse_floats("--lengths", args.lengths, low=LENGTH_RANGE[0], high=LENGTH_RANGE[1], what="link lengths [m]")
        )
        masses = None
        if args.masses is not None:
            masses = tuple(
                parse_floats(
                    "--masses",
                    args.masses,
                    len(lengths),
                    low=MASS_RANGE[0],
                    high=MASS_RANGE[1],
                    what="link masses [kg]",
                )
            )
        preset = None
    else:
        if args.masses is not None:
            raise CommandError("--masses: goes with --lengths (a custom arm); the preset arms have their own masses")
        lengths = masses = None
        preset = args.arm or DEFAULT_ARM
    n = 2 if lengths is None else len(lengths)
    gravity = (0.0, 0.0)
    if args.gravity is not None:
        gravity = tuple(
            parse_floats("--gravity", args.gravity, 2, low=-GRAVITY_MAX, high=GRAVITY_MAX, what="components [m/s^2]")
        )
    alignment, actuation = None, None
    if args.alignment is not None:
        if args.actuation is not None:
            raise CommandError("--alignment: a custom actuation and --actuation a preset; give one or the other")
        alignment = tuple(
            map(
                tuple,
                parse_rows("--alignment", args.alignment, low=-ALIGNMENT_MAX, high=ALIGNMENT_MAX, what="moment arms"),
            )
        )
        if len(alignment) != n:
            raise CommandError(
                f"--alignment: expected {n} rows (one per joint, separated by ';'), got {len(alignment)}"
            )
    else:
        actuation = args.actuation or DEFAULT_ACTUATION
        if actuation != "conventional" and n != 2:
            raise CommandError(
                f"--actuation {actuation}: defined for 2 joints, the arm has {n}; give --alignment and --limits"
            )
        if actuation == "big-biarticular" and preset != "paper-exp":
            raise CommandError(
                "--actuation big-biarticular: the experimental arm's set (--arm paper-exp, 0.15/0.15/0.3 N m); "
                "for another arm give --actuation biarticular with --limits"
            )
    m = _n_actuators(actuation, alignment, n)
    lim = lower = upper = None
    if limits:
        lim, lower, upper = _check_bounds(args, m)
        if alignment is not None and lim is None and lower is None:
            raise CommandError("--limits: required with --alignment (or give --lower and --upper)")
    return PlanarSpec(preset, lengths, masses, gravity, actuation, alignment, lim, lower, upper)


def _check_bounds(args, m):
    if args.lower is not None or args.upper is not None:
        if args.limits is not None:
            raise CommandError("--limits: give either --limits or --lower with --upper, not both")
        if args.lower is None or args.upper is None:
            raise CommandError(
                "--upper: required with --lower (give both)"
                if args.lower is not None
                else "--lower: required with --upper (give both)"
            )
        lower = parse_floats("--lower", args.lower, m, low=-TORQUE_MAX, high=TORQUE_MAX, what="bounds [N m]")
        upper = parse_floats("--upper", args.upper, m, low=-TORQUE_MAX, high=TORQUE_MAX, what="bounds [N m]")
        for i, (lo, hi) in enumerate(zip(lower, upper, strict=False)):
            if lo > hi:
                raise CommandError(
                    f"--lower, --upper: expected lower <= upper, got {lo:g} > {hi:g} for actuator {i + 1}"
                )
        return None, tuple(lower), tuple(upper)
    if args.limits is not None:
        return (
            tuple(parse_floats("--limits", args.limits, m, low=0.0, high=TORQUE_MAX, what="limits [N m]")),
            None,
            None,
        )
    return None, None, None


def _normalised(key):
    return re.sub(r"[^a-z]", "", str(key).lower())


def _preset_actuation(arm_name, actuation):
    """The library's preset set for ``actuation`` on a preset arm, matched by name."""
    from ..planar import experiment_actuations, simulation_actuations

    sets = simulation_actuations() if arm_name == "paper-sim" else experiment_actuations()
    want = _normalised(actuation)
    for key, value in sets.items():
        if _normalised(key).startswith(want):
            return value
    raise CommandError(f"--actuation {actuation}: not one of {arm_name}'s sets: {', '.join(map(str, sets))}")


def build_planar(spec):
    """``(arm, actuation)``: the library's :class:`~jaxime.PlanarArm` and :class:`~jaxime.Actuation` of ``spec``."""
    import numpy as np

    from ..core import Actuation
    from ..planar import PlanarArm

    gravity = np.asarray(spec.gravity, float)
    if spec.preset == "paper-sim":
        arm = PlanarArm.paper_simulation(gravity=gravity)
    elif spec.preset == "paper-exp":
        arm = PlanarArm.paper_experiment(gravity=gravity)
    else:
        masses = None if spec.masses is None else np.asarray(spec.masses, float)
        arm = PlanarArm.create(np.asarray(spec.lengths, float), masses, gravity=gravity)
    if spec.preset is not None and spec.alignment is None and spec.limits is None and spec.lower is None:
        return arm, _preset_actuation(spec.preset, spec.actuation)
    # Python's own defaults for a custom arm (conventional 1 each, bi-articular 2/3 each), and their alignment.
    if spec.alignment is not None:
        base = None
    elif spec.actuation == "conventional":
        base = Actuation.conventional(np.ones(arm.n_links))
    else:
        base = Actuation.biarticular()
    a = np.asarray(spec.alignment, float) if base is None else base.alignment
    names = None if base is None else base.names
    if spec.lower is not None:
        return arm, Actuation.create(a, lower=np.asarray(spec.lower), upper=np.asarray(spec.upper), names=names)
    if spec.limits is not None:
        return arm, Actuation.create(a, np.asarray(spec.limits), names=names)
    return arm, base


def describe_planar(spec, arm, actuation):
    """The arm and actuation as the JSON echo gives them: the preset names and every number."""
    import numpy as np

    def f(x):
        return np.asarray(x, float).tolist()

    arm_out = {"preset": spec.preset}
    for name in ("lengths", "masses", "com", "inertia", "gravity"):
        arm_out[name] = f(getattr(arm, name))
    act_out = {
        "preset": spec.actuation,
        "names": None if actuation.names is None else list(actuation.names),
        "alignment": f(actuation.alignment),
        "lower": f(actuation.lower),
        "upper": f(actuation.upper),
    }
    return arm_out, act_out


def planar_header(spec, arm, actuation):
    """One line naming the arm and its actuation, with units, for the human tables."""
    import numpy as np

    name = f"arm {spec.preset}" if spec.preset else "custom arm"
    lengths = ", ".join(f"{v:g}" for v in np.asarray(arm.lengths, float))
    g = np.asarray(arm.gravity, float)
    act = f"actuation {spec.actuation}" if spec.actuation else "custom actuation"
    lo, hi = np.asarray(actuation.lower, float), np.asarray(actuation.upper, float)
    bounds = ", ".join(f"+-{h:g}" if lo_ == -h else f"[{lo_:g}, {h:g}]" for lo_, h in zip(lo, hi, strict=False))
    return (
        f"{name} (lengths {lengths} m, gravity {g[0]:g}, {g[1]:g} m/s^2), "
        f"{act} ({len(lo)} actuators, bounds {bounds} N m)"
    )


# ---------------------------------------------------------------- the load


def add_load_arguments(parser, acceleration=False):
    """``--held | --mass KG | --inv-mass X``: the load scheme of every subcommand (see the module's notes)."""
    text = (
        "Default: --held. "
        if not acceleration
        else "Default: --held in force space, --mass 0 (no load) in acceleration space. "
    )
    g = parser.add_argument_group(
        "load on the end point (one of)",
        text + "A load's mass lies in 1e-9 to 1e9 kg (--inv-mass: 1e-9 to 1e9 1/kg, or 0).",
    )
    x = g.add_mutually_exclusive_group()
    x.add_argument(
        "--held",
        action="store_true",
        default=None,
        help="the end point is held still: a force sensor or an immovable object (inv_mass = 0 in Python)",
    )
    x.add_argument(
        "--mass",
        type=float_type(*LOAD_RANGE, what="a load mass [kg]", zero=True),
        metavar="KG",
        help="a point load of KG kg rides on the end point (inv_mass = 1/KG)",
    )
    x.add_argument(
        "--inv-mass",
        type=float_type(*LOAD_RANGE, what="an inverse load mass [1/kg]", zero=True),
        metavar="X",
        help="the load as X = 1/KG [1/kg], as in Python; 0 is --held",
    )


@dataclasses.dataclass(frozen=True)
class Load:
    """The load on the end point: held still, or a point mass (``mass`` kg, ``inv_mass`` 1/kg)."""

    held: bool
    mass: float | None
    inv_mass: float

    def describe(self):
        out = {"held": self.held}
        if self.mass is not None:
            out["mass"] = self.mass
        out["inv_mass"] = self.inv_mass
        return out

    def label(self):
        if self.held:
            return "held end point (inv_mass = 0)"
        if self.mass == 0:
            return "no load (mass = 0)"
        return f"load {self.mass:g} kg (inv_mass = {self.inv_mass:g} 1/kg)"


HELD = Load(True, None, 0.0)


def check_load(args, space="force", has_space=False):
    """The :class:`Load` of ``--held | --mass | --inv-mass`` in ``space`` (``"force"`` or ``"acceleration"``)."""
    mass, inv_mass = getattr(args, "mass", None), getattr(args, "inv_mass", None)
    if space == "acceleration":
        reject(args, ["held"], "in acceleration space the end point moves; give the load with --mass KG (0: no load)")
        if inv_mass == 0:
            raise CommandError(
                "--inv-mass: 0 is the held end point, which does not accelerate; give --mass KG (0: no load)"
            )
        if inv_mass is not None:
            return Load(False, 1.0 / inv_mass, inv_mass)
        mass = 0.0 if mass is None else mass
        return Load(False, mass, math.inf if mass == 0 else 1.0 / mass)
    if mass == 0:
        hint = (
            "--space acceleration --mass 0 gives the accelerations of the unloaded arm"
            if has_space
            else "give a positive mass, or --held"
        )
        raise CommandError(f"--mass: a zero load takes no force; {hint}")
    if mass is not None:
        return Load(False, mass, 1.0 / mass)
    if inv_mass:
        return Load(False, 1.0 / inv_mass, inv_mass)
    return HELD
