"""``jaxime eval``: the extended IME, its indices and the exact polytope at one posture."""

import functools
from types import SimpleNamespace

from .._cache import stored_jit
from ._args import CommandError, cli_words, dumps, parse_floats, reject, reject_empty
from ._arm import (
    ANGLE_MAX,
    PLANAR_OPTIONS,
    VELOCITY_MAX,
    add_load_arguments,
    add_planar_arguments,
    build_planar,
    check_load,
    check_planar,
    describe_planar,
    planar_header,
)
from ._models import add_model_arguments, axis_unit, check_model, check_written_load, load_arm, postures

DESCRIPTION = """\
The extended IME (ellipse), its indices and the exact polytope at one posture, of a planar arm
(a preset or --lengths) or of a MuJoCo model (--model).

--json prints one object. Its inputs echo what was computed: arm (or model), actuation (alignment
and bounds), q, qd, load, space, weighting, redundancy. Its results carry the Python field names:
the ExtendedIME's (matrix, shape_matrix, center, bias, c_omp, sigma, w_v, w_m, w_r, holding, empty)
and the Polytope's (inradius, zero_margin, and polytope_vertices, polytope_normals, polytope_offsets,
polytope_empty, polytope_unbounded; only the facets and vertices that exist). The polytope is given for
two or three position axes (--axes xy, xyz): in 3-D its vertices are a list of [x, y, z], unordered.
Numbers are float64; infinities and NaN are written as Python's json writes them: Infinity, -Infinity, NaN.
"""

EXAMPLE = "example: jaxime eval --arm paper-exp --actuation biarticular --limits 0.2,0.2,0.2 --q 0.765,1.567 --json"


def add_arguments(parser):
    parser.description = DESCRIPTION
    parser.epilog = EXAMPLE
    add_planar_arguments(parser)
    p = parser.add_argument_group("posture")
    p.add_argument(
        "--q",
        metavar="Q1,Q2,...",
        help=f"joint angles [rad], relative, |q| <= {ANGLE_MAX:g} (for --model: the values of the model's joints "
        "that move the point, in their order)",
    )
    p.add_argument("--qd", metavar="W1,W2,...", help="joint velocities [rad/s] (default 0)")
    add_load_arguments(parser, acceleration=True)
    m = parser.add_argument_group("measure")
    m.add_argument(
        "--space",
        choices=("force", "acceleration"),
        default="force",
        help="force space [N] (default), or acceleration space [m/s^2] (jaxime.extended_ime_acceleration; "
        "--mass 0: the dynamic-manipulability ellipsoid)",
    )
    m.add_argument(
        "--weighting",
        choices=("min-norm", "paper"),
        default="min-norm",
        help="normalised torque: minimum-norm (A L)^+ (default) or the paper's eq. (12) L^-1 A^+",
    )
    m.add_argument(
        "--redundancy",
        choices=("min-norm", "dynamic"),
        default="min-norm",
        help="reading of a redundant arm (more joints than task axes): the minimum-norm joint acceleration "
        "(default), or the arm's own dynamics; the same for a square arm",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (see above)")
    add_model_arguments(parser)


def check(args):
    """Every option checked, in plain Python, before anything heavy is imported."""
    reject_empty(args)
    args.model_spec = check_model(args)
    if args.model_spec is not None:
        reject(
            args, PLANAR_OPTIONS, "describes a planar arm; with --model the model file gives the arm and its actuators"
        )
        args.planar = None
    else:
        args.planar = check_planar(args)
    if args.q is None:
        raise CommandError("--q: required (joint angles in rad, e.g. --q 0.765,1.567)")
    # A model's joints are counted once it is loaded; the numbers are checked now.
    n = None if args.planar is None else args.planar.n_links
    args.q_values = parse_floats("--q", args.q, n, low=-ANGLE_MAX, high=ANGLE_MAX, what="joint angles [rad]")
    args.qd_values = None
    if args.qd is not None:
        args.qd_values = parse_floats(
            "--qd", args.qd, n, low=-VELOCITY_MAX, high=VELOCITY_MAX, what="joint velocities [rad/s]"
        )
    args.load = check_load(args, args.space, has_space=True)
    return args


def run(args):
    if args.model_spec is not None:
        out = _evaluate_model(args)
    else:
        out = _evaluate_planar(args)
    header = out.pop("header")
    if args.json:
        print(dumps(out))
    else:
        print_table(out, header, args.load.label())
    return 0


def _evaluate_planar(args):
    import numpy as np

    arm, actuation = build_planar(args.planar)
    q = np.asarray(args.q_values, float)
    qd = np.zeros_like(q) if args.qd_values is None else np.asarray(args.qd_values, float)
    arm_out, act_out = describe_planar(args.planar, arm, actuation)
    out = {"arm": arm_out, "actuation": act_out, "header": planar_header(args.planar, arm, actuation)}
    load = args.load.inv_mass if args.space == "force" else args.load.mass
    measures = _planar_measures(args.space, args.weighting, args.redundancy)
    ime, poly = measures.call((args.space, args.weighting, args.redundancy), arm, actuation, q, qd, load)
    return _results(out, args, q, qd, SimpleNamespace(**ime), SimpleNamespace(**poly), ("x", "y"))


POLYTOPE_FIELDS = ("count", "vertices", "normals", "offsets", "inradius", "zero_margin", "empty", "unbounded")


@functools.cache
def _planar_measures(space, weighting, redundancy):
    """The ellipse's and the polytope's fields, as dicts, from one program.

    The arguments are checked already. One program, kept whole once compiled
    (``stored_jit``), instead of the dynamics' dozen small eager ones keeps a
    run from the cache short.
    """
    from .. import planar

    def measures(arm, actuation, q, qd, load):
        kw = {"redundancy": redundancy}
        if space == "force":
            ime = planar.extended_ime(arm, actuation, q, qd, load, weighting=weighting, **kw)
            poly = planar.force_polytope(arm, actuation, q, qd, load, **kw)
        else:
            ime = planar.extended_ime_acceleration(arm, actuation, q, qd, load, weighting=weighting, **kw)
            poly = planar.acceleration_polytope(arm, actuation, q, qd, load, **kw)
        return {n: getattr(ime, n) for n in IME_FIELDS}, {n: getattr(poly, n) for n in POLYTOPE_FIELDS}

    return stored_jit(measures)


def _evaluate_model(args):
    from ..core import (
        acceleration_polytope_from_dynamics,
        extended_ime_acceleration_from_dynamics,
        extended_ime_from_dynamics,
        force_polytope_from_dynamics,
    )

    arm = load_arm(args.model_spec)
    check_written_load(arm, args.load)
    q, qd = postures(arm, args.q, args.qd)
    dyn, act = arm.evaluate(q, qd)
    out = args.model_spec.describe()
    out.update({"joints": list(arm.joints), "axes": list(arm.axes)})
    out["actuation"] = {
        "names": list(arm.actuators),
        "alignment": act.alignment,
        "lower": act.lower,
        "upper": act.upper,
    }
    out["header"] = (
        f"model {out['model']} at {_where(args.model_spec)}, joints {', '.join(arm.joints)}, "
        f"axes {''.join(arm.axes)}, {len(arm.actuators)} actuators"
    )
    kw = {"redundancy": args.redundancy}
    poly, note = None, None
    if args.space == "force":
        ime = extended_ime_from_dynamics(dyn, act, args.load.inv_mass, weighting=args.weighting, **kw)
        polytope, load = force_polytope_from_dynamics, args.load.inv_mass
    else:
        ime = extended_ime_acceleration_from_dynamics(dyn, act, args.load.mass, weighting=args.weighting, **kw)
        polytope, load = acceleration_polytope_from_dynamics, args.load.mass
    if len(arm.axes) in (2, 3) and not any(a.startswith("r") for a in arm.axes):
        try:
            poly = polytope(dyn, act, load, **kw)
        except ValueError as e:  # past the 3-D kernels' limits (many actuators): the ellipse still holds
            note = f"no exact polytope: {cli_words(e)}"
    else:
        note = (
            "the exact polytope is computed for two or three position axes (e.g. --axes xy or xyz); "
            f"not for {''.join(arm.axes)}"
        )
    if poly is not None and len(arm.axes) == 3 and int(poly.count) == 0 and not bool(poly.empty):
        note = "the exact polytope's vertices are not enumerated inside jit for this alignment; its facets are exact"
    out = _results(out, args, q, qd, ime, poly, arm.axes)
    if note is not None:
        out["notes"] = [note]
    return out


def _where(spec):
    return f"site {spec.site}" if spec.site else f"body {spec.body}"


IME_FIELDS = ("matrix", "shape_matrix", "center", "bias", "c_omp", "sigma", "w_v", "w_m", "w_r", "holding", "empty")


def _results(out, args, q, qd, ime, poly, axes):
    """The echoed inputs, then the ellipse's and the polytope's fields under their Python names."""
    import numpy as np

    out["q"] = np.asarray(q, float)
    out["qd"] = np.zeros_like(out["q"]) if qd is None else np.asarray(qd, float)
    out["load"] = args.load.describe()
    out["space"], out["weighting"], out["redundancy"] = args.space, args.weighting, args.redundancy
    out["units"] = axis_unit(axes, args.space)
    for name in IME_FIELDS:
        out[name] = np.asarray(getattr(ime, name))
    if poly is not None:
        count = int(poly.count)
        exists = np.isfinite(np.asarray(poly.offsets)) | np.any(np.asarray(poly.normals) != 0, axis=-1)
        out["polytope_vertices"] = np.asarray(poly.vertices)[:count]
        out["polytope_normals"] = np.asarray(poly.normals)[exists]
        out["polytope_offsets"] = np.asarray(poly.offsets)[exists]
        out["inradius"] = np.asarray(poly.inradius)
        out["zero_margin"] = np.asarray(poly.zero_margin)
        out["polytope_empty"] = np.asarray(poly.empty)
        out["polytope_unbounded"] = np.asarray(poly.unbounded)
    return out


# ---------------------------------------------------------------- the human table


def _fmt(v):
    import numpy as np

    a = np.asarray(v)
    if a.dtype == bool:
        return "yes" if bool(a) else "no"
    if a.ndim == 0:
        return f"{float(a):.6g}"
    return "[" + ", ".join(_fmt(x) for x in a) + "]"


def _rows(out):
    u, m = out["units"], len(out["center"])
    uu = f"({u})" if " " in u else u
    rows = [
        ("c_omp", "compensation factor", out["c_omp"], "1"),
        ("w_v", "volume index (product of semi-axes)", out["w_v"], f"{uu}^{m}"),
        ("w_m", "shortest semi-axis", out["w_m"], u),
        ("w_r", "isotropy (shortest / longest semi-axis)", out["w_r"], "1"),
        ("sigma", "singular values (1 / semi-axes)", out["sigma"], f"1/{uu}"),
        ("center", "ellipse's centre", out["center"], u),
        ("bias", "at zero joint torque", out["bias"], u),
        ("holding", "r^2: capacity spent holding the arm", out["holding"], "1"),
        ("empty", "ellipse empty (r^2 >= 1)", out["empty"], "yes/no"),
    ]
    if "inradius" in out:
        rows += [
            ("inradius", "polytope: guaranteed about the centre", out["inradius"], u),
            ("zero_margin", "polytope: guaranteed from zero", out["zero_margin"], u),
            ("polytope_empty", "polytope empty (no command holds it)", out["polytope_empty"], "yes/no"),
            ("polytope_unbounded", "polytope unbounded (singular, held)", out["polytope_unbounded"], "yes/no"),
        ]
    return rows


def print_table(out, header, load):
    """The results as a table: a header with the inputs, then one row per quantity (its JSON key) with its unit."""
    import numpy as np

    q = ", ".join(f"{v:g}" for v in out["q"])
    qd = ", ".join(f"{v:g}" for v in out["qd"])
    print(f"jaxime eval: {header}")
    print(
        f"  q = ({q}), qd = ({qd}) [rad, rad/s]; {load}; {out['space']} space [{out['units']}]; "
        f"weighting {out['weighting']}, redundancy {out['redundancy']}"
    )
    rows = _rows(out)
    if "polytope_vertices" in out:
        verts = "  ".join(_fmt(v) for v in np.asarray(out["polytope_vertices"]))
        order = "counter-clockwise" if len(out["center"]) == 2 else "unordered"
        rows.append(("polytope_vertices", order, verts, out["units"]))
    keys, width = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
    for key, label, value, unit in rows:
        text = value if isinstance(value, str) else _fmt(value)
        print(f"{key:>{keys}}  {label:<{width}}  {text}  [{unit}]")
    for note in out.get("notes", ()):
        print(f"note: {note}")
