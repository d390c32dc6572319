"""``jaxime mjcf`` (an arm's MuJoCo model) and ``jaxime verify`` (simulated forces against the theory)."""

import dataclasses
import inspect
import os

from ._args import (
    CommandError,
    check_writable_folder,
    dumps,
    float_type,
    int_type,
    parse_floats,
    parse_rows,
    reject,
    reject_empty,
)
from ._arm import (
    ANGLE_MAX,
    LOAD_RANGE,
    PLANAR_OPTIONS,
    VELOCITY_MAX,
    add_load_arguments,
    add_planar_arguments,
    build_planar,
    check_load,
    check_planar,
    describe_planar,
)

# ---------------------------------------------------------------- jaxime mjcf


def add_arguments_mjcf(parser):
    parser.description = (
        "Print the MuJoCo model (MJCF) of a planar arm and its actuators. The end point is free (nothing on it) "
        "unless --mass writes a point load on it (the paper's Section III) or --held a stiff constraint that "
        "holds it (the force sensor of Section IV)."
    )
    add_planar_arguments(parser)
    g = parser.add_argument_group("end point (default: free)")
    x = g.add_mutually_exclusive_group()
    x.add_argument(
        "--mass",
        "--load-mass",
        dest="mass",
        type=float_type(*LOAD_RANGE, what="a load mass [kg]", zero=True),
        metavar="KG",
        help="write a point load of KG kg on the end point (a body 'load'); --load-mass is the same",
    )
    x.add_argument(
        "--inv-mass",
        type=float_type(*LOAD_RANGE, what="an inverse load mass [1/kg]", zero=True),
        metavar="X",
        help="the same load as X = 1/KG [1/kg]; 0 is --held",
    )
    x.add_argument(
        "--held",
        "--sensor",
        dest="held",
        action="store_true",
        default=None,
        help="write a stiff constraint that holds the end point to the world (a sensor); --sensor is the same",
    )
    g.add_argument(
        "--q", metavar="Q1,Q2,...", help="with --held: the posture at which the end point is held [rad] (default 0)"
    )


def check_mjcf(args):
    reject_empty(args)
    args.planar = check_planar(args)
    if args.mass == 0:
        raise CommandError("--mass: a zero load writes no body; leave the option out for a free end point")
    args.load_mass = args.mass
    if args.inv_mass is not None:
        if args.inv_mass == 0:
            args.held = True
        else:
            args.load_mass = 1.0 / args.inv_mass
    args.sensor = bool(args.held)
    args.posture = None
    if args.q is not None:
        if not args.sensor:
            raise CommandError("--q: the posture at which --held holds the end point; give --held, or leave --q out")
        args.posture = parse_floats(
            "--q", args.q, args.planar.n_links, low=-ANGLE_MAX, high=ANGLE_MAX, what="joint angles [rad]"
        )
    return args


def run_mjcf(args):
    import numpy as np

    from ..sim import mjcf

    arm, actuation = build_planar(args.planar)
    posture = None if args.posture is None else np.asarray(args.posture)
    print(mjcf(arm, actuation, load_mass=args.load_mass, sensor=args.sensor, posture=posture), end="")
    return 0


# ---------------------------------------------------------------- jaxime verify

VERIFY_DESCRIPTION = """\
Check simulated forces (MJX) against the exact polytope and the extended IME.

Without arm options: the paper's cases (and the library's redundant arm), with figures in --out:
set-up 1, a load on the end point; set-up 2, the end point held by a force sensor.

With a planar arm (--lengths or --arm, --actuation or --alignment, --limits, --gravity) and --q:
that arm at those postures, tables only. The load decides the set-up: --held (default) runs
set-up 2 (a sensor holds the end point; the commands are the polytope's support points in
--directions directions), --mass KG runs set-up 1 (a KG kg load rides on the end point, moving at
--qd; the commands are the polytope's vertices, points along its edges and on the torque ellipse,
in the --redundancy reading of a redundant arm, both by default).
"""

CUSTOM = PLANAR_OPTIONS + ("q", "qd", "held", "mass", "inv_mass", "directions", "redundancy")


def add_arguments_verify(parser):
    parser.description = VERIFY_DESCRIPTION
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    parser.add_argument("--quick", action="store_true", help="fewer postures, commands and directions")
    paper = parser.add_argument_group("the paper's cases")
    paper.add_argument("--out", metavar="DIR", help="folder for the figures (default results/verify)")
    add_planar_arguments(parser)
    c = parser.add_argument_group("a planar arm's check")
    c.add_argument(
        "--q", metavar="Q1,Q2,...[;...]", help="postures [rad], one value per joint, postures separated by ';'"
    )
    c.add_argument("--qd", metavar="W1,W2,...", help="with --mass: the joint velocities [rad/s] (default 0)")
    c.add_argument(
        "--directions",
        type=int_type(3, 400),
        metavar="N",
        help="with --held: force directions, 3 to 400 (default 40, the paper's; 12 with --quick)",
    )
    c.add_argument(
        "--redundancy",
        choices=("min-norm", "dynamic"),
        help="with --mass, a redundant arm's reading (default: both); the sensor holds the arm in the min-norm one",
    )
    add_load_arguments(parser)


def check_verify(args):
    reject_empty(args)
    args.custom = any(getattr(args, d, None) is not None for d in CUSTOM)
    if not args.custom:
        args.out = os.path.join("results", "verify") if args.out is None else args.out
        check_writable_folder("--out", args.out)
        return args
    reject(args, ["out"], "the paper's cases write their figures there; a planar arm's check (--q, ...) prints tables")
    args.planar = check_planar(args)
    n = args.planar.n_links
    if n < 2:
        raise CommandError("--lengths: the simulated check needs at least 2 links (a planar end point has 2 axes)")
    if args.q is None:
        raise CommandError("--q: required with a planar arm: the postures to check [rad], e.g. --q 0.765,1.567")
    args.postures = parse_rows("--q", args.q, low=-ANGLE_MAX, high=ANGLE_MAX, what="joint angles [rad]")
    if len(args.postures[0]) != n:
        raise CommandError(f"--q: expected {n} joint angles per posture, got {len(args.postures[0])}")
    args.load = check_load(args)
    if args.load.held:
        reject(args, ["qd"], "the sensor holds the arm at rest; --qd goes with --mass")
        reject(args, ["redundancy"], "goes with --mass; the sensor holds a redundant arm in the min-norm reading")
    else:
        reject(
            args,
            ["directions"],
            "goes with --held (the sensor's set-up); with --mass the commands are the polytope's vertices and edges",
        )
    args.velocity = None
    if args.qd is not None:
        args.velocity = parse_floats(
            "--qd", args.qd, n, low=-VELOCITY_MAX, high=VELOCITY_MAX, what="joint velocities [rad/s]"
        )
    return args


def run_verify(args):
    return _run_custom(args) if args.custom else _run_paper(args)


def _get(result, key):
    """A field of a verification result, whether a dict or a dataclass."""
    return result[key] if isinstance(result, dict) else getattr(result, key)


def _plain(row):
    """A result row as a dict of its fields."""
    if isinstance(row, dict):
        return dict(row)
    return {f.name: getattr(row, f.name) for f in dataclasses.fields(row)}


def _run_custom(args):
    import numpy as np

    from .. import sim

    arm, actuation = build_planar(args.planar)
    arm_out, act_out = describe_planar(args.planar, arm, actuation)
    q = np.asarray(args.postures, float)
    out = {"arm": arm_out, "actuation": act_out, "q": q, "load": args.load.describe()}
    name = args.planar.actuation or "custom"
    if args.load.held:
        r = sim.verify_sensor(args.quick, arm=arm, actuations={name: actuation}, postures=q, directions=args.directions)
        out["setup"] = "sensor"
    else:
        qd = None if args.velocity is None else np.asarray([args.velocity], float)
        kw = {} if args.redundancy is None else {"readings": (args.redundancy,)}
        r = sim.verify_load(
            args.quick, arm=arm, actuations={name: actuation}, q=q, qd=qd, load_mass=np.asarray([args.load.mass]), **kw
        )
        out["setup"] = "load"
        out["qd"] = np.zeros(arm.n_links) if args.velocity is None else args.velocity
    out["rows"] = [_plain(row) for row in _get(r, "rows")]
    out["max_rel_error"] = float(_get(r, "max_rel_error"))
    out["clipped_commands"] = sum(int(row["clipped"]) for row in out["rows"])
    if args.json:
        print(dumps(out))
        return 0
    _print_custom(out, args.load)
    return 0


def _print_custom(out, load):
    e = _sci
    if out["setup"] == "sensor":
        _table(
            f"Sensor holding the end point ({load.label()}): MJX readings against the polytope's vertices",
            ["posture", "readings", "max rel. error", "mean rel. error", "drift [m]", "clipped"],
            [
                [
                    "q = (" + ", ".join(f"{v:.4g}" for v in r["q"]) + ") rad",
                    str(r["readings"]),
                    e(r["max_rel_error"]),
                    e(r["mean_rel_error"]),
                    e(r["max_drift"]),
                    str(r["clipped"]),
                ]
                for r in out["rows"]
            ],
        )
    else:
        _table(
            f"Load on the end point ({load.label()}): F = Mp (xdd - g) from MJX against F_bias + Q^-1 A tau_act",
            ["case", "reading", "samples", "max rel. error", "vs polygon vertices", "ellipse |level - 1|", "clipped"],
            [
                [
                    r["case"],
                    r["reading"],
                    str(r["samples"]),
                    e(r["max_rel_error"]),
                    e(r["max_vertex_error"]),
                    e(r["max_ellipse_error"]),
                    str(r["clipped"]),
                ]
                for r in out["rows"]
            ],
        )
    print(f"largest relative error {e(out['max_rel_error'])}; clipped commands {out['clipped_commands']}")


def _run_paper(args):
    from ..figures import load_forces_figure, sensor_forces_figures
    from ..sim import simulate_sensor_forces, verify_load, verify_sensor

    settle = inspect.signature(simulate_sensor_forces).parameters["steps"].default
    load = verify_load(quick=args.quick)
    sensor = verify_sensor(quick=args.quick)
    figures = [load_forces_figure(load, os.path.join(args.out, "load_fig5.png"))]
    figures += list(sensor_forces_figures(sensor, args.out))
    load_rows, sensor_rows = [_plain(r) for r in _get(load, "rows")], [_plain(r) for r in _get(sensor, "rows")]
    out = {
        "load_max_rel_error": float(_get(load, "max_rel_error")),
        "sensor_max_rel_error": float(_get(sensor, "max_rel_error")),
        "load": load_rows,
        "sensor": sensor_rows,
        "clipped_commands": sum(int(r["clipped"]) for r in load_rows + sensor_rows),
        "settling_steps": settle,
        "figures": [str(f) for f in figures if f],
    }
    if args.json:
        print(dumps(out))
        return 0
    _print_paper(out, settle)
    return 0


def _sci(x):
    return f"{x:.2e}"


def _name(actuation):
    return str(actuation).replace("2/3/2/3/2/3", "2/3, 2/3, 2/3")


def _table(title, header, rows, notes=()):
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]

    def line(cells):
        return "  ".join(
            c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths, strict=False))
        )

    print(title)
    print(line(header))
    print(line(["-" * w for w in widths]))
    for r in rows:
        print(line(r))
    for n in notes:
        print(n)
    print()


def _print_paper(out, settle):
    e = _sci

    def arm(r):
        return f"{r['arm']}, " if "arm" in r else ""

    def reading(r):
        return f" ({r['reading']})" if r.get("reading") not in (None, "square") else ""

    _table(
        "Load on the end point (Section III; loads 0.1 to 10 kg): F = Mp (xdd - g) from MJX forward dynamics",
        ["case", "actuation", "samples", "max rel. error", "vs polygon vertices", "ellipse |level - 1|", "clipped"],
        [
            [
                arm(r) + r["case"],
                _name(r["actuation"]) + reading(r),
                str(r["samples"]),
                e(r["max_rel_error"]),
                e(r["max_vertex_error"]),
                e(r["max_ellipse_error"]),
                str(r["clipped"]),
            ]
            for r in out["load"]
        ],
        [
            (
                "max rel. error: |F_mjx - F| / max(|F|, |F - F_bias|) with F = F_bias + Q^-1 A tau_act, "
                "over vertex, edge and ellipse commands"
            ),
            (
                "vs polygon vertices: distance from each vertex of the exact polytope to the simulated vertex forces, "
                "over the polygon's size"
            ),
            (
                "ellipse |level - 1|: commands on the inscribed torque ellipse give forces on the extended IME, "
                "(F - c)^T G (F - c) = 1"
            ),
        ],
    )
    _table(
        f"Force sensor holding the end point (Section IV): constraint force after {settle} MJX steps",
        ["actuation", "posture", "readings", "max rel. error", "mean rel. error", "drift [m]", "clipped"],
        [
            [
                arm(r) + _name(r["actuation"]),
                f"{r['posture']} q = (" + ", ".join(f"{v:.3f}" for v in r["q"]) + ")",
                str(r["readings"]),
                e(r["max_rel_error"]),
                e(r["mean_rel_error"]),
                e(r["max_drift"]),
                str(r["clipped"]),
            ]
            for r in out["sensor"]
        ],
        [
            (
                "one reading per direction, evenly in [0, 2 pi): the command maximises the force in that direction "
                "(a polygon vertex);"
            ),
            "rel. error: |F_sensor - F_vertex| / |F_vertex|; drift: how far the held end point gave way",
        ],
    )
    print(
        f"largest relative error: load on the end point {e(out['load_max_rel_error'])}, "
        f"force sensor {e(out['sensor_max_rel_error'])}"
    )
    if out["clipped_commands"]:
        print(
            f"note: MuJoCo clipped {out['clipped_commands']} commands to the actuator bounds "
            "(they lie outside the bounds)"
        )
    else:
        print("no command was clipped by MuJoCo: every command lies within the actuator bounds")
    print("figures: " + ", ".join(out["figures"]))
