"""``jaxime heatmap`` and the MuJoCo options of ``jaxime eval``: indices of a model written in MJCF."""

import os

import numpy as np

from ._args import CommandError, ime_json, jsonable, load_from_args, parse_floats

INDICES = ("w_m", "w_v", "w_r")
_INDEX_LABELS = {
    "w_m": "w_m: shortest semi-axis",
    "w_v": "w_v: product of semi-axes",
    "w_r": "w_r: isotropy",
}


def add_mjcf_arguments(parser):
    """The options that choose a MuJoCo model and its end point (``--mjcf``, ``--site`` or ``--body``, ...)."""
    g = parser.add_argument_group(
        "MuJoCo model (instead of a planar arm)",
        "--q then gives the values of the model's joints that move the point, in the model's joint (qpos) order; "
        "the other joints stay at the model's reference posture.",
    )
    g.add_argument("--mjcf", metavar="PATH", help="MuJoCo model file (MJCF XML)")
    _add_point_arguments(g)
    g.add_argument(
        "--joints",
        metavar="J1,J2,...",
        help="the joints --q sets (hinge or slide, default: every joint that moves the point); the others stay at their reference values",
    )


def _add_point_arguments(g):
    where = g.add_mutually_exclusive_group()
    where.add_argument("--site", metavar="NAME", help="end-point site")
    where.add_argument("--body", metavar="NAME", help="end-point body (its origin, or --point)")
    g.add_argument(
        "--point", metavar="X,Y,Z", help="end point's offset in the site's or body's frame [m] (default 0,0,0)"
    )
    g.add_argument(
        "--axes",
        default="xy",
        help="task axes kept: x, y, z (position) and rx, ry, rz (rotation), e.g. xy (default) or xyz",
    )
    g.add_argument(
        "--frame",
        choices=("world", "plane"),
        default="world",
        help="task axes: the world's (default), or 'plane': x, y in the plane normal to the joints' mean hinge axis, y up",
    )


def arm_from_args(args, joints=None):
    """A :class:`~jaxime.MujocoArm` from the options of :func:`add_mjcf_arguments`."""
    from ..models import MujocoArm

    if not (args.site or args.body):
        raise CommandError("--site, --body: give the end point, a site or a body of the model")
    point = np.array(parse_floats("--point", args.point, 3)) if args.point else None
    return MujocoArm.from_mjcf(
        args.mjcf, site=args.site, body=args.body, point=point, axes=args.axes, frame=args.frame, joints=joints
    )


def _postures(arm, args):
    n = arm.n_joints
    joints = ", ".join(arm.joints)
    if args.q is None:
        raise CommandError(f"--q: required: {n} values for the joints {joints}")
    q = parse_floats("--q", args.q)
    if len(q) != n:
        raise CommandError(f"--q: expected {n} values, for the joints {joints} (in that order), got {len(q)}")
    qd = None
    if getattr(args, "qd", None):
        qd = parse_floats("--qd", args.qd)
        if len(qd) != n:
            raise CommandError(f"--qd: expected {n} values, for the joints {joints}, got {len(qd)}")
        qd = np.array(qd)
    return np.array(q), qd


def eval_mjcf_from_args(args):
    """The JSON-ready numbers of ``jaxime eval --mjcf`` at one posture.

    Reads ``args.mjcf, site, body, point, axes, frame, joints`` (from
    :func:`add_mjcf_arguments`) and ``args.q, qd, mass, inv_mass, weighting``
    (from ``jaxime eval``'s own options).

    Returns:
      A dict with ``model, joints, actuators, axes, q, c_omp, matrix, center,
      bias, sigma, w_v, w_m, w_r`` and, for a planar task space (two axes),
      ``polytope_vertices`` and ``polytope_inradius``.
    """
    for option in ("lengths", "masses", "gravity", "alignment", "limits", "lower", "upper"):
        if getattr(args, option, None):
            raise CommandError(
                f"--{option}: describes a planar arm; with --mjcf the model file gives the arm and its actuators"
            )
    joints = args.joints if getattr(args, "joints", None) else None
    arm = arm_from_args(args, joints=joints)
    q, qd = _postures(arm, args)
    inv_mass = load_from_args(args)
    dyn, act = arm.evaluate(q, qd)
    from ..core import extended_ime_from_dynamics

    ime = extended_ime_from_dynamics(dyn, act, inv_mass, weighting=getattr(args, "weighting", "min-norm"))
    out = {
        "model": os.path.abspath(args.mjcf),
        "joints": list(arm.joints),
        "actuators": list(arm.actuators),
        "axes": list(arm.axes),
        "q": q.tolist(),
    }
    out.update(ime_json(ime))
    if len(arm.axes) == 2:
        from ..core import force_polytope_from_dynamics

        poly = force_polytope_from_dynamics(dyn, act, inv_mass)
        out["polytope_vertices"] = jsonable(np.asarray(poly.vertices)[: int(poly.count)])
        out["polytope_inradius"] = jsonable(poly.inradius)
    return out


def add_arguments_heatmap(parser):
    parser.add_argument("--mjcf", metavar="PATH", required=True, help="MuJoCo model file (MJCF XML)")
    _add_point_arguments(parser)
    parser.add_argument(
        "--joints",
        metavar="J1,J2",
        required=True,
        help="the two joints to sweep (horizontal, vertical axis) over their ranges ([-pi, pi] where unlimited); "
        "the other joints that move the point stay at the model's reference posture",
    )
    parser.add_argument("--index", choices=INDICES, default="w_m", help="index to draw (default w_m)")
    parser.add_argument("--grid", type=int, default=41, metavar="N", help="grid points per joint (default 41)")
    parser.add_argument(
        "--inv-mass",
        type=float,
        default=0.0,
        metavar="X",
        help="inverse load mass [1/kg] (default 0: an immovable load)",
    )
    parser.add_argument(
        "--weighting", choices=("min-norm", "paper"), default="min-norm", help="normalised torque (default min-norm)"
    )
    parser.add_argument("--out", default="heatmap.png", metavar="FILE.png", help="image to write (default heatmap.png)")


def index_units(axes, index):
    """Units of an index for task ``axes``: N for forces, N m for moments."""
    if index == "w_r":
        return ""
    rot = sum(a.startswith("r") for a in axes)
    unit = "N" if rot == 0 else ("N m" if rot == len(axes) else "N or N m")
    if index == "w_v":
        return f"{unit}^{len(axes)}" if rot in (0, len(axes)) else "mixed units"
    return unit


def run_heatmap(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    names = [s for s in args.joints.replace(" ", "").split(",") if s]
    if len(names) != 2:
        raise CommandError(f"--joints: expected two joint names separated by a comma, got {args.joints!r}")
    if args.grid < 2 or args.grid > 401:
        raise CommandError(f"--grid: expected 2 to 401 points per joint, got {args.grid}")
    if not (args.inv_mass >= 0 and np.isfinite(args.inv_mass)):
        raise CommandError(f"--inv-mass: expected a finite value >= 0 [1/kg], got {args.inv_mass}")
    if not args.out.lower().endswith(".png"):
        raise CommandError(f"--out: expected a .png file name, got {args.out!r}")
    arm = arm_from_args(args)
    for name in names:
        if name not in arm.joints:
            raise CommandError(
                f"--joints: {name!r} is not one of the joints that move the point: {', '.join(arm.joints)}"
            )
    if names[0] == names[1]:
        raise CommandError("--joints: expected two different joints")
    from ..figures import heatmap_figure, index_grid

    grid = index_grid(arm, names, args.grid, inv_mass=args.inv_mass, weighting=args.weighting)
    load = "immovable load" if args.inv_mass == 0 else f"load {1 / args.inv_mass:.3g} kg"
    title = f"{os.path.basename(args.mjcf)}: {args.index} at {'site ' + args.site if args.site else 'body ' + args.body} ({load})"
    heatmap_figure(args.out, grid, args.index, title=title, units=index_units(arm.axes, args.index))
    values = np.asarray(grid[args.index])
    fin = values[np.isfinite(values)]
    rng = f"{fin.min():.4g} to {fin.max():.4g}" if fin.size else "no finite values"
    print(f"wrote {args.out} ({args.index} from {rng} over {args.grid} x {args.grid} postures)")
    return 0
