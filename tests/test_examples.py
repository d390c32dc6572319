"""The examples a user copies run as written: docs/EXAMPLES.md's blocks and the docstrings' ``>>>`` lines.

Each ```python block of docs/EXAMPLES.md runs in a fresh Python process (a fresh namespace and
JAX's defaults, as when pasted into a new session) and carries its own assertion, so exiting with
status 0 is the check. The docstring examples run through :mod:`doctest` with the namespace of the
root ``conftest.py`` (``jaxime``, ``jax``, ``jnp``, ``np``), here under the suite's x64 and strict
promotion: their outputs are shapes and rounded numbers, the same in float32 and float64.
``python -m pytest --doctest-modules jaxime/planar ...`` runs the same examples in float32.
"""

import doctest
import importlib
import importlib.util
import os
import pathlib
import pkgutil
import re
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime

ROOT = pathlib.Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "docs" / "EXAMPLES.md"

# Every module with examples (``python -m jaxime`` is the one module that would start the CLI).
DOCTEST_MODULES = tuple(
    sorted(
        m.name
        for m in pkgutil.walk_packages(jaxime.__path__, "jaxime.")
        if m.name != "jaxime.__main__" and ">>>" in importlib.util.find_spec(m.name).loader.get_source(m.name)
    )
)


def python_blocks(text):
    """The bodies of the ```python fenced blocks of a Markdown text, in order."""
    return re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)


BLOCKS = python_blocks(EXAMPLES.read_text())


def test_examples_md_has_the_four_examples():
    assert len(BLOCKS) == 4
    assert all("assert " in block for block in BLOCKS), "every example checks what it shows"


@pytest.mark.parametrize("index", range(len(BLOCKS)), ids=[f"block{i}" for i in range(len(BLOCKS))])
def test_examples_md_block_runs(index, tmp_path):
    env = {**os.environ, "JAXIME_CACHE_DIR": "off", "MPLBACKEND": "Agg"}
    env.pop("JAX_ENABLE_X64", None)
    run = subprocess.run(
        [sys.executable, "-c", BLOCKS[index]], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600
    )
    assert run.returncode == 0, f"docs/EXAMPLES.md block {index} failed:\n{run.stdout}\n{run.stderr[-4000:]}"


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    tests = doctest.DocTestFinder().find(module, name, globs={"jaxime": jaxime, "jax": jax, "jnp": jnp, "np": np})
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in tests:
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples in {name} failed (see the output above)"
