"""The import graph: fem imports nothing from afmconfocal, and no module imports itself back.

Every ``import`` and ``from … import`` is counted, at module level or inside functions (a lazy
import still ties two modules together), except those under ``if TYPE_CHECKING:`` (annotations
only, never run). ``from package import submodule`` is an edge to the
submodule only, and a module's own parent packages are not counted (importing a package runs its
``__init__``, which may import the module's siblings: that is the package, not a circle).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("afmconfocal", "fem")


def _modules() -> dict[str, Path]:
    mods = {}
    for top in PACKAGES:
        for p in (ROOT / top).rglob("*.py"):
            parts = p.relative_to(ROOT).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return mods


def _is_type_checking(node: ast.AST) -> bool:
    """An ``if TYPE_CHECKING:`` block: imports for annotations only, not run."""
    return isinstance(node, ast.If) and (
        (isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING")
        or (isinstance(node.test, ast.Attribute) and node.test.attr == "TYPE_CHECKING"))


def _edges(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only = {id(n) for block in ast.walk(tree) if _is_type_checking(block)
                   for n in ast.walk(block)}
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            subs = {f"{module}.{a.name}" for a in node.names} & mods.keys()
            out.update(subs if subs else {module})
    ancestors = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    return {m for m in out if m in mods and m != name and m not in ancestors}


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _edges(name, path, mods) for name, path in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def test_fem_imports_nothing_from_afmconfocal() -> None:
    bad = sorted((m, d) for m, deps in _graph().items() if m.startswith("fem")
                 for d in deps if d.startswith("afmconfocal"))
    assert bad == []


def test_no_import_circles() -> None:
    assert _cycles(_graph()) == []


def test_the_walk_sees_a_circle() -> None:
    # the checker itself: a planted circle a -> b -> c -> a is found, a tree is not
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b", "c"}, "b": {"c"}, "c": set()}) == []
    graph = _graph()
    assert "afmconfocal.io.stack_records" in graph["afmconfocal.io.stack_tiff"]
    assert "afmconfocal.io.stack" not in graph["afmconfocal.io.stack_tiff"]


#: fem's layers, lowest first: a module imports only from its own layer or lower ones.
FEM_LAYERS = ("core", "physics", "solve", "problem", "post", "apps")


def test_fem_layers_import_only_downward() -> None:
    graph = _graph()
    flat = sorted(m for m in graph if m.startswith("fem.") and m.count(".") == 1
                  and m != "fem.__main__")
    assert flat == [f"fem.{layer}" for layer in sorted(FEM_LAYERS)], "a module outside a layer"

    def rank(module: str) -> int:
        return FEM_LAYERS.index(module.split(".")[1])

    upward = sorted((m, d) for m, deps in graph.items()
                    if m.startswith("fem.") and m.count(".") >= 2
                    for d in deps if d.startswith("fem.") and d.count(".") >= 2
                    and rank(d) > rank(m))
    assert upward == []
