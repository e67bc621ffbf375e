"""The package's layout rules (issue #11), checked on the AST import graph of the sources.

* no import circle between modules;
* a stage imports only itself and the stages before it (scene -> voxels -> transport -> solve ->
  display -> solution -> render -> compare -> cli; the integrators sit beside render);
* no library module over 500 lines.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "mitsuba_discrad"
STAGES = ["runtime", "errors", "files", "scene", "voxels", "transport", "solve", "display",
          "solution", "render", "integrators", "compare", "cli"]
RANK = {s: i for i, s in enumerate(STAGES)}
RANK.update({"runtime": 0, "errors": 0, "files": 0, "integrators": RANK["render"]})
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    out = {}
    for base, prefix in ((ROOT / PACKAGE, PACKAGE), (ROOT / "integrators",
                                                     f"{PACKAGE}.integrators")):
        for p in sorted(base.rglob("*.py")):
            rel = p.relative_to(base).with_suffix("").parts
            if rel[-1] == "__init__":
                rel = rel[:-1]
            out[".".join((prefix, *rel))] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """``{module: {imported modules of the package}}`` (submodule imports resolved)."""
    mods = _modules()
    graph = {}
    for name, path in mods.items():
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = pkg.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1])
                    base = f"{base}.{node.module}" if node.module else base
                else:
                    base = node.module or ""
                for a in node.names:
                    cand = f"{base}.{a.name}"
                    deps.add(cand if cand in mods else base)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def _stage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_no_import_circle():
    graph = import_graph()
    state, cycles = {}, []

    def visit(v, stack):
        state[v] = 1
        stack.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                cycles.append(stack[stack.index(w):] + [w])
            elif w not in state:
                visit(w, stack)
        stack.pop()
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            visit(v, [])
    assert not cycles, cycles


def test_stages_import_only_earlier_stages():
    bad = []
    for mod, deps in import_graph().items():
        s = _stage(mod)
        if s is None:  # the package's __init__ picks the variant and registers the plugins
            continue
        for d in deps:
            t = _stage(d)
            if t is not None and RANK[t] > RANK[s]:
                bad.append(f"{mod} -> {d}")
    assert not bad, bad


def test_graph_sees_the_imports():
    """The checks above would pass on an empty graph: make sure it holds known edges."""
    graph = import_graph()
    assert f"{PACKAGE}.solution.format" in graph[f"{PACKAGE}.solution.binding"]
    assert f"{PACKAGE}.solve.pipeline" in graph[f"{PACKAGE}.compare.methods"]
    assert len(graph) > 60


def test_library_modules_are_small():
    long = {name: n for name, p in _modules().items()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, long


def test_every_package_is_installed():
    """pyproject.toml lists its packages by name: a new sub-package must be listed too, or a
    (non-editable) install leaves it out."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
                 ["packages"])
    found = {".".join((PACKAGE, *p.parent.relative_to(ROOT / PACKAGE).parts)).rstrip(".")
             for p in (ROOT / PACKAGE).rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
