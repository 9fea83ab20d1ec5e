"""No import circles inside ``workbench/``, and no lower floor importing a higher one (see
:data:`FLOORS`), read from the source (nothing is imported).

The graph: one node per module (``workbench.a.b`` for ``workbench/a/b.py`` and
``workbench/a/b/__init__.py``). Its edges are the module's **module-level** imports: every
``import`` / ``from ... import`` statement that runs when the module is imported, including
those nested in a module-level ``if``/``try``/``with`` block, but not those under
``if TYPE_CHECKING:`` (they never run) and not those inside a function or class body (they
run later, when everything is loaded, and cannot deadlock the import).

* ``import a.b.c`` is an edge to ``a.b.c`` and to ``a.b`` and ``a``, whose ``__init__``
  Python runs first;
* ``from a.b import name`` is an edge to ``a.b`` (and ``a``), and to ``a.b.name`` as well
  when that is a submodule;
* relative imports are resolved against the importing module's package.

Only edges between modules of ``workbench`` are kept, and none from a module to a package
that contains it (``workbench.models.chain`` -> ``workbench.models``): Python has started
that ``__init__`` before the module, so such an import finds it already in ``sys.modules``.

The floor check reads the same graph with the imports inside functions and class bodies added
(``import_graph(functions=True)``): a function-level import hides a dependency from the
import-time graph, not from the layering.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workbench"


def _modules(package: Path) -> dict[str, Path]:
    mods = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    return mods


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def _module_level_imports(body):
    """Import statements that run at import time (not in functions, classes, TYPE_CHECKING)."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If):
            if not _is_type_checking(node.test):
                yield from _module_level_imports(node.body)
            yield from _module_level_imports(node.orelse)
        elif isinstance(node, ast.Try):
            for block in (node.body, node.orelse, node.finalbody):
                yield from _module_level_imports(block)
            for handler in node.handlers:
                yield from _module_level_imports(handler.body)
        elif isinstance(node, ast.With):
            yield from _module_level_imports(node.body)


def _all_imports(body):
    """Every import statement that may run: at module level, and inside functions and class
    bodies at any depth (but not under ``if TYPE_CHECKING:``)."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _all_imports(node.orelse)
            continue
        for value in ast.iter_fields(node):
            if isinstance(value[1], list):
                yield from _all_imports([n for n in value[1] if isinstance(n, ast.AST)])


def _with_parents(name: str) -> list[str]:
    parts = name.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts) + 1)]


def import_graph(package: Path = PACKAGE, functions: bool = False) -> dict[str, set[str]]:
    """module -> the modules it imports; ``functions=True`` adds the imports inside functions
    and class bodies (the import-time graph leaves them out)."""
    mods = _modules(package)
    statements = _all_imports if functions else _module_level_imports
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for mod, path in mods.items():
        package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in statements(tree.body):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                for alias in node.names:
                    targets += _with_parents(alias.name)
            else:
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                targets += _with_parents(source)
                for alias in node.names:
                    if f"{source}.{alias.name}" in mods:
                        targets.append(f"{source}.{alias.name}")
            ancestors = set(_with_parents(mod))
            graph[mod].update(t for t in targets if t in mods and t not in ancestors)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a closed path) per strongly connected component with more than one
    module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                components.append(comp)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_in(graph, set(comp)) for comp in components]


def _cycle_in(graph: dict[str, set[str]], comp: set[str]) -> list[str]:
    """A shortest closed path through the component from its first module."""
    start = min(comp)
    prev: dict[str, str | None] = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        if start in graph[v]:
            path = [v]
            while prev[path[-1]] is not None:
                path.append(prev[path[-1]])
            return path[::-1] + [start]
        for w in sorted(graph[v] & comp):
            if w not in prev:
                prev[w] = v
                queue.append(w)
    return sorted(comp)


def test_the_graph_is_read():
    graph = import_graph()
    assert "workbench" in graph and "workbench.models.model" in graph
    # a relative import, a package __init__ and a submodule named in `from . import x`
    assert "workbench.errors" in graph["workbench.models.model"]
    assert "workbench.models.model" in graph["workbench.models.chain"]
    assert "workbench.models" not in graph["workbench.models.chain"]     # its own package
    assert "workbench.report.plots" in graph["workbench.report"]


def test_edges_follow_the_rules(tmp_path):
    pkg = tmp_path / "pkg"
    files = {
        "__init__.py": "from . import a\n",
        "a/__init__.py": "",
        "a/b.py": "import pkg.c.d\nfrom pkg.c import e\n",
        "a/f.py": ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import b\n"
                   "try:\n    from ..c import d\nexcept ImportError:\n    pass\n"
                   "def later():\n    from . import b\n"),
        "c/__init__.py": "", "c/d.py": "", "c/e.py": "",
    }
    for name, text in files.items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(text)
    graph = import_graph(pkg)
    assert graph["pkg"] == {"pkg.a"}
    assert graph["pkg.a.b"] == {"pkg.c", "pkg.c.d", "pkg.c.e"}     # not pkg, pkg.a: its own
    assert graph["pkg.a.f"] == {"pkg.c", "pkg.c.d"}      # TYPE_CHECKING, function: left out


def test_no_import_cycles():
    cycles = find_cycles(import_graph())
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_cycle_finder_reports_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycles(graph) == [["a", "b", "c", "a"]]
    assert find_cycles({"a": {"b"}, "b": set()}) == []


# -- floors ---------------------------------------------------------------------------------
#: the floors of ``workbench``, lowest first: a module may import (at module level or inside a
#: function) modules of its own floor and of the floors below, never one above.  A module's
#: floor is that of its top-level name (``workbench.plan.ocp`` -> ``plan``).
FLOORS: list[set[str]] = [
    {"errors", "fields", "text", "plain", "choices", "environment", "progress", "compute",
     "trajectory"},
    {"limits"},
    {"models"},
    {"collision"},
    {"problem"},            # the file's schema, and resolve: builds the model and collision setup
    {"plan"},
    {"retime"},
    {"track"},
    {"checks", "assumptions"},
    {"report"},
    {"pipeline", "results"},
    {"bench"},
    {"compare"},
    {"cli"},
    {"workbench"},          # the package's __init__: the public names
]

#: today's upward imports, each (importer, imported) with why it stays for now
ALLOWED_UP: dict[tuple[str, str], str] = {
    ("workbench.plan.guess", "workbench.retime"):
        "guess='toppra' seeds the plan with a retimed straight line (function-level)",
}


def _floor_of(module: str) -> int:
    parts = module.split(".")
    unit = parts[1] if len(parts) > 1 else parts[0]
    for i, names in enumerate(FLOORS):
        if unit in names:
            return i
    raise AssertionError(f"{module}: its top-level name {unit!r} is on no floor of FLOORS")


def upward_imports(graph: dict[str, set[str]]) -> set[tuple[str, str]]:
    """(importer, imported) pairs where the imported module is on a higher floor."""
    return {(a, b) for a, targets in graph.items() for b in targets
            if _floor_of(b) > _floor_of(a)}


def test_every_module_is_on_a_floor():
    for module in import_graph():
        _floor_of(module)


def test_no_lower_floor_imports_a_higher_one():
    up = upward_imports(import_graph(functions=True))
    new = sorted(up - set(ALLOWED_UP))
    assert not new, ("imports of a higher floor (see FLOORS in tests/test_imports.py):\n"
                     + "\n".join(f"{a} -> {b}" for a, b in new))
    gone = sorted(set(ALLOWED_UP) - up)
    assert not gone, f"allowed upward imports that are gone (remove them from ALLOWED_UP): {gone}"


def test_a_function_level_import_of_a_higher_floor_is_found(tmp_path):
    pkg = tmp_path / "workbench"
    files = {"__init__.py": "", "errors.py": "def f():\n    from .plan import x\n",
             "limits.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from . import plan\n",
             "plan/__init__.py": "class A:\n    def g(self):\n        import workbench.cli\n",
             "cli.py": "from . import errors\n"}
    for name, text in files.items():
        (pkg / name).parent.mkdir(parents=True, exist_ok=True)
        (pkg / name).write_text(text)
    assert import_graph(pkg)["workbench.errors"] == set()            # not at import time
    graph = import_graph(pkg, functions=True)
    assert upward_imports(graph) == {("workbench.errors", "workbench.plan"),
                                     ("workbench.plan", "workbench.cli")}   # TYPE_CHECKING: not


#: the circles that function-level imports close today (none of them at import time), each
#: with the two imports that close it
KNOWN_CIRCLES: dict[frozenset[str], str] = {
    frozenset({"workbench.plan.clearance", "workbench.plan.dense_bounds", "workbench.plan.nlp",
               "workbench.plan.ocp"}):
        "ocp -> clearance.PlanCollision (its rows), and the re-solve passes "
        "(dense_bounds.hold_bounds, clearance.hold_clearance) import nlp back",
    frozenset({"workbench.collision.fit", "workbench.collision.geometry"}):
        "geometry -> fit (fitted capsules), fit -> geometry.enclosing_capsule (the fallback)",
    frozenset({"workbench.track.controllers", "workbench.track.mpc", "workbench.track.simulate"}):
        "simulate -> controllers.CONTROLLERS (the controller a run names), "
        "mpc -> simulate.stable_substeps",
}


def _components(graph: dict[str, set[str]]) -> set[frozenset[str]]:
    """The strongly connected components of more than one module."""
    def reach(v: str) -> set[str]:
        seen, todo = {v}, [v]
        while todo:
            for w in graph[todo.pop()]:
                if w not in seen:
                    seen.add(w)
                    todo.append(w)
        return seen

    reached = {v: reach(v) for v in graph}
    comps = {frozenset(w for w in reached[v] if v in reached[w]) for v in graph}
    return {c for c in comps if len(c) > 1}


def test_function_level_circles_are_the_known_ones():
    comps = _components(import_graph(functions=True))
    new = [sorted(c) for c in comps - set(KNOWN_CIRCLES)]
    assert not new, "new import circles through function-level imports:\n" + "\n".join(
        " , ".join(c) for c in new)
    gone = [sorted(c) for c in set(KNOWN_CIRCLES) - comps]
    assert not gone, f"known circles that changed or are gone (update KNOWN_CIRCLES): {gone}"


def test_components_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert _components(graph) == {frozenset("abc")}
