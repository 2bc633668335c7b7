"""The package's shape: layers that import only downwards, no import cycle, short modules.

Read from the source (``ast``), so the test sees every import, at module level or in a
function, without running any of them.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent / "covrl"
# lowest first; a module may import its own layer and those below it, never one above
LAYERS = (
    ("covrl", "covrl.atomic", "covrl.metrics", "covrl.registry"),  # torch-free helpers
    ("covrl.envs",),
    ("covrl.baselines",),
    ("covrl.runs", "covrl.evaluation"),
    ("covrl.learning",),
    ("covrl.config",),
    ("covrl.cli",),
)
# reads result files only: no torch, and nothing of covrl but these
ANALYSIS = ("covrl.analysis", "covrl.atomic", "covrl.metrics")
MAX_LINES = 500


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; ``from a import b`` counts ``a.b`` where
    that is a module of covrl, else ``a``)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:  # a submodule, or a name the module itself defines
                sub = f"{node.module}.{alias.name}"
                found.add(sub if sub in MODULES else node.module)
    return found


MODULES = {module_name(p): p for p in ROOT.rglob("*.py")}
GRAPH = {name: {m for m in imports(path) if m in MODULES} for name, path in MODULES.items()}


def layer_of(name: str) -> int | None:
    best = None
    for rank, prefixes in enumerate(LAYERS):
        for prefix in prefixes:
            if name == prefix or (prefix != "covrl" and name.startswith(prefix + ".")):
                best = rank
    return best


def is_analysis(name: str) -> bool:
    return name == "covrl.cli.report" or name.startswith("covrl.analysis")


def upward(name: str, graph: dict[str, set[str]]) -> list[str]:
    """What ``name`` imports that its layer may not: a higher layer, or for the analysis
    anything but :data:`ANALYSIS` (torch is checked apart)."""
    if is_analysis(name):
        return sorted(m for m in graph[name]
                      if not any(m == a or m.startswith(a + ".") for a in ANALYSIS))
    rank = layer_of(name)
    return sorted(m for m in graph[name] if (layer_of(m) or 0) > rank)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as a path that ends where it starts, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(name: str, path: list[str]) -> list[str] | None:
        state[name] = 1
        for other in sorted(graph.get(name, ())):
            if state.get(other) == 1:
                return path[path.index(other):] + [other]
            if other not in state and (cycle := visit(other, [*path, other])):
                return cycle
        state[name] = 2
        return None

    for name in sorted(graph):
        if name not in state and (cycle := visit(name, [name])):
            return cycle
    return None


@pytest.mark.parametrize("name", sorted(MODULES))
def test_a_module_imports_no_layer_above_its_own(name):
    assert layer_of(name) is not None or is_analysis(name), f"{name} is in no layer"
    assert not upward(name, GRAPH), f"{name} imports {upward(name, GRAPH)} from above it"
    if is_analysis(name):
        torch = [m for m in imports(MODULES[name])
                 if m.split(".")[0] in ("torch", "torchrl", "tensordict")]
        assert not torch, f"{name} imports {torch}"


def test_there_is_no_import_cycle():
    assert find_cycle(GRAPH) is None, " -> ".join(find_cycle(GRAPH))


def test_the_checks_see_a_cycle_and_an_upward_import():
    """Both checks can fail: made-up graphs with a cycle and with a layer inverted."""
    cycle = {"covrl.envs.a": {"covrl.envs.b"}, "covrl.envs.b": {"covrl.envs.c"},
             "covrl.envs.c": {"covrl.envs.a"}}
    assert find_cycle(cycle) == ["covrl.envs.a", "covrl.envs.b", "covrl.envs.c",
                                 "covrl.envs.a"]
    assert upward("covrl.envs.step", {"covrl.envs.step": {"covrl.learning.loop"}}) == [
        "covrl.learning.loop"]
    assert upward("covrl.analysis.tables", {"covrl.analysis.tables": {"covrl.envs"}}) == [
        "covrl.envs"]
    assert not upward("covrl.cli.train", {"covrl.cli.train": {"covrl.learning.loop"}})


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_is_over_500_lines(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= MAX_LINES, f"{name} has {lines} lines"
