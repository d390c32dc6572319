"""Doctest configuration: every ``>>>`` example in the package sees ``jaxime``, ``jax``, ``jnp`` and ``np``.

The examples run under JAX's defaults (float32); ``tests/conftest.py`` switches x64 on for the test
suite only, so an example shows no dtype-dependent digits (outputs are shapes or rounded numbers).
"""

import os
import pathlib

import pytest

# Examples never switch JAX's persistent compilation cache on for the test process.
os.environ.setdefault("JAXIME_CACHE_DIR", "off")

# ``python -m jaxime`` runs the command line on import: doctest collection must not import it,
# whether pytest walks the package or is handed the file (which bypasses ``collect_ignore``).
_MAIN = pathlib.Path(__file__).parent / "jaxime" / "__main__.py"


@pytest.hookimpl(wrapper=True)
def pytest_collect_file(file_path, parent):
    collectors = yield
    return [] if file_path == _MAIN else collectors


@pytest.fixture(autouse=True, scope="session")
def _doctest_names(doctest_namespace):
    import jax
    import jax.numpy as jnp
    import numpy as np

    import jaxime

    doctest_namespace.update(jaxime=jaxime, jax=jax, jnp=jnp, np=np)
