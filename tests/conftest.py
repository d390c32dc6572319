"""Test configuration: float64 everywhere (tests that check float32 pass float32 inputs explicitly).

Strict dtype promotion is on: the library must not rely on implicit promotion
(it passes under it; see the report in the commit that added this).
"""

import gc
import os
import pathlib

import jax
import numpy as np
import pytest

from jaxime._cache import _OFF, enable_compilation_cache

# The suite keeps its compiled programs between runs in its own folder (JAX's persistent cache),
# shared by parallel workers and by the commands the tests start; JAXIME_TEST_CACHE moves it, and
# JAXIME_TEST_CACHE=off runs every compilation cold.
_CACHE = os.environ.get("JAXIME_TEST_CACHE", str(pathlib.Path(__file__).parents[1] / ".pytest_cache" / "xla"))
if _CACHE.strip().lower() in _OFF:
    os.environ["JAXIME_CACHE_DIR"] = "off"
else:
    os.environ["JAXIME_CACHE_DIR"] = _CACHE
    # Python processes the tests start (examples, several-process sweeps) read JAX's own variables.
    os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
    os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
    os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "-1"
enable_compilation_cache()

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_programs():
    """Each test module's compiled programs are dropped when it ends.

    Every XLA CPU executable keeps memory mappings of its code; a whole suite's worth in one
    process reaches Linux's ``vm.max_map_count`` (65530), and XLA then crashes while compiling.
    """
    yield
    jax.clear_caches()
    gc.collect()


@pytest.fixture
def rng(request):
    """A generator seeded from the test's name, so every test has its own fixed inputs."""
    seed = sum(ord(ch) * (i + 1) for i, ch in enumerate(request.node.name)) % (2**32)
    return np.random.default_rng(seed)
