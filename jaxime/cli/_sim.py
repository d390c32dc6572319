"""``jaxime mjcf`` (print an arm's MuJoCo model) and ``jaxime verify`` (simulated forces vs theory)."""

import json
import math
import os

import numpy as np

from ._args import CommandError, add_arm_arguments, arm_from_args, parse_floats


def add_arguments_mjcf(parser):
    add_arm_arguments(parser)
    group = parser.add_argument_group("end point (default: free)")
    g = group.add_mutually_exclusive_group()
    g.add_argument("--load-mass", type=float, metavar="MP", help="a point load of MP kg rides on the end point, as in the paper's Section III")
    g.add_argument("--sensor", action="store_true", help="a stiff constraint holds the end point to the world, like the force sensor of Section IV")
    group.add_argument("--q", metavar="TH1,TH2,...", help="with --sensor: the posture at which the end point is held [rad] (default 0)")


def run_mjcf(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..sim import mjcf

    arm, actuation = arm_from_args(args)
    if args.load_mass is not None and not (math.isfinite(args.load_mass) and args.load_mass > 0):
        raise CommandError(f"--load-mass: expected a positive load mass [kg], got {args.load_mass}")
    if args.q and not args.sensor:
        raise CommandError("--q: only used with --sensor (where the sensor holds the end point)")
    posture = np.array(parse_floats("--q", args.q, arm.n_links)) if args.q else None
    print(mjcf(arm, actuation, load_mass=args.load_mass, sensor=args.sensor, posture=posture), end="")
    return 0


def add_arguments_verify(parser):
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--out", default=os.path.join("results", "verify"), metavar="DIR", help="folder for the figures (default results/verify)")
    parser.add_argument("--quick", action="store_true", help="fewer postures, commands and directions (about a minute)")


def _name(actuation):
    return actuation.replace("2/3/2/3/2/3", "2/3, 2/3, 2/3")


def _table(title, header, rows, notes=()):
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    line = lambda cells: "  ".join(c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))
    print(title)
    print(line(header))
    print(line(["-" * w for w in widths]))
    for r in rows:
        print(line(r))
    for n in notes:
        print(n)
    print()


def run_verify(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    from ..figures import load_forces_figure, sensor_forces_figures
    from ..sim import verify_load, verify_sensor
    from ..sim._simulate import SETTLE_STEPS

    try:
        os.makedirs(args.out, exist_ok=True)
    except OSError as e:
        raise CommandError(f"--out: cannot create folder {args.out!r} ({e.strerror})") from None
    load = verify_load(quick=args.quick)
    sensor = verify_sensor(quick=args.quick)
    figures = [load_forces_figure(load, os.path.join(args.out, "load_fig5.png"))] + sensor_forces_figures(sensor, args.out)
    clipped = sum(r["clipped"] for r in load["rows"]) + sum(r["clipped"] for r in sensor["rows"])
    out = {
        "load_max_rel_error": load["max_rel_error"],
        "sensor_max_rel_error": sensor["max_rel_error"],
        "load": load["rows"],
        "sensor": sensor["rows"],
        "clipped_commands": clipped,
        "settling_steps": SETTLE_STEPS,
        "figures": figures,
    }
    if args.json:
        print(json.dumps(out))
        return 0
    e = lambda x: f"{x:.2e}"
    _table(
        "Load on the end point (Section III; simulation arm of Table I; loads 0.5, 0.1, 2, 10 kg): F = Mp (xdd - g) from MJX forward dynamics",
        ["case", "actuation", "samples", "max rel. error", "vs polygon vertices", "ellipse |level - 1|", "clipped"],
        [[r["case"], _name(r["actuation"]), str(r["samples"]), e(r["max_rel_error"]), e(r["max_vertex_error"]), e(r["max_ellipse_error"]), str(r["clipped"])] for r in load["rows"]],
        [
            "max rel. error: |F_mjx - F| / max(|F|, |F - F_bias|) with F = F_bias + Q^-1 A tau_act, over vertex, edge and ellipse commands",
            "vs polygon vertices: distance from each vertex of jaxime.force_polytope to the simulated vertex forces, over the polygon's size",
            "ellipse |level - 1|: commands on the inscribed torque ellipse give forces on the extended IME, (F - c)^T G (F - c) = 1",
        ],
    )
    _table(
        f"Force sensor holding the end point (Section IV; experimental arm of Table IV): constraint force after {SETTLE_STEPS} MJX steps",
        ["actuation", "posture", "readings", "max rel. error", "mean rel. error", "drift [m]", "clipped"],
        [[_name(r["actuation"]), f"{r['posture']} q = ({r['q'][0]:.3f}, {r['q'][1]:.3f})", str(r["readings"]), e(r["max_rel_error"]), e(r["mean_rel_error"]), e(r["max_drift"]), str(r["clipped"])] for r in sensor["rows"]],
        [
            "one reading per direction, evenly in [0, 2 pi): the command maximises the force in that direction (a polygon vertex);",
            "rel. error: |F_sensor - F_vertex| / |F_vertex|; drift: how far the held end point gave way",
        ],
    )
    print(f"largest relative error: load on the end point {e(load['max_rel_error'])}, force sensor {e(sensor['max_rel_error'])}")
    if clipped:
        print(f"note: MuJoCo clipped {clipped} commands to the actuator bounds (they lie outside the bounds)")
    else:
        print("no command was clipped by MuJoCo: every command lies within the actuator bounds")
    print("figures: " + ", ".join(figures))
    return 0
