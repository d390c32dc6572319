"""``jaxime optimize`` (the best posture) and ``jaxime design`` (the best split of a torque budget)."""

import dataclasses
import math

from ._args import CommandError, dumps, float_type, int_type, parse_floats, reject, reject_empty
from ._arm import (
    ANGLE_MAX,
    TORQUE_MAX,
    add_load_arguments,
    add_planar_arguments,
    build_planar,
    check_load,
    check_planar,
    describe_planar,
    planar_header,
)

#: ``jaxime.optim.OBJECTIVES``, and their units for a planar arm's force [N].
OBJECTIVES = {"w_v": "N^2", "w_m": "N", "w_r": "1", "inradius": "N", "force": "N", "polytope_force": "N"}
DIRECTIONAL = ("force", "polytope_force")
POSITION_MAX = 1e6  # m


# ---------------------------------------------------------------- jaxime optimize


def add_arguments_optimize(parser):
    add_planar_arguments(parser)
    g = parser.add_argument_group("search")
    g.add_argument(
        "--objective",
        choices=tuple(OBJECTIVES),
        default="w_m",
        help="what to maximise: an index, the polytope's inradius, or the force along --direction of the ellipse "
        "(force) or the polytope (polytope_force) (default w_m)",
    )
    g.add_argument(
        "--direction", metavar="DX,DY", help="task direction for --objective force or polytope_force, e.g. 0,-1"
    )
    g.add_argument(
        "--target",
        metavar="X,Y",
        help="hold the end point at this point [m] (a 3-link arm moves along its self-motion manifold)",
    )
    g.add_argument("--joint-lower", metavar="LO1,...", help="joint limits [rad] (default -pi each)")
    g.add_argument("--joint-upper", metavar="HI1,...", help="joint limits [rad] (default pi each)")
    g.add_argument(
        "--restarts", type=int_type(1, 1000), default=8, metavar="N", help="random restarts, 1 to 1000 (default 8)"
    )
    g.add_argument(
        "--steps",
        type=int_type(1, 100000),
        default=300,
        metavar="N",
        help="Adam steps per restart, 1 to 100000 (default 300)",
    )
    g.add_argument(
        "--seed", type=int_type(0, 2**32 - 1), default=0, help="seed of the random restarts, 0 to 2^32 - 1 (default 0)"
    )
    add_load_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object (infinity as Infinity)")


def check_optimize(args):
    reject_empty(args)
    args.planar = check_planar(args)
    n = args.planar.n_links
    args.direction_values = None
    if args.direction is not None:
        if args.objective not in DIRECTIONAL:
            raise CommandError(f"--direction: applies to --objective force or polytope_force, not {args.objective}")
        d = parse_floats("--direction", args.direction, 2, low=-1e9, high=1e9, what="components")
        if math.hypot(*d) == 0:
            raise CommandError("--direction: expected a non-zero vector, e.g. 1,0")
        args.direction_values = d
    elif args.objective in DIRECTIONAL:
        raise CommandError(f"--direction: required with --objective {args.objective} (e.g. --direction 1,0)")
    args.target_values = None
    if args.target is not None:
        args.target_values = parse_floats(
            "--target", args.target, 2, low=-POSITION_MAX, high=POSITION_MAX, what="coordinates [m]"
        )
    limits = {}
    for dest in ("joint_lower", "joint_upper"):
        text = getattr(args, dest)
        option = "--" + dest.replace("_", "-")
        limits[dest] = (
            None
            if text is None
            else parse_floats(option, text, n, low=-ANGLE_MAX, high=ANGLE_MAX, what="joint limits [rad]")
        )
    lo, hi = limits["joint_lower"], limits["joint_upper"]
    if lo is not None and hi is not None:
        for i, (a, b) in enumerate(zip(lo, hi, strict=False)):
            if not a < b:
                raise CommandError(
                    f"--joint-lower, --joint-upper: expected lower < upper, got {a:g} >= {b:g} for joint {i + 1}"
                )
    args.joint_limits = lo, hi
    args.load = check_load(args)
    return args


def run_optimize(args):
    import numpy as np

    from ..optim import optimize_posture
    from ..planar import workspace_radii

    arm, actuation = build_planar(args.planar)
    lo, hi = (None if v is None else np.asarray(v) for v in args.joint_limits)
    target = None if args.target_values is None else np.asarray(args.target_values)
    res = optimize_posture(
        arm,
        actuation,
        args.objective,
        inv_mass=args.load.inv_mass,
        direction=args.direction_values,
        target=target,
        joint_lower=lo,
        joint_upper=hi,
        restarts=args.restarts,
        steps=args.steps,
        seed=args.seed,
    )
    arm_out, act_out = describe_planar(args.planar, arm, actuation)
    out = {
        "arm": arm_out,
        "actuation": act_out,
        "load": args.load.describe(),
        "objective_name": args.objective,
        "units": OBJECTIVES[args.objective],
        "direction": args.direction_values,
        "requested_target": args.target_values,
        "q": res.q,
        "objective": res.objective,
        "converged": res.converged,
        "reachable": res.reachable,
        "end_point": res.end_point,
        "target": res.target,
    }
    notes = []
    if target is not None and not bool(res.reachable):
        r_min, r_max = (float(v) for v in workspace_radii(arm))
        searched = np.asarray(res.target, float)
        note = (
            f"target ({target[0]:.4g}, {target[1]:.4g}) m is out of reach: the end point reaches distances "
            f"{r_min:.4g} to {r_max:.4g} m from the base"
        )
        if lo is not None or hi is not None:
            note += " (or the joint limits exclude it)"
        notes.append(note + f"; the result is for the nearest reachable point ({searched[0]:.4g}, {searched[1]:.4g}) m")
    if not bool(res.converged):
        notes.append("the search did not converge (more --steps or --restarts may help)")
    out["notes"] = notes
    if args.json:
        print(dumps(out))
        return 0
    _print_optimum(out, planar_header(args.planar, arm, actuation), args)
    return 0


def _print_optimum(out, header, args):
    import numpy as np

    d = out["direction"]
    print(f"jaxime optimize: {header}; {args.load.label()}")
    unit = "" if out["units"] == "1" else f" {out['units']}"
    print(
        f"objective  {out['objective_name']} = {float(out['objective']):.6g}{unit}"
        + (f" along ({d[0]:g}, {d[1]:g})" if d else "")
    )
    print(f"q          ({', '.join(f'{v:.6f}' for v in np.asarray(out['q']))}) rad")
    e = np.asarray(out["end_point"], float)
    print(f"end point  ({e[0]:.6f}, {e[1]:.6f}) m")
    print(f"converged  {'yes' if bool(out['converged']) else 'no'}")
    if out["requested_target"] is not None:
        print(f"reachable  {'yes' if bool(out['reachable']) else 'no'}")
    for note in out["notes"]:
        print(f"note: {note}")


# ---------------------------------------------------------------- jaxime design


def add_arguments_design(parser):
    add_planar_arguments(parser)
    g = parser.add_argument_group("design")
    g.add_argument(
        "--budget",
        type=float_type(1e-9, TORQUE_MAX, what="a total torque [N m]"),
        default=2.0,
        metavar="B",
        help="total of the actuator limits [N m] (default 2, as the paper's)",
    )
    g.add_argument(
        "--objective",
        choices=("mean", "worst"),
        default="mean",
        help="maximise the mean or the worst index over the region (default mean)",
    )
    g.add_argument("--index", choices=("w_m", "w_v", "w_r", "inradius"), default="w_m", help="the index (default w_m)")
    g.add_argument(
        "--region",
        metavar="XMIN,XMAX,YMIN,YMAX",
        help="task region [m] (default: a square in front of the arm, a quarter of its reach wide)",
    )
    g.add_argument(
        "--points",
        type=int_type(1, 100),
        default=10,
        metavar="K",
        help="K x K task points over the region, 1 to 100 (default 10)",
    )
    g.add_argument(
        "--elbow", choices=("up", "down"), default="up", help="elbow branch at the task points (default up: q2 > 0)"
    )
    g.add_argument("--lengths-too", action="store_true", help="also choose the link lengths (same total length)")
    g.add_argument(
        "--steps",
        type=int_type(1, 100000),
        default=400,
        metavar="N",
        help="projected-Adam steps, 1 to 100000 (default 400)",
    )
    g.add_argument(
        "--scan",
        type=int_type(0, 200),
        default=0,
        metavar="R",
        help="also scan the splits on a simplex lattice of step budget/R, as a check (0 to 200; default 0: no scan)",
    )
    add_load_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def default_region(lengths):
    """A square in front of the arm: ``x`` in ``[-R/4, R/4]``, ``y`` in ``[0.35 R, 0.85 R]``, ``R`` its reach."""
    r = float(sum(lengths))
    return (-0.25 * r, 0.25 * r, 0.35 * r, 0.85 * r)


def check_design(args):
    reject_empty(args)
    reject(args, ["limits", "lower", "upper"], "design chooses the limits; give their total with --budget")
    args.planar = check_planar(args, limits=False)
    if args.planar.n_links != 2:
        raise CommandError(
            f"--lengths: design over a Cartesian region needs a 2-link arm, got {args.planar.n_links} links"
        )
    if args.region is not None:
        region = parse_floats("--region", args.region, 4, low=-POSITION_MAX, high=POSITION_MAX, what="coordinates [m]")
        if not (region[0] < region[1] and region[2] < region[3]):
            raise CommandError(
                f"--region: expected XMIN < XMAX and YMIN < YMAX, got {', '.join(f'{v:g}' for v in region)}"
            )
        args.region_values = tuple(region)
    else:
        args.region_values = None
    args.load = check_load(args)
    return args


def run_design(args):
    import jax.numpy as jnp
    import numpy as np

    from ..core import Actuation
    from ..optim import design_actuation, region_points, scan_budget_split, workspace_objective
    from ..planar import posture_at_target

    # Only the alignment matters: the design chooses the limits.
    arm, actuation = build_planar(dataclasses.replace(args.planar, limits=(1.0,) * args.planar.n_actuators))
    region = args.region_values or default_region(np.asarray(arm.lengths, float))
    points = region_points(region, args.points)
    elbow = 1.0 if args.elbow == "up" else -1.0
    inv_mass, kind = args.load.inv_mass, args.objective
    a = np.asarray(actuation.alignment)
    res = design_actuation(
        arm,
        a,
        args.budget,
        points=points,
        elbow=elbow,
        kind=kind,
        index=args.index,
        inv_mass=inv_mass,
        optimize_lengths=args.lengths_too,
        steps=args.steps,
    )
    q, _ = posture_at_target(arm, jnp.zeros((len(points), 0)), jnp.asarray(points), elbow)
    m = a.shape[1]
    equal = Actuation.create(a, np.full(m, args.budget / m))
    conventional = Actuation.conventional(np.full(arm.n_links, args.budget / arm.n_links))

    def value(act):
        return float(workspace_objective(arm, act, q, kind, index=args.index, inv_mass=inv_mass))

    arm_out, act_out = describe_planar(args.planar, arm, actuation)
    act_out = {k: act_out[k] for k in ("preset", "names", "alignment")}
    out = {
        "arm": arm_out,
        "actuation": act_out,
        "load": args.load.describe(),
        "objective_name": f"{kind} {args.index}",
        "budget": args.budget,
        "region": list(region),
        "points": len(points),
        "limits": res.limits,
        "lengths": res.lengths,
        "objective": res.objective,
        "mean": res.mean,
        "worst": res.worst,
        "equal_split": value(equal),
        "conventional": value(conventional),
    }
    if args.lengths_too:
        out["notes"] = ["equal_split and conventional are for the arm's own lengths"]
    if args.scan:
        splits, mean, worst = scan_budget_split(
            arm, a, args.budget, points=points, elbow=elbow, index=args.index, inv_mass=inv_mass, resolution=args.scan
        )
        vals = np.asarray(mean if kind == "mean" else worst)
        i = int(np.argmax(vals))
        out["scan_best_limits"] = np.asarray(splits)[i]
        out["scan_best"] = float(vals[i])
    if args.json:
        print(dumps(out))
        return 0
    _print_design(out, actuation, args, arm)
    return 0


def _print_design(out, actuation, args, arm):
    import numpy as np

    region, m = out["region"], len(np.asarray(out["limits"]))
    names = actuation.names or tuple(f"actuator {i + 1}" for i in range(m))
    unit = "" if args.index == "w_r" else " N^2" if args.index == "w_v" else " N"
    print(
        f"jaxime design: {out['objective_name']}{unit} over {out['points']} points of the region "
        f"x {region[0]:g}..{region[1]:g} m, y {region[2]:g}..{region[3]:g} m; budget {args.budget:g} N m; "
        f"{args.load.label()}"
    )
    print(
        "best limits  "
        + ", ".join(f"{n} {v:.4f}" for n, v in zip(names, np.asarray(out["limits"], float), strict=False))
        + " N m"
    )
    if args.lengths_too:
        print(f"lengths      ({', '.join(f'{v:.4f}' for v in np.asarray(out['lengths'], float))}) m")
    print(
        f"objective    {float(out['objective']):.6g}{unit} "
        f"(mean {float(out['mean']):.6g}, worst {float(out['worst']):.6g})"
    )
    print(f"equal split  {out['equal_split']:.6g}{unit}")
    print(f"conventional {out['conventional']:.6g}{unit} (one motor per joint, {args.budget / arm.n_links:g} N m each)")
    if args.scan:
        print(
            f"lattice best {out['scan_best']:.6g}{unit} at "
            f"({', '.join(f'{v:.4f}' for v in np.asarray(out['scan_best_limits'], float))}) N m"
        )
