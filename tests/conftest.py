"""Test configuration: float64 everywhere (tests that check float32 pass float32 inputs explicitly).

Strict dtype promotion is on: the library must not rely on implicit promotion
(it passes under it; see the report in the commit that added this).
"""

import gc
import os

import jax
import numpy as np
import pytest

# Commands run in-process (``jaxime.cli.main``, ``reproduce``) would switch JAX's persistent
# compilation cache on for the whole test process; the tests of the cache run in child processes.
os.environ["JAXIME_CACHE_DIR"] = "off"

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
