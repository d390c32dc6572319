"""The README is right: its Python runs, its names exist, its commands are the ones CI and users run."""

import importlib
import pathlib
import re
import shlex

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


def test_the_python_example_runs():
    (block,) = _blocks("python")
    namespace = {}
    exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's own example
    assert namespace["ime"].w_m.shape == (3, 256, 256)
    assert namespace["dw_dq"].shape == (2,)


def test_ci_runs_the_readme_test_command():
    tests = [b.strip() for b in _blocks("bash") if "pytest" in b]
    assert len(tests) == 1
    assert tests[0] in (ROOT / ".ci" / "run").read_text()


def test_the_main_command_writes_where_it_says():
    (main,) = [b.strip() for b in _blocks("bash") if "reproduce" in b]
    assert "jaxime reproduce --out results" in main and "`results/`" in README


def _dotted_names():
    return sorted(set(re.findall(r"`(jaxime(?:\.[A-Za-z_][A-Za-z0-9_]*)+)", README)))


@pytest.mark.parametrize("name", _dotted_names())
def test_every_name_the_readme_gives_exists(name):
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for attr in parts[i:]:
            obj = getattr(obj, attr)
        return
    raise AssertionError(name)


def test_the_readme_names_its_subpackage_functions():
    assert len(_dotted_names()) >= 5


def test_the_command_line_example_runs(capsys, monkeypatch):
    from jaxime.cli import main

    monkeypatch.setenv("JAXIME_CACHE_DIR", "off")  # the test process keeps JAX's cache off
    (line,) = [b.strip() for b in _blocks("bash") if b.strip().startswith("jaxime eval")]
    assert main(shlex.split(line)[1:]) == 0
    assert '"w_m"' in capsys.readouterr().out
