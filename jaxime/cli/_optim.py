"""``jaxime optimize`` (best posture) and ``jaxime design`` (split of a torque budget)."""

import json
import math

import numpy as np

from ._args import CommandError, add_arm_arguments, arm_from_args, jsonable, load_from_args, parse_floats

OBJECTIVES = ("w_v", "w_m", "w_r", "inradius", "force", "polytope-force")


def _add_load(parser):
    load = parser.add_mutually_exclusive_group()
    load.add_argument("--mass", type=float, metavar="MP", help="load mass [kg] (default: infinite, a force sensor)")
    load.add_argument("--inv-mass", type=float, metavar="X", help="inverse load mass [1/kg] (0: infinite mass)")


def add_arguments_optimize(parser):
    add_arm_arguments(parser)
    g = parser.add_argument_group("search")
    g.add_argument("--objective", choices=OBJECTIVES, default="w_m", help="what to maximise: an index, the polygon's inradius, or the force along --direction (ellipse or polygon) (default w_m)")
    g.add_argument("--direction", metavar="DX,DY", help="task direction for --objective force / polytope-force")
    g.add_argument("--target", metavar="X,Y", help="hold the end point at this point [m] (a 3-link arm moves along its self-motion manifold)")
    g.add_argument("--joint-lower", metavar="LO1,...", help="joint limits [rad] (default -pi each)")
    g.add_argument("--joint-upper", metavar="HI1,...", help="joint limits [rad] (default pi each)")
    g.add_argument("--restarts", type=int, default=8, metavar="N", help="random restarts (default 8)")
    g.add_argument("--steps", type=int, default=300, metavar="N", help="Adam steps per restart (default 300)")
    g.add_argument("--seed", type=int, default=0, help="seed of the random restarts (default 0)")
    _add_load(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run_optimize(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jaxime

    from ..optim._posture import UNITS

    arm, actuation = arm_from_args(args)
    n = arm.n_links
    objective = args.objective.replace("-", "_")
    direction = parse_floats("--direction", args.direction, 2) if args.direction else None
    if objective in ("force", "polytope_force") and direction is None:
        raise CommandError(f"--direction: required with --objective {args.objective} (e.g. --direction 1,0)")
    if direction is not None and objective not in ("force", "polytope_force"):
        raise CommandError(f"--direction: applies to --objective force or polytope-force, not {args.objective}")
    if direction is not None and math.hypot(*direction) == 0:
        raise CommandError("--direction: expected a non-zero vector")
    target = np.array(parse_floats("--target", args.target, 2)) if args.target else None
    lower = np.array(parse_floats("--joint-lower", args.joint_lower, n)) if args.joint_lower else None
    upper = np.array(parse_floats("--joint-upper", args.joint_upper, n)) if args.joint_upper else None
    if args.restarts < 1 or args.steps < 1:
        raise CommandError("--restarts, --steps: expected at least 1")
    inv_mass = load_from_args(args)
    res = jaxime.optimize_posture(
        arm, actuation, objective, inv_mass=inv_mass, direction=direction, target=target,
        joint_lower=lower, joint_upper=upper, restarts=args.restarts, steps=args.steps, seed=args.seed,
    )  # fmt: skip
    out = {
        "objective_name": objective,
        "units": UNITS[objective],
        "inv_mass": inv_mass,
        "q": jsonable(res.q),
        "objective": jsonable(res.objective),
        "converged": bool(res.converged),
        "reachable": bool(res.reachable),
        "end_point": jsonable(res.end_point),
    }
    if direction is not None:
        out["direction"] = direction
    message = None
    if target is not None:
        out["target"] = target.tolist()
        out["target_searched"] = jsonable(res.target)
        if not out["reachable"]:
            r_min, r_max = (float(v) for v in jaxime.workspace_radii(arm))
            message = (
                f"target ({target[0]:.4g}, {target[1]:.4g}) m is out of reach: the end point reaches distances "
                f"{r_min:.4g} to {r_max:.4g} m from the base"
            )
            if lower is not None or upper is not None:
                message += " (or the joint limits exclude it)"
            message += f"; the result is for the nearest reachable point ({out['target_searched'][0]:.4g}, {out['target_searched'][1]:.4g}) m"
            out["message"] = message
    if not out["converged"]:
        out.setdefault("message", "the search did not converge (more --steps or --restarts may help)")
    if args.json:
        print(json.dumps(out))
        return 0
    unit = f" {out['units']}" if out["units"] else ""
    print(f"objective  {objective} = {_fmt(out['objective'])}{unit}" + (f" along ({direction[0]:g}, {direction[1]:g})" if direction else ""))
    print(f"q          ({', '.join(f'{v:.6f}' for v in out['q'])}) rad")
    print(f"end point  ({out['end_point'][0]:.6f}, {out['end_point'][1]:.6f}) m")
    print(f"converged  {'yes' if out['converged'] else 'no'}")
    if target is not None:
        print(f"reachable  {'yes' if out['reachable'] else 'no'}")
    if message or "message" in out:
        print(f"note: {out['message']}")
    return 0


def _fmt(v):
    return v if isinstance(v, str) else f"{v:.6g}"


def add_arguments_design(parser):
    add_arm_arguments(parser)
    g = parser.add_argument_group("design")
    g.add_argument("--budget", type=float, default=2.0, metavar="B", help="total of the actuator limits [N m] (default 2, as the paper's)")
    g.add_argument("--objective", choices=("mean", "worst"), default="mean", help="maximise the mean or the worst index over the region (default mean)")
    g.add_argument("--index", choices=("w_m", "w_v", "w_r", "inradius"), default="w_m", help="the index (default w_m)")
    g.add_argument("--region", metavar="XMIN,XMAX,YMIN,YMAX", help="task region [m] (default: a square in front of the arm, a quarter of its reach wide)")
    g.add_argument("--points", type=int, default=10, metavar="K", help="K x K task points over the region (default 10)")
    g.add_argument("--elbow", choices=("up", "down"), default="up", help="elbow branch at the task points (default up: q2 > 0)")
    g.add_argument("--lengths-too", action="store_true", help="also choose the link lengths (same total length)")
    g.add_argument("--steps", type=int, default=400, metavar="N", help="projected-Adam steps (default 400)")
    g.add_argument("--scan", type=int, default=0, metavar="R", help="also scan the splits on a simplex lattice of step budget/R, as a check")
    _add_load(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def default_region(arm):
    """A square in front of the arm: ``x`` in ``[-R/4, R/4]``, ``y`` in ``[0.35 R, 0.85 R]``, ``R`` its reach."""
    r = float(np.sum(np.asarray(arm.lengths)))
    return (-0.25 * r, 0.25 * r, 0.35 * r, 0.85 * r)


def run_design(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import jaxime

    if args.limits or args.lower or args.upper:
        raise CommandError("--limits, --lower, --upper: design chooses the limits; give the total with --budget")
    args.limits = None
    arm, actuation = _arm_and_alignment(args)
    if arm.n_links != 2:
        raise CommandError(f"--lengths: design over a Cartesian region needs a 2-link arm, got {arm.n_links} links")
    if not (args.budget > 0 and math.isfinite(args.budget)):
        raise CommandError(f"--budget: expected a positive total torque [N m], got {args.budget}")
    if args.points < 1 or args.steps < 1:
        raise CommandError("--points, --steps: expected at least 1")
    region = tuple(parse_floats("--region", args.region, 4)) if args.region else default_region(arm)
    points = jaxime.region_points(region, args.points)
    elbow = 1.0 if args.elbow == "up" else -1.0
    inv_mass = load_from_args(args)
    a = np.asarray(actuation.alignment)
    kind = args.objective
    res = jaxime.design_actuation(
        arm, a, args.budget, points=points, elbow=elbow, kind=kind, index=args.index, inv_mass=inv_mass,
        optimize_lengths=args.lengths_too, steps=args.steps,
    )  # fmt: skip
    q, _ = jaxime.posture_at_target(arm, jnp.zeros((len(points), 0)), jnp.asarray(points), elbow)
    m = a.shape[1]
    equal = jaxime.Actuation.create(a, np.full(m, args.budget / m))
    conventional = jaxime.Actuation.conventional(np.full(arm.n_links, args.budget / arm.n_links))
    value = lambda act: float(jaxime.workspace_objective(arm, act, q, kind, index=args.index, inv_mass=inv_mass))
    out = {
        "objective_name": f"{kind} {args.index}",
        "budget": args.budget,
        "inv_mass": inv_mass,
        "region": list(region),
        "points": len(points),
        "limits": jsonable(res.limits),
        "lengths": jsonable(res.lengths),
        "objective": jsonable(res.objective),
        "mean": jsonable(res.mean),
        "worst": jsonable(res.worst),
        "equal_split": value(equal),
        "conventional": value(conventional),
    }
    if args.lengths_too:
        out["note"] = "equal_split and conventional are for the arm's own lengths"
    if args.scan:
        splits, mean, worst = jaxime.scan_budget_split(arm, a, args.budget, points=points, elbow=elbow, index=args.index, inv_mass=inv_mass, resolution=args.scan)
        vals = mean if kind == "mean" else worst
        i = int(np.argmax(vals))
        out["scan_best_limits"] = splits[i].tolist()
        out["scan_best"] = float(vals[i])
    if args.json:
        print(json.dumps(out))
        return 0
    names = actuation.names or tuple(f"actuator {i + 1}" for i in range(m))
    print(f"{kind} {args.index} over {len(points)} points of the region x {region[0]:g}..{region[1]:g} m, y {region[2]:g}..{region[3]:g} m, budget {args.budget:g} N m")
    print("best limits  " + ", ".join(f"{n} {v:.4f}" for n, v in zip(names, out["limits"])) + " N m")
    if args.lengths_too:
        print(f"lengths      ({', '.join(f'{v:.4f}' for v in out['lengths'])}) m")
    print(f"objective    {out['objective']:.6g} (mean {out['mean']:.6g}, worst {out['worst']:.6g})")
    print(f"equal split  {out['equal_split']:.6g}")
    print(f"conventional {out['conventional']:.6g} (one motor per joint, {args.budget / arm.n_links:g} N m each)")
    if args.scan:
        print(f"lattice best {out['scan_best']:.6g} at ({', '.join(f'{v:.4f}' for v in out['scan_best_limits'])}) N m")
    return 0


def _arm_and_alignment(args):
    """The arm and an actuation with the chosen alignment (its limits are placeholders)."""
    if args.alignment:
        m = len(parse_floats("--alignment", str(args.alignment).split(";")[0]))
        args.limits = ",".join(["1"] * m)
    arm, actuation = arm_from_args(args)
    if not args.alignment and args.actuation == "biarticular" and actuation.names is None:
        actuation = actuation.replace(names=("mono 1", "mono 2", "bi"))
    return arm, actuation
