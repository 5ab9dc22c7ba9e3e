"""The code's layout holds: core's stages import only from earlier stages and shared modules,
no module imports another that imports it back (lazy imports inside functions included), and
freecad_workbench's api and features import no GUI module."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: core's subpackages in data-flow order; SHARED may be imported from anywhere in core.
STAGES = ("mesh", "curve_skeleton", "fields", "tessellation", "editing", "decomposition", "fabrication", "output",
          "analysis", "partition", "paths", "cli")
SHARED = ("errors", "atomic", "opencl", "geometry", "__init__")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Absolute names of the project modules a file imports anywhere in it (relative resolved)."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.add(target)
            out.update(f"{target}.{a.name}" for a in node.names)   # "from pkg import module"
    return out


def _project_modules(top: str) -> dict[str, Path]:
    return {_module_name(p): p for p in (ROOT / top).rglob("*.py")}


def _stage(module: str) -> str:
    return module.split(".")[1] if "." in module else "__init__"


def test_core_stages_import_only_earlier_stages_and_shared_modules():
    modules = _project_modules("core")
    wrong = []
    for name, path in modules.items():
        here = _stage(name)
        for target in _imports(path):
            if target not in modules or not target.startswith("core"):
                continue
            there = _stage(target)
            if there == here or there in SHARED:
                continue
            if here in SHARED:
                wrong.append(f"{name} (shared) imports the stage module {target}")
            elif STAGES.index(there) > STAGES.index(here):
                wrong.append(f"{name} ({here}) imports {target} of the later stage {there}")
    assert not wrong, "\n".join(sorted(wrong))


def test_no_import_cycles_in_the_project():
    modules = {**_project_modules("core"), **_project_modules("freecad_workbench"), **_project_modules("meshlab_filters")}
    graph = {name: {t for t in _imports(path) if t in modules and t != name} for name, path in modules.items()}
    # a package's __init__ is reached by importing any of its modules: count only explicit edges
    cycles = []
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name, [])
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_freecad_api_and_features_import_no_gui_module():
    modules = _project_modules("freecad_workbench")
    headless = [n for n in modules if n == "freecad_workbench.api" or n.startswith("freecad_workbench.features")]
    assert "freecad_workbench.api" in headless
    seen, todo = set(), list(headless)
    while todo:   # everything the api and the features reach, transitively
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(t for t in _imports(modules[name]) if t in modules)
    gui = sorted(n for n in seen if n.startswith("freecad_workbench.gui"))
    assert not gui, f"the headless api reaches GUI modules: {gui}"


def test_no_core_module_imports_freecad_or_pymeshlab():
    offenders = [f"{n} imports {t}" for n, p in _project_modules("core").items() for t in _imports(p)
                 if t.split(".")[0] in ("FreeCAD", "FreeCADGui", "pymeshlab", "freecad_workbench", "meshlab_filters")]
    assert not offenders, offenders
