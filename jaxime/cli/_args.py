"""What the subcommands share: the user-facing error, number parsing, the arm and load options, JSON output."""

import math

import numpy as np

ARMS = ("paper-sim", "paper-exp")
ACTUATIONS = ("conventional", "biarticular")


class CommandError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def parse_floats(name, text, count=None):
    """``"1,2.5,3"`` -> list of floats; ``count`` checks the length."""
    try:
        values = [float(v) for v in str(text).replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise CommandError(f"{name}: expected comma-separated numbers, got {text!r}") from None
    if count is not None and len(values) != count:
        raise CommandError(f"{name}: expected {count} comma-separated numbers, got {len(values)} ({text!r})")
    if not all(math.isfinite(v) for v in values):
        raise CommandError(f"{name}: expected finite numbers, got {text!r}")
    return values


def parse_matrix(name, text):
    """``"1,0,1;0,1,1"`` -> rows of floats (rows are joints)."""
    rows = [parse_floats(name, r) for r in str(text).split(";") if r.strip()]
    if not rows or len({len(r) for r in rows}) != 1:
        raise CommandError(f"{name}: expected rows of equal length separated by ';', got {text!r}")
    return rows


def add_arm_arguments(parser):
    """Options that choose a planar arm and its actuation (shared by several subcommands)."""
    g = parser.add_argument_group("arm and actuation")
    g.add_argument("--arm", choices=ARMS, default="paper-sim", help="preset arm: the paper's simulation arm (Table I) or experimental arm (Table IV)")
    g.add_argument("--lengths", metavar="L1,L2,...", help="custom arm: link lengths [m] (uniform thin rods unless --masses)")
    g.add_argument("--masses", metavar="M1,M2,...", help="custom arm: link masses [kg] (default 1 each)")
    g.add_argument("--gravity", metavar="GX,GY", help="gravity acceleration in the arm's plane [m/s^2] (default 0,0: horizontal plane)")
    g.add_argument("--actuation", choices=ACTUATIONS, default="biarticular", help="preset actuation: one motor per joint, or two mono-articular and one bi-articular")
    g.add_argument("--alignment", metavar='"a11,a12,...;a21,..."', help="custom alignment matrix, rows = joints, columns = actuators")
    g.add_argument("--limits", metavar="T1,T2[,T3...]", help="symmetric actuator bounds |tau_i| <= T_i [N m] (default: the paper's)")
    g.add_argument("--lower", metavar="LO1,...", help="lower actuator bounds [N m] (with --upper, instead of --limits)")
    g.add_argument("--upper", metavar="HI1,...", help="upper actuator bounds [N m]")


def arm_from_args(args):
    """``(arm, actuation)`` from the options of :func:`add_arm_arguments`."""
    import jaxime

    gravity = parse_floats("--gravity", args.gravity, 2) if args.gravity else (0.0, 0.0)
    if args.lengths:
        lengths = parse_floats("--lengths", args.lengths)
        masses = parse_floats("--masses", args.masses, len(lengths)) if args.masses else None
        arm = jaxime.PlanarArm.create(np.array(lengths), None if masses is None else np.array(masses), gravity=np.array(gravity))
    else:
        if args.masses:
            raise CommandError("--masses: goes with --lengths (a custom arm)")
        arm = (jaxime.PlanarArm.paper_simulation if args.arm == "paper-sim" else jaxime.PlanarArm.paper_experiment)(gravity=np.array(gravity))
    n = arm.n_links
    if args.alignment:
        alignment = np.array(parse_matrix("--alignment", args.alignment))
    elif args.actuation == "conventional":
        alignment = np.eye(n)
    else:
        if n != 2:
            raise CommandError(f"--actuation biarticular: defined for 2 joints, the arm has {n}; give --alignment")
        alignment = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    if alignment.shape[0] != n:
        raise CommandError(f"--alignment: expected {n} rows (one per joint), got {alignment.shape[0]}")
    m = alignment.shape[1]
    if args.lower or args.upper:
        if args.limits:
            raise CommandError("--limits: give either --limits or --lower/--upper")
        if not (args.lower and args.upper):
            raise CommandError("--lower, --upper: give both")
        lower = np.array(parse_floats("--lower", args.lower, m))
        upper = np.array(parse_floats("--upper", args.upper, m))
        return arm, jaxime.Actuation.create(alignment, lower=lower, upper=upper)
    if args.limits:
        limits = np.array(parse_floats("--limits", args.limits, m))
    elif args.alignment:
        raise CommandError("--limits: required with --alignment (or give --lower and --upper)")
    elif args.arm == "paper-exp" and not args.lengths:
        limits = np.full(m, 0.3) if args.actuation == "conventional" else np.full(m, 0.2)
    else:
        limits = np.ones(m) if args.actuation == "conventional" else np.full(m, 2 / 3)
    return arm, jaxime.Actuation.create(alignment, limits)


def jsonable(x):
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        v = float(a)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else None
    return [jsonable(v) for v in a]


def load_from_args(args):
    if args.mass is not None:
        if not (args.mass >= 0) or not math.isfinite(args.mass):
            raise CommandError(f"--mass: expected a finite load mass >= 0 [kg], got {args.mass}")
        if args.mass == 0:
            raise CommandError("--mass: a zero load takes no force; use the acceleration-space measure (library: jaxime.extended_ime_acceleration)")
        return 1.0 / args.mass
    if args.inv_mass is not None:
        if not (args.inv_mass >= 0) or not math.isfinite(args.inv_mass):
            raise CommandError(f"--inv-mass: expected a finite value >= 0 [1/kg], got {args.inv_mass}")
        return args.inv_mass
    return 0.0


def ime_json(ime):
    """The fields of an :class:`~jaxime.ExtendedIME` at one posture, JSON-ready (inf as a string)."""
    return {k: jsonable(getattr(ime, k)) for k in ("c_omp", "matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r")}


