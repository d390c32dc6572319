"""The package's layers: imports point one way, there are no cycles, and ``import jaxime`` stays light.

The graph is read from the source (every ``import`` statement, those inside functions included),
so a lazy import that closes a cycle or reaches up a layer fails here as surely as a top-level one.
"""

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1] / "jaxime"

# Lower layers never import higher ones; equal ranks may not import each other either.
RANKS = {
    "core": 0,
    "planar": 1,
    "models": 2,
    "sim": 3,
    "optim": 3,
    "figures": 4,
    "cli": 5,
}
# Modules outside the layers: the cache helper is a leaf; the front door re-exports every layer.
LEAVES = {"jaxime._cache"}
FRONT = {"jaxime", "jaxime.__main__"}


def _module_name(path):
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules():
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(name, modules):
    """The module an import reaches: ``name`` itself, or its longest prefix that is a module."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module, path, modules):
    """Every jaxime module that ``module`` imports, at any depth of its code."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module
            # ``from pkg import sub`` imports the submodule when there is one.
            names = [f"{prefix}.{a.name}" if f"{prefix}.{a.name}" in modules else prefix for a in node.names]
        else:
            continue
        for n in names:
            if n == "jaxime" or n.startswith("jaxime."):
                target = _resolve(n, modules)
                if target and target != module:
                    out.add(target)
    return out


def _graph():
    modules = _modules()
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in RANKS else None


def _cycle(graph):
    """One import cycle as a list of modules, or ``None``."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == "open":
                return stack[stack.index(n) :] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        state[m] = "done"
        stack.pop()
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_the_graph_is_read_from_every_module():
    graph = _graph()
    assert {"jaxime.core", "jaxime.core._ime", "jaxime.figures", "jaxime.cli._main"} <= set(graph)
    # A lazy import inside a function counts: the front door's lazy loader reaches every layer.
    assert {_layer(m) for m in graph["jaxime"]} >= {"core", "planar"}


def test_there_are_no_import_cycles():
    assert _cycle(_graph()) is None


def test_imports_point_down_the_layers():
    upward = []
    for module, targets in _graph().items():
        if module in FRONT or module in LEAVES:
            continue
        layer = _layer(module)
        for t in targets:
            if t in LEAVES:
                continue
            if t in FRONT:
                if layer != "cli":  # only the command line sits above the front door
                    upward.append((module, t))
                continue
            other = _layer(t)
            if other != layer and RANKS[other] >= RANKS[layer]:
                upward.append((module, t))
    assert not upward, upward


def test_an_upward_import_would_be_seen():
    graph = _graph()
    assert {"jaxime.core", "jaxime.core.internal"} <= graph["jaxime.planar._measures"]  # downward edges are read
    assert RANKS[_layer("jaxime.figures._plot")] > RANKS[_layer("jaxime.core._ime")]


def test_the_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


@pytest.mark.parametrize(
    "statement, absent",
    [
        ("import jaxime", ("jax", "matplotlib", "mujoco")),
        ("import jaxime; jaxime.PlanarArm", ("matplotlib", "mujoco")),
        ("import jaxime.core, jaxime.planar, jaxime.optim", ("matplotlib", "mujoco")),
    ],
)
def test_importing_the_front_door_stays_light(statement, absent):
    code = f"{statement}\nimport sys\nprint(' '.join(m for m in {absent!r} if m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert loaded == []
