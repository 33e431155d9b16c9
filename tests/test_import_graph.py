"""The packages' own import graphs have no circle (module-level and function-level
imports alike): a module that imports another imports nothing that imports it back."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"drillstring": ROOT / "fmu_src" / "drillstring",
            "drillstring_stability": ROOT / "stability" / "drillstring_stability",
            "drillstring_stability.explore": ROOT / "stability" / "drillstring_stability" / "explore",
            "fmi_plumbing": ROOT / "fmu_src" / "fmi_plumbing",
            "drillrig": ROOT / "fmu_src" / "drillrig",
            "rig_control": ROOT / "fmu_src" / "rig_control",
            "rigsim": ROOT / "fmu_src" / "rigsim"}


def _graph(package: str, folder: Path) -> dict[str, set[str]]:
    modules = {p.stem for p in folder.glob("*.py") if p.stem not in ("__init__", "__main__")}
    graph = {m: set() for m in modules}
    for m in modules:
        tree = ast.parse((folder / f"{m}.py").read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                if node.level == 1 and node.module:                      # from .x import y
                    target = node.module.split(".")[0]
                elif node.level == 0 and node.module and node.module.startswith(package + "."):
                    target = node.module[len(package) + 1:].split(".")[0]  # from package.x import y
                elif node.level == 1 and node.module is None:            # from . import x, y
                    graph[m] |= {a.name for a in node.names if a.name in modules}
                    continue
                else:
                    continue
                if target in modules and target != m:
                    graph[m].add(target)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == "open":
                return stack[stack.index(n):] + [n]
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


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_no_import_circle(package):
    graph = _graph(package, PACKAGES[package])
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_check_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def _imported_packages(path: Path) -> set[str]:
    """Top-level packages a module imports, at module level or inside functions."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found


#: the drill string's packages: the generic co-simulation engine imports none of them
DRILL_STRING_PACKAGES = {"drillstring", "drillstring_stability", "rig_control", "drillrig", "value_ranges",
                         "fmi_plumbing"}


@pytest.mark.parametrize("module", sorted(p.name for p in PACKAGES["rigsim"].glob("*.py")))
def test_rigsim_imports_nothing_of_the_drill_string(module):
    bad = _imported_packages(PACKAGES["rigsim"] / module) & DRILL_STRING_PACKAGES
    assert not bad, f"rigsim/{module} imports {sorted(bad)}: the project's rig belongs in drillrig"


def import_closure(package: str, folder: Path, start: str) -> set[str]:
    """Module files of ``package`` that importing ``package.start`` can load: its package
    ``__init__`` (its module-level imports: a PEP 562 ``__getattr__`` loads its modules only
    when their names are asked for) and, transitively, every module ``start`` imports
    (module or function level)."""
    modules = {p.stem for p in folder.glob("*.py")}
    graph = _graph(package, folder)
    graph["__init__"] = set()
    for node in ast.parse((folder / "__init__.py").read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
            graph["__init__"].add(node.module.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.level == 1:
            graph["__init__"] |= {a.name for a in node.names if a.name in modules}
    seen, todo = set(), ["__init__", start]
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo.extend(graph.get(m, ()))
    return {f"{m}.py" for m in seen}


def test_drillstring_fmu_bundles_the_import_closure_of_the_margin():
    import importlib.util
    spec = importlib.util.spec_from_file_location("build_fmu_for_test", ROOT / "build" / "build_fmu.py")
    build_fmu = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build_fmu)
    closure = import_closure("drillstring_stability", PACKAGES["drillstring_stability"], "margin")
    assert closure == set(build_fmu.STABILITY_MODULES)
    assert closure == {"__init__.py", "analysis.py", "margin.py", "semidiscretization.py"}

def test_nothing_outside_the_explorer_imports_it():
    # the web app is a leaf: the CLI reaches it only inside its ``explore`` command
    pkg = PACKAGES["drillstring_stability"]
    for path in pkg.glob("*.py"):
        tree = ast.parse(path.read_text())
        top_level = [n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))]
        for node in top_level:
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else [a.name for a in node.names]
            assert not any("explore" in n for n in names), (path.name, names)
