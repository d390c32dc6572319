"""MuJoCo models on the command line: the ``--model`` options of ``eval``, and ``jaxime heatmap``."""

import contextlib
import dataclasses
import os
import re
import sys
import tempfile
import warnings

from ._args import (
    CommandError,
    apply_umask,
    check_writable_file,
    cli_words,
    int_type,
    parse_floats,
    reject,
    reject_empty,
    show,
)
from ._arm import ANGLE_MAX, add_load_arguments, check_load

MODEL_OPTIONS = ("site", "body", "point", "axes", "frame", "joints")
AXES = ("x", "y", "z", "rx", "ry", "rz")
INDICES = ("w_m", "w_v", "w_r")
POINT_MAX = 1e6  # m


def add_model_arguments(parser, joints=True):
    """The options that choose a MuJoCo model and its end point (``--model``, ``--site`` or ``--body``, ...)."""
    g = parser.add_argument_group(
        "MuJoCo model (instead of a planar arm)",
        "--q then gives the values of the joints that move the point (or those of --joints), in the model's "
        "joint (qpos) order; the other joints stay at the model's reference posture.",
    )
    g.add_argument(
        "--model",
        metavar="PATH",
        help="model file: MJCF (.xml) or MuJoCo binary (.mjb), whatever jaxime.models.load_model reads",
    )
    g.add_argument("--mjcf", metavar="PATH", help="the same as --model")
    where = g.add_mutually_exclusive_group()
    where.add_argument("--site", metavar="NAME", help="end-point site")
    where.add_argument("--body", metavar="NAME", help="end-point body (its origin, or --point)")
    g.add_argument(
        "--point", metavar="X,Y,Z", help="end point's offset in the site's or body's frame [m] (default 0,0,0)"
    )
    g.add_argument(
        "--axes",
        metavar="AXES",
        help="task axes kept: x, y, z (position) and rx, ry, rz (rotation), e.g. xy (default) or xyz",
    )
    g.add_argument(
        "--frame",
        choices=("world", "plane"),
        help="task axes: the world's (default), or 'plane': x, y in the plane normal to the joints' mean hinge "
        "axis, y up",
    )
    if joints:
        g.add_argument(
            "--joints",
            metavar="J1,J2,...",
            help="the joints --q sets (hinge or slide; default: every joint that moves the point); the others stay "
            "at their reference values",
        )


@dataclasses.dataclass(frozen=True)
class ModelSpec:
    """A model and its end point as the options give them, checked before MuJoCo is imported."""

    path: str
    site: str | None
    body: str | None
    point: tuple | None
    axes: str
    frame: str
    joints: tuple | None

    def describe(self):
        out = {"model": os.path.abspath(self.path)}
        out.update({"site": self.site} if self.site is not None else {"body": self.body})
        out["point"] = list(self.point) if self.point is not None else [0.0, 0.0, 0.0]
        out["frame"] = self.frame
        return out


def parse_axes(option, text):
    """``"xyrz"`` -> ``("x", "y", "rz")``, checked: known letters, each once."""
    tokens = re.findall(r"r[xyz]|[xyz]|.", str(text).replace(",", "").replace(" ", "").lower())
    bad = [t for t in tokens if t not in AXES]
    if bad or not tokens:
        raise CommandError(f"{option}: expected letters from x, y, z, rx, ry, rz (e.g. xy or xyz), got {show(text)}")
    if len(set(tokens)) != len(tokens):
        raise CommandError(f"{option}: each axis once, got {show(text)}")
    return tuple(tokens)


def check_model(args, required=False, joints=True):
    """A :class:`ModelSpec` from :func:`add_model_arguments`' options; ``None`` without ``--model``."""
    path = args.model
    if args.mjcf is not None:
        if path is not None:
            raise CommandError("--mjcf: the same as --model; give one of them")
        path = args.mjcf
    if path is None:
        if required:
            raise CommandError("--model: required (a MuJoCo model file, e.g. --model arm.xml --site hand)")
        reject(
            args,
            MODEL_OPTIONS if joints else MODEL_OPTIONS[:-1],
            "applies to a MuJoCo model; give --model PATH, or leave the option out",
        )
        return None
    option = "--mjcf" if args.mjcf is not None else "--model"
    if not os.path.isfile(path):
        raise CommandError(f"{option}: no such file: {show(path, 80)}")
    if not os.access(path, os.R_OK):
        raise CommandError(f"{option}: cannot read {show(path, 80)}")
    if args.site is None and args.body is None:
        raise CommandError("--site, --body: give the end point, a site or a body of the model")
    point = None
    if args.point is not None:
        point = tuple(parse_floats("--point", args.point, 3, low=-POINT_MAX, high=POINT_MAX, what="coordinates [m]"))
    axes = "xy" if args.axes is None else "".join(parse_axes("--axes", args.axes))
    names = None
    if joints and args.joints is not None:
        names = tuple(s for s in args.joints.replace(" ", "").split(","))
        if not all(names):
            raise CommandError(f"--joints: expected joint names separated by commas, got {show(args.joints)}")
    return ModelSpec(path, args.site, args.body, point, axes, args.frame or "world", names)


@contextlib.contextmanager
def native_output():
    """Catches what C code (MuJoCo) prints on file descriptors 1 and 2; yields a list that receives the text."""
    caught = []
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no real descriptors (an embedding host): nothing to catch
        yield caught
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            yield caught
        finally:
            _flush_c_streams()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            tmp.seek(0)
            caught.append(tmp.read().decode(errors="replace"))


@contextlib.contextmanager
def mujoco_warnings():
    """MuJoCo's warnings into a list, instead of the terminal and a ``MUJOCO_LOG.TXT`` in the working folder."""
    import mujoco

    caught = []
    before = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(caught.append)
    try:
        yield caught
    finally:
        mujoco.set_mju_user_warning(before)


def _flush_c_streams():
    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None).fflush(None)


def load_arm(spec):
    """The :class:`~jaxime.models.MujocoArm` of ``spec``; MuJoCo's own notices are kept off the terminal."""
    from ..models import MujocoArm

    point = None if spec.point is None else list(spec.point)
    try:
        with warnings.catch_warnings(record=True) as found, mujoco_warnings() as notices, native_output() as caught:
            warnings.simplefilter("always")
            arm = MujocoArm.from_model(
                spec.path,
                site=spec.site,
                body=spec.body,
                point=point,
                axes=spec.axes,
                frame=spec.frame,
                joints=None if spec.joints is None else list(spec.joints),
            )
    except (ValueError, TypeError) as e:
        notice = " ".join(" ".join(notices + caught).split()).replace("WARNING: ", "")
        raise CommandError(cli_words(e) + (f" (MuJoCo: {show(notice, 200)[1:-1]})" if notice else "")) from None
    for w in found:  # jaxime's own warnings about the model matter; MuJoCo's and MJX's notices do not
        if not issubclass(w.category, DeprecationWarning):
            print(f"jaxime: warning: {cli_words(w.message)}", file=sys.stderr)
    _check_ranges(arm)
    if len(arm.axes) > arm.n_joints:
        raise CommandError(
            f"--axes: {''.join(arm.axes)} keeps {len(arm.axes)} task axes, but {arm.n_joints} joints "
            f"({', '.join(arm.joints)}) move the point; keep at most {arm.n_joints} axes"
        )
    return arm


def _check_ranges(arm):
    """Refuses an actuator whose input range is not finite (``ctrlrange="-1 nan"``): its forces would be NaN."""
    import numpy as np

    for name, lo, hi in zip(arm.actuators, np.asarray(arm.input_lower), np.asarray(arm.input_upper), strict=False):
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise CommandError(
                f"--model: actuator {name!r} has the input range [{lo:g}, {hi:g}]; give it a finite ctrlrange "
                "(or forcerange) in the model"
            )


def written_load(arm):
    """The mass [kg] of the load ``jaxime mjcf --mass`` writes (a body and a site ``load``), or ``None``."""
    import mujoco

    m = arm.model
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "load")
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "load")
    if body < 0 or site < 0 or int(m.site_bodyid[site]) != body:
        return None
    return float(m.body_mass[body])


def check_written_load(arm, load):
    """Refuses a load option on a model that already carries the load on its end point (it would count twice)."""
    mass = written_load(arm)
    if mass is None or load.held or load.mass == 0:
        return
    raise CommandError(
        f"--mass, --inv-mass: the model already carries a {mass:g} kg load on its end point (body 'load', as "
        "jaxime mjcf --mass writes it), so the load would count twice; evaluate it with --held, or with "
        "--space acceleration --mass 0 for the load's accelerations"
    )


def postures(arm, q_text, qd_text):
    """``(q, qd)`` numpy arrays for the model's joints, counted against :attr:`~jaxime.models.MujocoArm.joints`."""
    import numpy as np

    n, names = arm.n_joints, ", ".join(arm.joints)
    q = parse_floats("--q", q_text, low=-ANGLE_MAX, high=ANGLE_MAX, what="joint values [rad or m]")
    if len(q) != n:
        raise CommandError(f"--q: expected {n} values, for the joints {names} (in that order), got {len(q)}")
    qd = None
    if qd_text is not None:
        qd = parse_floats("--qd", qd_text, low=-1e4, high=1e4, what="joint velocities")
        if len(qd) != n:
            raise CommandError(f"--qd: expected {n} values, for the joints {names}, got {len(qd)}")
        qd = np.array(qd)
    return np.array(q), qd


def axis_unit(axes, space="force"):
    """The unit of a task-space vector over ``axes``: N or N m (force), m/s^2 or rad/s^2 (acceleration)."""
    lin, rot = ("N", "N m") if space == "force" else ("m/s^2", "rad/s^2")
    n_rot = sum(a.startswith("r") for a in axes)
    return lin if n_rot == 0 else rot if n_rot == len(axes) else f"{lin} or {rot}"


def index_units(axes, index, space="force"):
    """Units of an index over task ``axes``: ``w_m`` a force (or moment), ``w_v`` its m-th power, ``w_r`` 1."""
    if index == "w_r":
        return "1"
    unit = axis_unit(axes, space)
    if index == "w_v":
        return f"({unit})^{len(axes)}" if " or " in unit else f"{unit}^{len(axes)}"
    return unit


# ---------------------------------------------------------------- jaxime heatmap


def add_arguments_heatmap(parser):
    add_model_arguments(parser, joints=False)
    parser.add_argument(
        "--joints",
        metavar="J1,J2",
        help="the two joints to sweep (horizontal, vertical axis) over their ranges ([-pi, pi] where unlimited); "
        "the other joints that move the point stay at the model's reference posture (required)",
    )
    parser.add_argument("--index", choices=INDICES, default="w_m", help="index to draw (default w_m)")
    parser.add_argument(
        "--grid", type=int_type(2, 401), default=41, metavar="N", help="grid points per joint, 2 to 401 (default 41)"
    )
    parser.add_argument(
        "--space", choices=("force", "acceleration"), default="force", help="force (default) or acceleration space"
    )
    add_load_arguments(parser, acceleration=True)
    parser.add_argument(
        "--weighting", choices=("min-norm", "paper"), default="min-norm", help="normalised torque (default min-norm)"
    )
    parser.add_argument(
        "--redundancy",
        choices=("min-norm", "dynamic"),
        default="min-norm",
        help="reading of a redundant arm (more joints than axes; default min-norm)",
    )
    parser.add_argument("--out", default="heatmap.png", metavar="FILE.png", help="image to write (default heatmap.png)")


def check_heatmap(args):
    reject_empty(args)
    args.spec = check_model(args, required=True, joints=False)
    if args.joints is None:
        raise CommandError("--joints: required: the two joints to sweep, e.g. --joints shoulder,elbow")
    names = [s for s in args.joints.replace(" ", "").split(",")]
    if len(names) != 2 or not all(names):
        raise CommandError(f"--joints: expected two joint names separated by a comma, got {show(args.joints)}")
    if names[0] == names[1]:
        raise CommandError("--joints: expected two different joints")
    args.names = names
    args.load = check_load(args, args.space, has_space=True)
    check_writable_file("--out", args.out, ".png")
    return args


def run_heatmap(args):
    import numpy as np

    arm = load_arm(args.spec)
    for name in args.names:
        if name not in arm.joints:
            raise CommandError(
                f"--joints: {name!r} is not one of the joints that move the point: {', '.join(arm.joints)}"
            )
    check_written_load(arm, args.load)
    grid = index_grid(arm, args.names, args.grid, args.space, args.load, args.weighting, args.redundancy)
    from ..figures import heatmap_figure

    where = f"site {args.spec.site}" if args.spec.site else f"body {args.spec.body}"
    title = f"{os.path.basename(args.spec.path)}: {args.index} at {where} ({args.load.label()})"
    units = index_units(arm.axes, args.index, args.space)
    heatmap_figure(args.out, grid, args.index, title=title, units="" if units == "1" else units)
    apply_umask(args.out)
    values = np.asarray(grid[args.index])
    fin = values[np.isfinite(values)]
    rng = f"{fin.min():.4g} to {fin.max():.4g} {units}" if fin.size else "no finite values"
    print(f"wrote {args.out} ({args.index} from {rng} over {args.grid} x {args.grid} postures)")
    return 0


def index_grid(arm, names, n, space, load, weighting, redundancy):
    """Indices over a grid of two joints (rows: the second, columns: the first), as ``heatmap_figure`` reads them."""
    import numpy as np

    from ..core import extended_ime_acceleration_from_dynamics, extended_ime_from_dynamics

    ranges = np.asarray(arm.joint_ranges, float)
    ix, iy = (arm.joints.index(s) for s in names)
    xs, ys = np.linspace(*ranges[ix], n), np.linspace(*ranges[iy], n)
    q = np.tile(np.asarray(arm.default_q, float), (n, n, 1))
    q[..., ix] = xs[None, :]
    q[..., iy] = ys[:, None]
    dyn, act = arm.evaluate(q.reshape(-1, arm.n_joints))
    if space == "force":
        ime = extended_ime_from_dynamics(dyn, act, load.inv_mass, weighting=weighting, redundancy=redundancy)
    else:
        ime = extended_ime_acceleration_from_dynamics(dyn, act, load.mass, weighting=weighting, redundancy=redundancy)
    grid = {"x": xs, "y": ys, "names": tuple(names), "axes": arm.axes}
    for key in INDICES + ("c_omp",):
        grid[key] = np.asarray(getattr(ime, key)).reshape(n, n)
    return grid
