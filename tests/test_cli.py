"""The ``jaxime`` command line, as a user meets it: every subcommand through its real entry point.

Each test calls ``jaxime.cli.main(argv)`` in-process (``capsys`` reads what it
prints), so a wrong argument costs milliseconds; the few that need a fresh
interpreter (what ``--help`` imports, ``reproduce --quick``) run one. Numbers are
compared with the Python library called directly, which the command line must
reproduce to rounding.

What the command line promises:

- every argument is checked before any JAX work, and every failure is one line
  on stderr that names the argument, never a traceback (exit status 2);
- negative numbers are typed as people type them (``--q -0.5,1``);
- an option that does not apply, or an empty value, is an error that says why;
- the defaults are Python's: the preset arms and actuations of
  ``jaxime.planar.simulation_actuations()`` and ``experiment_actuations()``;
- one load scheme everywhere: ``--held`` (default) | ``--mass KG`` | ``--inv-mass X``;
- ``--json`` echoes the inputs and names every result as its Python field, with
  infinity as Python's json writes it (``Infinity``).
"""

import json
import os
import pathlib
import re
import subprocess
import sys

import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxime
from jaxime import planar
from jaxime.cli import _bench as cli_bench
from jaxime.cli import _eval as cli_eval
from jaxime.cli import main
from jaxime.models import MujocoArm

COMMANDS = ("eval", "mjcf", "verify", "optimize", "design", "heatmap", "reproduce", "bench")
WORKLOADS_ALL = ("bandwidth", "ime2", "ime3", "polytope2", "polytope3", "grad", "mjx", "optimize", "sweep")
README_EXAMPLE = [
    "eval",
    "--arm",
    "paper-exp",
    "--actuation",
    "biarticular",
    "--limits",
    "0.2,0.2,0.2",
    "--q",
    "0.765,1.567",
    "--json",
]


@pytest.fixture(autouse=True)
def _no_persistent_cache(monkeypatch):
    """In-process runs leave JAX's configuration alone: the persistent cache stays off in the test process."""
    monkeypatch.setenv("JAXIME_CACHE_DIR", "off")


def cli(capsys, *argv):
    """``(exit status, stdout, stderr)`` of ``jaxime ARGV``."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def cli_json(capsys, *argv):
    """The JSON object that ``jaxime ARGV --json`` prints (it must succeed)."""
    code, out, err = cli(capsys, *argv, "--json")
    assert code == 0, err
    return json.loads(out)


def assert_one_line_error(code, err, name):
    assert code == 2, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert name in err, f"{name!r} not named in: {err}"


def close(a, b, rtol=1e-12, atol=1e-12):
    np.testing.assert_allclose(np.asarray(a, float), np.asarray(b, float), rtol=rtol, atol=atol)


# ------------------------------------------------------------------ models used below

PLANAR = {
    "lengths": [0.9, 0.7],
    "masses": [1.4, 0.8],
    "com": [0.35, 0.3],
    "inertia": [0.09, 0.04],
    "gravity": [0.8, -9.81],
}
#: Two mono-articular motors, a bi-articular one and one with unequal moment arms; asymmetric bounds.
PLANAR_A = [[1.0, 0.0, 1.0, 1.2], [0.0, 1.0, 1.0, -0.8]]
PLANAR_LO, PLANAR_HI = [-1.0, -0.7, -0.5, -0.4], [1.0, 0.9, 0.5, 0.6]

#: Three hinges with different axes that move the site "hand" in 3-D.
SPATIAL = """
<mujoco>
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81"><flag contact="disable"/></option>
  <worldbody>
    <body name="upper">
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <joint name="pitch" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.03" mass="1"/>
      <body name="fore" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="0.6"/>
        <site name="hand" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="yaw" ctrlrange="-2 2"/>
    <motor joint="pitch" ctrlrange="-3 3"/>
    <motor joint="elbow" ctrlrange="-1.5 1.5"/>
  </actuator>
</mujoco>
"""

#: Two hinges, one motor: the elbow is moved by no actuator.
UNACTUATED = """
<mujoco>
  <worldbody>
    <body><joint name="j0" type="hinge" axis="0 0 1"/><geom type="capsule" fromto="0 0 0 1 0 0" size="0.02" mass="1"/>
      <body pos="1 0 0"><joint name="j1" type="hinge" axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 1 0 0" size="0.02" mass="1"/>
        <site name="end" pos="1 0 0"/></body></body>
  </worldbody>
  <actuator><motor joint="j0" ctrlrange="-1 1" ctrllimited="true"/></actuator>
</mujoco>
"""


@pytest.fixture(scope="module")
def planar_model(tmp_path_factory):
    """``(path, arm, actuation)``: a planar arm's MJCF written by ``jaxime.sim.mjcf``, and the arm itself."""
    arm = jaxime.PlanarArm.create(**{k: np.array(v) for k, v in PLANAR.items()})
    act = jaxime.Actuation.create(np.array(PLANAR_A), lower=np.array(PLANAR_LO), upper=np.array(PLANAR_HI))
    path = tmp_path_factory.mktemp("models") / "planar.xml"
    path.write_text(jaxime.sim.mjcf(arm, act))
    return str(path), arm, act


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("more-models")
    files = {"spatial": SPATIAL, "unactuated": UNACTUATED, "bad.mjb": "not a model"}
    for name, text in files.items():
        (folder / (name if "." in name else name + ".xml")).write_text(text)
    return {name.split(".")[0]: str(folder / (name if "." in name else name + ".xml")) for name in files}


# ------------------------------------------------------------------ help and start-up


def test_help_imports_no_jax_and_every_cli_module_is_light():
    """``jaxime --help`` and ``jaxime CMD --help`` answer without importing JAX, MuJoCo or matplotlib."""
    code = (
        "import sys, io, contextlib\n"
        "from jaxime.cli import main\n"
        f"for argv in [['--help']] + [[c, '--help'] for c in {COMMANDS!r}]:\n"
        "    with contextlib.redirect_stdout(io.StringIO()):\n"
        "        assert main(argv) == 0, argv\n"
        "import jaxime.cli._args, jaxime.cli._arm, jaxime.cli._eval, jaxime.cli._models, jaxime.cli._optim\n"
        "import jaxime.cli._sim, jaxime.cli._reproduce, jaxime.cli._bench, jaxime._cache\n"
        "heavy = ('jax', 'jaxlib', 'mujoco', 'matplotlib')\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in heavy or m.startswith('jaxime.core')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_wrong_arguments_fail_before_jax_is_imported():
    """Checking comes first: a wrong option never costs a JAX import, let alone a compilation."""
    code = (
        "import sys, io, contextlib\n"
        "from jaxime.cli import main\n"
        "cases = [['eval', '--q', '1'], ['eval', '--q', '1,1', '--site', 'tip'],\n"
        "         ['optimize', '--seed', '99999999999999999999999'],\n"
        "         ['design', '--scan', '-1'], ['verify', '--out', '/proc/1'], ['bench', '--sizes', 'grid2=1e400'],\n"
        "         ['mjcf', '--mass', '0'],\n"
        "         ['heatmap', '--model', '/nonexistent.xml', '--site', 's', '--joints', 'a,b']]\n"
        "with contextlib.redirect_stderr(io.StringIO()):\n"
        "    codes = [main(c) for c in cases]\n"
        "print(codes, 'jax' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"{[2] * 8} False", out.stdout + out.stderr


def test_help_states_the_defaults(capsys):
    code, out, _ = cli(capsys, "eval", "--help")
    text = " ".join(out.split())
    assert code == 0
    assert "Default: --arm paper-sim --actuation biarticular" in text
    for limits in (
        "conventional 1/1",
        "biarticular 2/3 each",
        "conventional 0.3/0.3",
        "biarticular 0.2/0.2/0.2",
        "big-biarticular 0.15/0.15/0.3",
    ):
        assert limits in text
    assert "Default: --held in force space" in text and "Infinity" in text
    assert "--model PATH" in text and "in the model's joint (qpos) order" in text


def test_no_command_and_version(capsys):
    code, _, err = cli(capsys)
    assert code == 2 and "give a command" in err
    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.strip() == f"jaxime {jaxime.__version__}"


def test_x64_is_switched_on_in_one_place():
    folder = os.path.dirname(jaxime.cli.__file__)
    sources = {f: pathlib.Path(folder, f).read_text() for f in sorted(os.listdir(folder)) if f.endswith(".py")}
    assert [f for f, text in sources.items() if "jax_enable_x64" in text] == ["_main.py"]


# ------------------------------------------------------------------ the fuzz: malformed invocations

#: ``(argv, the argument the error must name)``; ``{model}`` is an existing file, ``{dir}`` a folder,
#: ``{file}`` a plain file. Every one must fail with exit status 2 and one line, before any JAX work.
FUZZ = {
    "eval": [
        (["--q"], "--q"),
        (["--q", "abc"], "--q"),
        (["--q", "1"], "--q"),
        (["--q", "1,2,3"], "--q"),
        (["--q", "nan,1"], "--q"),
        (["--q", "inf,1"], "--q"),
        (["--q", "1e400,1"], "--q"),
        (["--q", "1,,2"], "--q"),
        (["--q", ""], "--q"),
        ([], "--q"),
        (["--q", "0.1,0.2", "--qd", "1"], "--qd"),
        (["--q", "0,1", "--qd", "1e300,0"], "--qd"),
        (["--lengths", "", "--q", "1,1"], "--lengths"),
        (["--lengths", "1e200,1e200", "--q", "1,1"], "--lengths"),
        (["--lengths", "-1,1", "--q", "1,1"], "--lengths"),
        (["--lengths", "0,1", "--q", "1,1"], "--lengths"),
        (["--masses", "1,1", "--q", "1,1"], "--masses"),
        (["--lengths", "1,1", "--masses", "1", "--q", "1,1"], "--masses"),
        (["--lengths", "1,1", "--arm", "paper-exp", "--q", "1,1"], "--lengths"),
        (["--arm", "paper-x", "--q", "1,1"], "--arm"),
        (["--gravity", "0,-9.81,0", "--q", "1,1"], "--gravity"),
        (["--gravity", "0,-1e9", "--q", "1,1"], "--gravity"),
        (["--actuation", "triarticular", "--q", "1,1"], "--actuation"),
        (["--actuation", "big-biarticular", "--q", "1,1"], "--actuation"),
        (["--alignment", "1,0;0,1", "--q", "1,1"], "--limits"),
        (["--alignment", "1,0,1", "--limits", "1,1,1", "--q", "1,1"], "--alignment"),
        (["--alignment", "1,0;0", "--q", "1,1"], "--alignment"),
        (["--alignment", "1,0;0,1", "--actuation", "conventional", "--q", "1,1"], "--alignment"),
        (["--limits", "1,1", "--q", "1,1"], "--limits"),
        (["--limits", "-1,1,1", "--q", "1,1"], "--limits"),
        (["--limits", "1,1,1", "--lower", "-1,-1,-1", "--upper", "1,1,1", "--q", "1,1"], "--limits"),
        (["--lower", "-1,-1,-1", "--q", "1,1"], "--upper"),
        (["--lower", "1,1,1", "--upper", "0,0,0", "--q", "1,1"], "--lower"),
        (["--mass", "0", "--q", "1,1"], "--mass"),
        (["--mass", "-1", "--q", "1,1"], "--mass"),
        (["--mass", "1e-320", "--q", "1,1"], "--mass"),
        (["--mass", "abc", "--q", "1,1"], "--mass"),
        (["--inv-mass", "1e300", "--q", "1,1"], "--inv-mass"),
        (["--mass", "1", "--inv-mass", "1", "--q", "1,1"], "--inv-mass"),
        (["--held", "--space", "acceleration", "--q", "1,1"], "--held"),
        (["--inv-mass", "0", "--space", "acceleration", "--q", "1,1"], "--inv-mass"),
        (["--space", "joint", "--q", "1,1"], "--space"),
        (["--weighting", "x", "--q", "1,1"], "--weighting"),
        (["--redundancy", "pseudo", "--q", "1,1"], "--redundancy"),
        (["--site", "tip", "--q", "1,1"], "--site"),
        (["--axes", "xyz", "--q", "1,1"], "--axes"),
        (["--joints", "j1", "--q", "1,1"], "--joints"),
        (["--point", "1,2,3", "--q", "1,1"], "--point"),
        (["--body", "b", "--q", "1,1"], "--body"),
        (["--frame", "plane", "--q", "1,1"], "--frame"),
        (["--mjcf", "", "--q", "1,1"], "--mjcf"),
        (["--model", "", "--q", "1,1"], "--model"),
        (["--model", "/nonexistent/arm.xml", "--site", "s", "--q", "1"], "--model"),
        (["--model", "{model}", "--mjcf", "{model}", "--q", "1"], "--mjcf"),
        (["--model", "{model}", "--q", "1,1"], "--site"),
        (["--model", "{model}", "--site", "end", "--lengths", "1,1", "--q", "1,1"], "--lengths"),
        (["--model", "{model}", "--site", "end", "--axes", "xw", "--q", "1,1"], "--axes"),
        (["--model", "{model}", "--site", "end", "--axes", "xx", "--q", "1,1"], "--axes"),
        (["--model", "{model}", "--site", "end", "--point", "1,2", "--q", "1,1"], "--point"),
        (["--model", "{model}", "--site", "end", "--q", "1,nan"], "--q"),
        (["--model", "{model}", "--site", "end", "--joints", "a,,b", "--q", "1,1"], "--joints"),
        (["--model", "{model}", "--site", "e", "--body", "b"], "--body"),
        (["--frame", "moon"], "--frame"),
        (["--q", "1,1", "--bogus"], "--bogus"),
        (["--q", "1,1", "--mas", "1"], "--mas"),
    ],
    "mjcf": [
        (["--lengths", ""], "--lengths"),
        (["--lengths", "1e200,1"], "--lengths"),
        (["--lengths", "-1,1"], "--lengths"),
        (["--lengths", "a,b"], "--lengths"),
        (["--masses", "1,1"], "--masses"),
        (["--lengths", "1,1", "--masses", "1,0"], "--masses"),
        (["--lengths", "1,1", "--masses", "1"], "--masses"),
        (["--lengths", "1,1", "--arm", "paper-sim"], "--lengths"),
        (["--arm", "x"], "--arm"),
        (["--gravity", "1"], "--gravity"),
        (["--gravity", "0,nan"], "--gravity"),
        (["--actuation", "x"], "--actuation"),
        (["--actuation", "big-biarticular"], "--actuation"),
        (["--lengths", "1,1,1"], "--actuation"),
        (["--alignment", "1,0;0,1"], "--limits"),
        (["--alignment", "1;0;1", "--limits", "1"], "--alignment"),
        (["--alignment", "1,0;0,1", "--actuation", "biarticular", "--limits", "1,1"], "--alignment"),
        (["--limits", "1,1"], "--limits"),
        (["--limits", "1,1,1e12"], "--limits"),
        (["--lower", "-1,-1,-1"], "--upper"),
        (["--upper", "1,1,1"], "--lower"),
        (["--lower", "0,0,2", "--upper", "1,1,1"], "--lower"),
        (["--mass", "0"], "--mass"),
        (["--load-mass", "0"], "--mass"),
        (["--mass", "-1"], "--mass"),
        (["--mass", "1e-320"], "--mass"),
        (["--mass", "inf"], "--mass"),
        (["--inv-mass", "abc"], "--inv-mass"),
        (["--mass", "1", "--held"], "--held"),
        (["--sensor", "--mass", "1"], "--mass"),
        (["--q", "1,1"], "--q"),
        (["--held", "--q", "1"], "--q"),
        (["--held", "--q", "nan,1"], "--q"),
        (["--held", "--q", ""], "--q"),
        (["--bogus"], "--bogus"),
        (["--json"], "--json"),
    ],
    "verify": [
        (["--out", ""], "--out"),
        (["--out", "/proc/1"], "--out"),
        (["--out", "{file}"], "--out"),
        (["--quick=1", "--q", "1,1"], "--quick"),
        (["--out", "{dir}", "--q", "1,1"], "--out"),
        (["--lengths", "1", "--actuation", "conventional", "--q", "1"], "--lengths"),
        (["--arm", "paper-exp"], "--q"),
        (["--q", "1"], "--q"),
        (["--q", "1,2,3"], "--q"),
        (["--q", "1,2;3"], "--q"),
        (["--q", "a,b"], "--q"),
        (["--q", "1,1;"], "--q"),
        (["--q", "1,1", "--qd", "1,1"], "--qd"),
        (["--q", "1,1", "--mass", "1", "--directions", "5"], "--directions"),
        (["--directions", "2", "--q", "1,1"], "--directions"),
        (["--directions", "abc", "--q", "1,1"], "--directions"),
        (["--q", "1,1", "--mass", "0"], "--mass"),
        (["--q", "1,1", "--mass", "1", "--qd", "1"], "--qd"),
        (["--q", "1,1", "--mass", "1", "--qd", "1e9,0"], "--qd"),
        (["--q", "1,1", "--inv-mass", "-2"], "--inv-mass"),
        (["--q", "1,1", "--held", "--mass", "1"], "--mass"),
        (["--lengths", "", "--q", "1,1"], "--lengths"),
        (["--lengths", "1,1", "--masses", "0,1", "--q", "1,1"], "--masses"),
        (["--gravity", "0,-9.81,0", "--q", "1,1"], "--gravity"),
        (["--actuation", "big-biarticular", "--q", "1,1"], "--actuation"),
        (["--alignment", "1,0;0,1", "--q", "1,1"], "--limits"),
        (["--limits", "1,1", "--q", "1,1"], "--limits"),
        (["--lower", "-1,-1,-1", "--q", "1,1"], "--upper"),
        (["--arm", "paper-exp", "--lengths", "1,1", "--q", "1,1"], "--lengths"),
        (["--q", "1,1", "--space", "acceleration"], "--space"),
        (["--bogus"], "--bogus"),
        (["--json=1"], "--json"),
    ],
    "optimize": [
        (["--lengths", ""], "--lengths"),
        (["--lengths", "1e200,1"], "--lengths"),
        (["--masses", "1,1"], "--masses"),
        (["--arm", "x"], "--arm"),
        (["--gravity", "0"], "--gravity"),
        (["--actuation", "x"], "--actuation"),
        (["--lengths", "1,1,1"], "--actuation"),
        (["--alignment", "1,0;0,1"], "--limits"),
        (["--limits", "1,1"], "--limits"),
        (["--lower", "-1,-1,-1"], "--upper"),
        (["--objective", "polytope-force"], "--objective"),
        (["--objective", "force"], "--direction"),
        (["--direction", "1,0"], "--direction"),
        (["--objective", "force", "--direction", "0,0"], "--direction"),
        (["--objective", "force", "--direction", "1"], "--direction"),
        (["--objective", "polytope_force", "--direction", "a,b"], "--direction"),
        (["--target", "1"], "--target"),
        (["--target", "1e300,0"], "--target"),
        (["--joint-lower", "1"], "--joint-lower"),
        (["--joint-upper", "1,nan"], "--joint-upper"),
        (["--joint-lower", "1,1", "--joint-upper", "0,0"], "--joint-lower"),
        (["--restarts", "0"], "--restarts"),
        (["--restarts", "1e3"], "--restarts"),
        (["--steps", "0"], "--steps"),
        (["--steps", "1e9"], "--steps"),
        (["--seed", "99999999999999999999999"], "--seed"),
        (["--seed", "-1"], "--seed"),
        (["--seed", "x"], "--seed"),
        (["--mass", "0"], "--mass"),
        (["--held", "--mass", "1"], "--mass"),
        (["--inv-mass", "inf"], "--inv-mass"),
        (["--q", "1,1"], "--q"),
        (["--bogus"], "--bogus"),
    ],
    "design": [
        (["--limits", "1,1,1"], "--limits"),
        (["--lower", "-1,-1,-1"], "--lower"),
        (["--upper", "1,1,1"], "--upper"),
        (["--budget", "0"], "--budget"),
        (["--budget", "-1"], "--budget"),
        (["--budget", "inf"], "--budget"),
        (["--budget", "abc"], "--budget"),
        (["--budget", "1e300"], "--budget"),
        (["--region", "1,2,3"], "--region"),
        (["--region", "1,0,0,1"], "--region"),
        (["--region", "a,b,c,d"], "--region"),
        (["--region", ""], "--region"),
        (["--region", "-1e9,1,0,1"], "--region"),
        (["--points", "0"], "--points"),
        (["--points", "1000"], "--points"),
        (["--points", "2.5"], "--points"),
        (["--scan", "-1"], "--scan"),
        (["--scan", "1e3"], "--scan"),
        (["--scan", "1000"], "--scan"),
        (["--steps", "0"], "--steps"),
        (["--objective", "median"], "--objective"),
        (["--index", "w_x"], "--index"),
        (["--elbow", "left"], "--elbow"),
        (["--lengths", "1,1,1", "--actuation", "conventional"], "--lengths"),
        (["--lengths", "1,-1"], "--lengths"),
        (["--masses", "1,1"], "--masses"),
        (["--gravity", "1,2,3"], "--gravity"),
        (["--actuation", "big-biarticular"], "--actuation"),
        (["--alignment", "1,0,1"], "--alignment"),
        (["--mass", "0"], "--mass"),
        (["--inv-mass", "-1"], "--inv-mass"),
        (["--bogus"], "--bogus"),
    ],
    "heatmap": [
        ([], "--model"),
        (["--mjcf", ""], "--mjcf"),
        (["--model", "/nonexistent.xml", "--site", "s", "--joints", "a,b"], "--model"),
        (["--model", "{model}", "--mjcf", "{model}"], "--mjcf"),
        (["--model", "{model}", "--joints", "a,b"], "--site"),
        (["--model", "{model}", "--site", "end"], "--joints"),
        (["--model", "{model}", "--site", "end", "--joints", "a"], "--joints"),
        (["--model", "{model}", "--site", "end", "--joints", "a,a"], "--joints"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b,c"], "--joints"),
        (["--model", "{model}", "--site", "end", "--joints", ""], "--joints"),
        (["--model", "{model}", "--site", "end", "--joints", ",b"], "--joints"),
        (["--grid", "1"], "--grid"),
        (["--grid", "1000"], "--grid"),
        (["--grid", "x"], "--grid"),
        (["--index", "inradius"], "--index"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--out", "x.jpg"], "--out"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--out", "/proc/1/x.png"], "--out"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--out", "/nonexistent/dir/x.png"], "--out"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--out", ""], "--out"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--mass", "0"], "--mass"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--held", "--space", "acceleration"], "--held"),
        (
            ["--model", "{model}", "--site", "end", "--joints", "a,b", "--inv-mass", "0", "--space", "acceleration"],
            "--inv-mass",
        ),
        (["--mass", "-2"], "--mass"),
        (["--space", "x"], "--space"),
        (["--weighting", "x"], "--weighting"),
        (["--redundancy", "x"], "--redundancy"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--point", "1,2"], "--point"),
        (["--model", "{model}", "--site", "end", "--joints", "a,b", "--axes", "xq"], "--axes"),
        (["--frame", "x"], "--frame"),
        (["--site", "a", "--body", "b"], "--body"),
        (["--q", "1,1"], "--q"),
        (["--bogus"], "--bogus"),
    ],
    "reproduce": [
        (["--out", ""], "--out"),
        (["--out", " "], "--out"),
        (["--out", "/proc/1"], "--out"),
        (["--out", "/proc/1/sub"], "--out"),
        (["--out", "{file}"], "--out"),
        (["--out", "{file}/sub"], "--out"),
        (["--out", "/dev/null"], "--out"),
        (["--out", "/dev/null/x"], "--out"),
        (["--out"], "--out"),
        (["--out="], "--out"),
        (["--quick=1"], "--quick"),
        (["--quick", "--out", "/proc/1"], "--out"),
        (["--jobs", "0"], "--jobs"),
        (["--jobs", "two"], "--jobs"),
        (["--jobs", "1.5"], "--jobs"),
        (["--jobs"], "--jobs"),
        (["--bogus"], "--bogus"),
        (["--mass", "1"], "--mass"),
        (["--q", "1,1"], "--q"),
        (["--json"], "--json"),
        (["--seed", "1"], "--seed"),
        (["--arm", "paper-sim"], "--arm"),
        (["--lengths", "1,1"], "--lengths"),
        (["--model", "x.xml"], "--model"),
        (["--site", "end"], "--site"),
        (["--device", "gpu"], "--device"),
        (["--sizes", "grid2=1"], "--sizes"),
        (["--grid", "5"], "--grid"),
        (["--index", "w_m"], "--index"),
        (["--steps", "1"], "--steps"),
        (["--points", "1"], "--points"),
        (["--held"], "--held"),
        (["--inv-mass", "1"], "--inv-mass"),
        (["--space", "force"], "--space"),
        (["--qu"], "--qu"),
        (["--out", "{dir}", "extra"], "extra"),
    ],
    "bench": [
        (["--device", "tpu"], "--device"),
        (["--dtype", "float16"], "--dtype"),
        (["--sizes", "grid2=abc"], "--sizes"),
        (["--sizes", "grid2=-5"], "--sizes"),
        (["--sizes", "grid2=1e400"], "--sizes"),
        (["--sizes", "sweep=nan"], "--sizes"),
        (["--sizes", "chunk=0"], "--sizes"),
        (["--sizes", "bogus=1"], "--sizes"),
        (["--sizes", "grid2"], "--sizes"),
        (["--sizes", "grid2=1.5"], "--sizes"),
        (["--sizes", ",,"], "--sizes"),
        (["--sizes", "grid2=1e20"], "--sizes"),
        (["--sizes", "copy=0"], "--sizes"),
        (["--sizes", "mjx=-1"], "--sizes"),
        (["--sizes", "targets=inf"], "--sizes"),
        (["--sizes", "grid2=2,grid3=x"], "--sizes"),
        (["--sizes"], "--sizes"),
        (["--only", "bogus"], "--only"),
        (["--only", ","], "--only"),
        (["--only", "ime2,foo"], "--only"),
        (["--repeat", "0"], "--repeat"),
        (["--repeat", "abc"], "--repeat"),
        (["--repeat", "100000"], "--repeat"),
        (["--repeat", "-3"], "--repeat"),
        (["--json", ""], "--json"),
        (["--json", "/proc/1/x.json"], "--json"),
        (["--json", "/nonexistent/x.json"], "--json"),
        (["--json", "{dir}"], "--json"),
        (["--quick=1"], "--quick"),
        (["--bogus"], "--bogus"),
        (["--device"], "--device"),
        (["--mass", "1"], "--mass"),
    ],
}


def test_the_fuzz_has_at_least_30_cases_per_subcommand():
    assert set(FUZZ) == set(COMMANDS)
    assert all(len(cases) >= 30 for cases in FUZZ.values()), {k: len(v) for k, v in FUZZ.items()}


@pytest.mark.parametrize("command", COMMANDS)
def test_malformed_invocations_fail_cleanly_and_name_the_argument(command, planar_model, tmp_path, capsys):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    subs = {"{model}": planar_model[0], "{dir}": str(tmp_path), "{file}": str(plain)}
    for argv, name in FUZZ[command]:
        argv = [command] + [subs.get(a, a.replace("{file}", str(plain))) for a in argv]
        code, out, err = cli(capsys, *argv)
        assert code == 2, f"{argv}: exit {code}\n{err}{out[:300]}"
        assert "Traceback" not in err and err.count("\n") == 1, f"{argv}:\n{err}"
        assert name in err, f"{argv}: {name!r} not named in: {err}"


# ------------------------------------------------------------------ issue 14: a command line that never lies or crashes


def test_negative_numbers_are_values(capsys):
    """``--q -0.5,1.0`` and ``--gravity 0,-9.81``, as typed (argparse alone reads them as options)."""
    spaced = cli_json(capsys, "eval", "--q", "-0.5,1.0", "--gravity", "0,-9.81", "--qd", "-1,-2", "--mass", "0.5")
    joined = cli_json(capsys, "eval", "--q=-0.5,1.0", "--gravity=0,-9.81", "--qd=-1,-2", "--mass", "0.5")
    assert spaced == joined and spaced["q"] == [-0.5, 1.0] and spaced["arm"]["gravity"] == [0.0, -9.81]
    code, _, err = cli(capsys, "design", "--region", "-0.5,0.5,0.7,1.2", "--budget", "-1")
    assert_one_line_error(code, err, "--budget")  # --region's negative value was read, --budget's checked


def test_outputs_are_checked_before_the_work(capsys, planar_model):
    for argv, name in (
        (["verify", "--quick", "--out", "/proc/1"], "--out"),
        (["reproduce", "--out", "/proc/1"], "--out"),
        (
            [
                "heatmap",
                "--model",
                planar_model[0],
                "--site",
                "end",
                "--joints",
                "joint1,joint2",
                "--out",
                "/proc/1/map.png",
            ],
            "--out",
        ),
        (["bench", "--quick", "--json", "/proc/1/bench.json"], "--json"),
    ):
        code, _, err = cli(capsys, *argv)
        assert_one_line_error(code, err, name)
        assert "cannot write" in err


def test_bench_without_a_gpu_is_a_clean_error(capsys):
    import jax

    if any(d.platform == "gpu" for d in jax.devices()):
        pytest.skip("this machine has a GPU")
    code, _, err = cli(capsys, "bench", "--device", "gpu", "--quick", "--only", "ime2")
    assert_one_line_error(code, err, "--device gpu")
    assert "use --device cpu" in err
    assert jax.config.jax_platforms != "cuda"  # left as it was


def test_bench_fails_when_a_workload_fails(capsys, tmp_path, monkeypatch):
    """The benchmark script reports a failed workload in its JSON; ``jaxime bench`` then exits 1 and names it."""
    import jax

    script = tmp_path / "benchmark.py"
    script.write_text(
        "import json\n"
        "DEFAULT_SIZES = {'cpu': {'grid2': 4}, 'gpu': {'grid2': 4}, 'quick': {'grid2': 2}}\n"
        "WORKLOADS = ('ime2', 'sweep')\n"
        "def add_arguments(p):\n"
        "    p.add_argument('--device', choices=('cpu', 'gpu'), default='cpu')\n"
        "    p.add_argument('--dtype', default='float32')\n"
        "    p.add_argument('--quick', action='store_true')\n"
        "    p.add_argument('--sizes', default='')\n"
        "    p.add_argument('--only', default='')\n"
        "    p.add_argument('--repeat', type=int, default=1)\n"
        "    p.add_argument('--json')\n"
        "def run(args):\n"
        "    rows = [dict(workload='ime2', impl='x', rate=1.0),\n"
        "            dict(workload='sweep', impl='failed', error='MemoryError: too big', rate=None)]\n"
        "    json.dump(dict(rows=rows), open(args.json, 'w'))\n"
        "    return 0\n"
    )
    monkeypatch.setattr(cli_bench, "SCRIPT", script)
    device = "gpu" if jax.default_backend() == "gpu" else "cpu"  # in-process: the platform JAX already runs on
    code, _, err = cli(capsys, "bench", "--quick", "--device", device)
    assert code == 1 and err.count("\n") == 1 and "sweep (MemoryError: too big)" in err
    monkeypatch.setattr(cli_bench, "SCRIPT", tmp_path / "missing.py")
    code, _, err = cli(capsys, "bench", "--quick", "--device", device)
    assert code == 2 and "missing from this installation" in err


def test_bench_runs_the_benchmark_script(capsys, tmp_path):
    import jax

    if jax.devices()[0].platform != "cpu":
        pytest.skip("in-process, JAX already runs on another platform")
    before = jax.config.jax_platforms
    try:
        code, _, err = cli(
            capsys, "bench", "--quick", "--only", "bandwidth", "--repeat", "1", "--json", tmp_path / "b.json"
        )
    finally:
        jax.config.update("jax_platforms", before)
    assert code == 0, err
    rows = json.loads((tmp_path / "b.json").read_text())["rows"]
    assert {r["workload"] for r in rows} == {"bandwidth"} and all(r["rate"] > 0 for r in rows)


@pytest.mark.parametrize("only", ["ime2,polytope2", pytest.param(",".join(WORKLOADS_ALL), marks=pytest.mark.slow)])
def test_bench_workloads_run_against_the_current_api(capsys, tmp_path, only):
    """Every row of the named workloads is measured (a renamed library function fails the run)."""
    import jax

    if jax.devices()[0].platform != "cpu":
        pytest.skip("in-process, JAX already runs on another platform")
    before = jax.config.jax_platforms
    try:
        code, _, err = cli(capsys, "bench", "--quick", "--only", only, "--repeat", "1", "--json", tmp_path / "b.json")
    finally:
        jax.config.update("jax_platforms", before)
    assert code == 0, err
    rows = json.loads((tmp_path / "b.json").read_text())["rows"]
    assert {r["group"] for r in rows} == set(only.split(","))
    assert all(r["rate"] is not None and r["rate"] > 0 for r in rows), [r for r in rows if not r["rate"]]
    # Compiled rows carry the compile time, the first call and XLA's count of the work: the floors.
    compiled = [r for r in rows if "xla_flops" in r]
    assert compiled and all(r["first_run_s"] > 0 and r["xla_flops"] > 0 and r["xla_bytes"] > 0 for r in compiled)


def test_ctrl_c_and_unexpected_failures_are_one_line(capsys, monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_eval, "run", interrupted)
    code, _, err = cli(capsys, "eval", "--q", "1,1")
    assert code == 130 and err == "jaxime eval: interrupted\n"

    def broken(args):
        raise RuntimeError("XLA ran out of\nmemory")

    monkeypatch.setattr(cli_eval, "run", broken)
    code, _, err = cli(capsys, "eval", "--q", "1,1")
    assert (
        code == 1
        and err == "jaxime eval: error: RuntimeError: XLA ran out of memory (set JAXIME_DEBUG=1 to see where)\n"
    )


def test_options_that_do_not_apply_are_errors_that_say_why(capsys):
    for argv, name, why in (
        (["eval", "--q", "1,1", "--site", "tip"], "--site", "applies to a MuJoCo model"),
        (["eval", "--q", "1,1", "--axes", "xyz"], "--axes", "applies to a MuJoCo model"),
        (["eval", "--q", "1,1", "--joints", "j1"], "--joints", "applies to a MuJoCo model"),
        (["eval", "--q", "1,1", "--point", "1,2,3"], "--point", "applies to a MuJoCo model"),
        (["eval", "--q", "1,1", "--mjcf", ""], "--mjcf", "empty value (an unset shell variable?)"),
        (["eval", "--q", "1,1", "--lengths", ""], "--lengths", "empty value"),
        (["eval", "--q", "1,1", "--limits", ""], "--limits", "empty value"),
        (["eval", "--q", "1,1", "--alignment", ""], "--alignment", "empty value"),
        (["mjcf", "--q", "1,1"], "--q", "give --held"),
        (["verify", "--out", "x", "--q", "1,1"], "--out", "the paper's cases write their figures there"),
        (["verify", "--q", "1,1", "--redundancy", "dynamic"], "--redundancy", "goes with --mass"),
        (["design", "--limits", "1,1,1"], "--limits", "design chooses the limits"),
    ):
        code, _, err = cli(capsys, *argv)
        assert_one_line_error(code, err, name)
        assert why in err, err


def test_errors_stay_short_and_name_the_range(capsys):
    long_q = ",".join(["0.5"] * 20000)
    code, _, err = cli(capsys, "eval", "--q", long_q)
    assert_one_line_error(code, err, "--q")
    assert len(err) < 300
    code, _, err = cli(capsys, "eval", "--lengths", "1e200,1e200", "--q", "1,1")
    assert_one_line_error(code, err, "--lengths")
    assert "1e-06 to 1e+06" in err and "inertia" not in err
    code, _, err = cli(capsys, "eval", "--q", "1,1", "--mass", "1e-320")
    assert_one_line_error(code, err, "--mass")
    assert "1e-09 to 1e+09" in err and "inv_mass" not in err


def test_library_errors_come_in_the_command_lines_words(capsys, model_files):
    code, _, err = cli(capsys, "eval", "--model", model_files["unactuated"], "--site", "end", "--q", "0.3,0.5")
    assert_one_line_error(code, err, "--joints")
    assert "joints=" not in err and "hold it with --joints" in err


def test_a_model_with_a_nan_bound_is_refused(planar_model, tmp_path, capsys):
    path = tmp_path / "nan.xml"
    path.write_text(
        re.sub(r'ctrlrange="[^"]*"', 'ctrlrange="-1 nan"', pathlib.Path(planar_model[0]).read_text(), count=1)
    )
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "end", "--q", "0.4,1.1")
    assert_one_line_error(code, err, "--model")
    assert "finite ctrlrange" in err


def test_mujoco_noise_stays_off_the_terminal(capfd, model_files, tmp_path, monkeypatch):
    """MuJoCo's notice about a broken .mjb becomes part of the one-line error; nothing else is printed or written."""
    monkeypatch.chdir(tmp_path)
    assert main(["eval", "--model", model_files["bad"], "--site", "end", "--q", "0.4,1.1"]) == 2
    out, err = capfd.readouterr()
    assert out == "" and err.count("\n") == 1 and "--model: MuJoCo could not load" in err
    assert "(MuJoCo: Model file has an incomplete header)" in err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def _assert_consistent(out):
    """``matrix``, ``sigma`` and the indices tell one story: eigenvalues of ``matrix`` are ``sigma^2``."""
    g, s = np.asarray(out["matrix"], float), np.asarray(out["sigma"], float)
    assert not np.any(np.isnan(g)) and not np.any(np.isnan(s))
    if np.all(np.isfinite(g)):
        close(np.linalg.eigvalsh(g)[::-1], s**2, rtol=1e-6, atol=1e-6 * s.max() ** 2)  # norm-wise: the inputs span 1e12
    else:  # a collapsed ellipse: an infinite entry beside an infinite singular value, never a zero matrix
        assert np.isinf(s).any() and not np.all(g == 0)
    w_m = 0.0 if np.isinf(s[0]) else (np.inf if s[0] == 0 else 1 / s[0])
    close(out["w_m"], w_m, rtol=1e-9)


@pytest.mark.parametrize(
    "argv",
    [
        ["--q", "0.3,1.0"],
        ["--q", "0.3,0"],  # held at a singular posture: unbounded along one axis
        ["--q", "0.3,0", "--mass", "0.5"],  # a load at a singular posture: collapsed
        ["--q", "0.3,1.0", "--inv-mass", "1e9"],  # the largest inverse mass the command line takes
        ["--q", "0.3,1e-4", "--mass", "1e9"],
        ["--q", "0.3,1.0", "--limits", "1e9,1e-9,1"],
        ["--lengths", "1e-6,1e6", "--q", "0.3,1.0", "--mass", "1e-9"],
        ["--q", "0.3,1.0", "--qd", "1e4,-1e4", "--mass", "1"],
    ],
)
def test_eval_never_contradicts_itself(argv, capsys):
    _assert_consistent(cli_json(capsys, "eval", *argv))


# ------------------------------------------------------------------ issue 15: one meaning per name


def _preset(sets, upper):
    """The preset of ``sets`` whose upper bounds are ``upper`` (the names are the library's to choose)."""
    hits = [
        a for a in sets.values() if np.shape(a.upper) == np.shape(upper) and np.allclose(np.asarray(a.upper), upper)
    ]
    assert len(hits) == 1
    return hits[0]


@pytest.mark.parametrize(
    "arm_name, actuation, upper",
    [
        ("paper-exp", None, [0.2, 0.2, 0.2]),
        ("paper-exp", "biarticular", [0.2, 0.2, 0.2]),
        ("paper-exp", "conventional", [0.3, 0.3]),
        ("paper-exp", "big-biarticular", [0.15, 0.15, 0.3]),
        ("paper-sim", None, [2 / 3] * 3),
        ("paper-sim", "conventional", [1.0, 1.0]),
        (None, None, [2 / 3] * 3),
    ],
)
def test_presets_are_named_by_arm_and_match_python(arm_name, actuation, upper, capsys):
    argv = (
        ["eval", "--q", "0.765,1.567"]
        + (["--arm", arm_name] if arm_name else [])
        + (["--actuation", actuation] if actuation else [])
    )
    out = cli_json(capsys, *argv)
    close(out["actuation"]["upper"], upper)
    arm = planar.PlanarArm.paper_experiment() if arm_name == "paper-exp" else planar.PlanarArm.paper_simulation()
    sets = planar.experiment_actuations() if arm_name == "paper-exp" else planar.simulation_actuations()
    ref = jaxime.extended_ime(arm, _preset(sets, upper), jnp.array([0.765, 1.567]))
    close(out["w_m"], ref.w_m)
    assert out["arm"]["preset"] == (arm_name or "paper-sim") and out["actuation"]["preset"] == (
        actuation or "biarticular"
    )


def test_the_big_biarticular_set_belongs_to_the_experimental_arm(capsys):
    code, _, err = cli(capsys, "eval", "--arm", "paper-sim", "--actuation", "big-biarticular", "--q", "1,1")
    assert_one_line_error(code, err, "--actuation big-biarticular")
    assert "--arm paper-exp" in err


def test_readme_example_gives_the_papers_number(capsys):
    """``jaxime eval --arm paper-exp --actuation biarticular --limits 0.2,0.2,0.2 --q 0.765,1.567 --json``."""
    out = cli_json(capsys, *README_EXAMPLE[:-1])
    assert abs(out["w_m"] - 1.6055) < 5e-5 and out["load"] == {"held": True, "inv_mass": 0.0}
    ref = jaxime.extended_ime(
        planar.PlanarArm.paper_experiment(), jaxime.Actuation.biarticular((0.2, 0.2, 0.2)), jnp.array([0.765, 1.567])
    )
    close(out["w_m"], ref.w_m)


def test_json_keys_are_the_python_field_names(capsys):
    out = cli_json(capsys, "eval", "--q", "0.4,1.1", "--mass", "0.5")
    for field in jaxime.ExtendedIME.__dataclass_fields__:
        assert field in out, field
    for field in (
        "inradius",
        "zero_margin",
        "polytope_vertices",
        "polytope_normals",
        "polytope_offsets",
        "polytope_empty",
        "polytope_unbounded",
    ):
        assert field in out, field
    assert "polytope_inradius" not in out and "shape" not in out
    code, _, err = cli(capsys, "optimize", "--objective", "polytope-force", "--direction", "1,0")
    assert_one_line_error(code, err, "--objective")
    assert "polytope_force" in err


def test_one_load_scheme(capsys):
    """``--held`` (the default) is ``inv_mass = 0``; ``--mass 0.5`` and ``--inv-mass 2`` are the same load."""
    arm, act = planar.PlanarArm.paper_simulation(gravity=(0.0, -9.81)), jaxime.Actuation.biarticular()
    q = jnp.array([0.4, 1.1])
    base = ["eval", "--q", "0.4,1.1", "--gravity", "0,-9.81"]
    default, held, zero = (cli_json(capsys, *base, *x) for x in ([], ["--held"], ["--inv-mass", "0"]))
    assert default == held == zero and held["load"] == {"held": True, "inv_mass": 0.0}
    close(held["w_m"], jaxime.extended_ime(arm, act, q, inv_mass=0.0).w_m)
    by_mass, by_inv = cli_json(capsys, *base, "--mass", "0.5"), cli_json(capsys, *base, "--inv-mass", "2")
    assert by_mass["load"] == {"held": False, "mass": 0.5, "inv_mass": 2.0}
    for field in ("w_m", "center", "matrix", "inradius"):
        close(by_mass[field], by_inv[field])
    close(by_mass["w_m"], jaxime.extended_ime(arm, act, q, inv_mass=2.0).w_m)
    code, _, err = cli(capsys, *base, "--mass", "0")
    assert_one_line_error(code, err, "--mass")
    assert "--space acceleration --mass 0" in err


def test_acceleration_space_gives_the_dynamic_manipulability_ellipsoid(capsys):
    arm, act = planar.PlanarArm.paper_simulation(gravity=(0.0, -9.81)), jaxime.Actuation.biarticular()
    q, qd = jnp.array([0.4, 1.1]), jnp.array([0.5, -1.0])
    base = ["eval", "--q", "0.4,1.1", "--qd", "0.5,-1", "--gravity", "0,-9.81", "--space", "acceleration"]
    dme = cli_json(capsys, *base)
    assert dme == cli_json(capsys, *base, "--mass", "0")
    assert dme["load"] == {"held": False, "mass": 0.0, "inv_mass": np.inf} and dme["units"] == "m/s^2"
    ime = jaxime.extended_ime_acceleration(arm, act, q, qd, mass=0.0)
    poly = jaxime.acceleration_polytope(arm, act, q, qd, mass=0.0)
    for field in ("w_m", "w_v", "center", "matrix", "sigma"):
        close(dme[field], getattr(ime, field))
    close(dme["inradius"], poly.inradius)
    close(dme["polytope_vertices"], np.asarray(poly.vertices)[: int(poly.count)])
    loaded = cli_json(capsys, *base, "--mass", "2")
    close(loaded["w_m"], jaxime.extended_ime_acceleration(arm, act, q, qd, mass=2.0).w_m)


def test_eval_json_echoes_its_inputs(capsys):
    out = cli_json(
        capsys,
        "eval",
        "--lengths",
        "0.5,0.4",
        "--masses",
        "2,1",
        "--gravity",
        "0,-9.81",
        "--alignment",
        "1,0,1;0,1,1",
        "--lower",
        "-1,-0.5,-0.2",
        "--upper",
        "1,0.8,0.3",
        "--q",
        "0.3,0.9",
        "--qd",
        "0.1,-0.2",
        "--mass",
        "0.25",
        "--weighting",
        "paper",
        "--redundancy",
        "dynamic",
    )
    assert out["arm"]["preset"] is None and out["arm"]["lengths"] == [0.5, 0.4] and out["arm"]["masses"] == [2.0, 1.0]
    close(out["arm"]["inertia"], [2 * 0.25 / 12, 1 * 0.16 / 12])
    assert out["arm"]["gravity"] == [0.0, -9.81]
    assert out["actuation"] == {
        "preset": None,
        "names": None,
        "alignment": [[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]],
        "lower": [-1.0, -0.5, -0.2],
        "upper": [1.0, 0.8, 0.3],
    }
    assert out["q"] == [0.3, 0.9] and out["qd"] == [0.1, -0.2]
    assert out["load"] == {"held": False, "mass": 0.25, "inv_mass": 4.0}
    assert (out["space"], out["weighting"], out["redundancy"], out["units"]) == ("force", "paper", "dynamic", "N")


def test_infinity_is_written_one_way(capsys):
    """Held at a singular posture, ``w_v`` is infinite: JSON's ``Infinity``, never the string ``"inf"``."""
    code, text, _ = cli(capsys, "eval", "--q", "0.3,0", "--json")
    assert code == 0 and '"w_v": Infinity' in text and '"inf"' not in text
    out = json.loads(text)
    assert out["w_v"] == np.inf and out["polytope_unbounded"] is True


def test_the_table_has_a_header_and_units_on_every_row(capsys):
    code, text, _ = cli(capsys, "eval", "--arm", "paper-exp", "--q", "0.765,1.567", "--mass", "2")
    lines = text.splitlines()
    assert code == 0
    assert (
        lines[0].startswith("jaxime eval: arm paper-exp (lengths 0.165, 0.185 m")
        and "actuation biarticular" in lines[0]
    )
    assert (
        "q = (0.765, 1.567)" in lines[1]
        and "load 2 kg (inv_mass = 0.5 1/kg)" in lines[1]
        and "force space [N]" in lines[1]
    )
    rows = lines[2:]
    assert len(rows) >= 12 and all(re.search(r"\[[^\]]+\]$", r) for r in rows), rows
    assert re.search(r"^ +w_v .* \[N\^2\]$", text, re.MULTILINE) and re.search(r"^ +w_m .* \[N\]$", text, re.MULTILINE)


def test_mjcf_writes_the_load_and_eval_refuses_to_count_it_twice(capsys, tmp_path):
    code, xml, _ = cli(capsys, "mjcf", "--mass", "0.5")
    assert code == 0 and mujoco.MjModel.from_xml_string(xml).body("load").mass[0] == 0.5
    code, same, _ = cli(capsys, "mjcf", "--load-mass", "0.5")
    assert same == xml
    assert cli(capsys, "mjcf", "--inv-mass", "2")[1] == xml
    path = tmp_path / "loaded.xml"
    path.write_text(xml)
    for load in (["--mass", "0.5"], ["--inv-mass", "2"], ["--space", "acceleration", "--mass", "0.5"]):
        code, _, err = cli(capsys, "eval", "--model", path, "--site", "end", "--q", "0.4,1.1", *load)
        assert_one_line_error(code, err, "--mass")
        assert "already carries a 0.5 kg load" in err and "count twice" in err


def test_mjcf_prints_a_model_mujoco_compiles(capsys):
    code, xml, _ = cli(
        capsys, "mjcf", "--arm", "paper-exp", "--actuation", "big-biarticular", "--held", "--q", "0.765,1.567"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    assert code == 0 and model.neq == 1 and model.nu == 3
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], [0.15, 0.15, 0.3])
    assert (
        cli(capsys, "mjcf", "--arm", "paper-exp", "--limits", "0.15,0.15,0.3", "--sensor", "--q", "0.765,1.567")[1]
        == xml
    )
    code, free, _ = cli(capsys, "mjcf", "--lengths", "1,0.8,0.5", "--actuation", "conventional", "--gravity", "0,-9.81")
    model = mujoco.MjModel.from_xml_string(free)
    assert code == 0 and model.nu == 3 and model.neq == 0 and model.nbody == 4
    np.testing.assert_allclose(model.opt.gravity, [0, -9.81, 0])


# ------------------------------------------------------------------ issue 11: redundant arms


def test_redundant_arm_both_readings_with_holding_and_empty(capsys):
    arm = planar.PlanarArm.create(np.array([0.5, 0.4, 0.3]), gravity=np.array([0.0, -9.81]))
    act = planar.animal_actuation(0.8)
    a = ";".join(",".join(f"{v:g}" for v in row) for row in np.asarray(act.alignment))
    q = jnp.array([0.4, 0.9, -0.6])
    base = [
        "eval",
        "--lengths",
        "0.5,0.4,0.3",
        "--gravity",
        "0,-9.81",
        "--alignment",
        a,
        "--limits",
        ",".join(["0.8"] * 6),
        "--q",
        "0.4,0.9,-0.6",
    ]
    for reading in ("min-norm", "dynamic"):
        out = cli_json(capsys, *base, "--redundancy", reading)
        ime = jaxime.extended_ime(arm, act, q, redundancy=reading)
        for field in ("w_m", "w_v", "w_r", "center", "bias", "holding"):
            close(out[field], getattr(ime, field))
        assert out["empty"] == bool(ime.empty) and out["redundancy"] == reading
    poly = jaxime.force_polytope(arm, act, q)  # the polytope's reading follows --redundancy too (min-norm here)
    assert out["polytope_empty"] is False and cli_json(capsys, *base)["polytope_empty"] == bool(poly.empty)
    close(cli_json(capsys, *base)["inradius"], poly.inradius)
    assert cli_json(capsys, *base)["holding"] > 0  # the min-norm reading spends capacity on holding the arm up
    _, text, _ = cli(capsys, *base)
    assert re.search(r"^ +holding .*\[1\]$", text, re.MULTILINE) and re.search(
        r"^ +polytope_empty .*\[yes/no\]$", text, re.MULTILINE
    )


# ------------------------------------------------------------------ issue 13: any model


def test_eval_model_json_matches_the_library_in_float64(planar_model, capfd):
    """The model path in float64, and quiet: MJX's and MuJoCo's notices stay off stderr."""
    path, arm, act = planar_model
    q, qd = jnp.array([0.4, -1.1]), jnp.array([0.3, 0.7])
    argv = [
        "eval",
        "--model",
        path,
        "--site",
        "end",
        "--q",
        "0.4,-1.1",
        "--qd",
        "0.3,0.7",
        "--inv-mass",
        "0.5",
        "--json",
    ]
    assert main(argv) == 0
    text, err = capfd.readouterr()
    assert err == ""
    out = json.loads(text)
    assert out["joints"] == ["joint1", "joint2"] and out["axes"] == ["x", "y"] and out["site"] == "end"
    close(out["actuation"]["alignment"], PLANAR_A)
    ref = jaxime.extended_ime(arm, act, q, qd, inv_mass=0.5)
    for field in ("c_omp", "w_v", "w_m", "w_r", "sigma", "center", "bias", "matrix"):
        close(out[field], getattr(ref, field), rtol=1e-9, atol=1e-12)
    poly = jaxime.force_polytope(arm, act, q, qd, inv_mass=0.5)
    close(out["polytope_vertices"], np.asarray(poly.vertices)[: int(poly.count)], rtol=1e-9)
    close(out["inradius"], poly.inradius, rtol=1e-9)
    assert np.asarray(out["polytope_normals"]).shape == (8, 2) and len(out["polytope_offsets"]) == 8
    # --mjcf is the same option: it loads the model (whose joints then count --q)
    assert main(["eval", "--mjcf", path, "--site", "end", "--q", "0.4"]) == 2
    assert "--q: expected 2 values, for the joints joint1, joint2" in capfd.readouterr().err


def _check_spatial_json(out, arm, q, inv_mass=0.0):
    """The 3-axis JSON of ``jaxime eval``: the ellipse and the exact 3-D polytope in float64, as the library's."""
    dyn, act = arm.evaluate(jnp.asarray(q))
    ime = jaxime.extended_ime_from_dynamics(dyn, act, inv_mass)
    poly = jaxime.force_polytope_from_dynamics(dyn, act, inv_mass)
    for field in ("w_v", "w_m", "w_r", "c_omp", "matrix", "center"):
        close(out[field], getattr(ime, field), rtol=1e-9)
    assert np.asarray(out["matrix"]).shape == (3, 3) and np.asarray(out["matrix"]).dtype == np.float64
    count = int(poly.count)
    verts = np.asarray(out["polytope_vertices"])
    assert verts.shape == (count, 3) and count >= 4 and verts.dtype == np.float64
    close(verts, np.asarray(poly.vertices)[:count], rtol=1e-9, atol=1e-9)
    normals, offsets = np.asarray(out["polytope_normals"]), np.asarray(out["polytope_offsets"])
    assert normals.shape[1:] == (3,) and len(offsets) == len(normals) > 0
    close(np.linalg.norm(normals, axis=1), 1.0)
    scale = 1 + np.max(np.abs(verts))
    assert np.all(verts @ normals.T <= offsets + 1e-9 * scale)  # every vertex inside every facet
    close(out["inradius"], poly.inradius, rtol=1e-9)
    assert "notes" not in out


def test_eval_model_in_three_axes_gives_the_ellipse_and_the_exact_polytope(model_files, capsys):
    path = model_files["spatial"]
    q = [0.3, -0.4, 1.2]
    out = cli_json(capsys, "eval", "--model", path, "--site", "hand", "--axes", "xyz", "--q", "0.3,-0.4,1.2")
    _check_spatial_json(out, MujocoArm.from_mjcf(path, site="hand", axes="xyz"), q)
    # The same end point named by its body ("fore", with the site's offset) gives the same sets.
    by_body = cli_json(
        capsys, "eval", "--model", path, "--body", "fore", "--point", "0.4,0,0", "--axes", "xyz", "--q", "0.3,-0.4,1.2"
    )
    close(by_body["polytope_vertices"], out["polytope_vertices"], rtol=1e-9, atol=1e-9)
    # Infinity as Python's json writes it: w_v with the elbow straight (a singular posture, held).
    argv = ["eval", "--model", path, "--site", "hand", "--axes", "xyz", "--q", "0.3,-0.4,0", "--json"]
    code, text, err = cli(capsys, *argv)
    assert code == 0, err
    assert '"w_v": Infinity' in text and json.loads(text)["polytope_unbounded"] is True
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "hand", "--axes", "xyzrx", "--q", "0.3,-0.4,1.2")
    assert_one_line_error(code, err, "--axes")
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "hand", "--axes", "xyz", "--q", "0.3,-0.4")
    assert_one_line_error(code, err, "--q")
    assert "yaw, pitch, elbow" in err
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "palm", "--axes", "xyz", "--q", "0.3,-0.4,1.2")
    assert_one_line_error(code, err, "palm")
    assert "hand" in err  # the names that exist
    code, _, err = cli(capsys, "eval", "--model", path, "--body", "hand", "--axes", "xyz", "--q", "0.3,-0.4,1.2")
    assert_one_line_error(code, err, "'hand'")
    assert "upper" in err and "fore" in err


def test_eval_urdf_panda_gives_the_exact_3d_polytope(capsys):
    try:
        path = jaxime.models.example_robot("panda")
    except ImportError as e:
        pytest.skip(str(e))
    q = [0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.7]
    argv = ["eval", "--model", path, "--site", "panda_hand_tcp", "--axes", "xyz", "--q", ",".join(map(str, q))]
    out = cli_json(capsys, *argv)
    _check_spatial_json(out, MujocoArm.from_model(str(path), site="panda_hand_tcp", axes="xyz"), q)
    code, _, err = cli(capsys, *argv[:-1], "0.1,0.2")
    assert_one_line_error(code, err, "--q")
    assert "expected 7 values" in err


def test_eval_model_errors_are_one_line(planar_model, capsys):
    path = planar_model[0]
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "end", "--q", "0.4", "--json")
    assert err == "jaxime eval: error: --q: expected 2 values, for the joints joint1, joint2 (in that order), got 1\n"
    code, _, err = cli(capsys, "eval", "--model", path, "--site", "tip", "--q", "0.4,1")
    assert (
        code == 2
        and err.startswith("jaxime eval: error: site 'tip' not found; the model's sites are: end")
        and err.count("\n") == 1
    )
    code, _, err = cli(
        capsys, "heatmap", "--model", path, "--site", "end", "--joints", "joint1,jx", "--out", "/tmp/never.png"
    )
    assert code == 2 and "--joints: 'jx' is not one of the joints that move the point: joint1, joint2" in err


def test_heatmap_writes_an_image_under_the_users_umask(planar_model, tmp_path, capsys):
    out = tmp_path / "map.png"
    old = os.umask(0o027)
    try:
        code, text, err = cli(
            capsys,
            "heatmap",
            "--model",
            planar_model[0],
            "--site",
            "end",
            "--joints",
            "joint1,joint2",
            "--grid",
            "6",
            "--index",
            "w_r",
            "--mass",
            "0.5",
            "--redundancy",
            "dynamic",
            "--out",
            out,
        )
    finally:
        os.umask(old)
    assert code == 0, err
    assert out.stat().st_size > 1000 and (out.stat().st_mode & 0o777) == 0o640
    assert text.startswith(f"wrote {out} (w_r from ") and "over 6 x 6 postures" in text


# ------------------------------------------------------------------ the other subcommands, end to end


def test_optimize_reports_the_optimum_and_flags_an_unreachable_target(capsys):
    out = cli_json(capsys, "optimize", "--objective", "w_m", "--inv-mass", "2", "--restarts", "3", "--steps", "60")
    arm, act = planar.PlanarArm.paper_simulation(), jaxime.Actuation.biarticular()
    ref = jaxime.optim.optimize_posture(arm, act, "w_m", inv_mass=2.0, restarts=3, steps=60)
    close(out["objective"], ref.objective)
    close(out["q"], ref.q)
    assert out["objective_name"] == "w_m" and out["units"] == "N" and out["load"]["inv_mass"] == 2.0
    code, text, _ = cli(
        capsys,
        "optimize",
        "--objective",
        "inradius",
        "--mass",
        "0.5",
        "--target",
        "3,0",
        "--restarts",
        "3",
        "--steps",
        "60",
    )
    assert code == 0 and "reachable  no" in text and "out of reach" in text and "(2, 0) m" in text


def test_design_matches_the_library(capsys):
    region = (-0.5, 0.5, 0.7, 1.2)
    out = cli_json(capsys, "design", "--mass", "0.5", "--points", "3", "--steps", "60", "--region", "-0.5,0.5,0.7,1.2")
    arm = planar.PlanarArm.paper_simulation()
    ref = jaxime.optim.design_actuation(
        arm, [[1, 0, 1], [0, 1, 1]], 2.0, points=jaxime.optim.region_points(region, 3), inv_mass=2.0, steps=60
    )
    close(out["limits"], ref.limits, rtol=1e-10)
    assert abs(sum(out["limits"]) - 2.0) < 1e-9 and out["objective"] >= out["equal_split"]
    assert out["region"] == list(region) and out["load"] == {"held": False, "mass": 0.5, "inv_mass": 2.0}


@pytest.mark.slow
def test_verify_a_custom_arm_with_a_sensor_and_with_a_load(capsys):
    """The load picks the set-up: held (default), the sensor's; a mass, the load's, here on a moving vertical arm."""
    base = ["verify", "--quick", "--arm", "paper-exp", "--actuation", "conventional", "--q", "0.765,1.567"]
    out = cli_json(capsys, *base, "--directions", "6")
    assert out["setup"] == "sensor" and out["max_rel_error"] <= 1e-2 and out["clipped_commands"] == 0
    assert out["actuation"]["upper"] == [0.3, 0.3] and out["rows"][0]["readings"] == 6
    load = ["--lengths", "0.8,0.6", "--gravity", "0,-9.81", "--q", "0.5,1.2", "--qd", "1,-1", "--mass", "0.5"]
    out = cli_json(capsys, "verify", "--quick", *load)
    assert out["setup"] == "load" and out["load"] == {"held": False, "mass": 0.5, "inv_mass": 2.0}
    assert out["max_rel_error"] <= 1e-6 and all(r["max_ellipse_error"] <= 1e-6 for r in out["rows"])


@pytest.mark.slow
def test_verify_quick_writes_figures_and_json(tmp_path, capsys):
    out = cli_json(capsys, "verify", "--quick", "--out", tmp_path)
    assert out["load_max_rel_error"] <= 1e-6
    assert out["sensor_max_rel_error"] <= 1e-2
    assert out["clipped_commands"] == 0
    assert sorted(p.name for p in tmp_path.glob("*.png")) == [
        "load_fig5.png",
        "sensor_3_link_vertical.png",
        "sensor_fig12.png",
        "sensor_fig13.png",
        "sensor_fig14.png",
    ]


@pytest.mark.slow
def test_reproduce_quick_through_the_installed_entry_point(tmp_path):
    env = dict(os.environ, JAXIME_CACHE_DIR=str(tmp_path / "cache"))
    run = subprocess.run(
        [sys.executable, "-m", "jaxime", "reproduce", "--quick", "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    assert "Traceback" not in run.stderr and (tmp_path / "out" / "summary.md").is_file()


# ------------------------------------------------------------------ the compilation cache


def test_compilation_cache_folder_and_switch(monkeypatch, tmp_path):
    from jaxime._cache import cache_dir

    monkeypatch.delenv("JAXIME_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == str(tmp_path / "xdg" / "jaxime" / "jax")
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_dir() == str(tmp_path / "home" / ".cache" / "jaxime" / "jax")
    monkeypatch.setenv("JAXIME_CACHE_DIR", str(tmp_path / "mine"))
    assert cache_dir() == str(tmp_path / "mine")
    for off in ("off", "", "OFF"):
        monkeypatch.setenv("JAXIME_CACHE_DIR", off)
        assert cache_dir() is None and jaxime.enable_compilation_cache() is None
    assert cache_dir(tmp_path / "given") == str(tmp_path / "given")


def test_enable_compilation_cache_caches_every_program(tmp_path):
    # In a child process: once JAX's persistent cache is on in a process it stays on.
    code = (
        "import sys, jax, jaxime\n"
        "folder = jaxime.enable_compilation_cache(sys.argv[1])\n"
        "names = ('jax_compilation_cache_dir', 'jax_persistent_cache_min_compile_time_secs',"
        " 'jax_persistent_cache_min_entry_size_bytes')\n"
        "print(folder, *[getattr(jax.config, n) for n in names])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path / "c")], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == [str(tmp_path / "c"), str(tmp_path / "c"), "0.0", "-1"]
    assert (tmp_path / "c").is_dir()
