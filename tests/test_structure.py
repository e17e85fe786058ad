"""The package's shape: core/ stays free of Blender and OpenCV, and no two modules import each other.

Both are read from the source with `ast`, every import counted, also those inside functions: an
import deferred to a function is still a dependency, and two modules that need each other (however
late) are one module in two files.
"""
from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "zhang_calib"
#: What core/ must never import, at any depth (docs/architecture.md).
NOT_IN_CORE = ("bpy", "mathutils", "cv2")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(name: str) -> tuple[set[str], set[str]]:
    """(the zhang_calib modules `name` imports, the top-level names of everything else it imports)."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    ours, others = set(), set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                (ours if alias.name.split(".")[0] == "zhang_calib" else others).add(
                    alias.name if alias.name.split(".")[0] == "zhang_calib" else alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if node.module.split(".")[0] != "zhang_calib":
                    others.add(node.module.split(".")[0])
                    continue
                base = node.module
            else:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - (node.level - 1)] + ([node.module] if node.module else []))
            for alias in node.names:
                child = f"{base}.{alias.name}"
                ours.add(child if child in MODULES else base)
    return {m for m in ours if m in MODULES and m != name}, others


GRAPH = {name: imports_of(name)[0] for name in MODULES}


def test_core_never_imports_blender_or_opencv():
    offenders = {name: sorted(set(NOT_IN_CORE) & imports_of(name)[1])
                 for name in MODULES if name.startswith("zhang_calib.core")}
    assert not {k: v for k, v in offenders.items() if v}


def test_no_import_circles():
    """Tarjan's strongly connected components: any component of two or more modules is a circle."""
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in GRAPH:
        if v not in index:
            visit(v)
    assert circles == []


def test_the_checks_see_what_they_look_for():
    """The graph is not empty by a parsing mistake: known edges are in it."""
    assert "zhang_calib.core.solve.stages" in GRAPH["zhang_calib.core.solve.calibrate"]
    assert "zhang_calib.core.trust.model_choice" in GRAPH["zhang_calib.core.solve.calibrate"]
    assert "zhang_calib.core.solve.stages" in GRAPH["zhang_calib.core.trust.model_choice"]
    assert "cv2" in imports_of("zhang_calib.detect.photo")[1]
