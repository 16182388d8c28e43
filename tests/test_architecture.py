"""The package's structure: layers in order, no import circles, optional dependencies where they
belong.

The import graph is read from the source (``ast``), counting every import, at module level or
inside a function: an import inside a function that closes a circle is still a circle, and one
that reaches up a layer still reaches up.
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
    "pymunk": ("cohesive_hopper.engine.backends.pymunk",),
    "stable_baselines3": ("cohesive_hopper_envs",),
    "torch": ("cohesive_hopper_envs",),
}

#: The layers and what each stands on directly (a layer may import itself and every layer below it,
#: the closure of this table; nothing else). Bottom up: the versions, the model (what the world
#: is), the engine (how it moves), the analysis (arrays in, typed results out), then two wings:
#: campaigns (many trials), and render -> interactive (the picture and the window); the public API
#: (the package root's re-exports) stands on the engine; the command line and the env layer
#: (cohesive_hopper_envs) on top of all, and nothing but ``__main__`` imports the command line.
BELOW = {
    "version": (),
    "model": ("version",),
    "engine": ("model",),
    "analysis": ("engine",),
    "campaigns": ("analysis",),
    "render": ("analysis",),
    "interactive": ("render",),
    "api": ("engine",),
    "cli": ("api", "campaigns", "interactive"),
    "envs": ("api", "campaigns", "interactive"),
}
#: the layers that are subpackages of cohesive_hopper (each ``__init__`` says what it may import)
SUBPACKAGES = ("model", "engine", "analysis", "campaigns", "render", "interactive")
#: the modules at the top of cohesive_hopper, by layer
TOP_MODULES = {"_version": "version", "cli": "cli", "__main__": "cli"}


def layer(module: str) -> str | None:
    """The layer of a dotted module name, or None for a module placed in no layer."""
    parts = module.split(".")
    if parts[0] == "cohesive_hopper_envs":
        return "envs"
    if module == "cohesive_hopper":
        return "api"
    if parts[1] in SUBPACKAGES:
        return parts[1]
    if parts[1] == "cli":  # the command line, a package of its own on top
        return "cli"
    return TOP_MODULES.get(parts[1]) if len(parts) == 2 else None


def allowed(name: str) -> set[str]:
    """The layers a module of layer ``name`` may import: itself and all below it."""
    out, todo = {name}, [name]
    while todo:
        for lower in BELOW[todo.pop()]:
            if lower not in out:
                out.add(lower)
                todo.append(lower)
    return out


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
    assert (
        "cohesive_hopper.model.laws" in g["cohesive_hopper.engine.backends.numba_backend.compiler"]
    )
    assert "cohesive_hopper.engine.state" in g["cohesive_hopper.engine.protocol"]
    assert "cohesive_hopper" in g["cohesive_hopper_envs.core"]


def test_no_import_cycles():
    """No module imports, directly or through others, a module that imports it."""
    cycle = find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_the_layer_order_is_a_partial_order_with_the_intended_walls():
    for name in BELOW:
        for lower in allowed(name) - {name}:
            assert name not in allowed(lower), (name, lower)  # no two layers under each other
    assert allowed("model") == {"model", "version"}
    assert allowed("engine") == {"engine", "model", "version"}
    assert allowed("campaigns") == {"campaigns", "analysis", "engine", "model", "version"}
    assert allowed("interactive") == {"interactive", "render"} | allowed("analysis")
    assert "cli" not in allowed("envs") and "envs" not in allowed("cli")


def test_every_module_is_in_a_layer():
    """A new module goes into a layer's subpackage (or is named in TOP_MODULES)."""
    unplaced = sorted(m for m in _modules() if layer(m) is None)
    assert not unplaced, f"modules in no layer: {unplaced}"


def test_imports_only_run_down_the_layers():
    """No module imports a module of a layer above its own or beside it (campaigns and the
    render / interactive wing do not import each other); the package root is imported only by the
    command line and the env layer."""
    wrong = [
        f"{mod} ({layer(mod)}) imports {t} ({layer(t)})"
        for mod, targets in sorted(_graph().items())
        for t in sorted(targets)
        if layer(t) not in allowed(layer(mod))
    ]
    assert not wrong, "imports against the layer order:\n" + "\n".join(wrong)


def test_each_layer_says_what_it_may_import():
    for sub in SUBPACKAGES:
        init = ROOT / "cohesive_hopper" / sub / "__init__.py"
        doc = ast.get_docstring(ast.parse(init.read_text())) or ""
        assert "May import" in doc, f"{init.relative_to(ROOT)}: the docstring names no imports"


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
