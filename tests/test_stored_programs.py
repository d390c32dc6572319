"""Traced programs kept on disk (``stored_jit``): what a fresh process reads instead of tracing.

With the compilation cache on, jaxime's larger programs are exported once and read back by later
processes. What must hold: the program read back gives the plain ``jax.jit``'s results, for new
values of the same shapes, without tracing; static arguments name the program whether given by
position or by keyword; anything under a trace, or with the cache off, is the plain ``jax.jit``;
a file that cannot be read is replaced; another shape, static value or key is another program; a
file of an older source is removed when the new one is written.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxime
from jaxime import _cache, planar
from jaxime.planar._measures import _measure


@pytest.fixture
def folder(monkeypatch, tmp_path):
    """A fresh program folder, and nothing this process read or exported before."""
    path = tmp_path / "programs"
    monkeypatch.setattr(_cache, "program_folder", lambda: str(path))
    monkeypatch.setattr(_cache, "_LOADED", {})
    return path


@pytest.fixture
def exports(monkeypatch):
    """Every trace for export, counted (a stored program read back is never traced)."""
    calls = []
    real = jax.export.export

    def export(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(jax.export, "export", export)
    return calls


def _inputs(rng):
    """The experimental arm and a bi-articular actuation at a random posture, velocity and load."""
    arm = planar.PlanarArm.paper_experiment()
    act = jaxime.Actuation.create([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]], rng.uniform(0.1, 0.5, 3))
    return arm, act, rng.uniform(-2.5, 2.5, 2), rng.uniform(-1.0, 1.0, 2), float(rng.uniform(0.0, 3.0))


def _assert_same(got, want):
    assert jax.tree.structure(got) == jax.tree.structure(want)
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(np.asarray(g), np.asarray(w), rtol=1e-13, atol=1e-15)


def test_a_program_read_back_gives_the_plain_results_without_tracing(folder, exports, monkeypatch):
    rng = np.random.default_rng(3)
    options = (("redundancy", "min-norm"), ("weighting", "min-norm"))
    _measure(*_inputs(rng), "ime", options)
    (stored,) = folder.iterdir()
    assert len(exports) == 1
    for _ in range(3):  # a fresh process each time: nothing in memory, the file read back
        monkeypatch.setattr(_cache, "_LOADED", {})
        args = _inputs(rng)
        _assert_same(_measure(*args, "ime", options), _measure._jitted(*args, "ime", options))
    assert len(exports) == 1 and list(folder.iterdir()) == [stored]


def test_static_arguments_name_the_program_by_position_or_keyword(folder, exports):
    rng = np.random.default_rng(4)
    args = _inputs(rng)
    options = (("redundancy", "min-norm"),)
    by_position = _measure(*args, "polytope", options)
    by_keyword = _measure(*args, measure="polytope", options=options)
    _assert_same(by_keyword, by_position)
    _assert_same(by_position, _measure._jitted(*args, "polytope", options))
    assert len(exports) == 1
    _measure(*args, "ime", options)  # another static value: another program
    assert len(exports) == 2 and len(list(folder.iterdir())) == 2


def test_under_a_trace_or_without_the_cache_it_is_the_plain_jit(folder, exports, monkeypatch):
    rng = np.random.default_rng(5)
    arm, act, q, qd, load = _inputs(rng)
    options = (("redundancy", "min-norm"), ("weighting", "min-norm"))
    w_m = lambda q: _measure(arm, act, q, qd, load, "ime", options).w_m
    g = jax.grad(w_m)(jnp.asarray(q))
    h = 1e-6
    fd = [(w_m(q + h * e) - w_m(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=1e-6, atol=1e-7)
    traced_inside = len(exports)
    jax.jit(w_m)(jnp.asarray(q))
    assert len(exports) == traced_inside  # inside a jit: never exported
    want = float(w_m(q))
    traced_outside = len(exports)
    with jax.disable_jit():  # eager, as asked: nothing compiled, nothing exported (a new shape)
        both = _measure(arm, act, np.stack([q, q]), np.stack([qd, qd]), load, "ime", options).w_m
    np.testing.assert_allclose(np.asarray(both), [want, want], rtol=1e-12)
    assert len(exports) == traced_outside
    monkeypatch.setattr(_cache, "program_folder", lambda: None)
    monkeypatch.setattr(_cache, "_LOADED", {})
    before = sorted(folder.iterdir()) if folder.exists() else []
    _assert_same(_measure(arm, act, q, qd, 0.5, "ime", options), _measure._jitted(arm, act, q, qd, 0.5, "ime", options))
    assert (sorted(folder.iterdir()) if folder.exists() else []) == before


def test_an_unreadable_file_is_replaced_and_shapes_and_keys_name_programs(folder, exports, monkeypatch):
    @_cache.stored_jit
    def total(x):
        return {"s": jnp.sin(x).sum()}

    total(np.zeros(3))
    (path,) = folder.iterdir()
    path.write_bytes(b"not a program")
    monkeypatch.setattr(_cache, "_LOADED", {})
    assert float(total(np.full(3, 0.5))["s"]) == pytest.approx(3 * np.sin(0.5), rel=1e-15)
    assert path.read_bytes() != b"not a program" and len(exports) == 2
    total(np.zeros(4))  # another shape: another program beside it
    assert len(list(folder.iterdir())) == 2

    def scaled(c):  # a closure: its constant must name the program
        return _cache.stored_jit(lambda x: x * c)

    a, b = scaled(2.0), scaled(3.0)
    assert float(a.call(2.0, np.ones(()))) == 2.0 and float(b.call(3.0, np.ones(()))) == 3.0


def test_writing_a_program_removes_the_same_program_of_an_older_source(folder, monkeypatch):
    @_cache.stored_jit
    def double(x):
        return 2 * x

    double(np.ones(2))
    (current,) = folder.iterdir()
    name, digest, rest = current.name.split("-", 2)
    older = folder / f"{name}-{'0' * len(digest)}-{rest}"
    other = folder / f"some.other.program-{'0' * len(digest)}-{rest}"
    older.write_bytes(b"old")
    other.write_bytes(b"other")
    monkeypatch.setattr(_cache, "_LOADED", {})
    current.unlink()
    double(np.ones(2))
    assert sorted(p.name for p in folder.iterdir()) == sorted([current.name, other.name])


def test_programs_are_kept_inside_the_compilation_cache_folder(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys, numpy as np, jaxime\n"
        "jaxime.enable_compilation_cache(sys.argv[1])\n"
        "from jaxime import _cache\n"
        "print(_cache.program_folder())\n"
    )
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "c")], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(tmp_path / "c" / "programs")
