"""``jaxime eval``: the extended IME, its indices and the force polytope at one posture."""

import json

import numpy as np

from ._args import CommandError, add_arm_arguments, arm_from_args, ime_json, jsonable, load_from_args, parse_floats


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
        from ._models import add_mjcf_arguments
    except ImportError:
        return
    add_mjcf_arguments(parser)


def evaluate(arm, actuation, q, qd, inv_mass, weighting="min-norm"):
    """The JSON-ready numbers of ``jaxime eval`` at one posture (float64)."""
    import jaxime

    ime = jaxime.extended_ime(arm, actuation, q, qd, inv_mass, weighting=weighting)
    out = ime_json(ime)
    poly = jaxime.force_polytope(arm, actuation, q, qd, inv_mass)
    count = int(poly.count)
    out["polytope_vertices"] = jsonable(np.asarray(poly.vertices)[:count])
    out["polytope_inradius"] = jsonable(poly.inradius)
    return out


def run(args):
    import jax

    jax.config.update("jax_enable_x64", True)
    if getattr(args, "mjcf", None):
        from ._models import eval_mjcf_from_args

        out = eval_mjcf_from_args(args)
    else:
        arm, actuation = arm_from_args(args)
        if args.q is None:
            raise CommandError("--q: required (joint angles in rad, e.g. --q 0.765,1.567)")
        n = arm.n_links
        q = np.array(parse_floats("--q", args.q, n))
        qd = np.array(parse_floats("--qd", args.qd, n)) if args.qd else None
        out = {"q": q.tolist()}
        out.update(evaluate(arm, actuation, q, qd, load_from_args(args), args.weighting))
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
