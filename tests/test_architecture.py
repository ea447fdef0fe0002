"""The dependency rules of docs/architecture.md, checked on the source's imports (ast)."""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "controller": {
        "app",
        "hardware",
        "fastapi",
        "serial",
        "pymavlink",
        "viser",
        "asyncio",
        "uvicorn",
        "starlette",
        "threading",
        "socket",
        "time",
        "random",
    },
    "hardware": {"app", "fastapi", "uvicorn", "starlette", "viser"},
    # the web layer depends on the runtime only
    "app/api": {"hardware", "serial", "pymavlink"},
}


def imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def violations(package: str) -> list[str]:
    found = []
    for path in sorted((ROOT / package).rglob("*.py")):
        bad = imported_roots(path) & FORBIDDEN[package]
        found.extend(f"{path.relative_to(ROOT)} imports {name}" for name in sorted(bad))
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_layer_imports(package: str) -> None:
    assert any((ROOT / package).rglob("*.py")), package
    assert violations(package) == []


def test_checker_detects_a_forbidden_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("import asyncio\nfrom hardware.sim import plant\nfrom . import x\n")
    assert imported_roots(bad) == {"asyncio", "hardware"}


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_hardware_never_builds_or_runs_control() -> None:
    """Drivers and the plant use the core's data types and models, never its controllers."""
    control = {"controller.step", "controller.modes", "controller.feeder", "controller.safety"}
    found = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in sorted((ROOT / "hardware").rglob("*.py"))
        for name in sorted(imported_modules(path) & control)
    ]
    assert found == []


# ------------------------------------------------------------------------------------------
# import cycles
# ------------------------------------------------------------------------------------------
# Every import among the project's modules counts: at module level and inside functions (an
# import moved into a function to dodge a cycle is still a cycle), ``from . import x``
# (relative) and ``importlib.import_module("a.b")`` with the name written in the file. Only
# imports under ``if TYPE_CHECKING:`` are left out (they never run).

CYCLE_PACKAGES = ("app", "controller", "hardware")

# Cycles allowed (each entry the set of modules of one strongly connected component of the
# import graph). None: the CLI dispatcher's cycle went with issue 15's thin CLI. A cycle that
# is not listed fails the test, and so does a listed one that no longer exists.
KNOWN_CYCLES: list[frozenset[str]] = []


def module_name(path: Path, root: Path = ROOT) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node of ``tree`` except the bodies of ``if TYPE_CHECKING:`` blocks."""
    out: list[ast.AST] = []
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        out.append(node)
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            stack.extend(node.orelse)
            continue
        stack.extend(ast.iter_child_nodes(node))
    return out


def _string_imports(nodes: list[ast.AST]) -> list[tuple[str, int]]:
    """Names written as string constants in a file that calls ``importlib.import_module``
    (e.g. a table of sub-command modules): each one that is a module's name is an import."""
    calls = any(
        isinstance(n, ast.Call)
        and (
            (isinstance(n.func, ast.Attribute) and n.func.attr == "import_module")
            or (isinstance(n.func, ast.Name) and n.func.id in ("import_module", "__import__"))
        )
        for n in nodes
    )
    if not calls:
        return []
    return [
        (n.value, n.lineno)
        for n in nodes
        if isinstance(n, ast.Constant)
        and isinstance(n.value, str)
        and n.value.split(".")[0] in CYCLE_PACKAGES
    ]


def import_edges(path: Path, modules: set[str], root: Path = ROOT) -> list[tuple[str, int, str]]:
    """(imported module, line, how) for every import of a project module in ``path``; ``how``
    is "module level", "in a function" or "by name"."""
    me = module_name(path, root)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    nodes = _runtime_nodes(tree)
    in_function: set[int] = set()
    for node in nodes:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            in_function.update(id(n) for n in ast.walk(node) if n is not node)
    raw: list[tuple[str, int, str]] = []
    for node in nodes:
        how = "in a function" if id(node) in in_function else "module level"
        if isinstance(node, ast.Import):
            raw.extend((alias.name, node.lineno, how) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                raw.append((sub if sub in modules else target, node.lineno, how))
    # by name: only a string that is exactly a module's name
    raw.extend((name, line, "by name") for name, line in _string_imports(nodes) if name in modules)
    edges = []
    for name, line, how in raw:
        # the module itself, else the deepest project package above it (``import a.b.c``
        # of a name that is not a module, ``from a.b import attr``)
        while name and name not in modules:
            name = name.rpartition(".")[0]
        if name and name != me and not me.startswith(name + "."):
            edges.append((name, line, how))
    return edges


def import_graph(
    root: Path = ROOT, packages: tuple[str, ...] = CYCLE_PACKAGES
) -> dict[str, dict[str, tuple[str, int, str]]]:
    """module -> {imported module: (file, line, how) of its first import}."""
    files = [path for pkg in packages for path in sorted((root / pkg).rglob("*.py"))]
    paths = {module_name(path, root): path for path in files}
    modules = set(paths)
    graph: dict[str, dict[str, tuple[str, int, str]]] = {m: {} for m in modules}
    for mod, path in paths.items():
        rel = str(path.relative_to(root))
        for target, line, how in import_edges(path, modules, root):
            graph[mod].setdefault(target, (rel, line, how))
    return graph


def strongly_connected(graph: dict[str, dict[str, tuple[str, int, str]]]) -> list[frozenset[str]]:
    """The import cycles: components of two or more modules that import each other (Tarjan,
    iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    found: list[frozenset[str]] = []
    counter = 0
    for start in sorted(graph):
        if start in index:
            continue
        work: list[tuple[str, list[str]]] = [(start, sorted(graph[start]))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, todo = work[-1]
            if todo:
                nxt = todo.pop()
                if nxt not in index:
                    index[nxt] = low[nxt] = counter
                    counter += 1
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, sorted(graph[nxt])))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = set()
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    comp.add(m)
                    if m == node:
                        break
                if len(comp) > 1:
                    found.append(frozenset(comp))
    return sorted(found, key=sorted)


def describe_cycle(graph: dict[str, dict[str, tuple[str, int, str]]], comp: frozenset[str]) -> str:
    """One shortest loop through the component, each step with the file and line."""
    start = min(comp)
    parent: dict[str, str] = {}
    queue = [start]
    loop_end = None
    while queue and loop_end is None:
        node = queue.pop(0)
        for nxt in sorted(graph[node]):
            if nxt == start:
                loop_end = node
                break
            if nxt in comp and nxt not in parent:
                parent[nxt] = node
                queue.append(nxt)
    path = [start]
    node = loop_end if loop_end is not None else start
    while node != start:
        path.insert(1, node)
        node = parent[node]
    path.append(start)
    steps = [
        f"{a} imports {b} ({graph[a][b][0]}:{graph[a][b][1]}, {graph[a][b][2]})"
        for a, b in itertools.pairwise(path)
    ]
    others = sorted(comp - set(path))
    extra = f"; the cycle also holds {', '.join(others)}" if others else ""
    return f"import cycle {' -> '.join(path)}: " + "; ".join(steps) + extra


def test_no_import_cycles() -> None:
    graph = import_graph()
    cycles = strongly_connected(graph)
    assert all(not any(m.startswith("hardware.sim") for m in c) for c in KNOWN_CYCLES)
    new = [describe_cycle(graph, c) for c in cycles if c not in KNOWN_CYCLES]
    gone = [sorted(c) for c in KNOWN_CYCLES if c not in cycles]
    assert new == [], "\n".join(new)
    assert gone == [], f"KNOWN_CYCLES lists cycles that no longer exist, remove them: {gone}"


# The web layer and the other parts of app/ form a tree of packages as well: app.api may import
# app.missions, but then nothing in app.missions imports app.api (a cycle of packages is a
# cycle even when no two modules import each other).

APP_PACKAGE = "app"


def package_of(module: str, parent: str = APP_PACKAGE) -> str:
    """``app.api.routes.sim`` -> ``app.api``: the sub-package (or top-level module) of
    ``parent`` that holds ``module``."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == parent and len(parts) > 1 else parts[0]


def package_graph(
    graph: dict[str, dict[str, tuple[str, int, str]]], parent: str = APP_PACKAGE
) -> dict[str, dict[str, tuple[str, int, str]]]:
    """``parent``'s sub-packages: a -> b when a module of a imports a module of b (with the
    file and line of the first such import)."""
    out: dict[str, dict[str, tuple[str, int, str]]] = {}
    for mod, targets in sorted(graph.items()):
        if package_of(mod, parent).partition(".")[0] != parent:
            continue
        a = package_of(mod, parent)
        out.setdefault(a, {})
        for target, where in sorted(targets.items()):
            b = package_of(target, parent)
            if b.partition(".")[0] == parent and b != a:
                out[a].setdefault(b, where)
                out.setdefault(b, {})
    return out


def test_no_cycles_between_app_packages() -> None:
    graph = package_graph(import_graph())
    assert {"app.api", "app.missions", "app.recording", "app.runtime", "app.cli"} <= set(graph)
    cycles = [describe_cycle(graph, c) for c in strongly_connected(graph)]
    assert cycles == [], "\n".join(cycles)


def test_package_cycle_check_sees_a_cycle_no_module_pair_has(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "app/__init__.py": "",
            "app/x/__init__.py": "",
            "app/y/__init__.py": "",
            # x.a -> y.b and y.c -> x.d: no module cycle, but app.x <-> app.y
            "app/x/a.py": "from app.y import b\n",
            "app/x/d.py": "",
            "app/y/b.py": "",
            "app/y/c.py": "def f():\n    from app.x.d import thing\n",
            "app/z.py": "import app.x.a\n",  # z -> x only: no cycle
        },
    )
    modules = import_graph(root, ("app",))
    assert strongly_connected(modules) == []
    graph = package_graph(modules)
    assert strongly_connected(graph) == [frozenset({"app.x", "app.y"})]
    text = describe_cycle(graph, frozenset({"app.x", "app.y"}))
    assert "app/x/a.py:1, module level" in text and "app/y/c.py:2, in a function" in text


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text, encoding="utf-8")
    return tmp_path


def test_cycle_check_sees_function_level_relative_and_by_name_imports(tmp_path: Path) -> None:
    root = _tree(
        tmp_path,
        {
            "hardware/__init__.py": "",
            "hardware/sim/__init__.py": "",
            # a -> b at module level, b -> a inside a function: a cycle
            "hardware/sim/a.py": "from hardware.sim import b\n",
            "hardware/sim/b.py": "def f():\n    from hardware.sim.a import thing\n",
            # relative: c -> d, d -> c
            "hardware/sim/c.py": "from . import d\n",
            "hardware/sim/d.py": "from .c import x\n",
            # by name: e imports f through importlib, f imports e
            "hardware/sim/e.py": "import importlib\nM = ('hardware.sim.f',)\n"
            "def g():\n    return importlib.import_module(M[0])\n",
            "hardware/sim/f.py": "import hardware.sim.e\n",
            # a string that is not a module's name is no import: no cycle
            "hardware/sim/i.py": "import importlib\nDOC = 'hardware.sim.j.attr'\n"
            "def g():\n    return importlib.import_module('json')\n",
            "hardware/sim/j.py": "import hardware.sim.i\n",
            # TYPE_CHECKING only: no cycle
            "hardware/sim/g.py": "from typing import TYPE_CHECKING\nimport hardware.sim.h\n"
            "if TYPE_CHECKING:\n    pass\n",
            "hardware/sim/h.py": "import typing\nif typing.TYPE_CHECKING:\n"
            "    from hardware.sim.g import x\n",
        },
    )
    graph = import_graph(root, ("hardware",))
    cycles = strongly_connected(graph)
    assert cycles == [
        frozenset({"hardware.sim.a", "hardware.sim.b"}),
        frozenset({"hardware.sim.c", "hardware.sim.d"}),
        frozenset({"hardware.sim.e", "hardware.sim.f"}),
    ]
    text = describe_cycle(graph, cycles[0])
    assert "hardware/sim/b.py:2, in a function" in text
    assert "hardware/sim/a.py:1, module level" in text


def plain_import_violations(path: Path) -> list[str]:
    """Imports inside functions and imports guarded by ``except ImportError`` in ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            found.extend(
                f"{rel}:{n.lineno}: import inside {node.name}()"
                for n in ast.walk(node)
                if isinstance(n, ast.Import | ast.ImportFrom)
            )
        elif isinstance(node, ast.Try):
            caught: list[ast.expr] = []
            for handler in node.handlers:
                if isinstance(handler.type, ast.Tuple):
                    caught.extend(handler.type.elts)
                elif handler.type is not None:
                    caught.append(handler.type)
            if any(
                isinstance(c, ast.Name) and c.id in ("ImportError", "ModuleNotFoundError")
                for c in caught
            ):
                found.append(f"{rel}:{node.lineno}: import guarded by except ImportError")
    return found


def test_hardware_sim_imports_plainly() -> None:
    """The simulated plant is one package of this build: its modules import each other at
    module level, never inside a function or behind ``except ImportError``."""
    files = sorted((ROOT / "hardware" / "sim").rglob("*.py"))
    assert files
    assert [v for path in files for v in plain_import_violations(path)] == []


def test_plain_import_check_detects_both_dodges(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text(
        "try:\n    from hardware.sim.rov import RovParams\nexcept (ImportError, OSError):\n"
        "    RovParams = None\n\ndef f():\n    from hardware.sim.plant import Plant\n"
    )
    assert plain_import_violations(bad) == [
        f"{bad}:1: import guarded by except ImportError",
        f"{bad}:7: import inside f()",
    ]
