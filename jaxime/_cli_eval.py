"""``jaxime eval``: the extended IME, its indices and the force polytope at one posture."""

import json
import math

import numpy as np

from ._cli import CommandError

ARMS = ("paper-sim", "paper-exp")
ACTUATIONS = ("conventional", "biarticular")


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


def add_arguments(parser):
    add_arm_arguments(parser)
    p = parser.add_argument_group("posture and load")
    p.add_argument("--q", metavar="TH1,TH2,...", help="joint angles [rad] (relative; for --mjcf, in the order of the model's joints that move the point)")
    p.add_argument("--qd", metavar="W1,W2,...", help="joint velocities [rad/s] (default 0)")
    load = p.add_mutually_exclusive_group()
    load.add_argument("--mass", type=float, metavar="MP", help="load mass [kg] (default: infinite, a force sensor)")
    load.add_argument("--inv-mass", type=float, metavar="X", help="inverse load mass [1/kg] (0: infinite mass)")
    parser.add_argument("--weighting", choices=("min-norm", "paper"), default="min-norm", help="normalised torque: minimum-norm (A L)^+ (default) or the paper's eq. (12) L^-1 A^+")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    try:
        from ._cli_mujoco import add_mjcf_arguments
    except ImportError:
        return
    add_mjcf_arguments(parser)


def _jsonable(x):
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        v = float(a)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else None
    return [_jsonable(v) for v in a]


def _inv_mass(args):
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
    return {k: _jsonable(getattr(ime, k)) for k in ("c_omp", "matrix", "center", "bias", "sigma", "w_v", "w_m", "w_r")}


def evaluate(arm, actuation, q, qd, inv_mass, weighting="min-norm"):
    """The JSON-ready numbers of ``jaxime eval`` at one posture (float64)."""
    import jaxime

    ime = jaxime.extended_ime(arm, actuation, q, qd, inv_mass, weighting=weighting)
    out = ime_json(ime)
    poly = jaxime.force_polytope(arm, actuation, q, qd, inv_mass)
    count = int(poly.count)
    out["polytope_vertices"] = _jsonable(np.asarray(poly.vertices)[:count])
    out["polytope_inradius"] = _jsonable(poly.inradius)
    return out


def run(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    if getattr(args, "mjcf", None):
        from ._cli_mujoco import eval_mjcf_from_args

        out = eval_mjcf_from_args(args)
    else:
        arm, actuation = arm_from_args(args)
        if args.q is None:
            raise CommandError("--q: required (joint angles in rad, e.g. --q 0.765,1.567)")
        n = arm.n_links
        q = np.array(parse_floats("--q", args.q, n))
        qd = np.array(parse_floats("--qd", args.qd, n)) if args.qd else None
        out = {"q": q.tolist()}
        out.update(evaluate(arm, actuation, q, qd, _inv_mass(args), args.weighting))
    if args.json:
        print(json.dumps(out))
        return 0
    _print_table(out)
    return 0


def _fmt(v):
    if isinstance(v, str) or v is None:
        return str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return f"{v:.6g}"


def _print_table(out):
    rows = [
        ("c_omp", "compensation factor", out["c_omp"]),
        ("w_v", "volume index (prod 1/sigma)", out["w_v"]),
        ("w_m", "shortest semi-axis [N]", out["w_m"]),
        ("w_r", "isotropy (sigma_min/sigma_max)", out["w_r"]),
        ("sigma", "singular values of c P Q", out["sigma"]),
        ("center", "ellipse centre [N]", out["center"]),
    ]
    if "polytope_inradius" in out and out["polytope_inradius"] is not None:
        rows.append(("inradius", "exact polygon's guaranteed force [N]", out["polytope_inradius"]))
    width = max(len(r[1]) for r in rows)
    for key, label, value in rows:
        print(f"{key:>9}  {label:<{width}}  {_fmt(value)}")
    if out.get("polytope_vertices"):
        print(f"{'vertices':>9}  {'exact force polygon [N]':<{width}}  " + "  ".join(_fmt(v) for v in out["polytope_vertices"]))
