"""The package's structure: no import circles, and optional dependencies where they belong.

The import graph is read from the source (``ast``), counting every import, at module level or
inside a function: an import inside a function that closes a circle is still a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"cohesive_hopper": ROOT / "cohesive_hopper", "cohesive_hopper_envs": ROOT / "envs"}

#: third-party imports allowed only in these modules (prefixes of dotted module names)
CONFINED = {
    "gymnasium": ("cohesive_hopper_envs",),
    "pygame": ("cohesive_hopper.render.pygame_draw", "cohesive_hopper.interactive.app"),
    "numba": ("cohesive_hopper.engine.backends.numba_backend",),
    "pymunk": ("cohesive_hopper.engine.backends.pymunk_backend",),
    "stable_baselines3": ("cohesive_hopper_envs",),
    "torch": ("cohesive_hopper_envs",),
}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg, folder in PACKAGES.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder).with_suffix("")
            parts = [pkg, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _imports(name: str, path: Path, known: set[str] | None = None) -> set[str]:
    """Every module ``name`` imports (absolute dotted names), resolving relative imports.

    ``from p import x`` counts as an import of the module ``p.x`` when that is a module of
    ``known``, else of ``p`` (x is a name defined in p)."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                mod = ".".join(
                    base[: len(base) - node.level + 1] + ([node.module] if node.module else [])
                )
            else:
                mod = node.module or ""
            for a in node.names:
                sub = f"{mod}.{a.name}"
                found.add(sub if known is not None and sub in known else mod)
    return found


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        targets = set()
        for imp in _imports(name, path, set(mods)):
            # the longest known module that the import names (a name imported from a module
            # counts as an import of that module)
            parts = imp.split(".")
            for k in range(len(parts), 0, -1):
                cand = ".".join(parts[:k])
                if cand in mods:
                    if cand != name:
                        targets.add(cand)
                    break
        graph[name] = targets
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the graph as a list of nodes, or None (iterative depth-first search)."""
    colour = dict.fromkeys(graph, 0)
    for start in sorted(graph):
        if colour[start]:
            continue
        stack = [(start, iter(sorted(graph[start])))]
        path = [start]
        colour[start] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                colour[node] = 2
                stack.pop()
                path.pop()
            elif colour.get(nxt, 2) == 1:
                return path[path.index(nxt) :] + [nxt]
            elif colour.get(nxt) == 0:
                colour[nxt] = 1
                stack.append((nxt, iter(sorted(graph[nxt]))))
                path.append(nxt)
    return None


def test_cycle_finder_finds_a_cycle_and_accepts_a_tree():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_import_graph_is_read_from_the_source():
    g = _graph()
    assert "cohesive_hopper.model.laws" in g["cohesive_hopper.engine.backends.numba_backend"]
    assert "cohesive_hopper.engine.state" in g["cohesive_hopper.engine.protocol"]
    assert "cohesive_hopper" in g["cohesive_hopper_envs.core"]


def test_no_import_cycles():
    """No module imports, directly or through others, a module that imports it."""
    cycle = find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_library_never_imports_the_env_layer():
    g = _graph()
    for mod, targets in g.items():
        if mod.startswith("cohesive_hopper.") or mod == "cohesive_hopper":
            assert not any(t.startswith("cohesive_hopper_envs") for t in targets), mod


@pytest.mark.parametrize("dep", sorted(CONFINED))
def test_optional_dependencies_stay_in_their_modules(dep):
    mods = _modules()
    for name, path in mods.items():
        if any(name == p or name.startswith(p + ".") for p in CONFINED[dep]):
            continue
        for imp in _imports(name, path):
            assert imp != dep and not imp.startswith(dep + "."), f"{name} imports {imp}"
