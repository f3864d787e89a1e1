"""The import graph of ``src/animkit`` against the one layer table in ``docs/design.md`` ("Layers").

Every import counts: module level, inside functions, under ``if TYPE_CHECKING:``, relative or absolute, and the
dynamic ones animkit makes (a string naming an animkit module, as the CLI's lazy command table and the backend
``Kernel`` declarations hold; an f-string ``"animkit.pkg.{name}"`` names every module of ``animkit.pkg``).  The
rules:

* every package of ``src/animkit`` sits in exactly one layer of the table;
* a package imports only packages of lower layers (none of its own layer, none above), so there is no cycle
  between packages;
* no cycle between modules (a cycle through function-level imports counts; annotations under
  ``TYPE_CHECKING`` do not, since they import nothing at run time, but they do count for the layers);
* no ``_private`` module or name of another package is imported or reached as a module attribute.  A name is
  private to the package that holds it: ``animkit.io._gltf_types`` to ``animkit.io``, and the top-level
  ``animkit._shapes`` / ``animkit._fileio`` to animkit as a whole (every subpackage may use them).
"""

from __future__ import annotations

import ast
import re
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "animkit"
DESIGN = ROOT / "docs" / "design.md"

# Edges the table forbids that are still there, each with the reason it waits.  The test fails when one of them
# is gone (so the list only shrinks): remove the entry then.
KNOWN: dict[tuple[str, str], str] = {}


@dataclass(frozen=True)
class Import:
    source: str  # importing module
    target: str  # imported module (a package's __init__ is the package name)
    name: str | None  # the name taken from it (None: the module itself)
    line: int
    typing_only: bool  # under `if TYPE_CHECKING:`


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in sorted(SRC.rglob("*.py")):
        parts = list(p.relative_to(SRC.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


MODULES = _modules()


def _typing_only_nodes(tree: ast.AST) -> set[int]:
    ids: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            t = node.test
            name = t.id if isinstance(t, ast.Name) else t.attr if isinstance(t, ast.Attribute) else None
            if name == "TYPE_CHECKING":
                for child in node.body:
                    ids.update(id(n) for n in ast.walk(child))
    return ids


def _logger_args(tree: ast.AST) -> set[int]:
    """Strings passed to ``logging.getLogger`` (a logger named like a package is no import)."""
    ids: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            f = node.func
            if (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)) == "getLogger":
                ids.update(id(a) for a in node.args)
    return ids


def _imports_of(module: str) -> tuple[list[Import], dict[str, str], ast.AST]:
    """The imports of one module, and which local names are bound to animkit modules (for attribute checks)."""
    path, is_pkg = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    package = module if is_pkg else module.rpartition(".")[0]
    typing_only = _typing_only_nodes(tree)
    loggers = _logger_args(tree)
    found: list[Import] = []
    bound: dict[str, str] = {}
    for node in ast.walk(tree):
        t_only = id(node) in typing_only
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "animkit" or a.name.startswith("animkit."):
                    found.append(Import(module, a.name, None, node.lineno, t_only))
                    bound[a.asname or a.name.split(".")[0]] = a.name if a.asname else "animkit"
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target != "animkit" and not target.startswith("animkit."):
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                if sub in MODULES:  # "from pkg import submodule"
                    found.append(Import(module, sub, None, node.lineno, t_only))
                    bound[a.asname or a.name] = sub
                else:
                    found.append(Import(module, target, a.name, node.lineno, t_only))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in loggers:
            name = node.value.partition(":")[0]
            if name in MODULES and name.startswith("animkit."):
                found.append(Import(module, name, None, node.lineno, t_only))
        elif isinstance(node, ast.JoinedStr) and node.values and isinstance(node.values[0], ast.Constant):
            head = str(node.values[0].value)
            if head.startswith("animkit.") and head.endswith(".") and head[:-1] in MODULES:
                found += [Import(module, m, None, node.lineno, t_only) for m in MODULES if m.startswith(head)]
    return found, bound, tree


IMPORTS: dict[str, list[Import]] = {}
BOUND: dict[str, dict[str, str]] = {}
TREES: dict[str, ast.AST] = {}
for _m in MODULES:
    IMPORTS[_m], BOUND[_m], TREES[_m] = _imports_of(_m)


def package_of(module: str) -> str:
    """The layer-table entry a module belongs to: ``animkit.io.gltf`` -> ``io``, ``animkit._shapes`` -> ``_shapes``,
    the top-level ``animkit/__init__`` -> ``animkit``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "animkit"


def layer_table() -> dict[str, int]:
    """Package -> layer number, read from the table under "## Layers" in docs/design.md."""
    text = DESIGN.read_text(encoding="utf-8")
    section = text.split("\n## Layers\n", 1)[1].split("\n## ", 1)[0]
    layers: dict[str, int] = {}
    for row in re.findall(r"^\|\s*(\d+)\s*\|([^|]*)\|", section, re.M):
        for name in re.findall(r"`([A-Za-z_][\w]*)`", row[1]):
            assert name not in layers, f"docs/design.md puts {name} in two layers"
            layers[name] = int(row[0])
    assert layers, "docs/design.md has no layer table under '## Layers'"
    return layers


LAYERS = layer_table()


def _owner_ok(importer: str, owner: str) -> bool:
    """Whether ``importer`` is inside ``owner`` (the package a private name belongs to)."""
    return importer == owner or importer.startswith(owner + ".")


def _private_violations(imp: Import) -> list[str]:
    out = []
    parts = imp.target.split(".")
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            owner = ".".join(parts[:i])
            if not _owner_ok(imp.source, owner):
                out.append(f"{imp.source}:{imp.line} imports private module {imp.target} (private to {owner})")
            break
    if imp.name and imp.name.startswith("_") and not imp.name.startswith("__"):
        path_is_pkg = MODULES.get(imp.target, (None, False))[1]
        owner = imp.target if path_is_pkg else imp.target.rpartition(".")[0]
        if not _owner_ok(imp.source, owner):
            out.append(f"{imp.source}:{imp.line} imports private name {imp.name} of {imp.target}")
    return out


def test_every_package_is_in_the_layer_table_and_every_entry_exists():
    packages = {package_of(m) for m in MODULES}
    assert packages - set(LAYERS) == set(), "packages missing from the table in docs/design.md"
    assert set(LAYERS) - packages == set(), "table entries with no package in src/animkit"


def test_imports_go_only_to_lower_layers():
    bad = []
    for imports in IMPORTS.values():
        for imp in imports:
            a, b = package_of(imp.source), package_of(imp.target)
            if a != b and LAYERS[b] >= LAYERS[a] and (imp.source, imp.target) not in KNOWN:
                bad.append(f"{imp.source}:{imp.line} (layer {LAYERS[a]}) imports {imp.target} (layer {LAYERS[b]})")
    assert not bad, "imports against the layer table of docs/design.md:\n" + "\n".join(sorted(set(bad)))


def test_known_exceptions_still_exist():
    """Each KNOWN edge must still be in the code (otherwise remove it from the list)."""
    edges = {(i.source, i.target) for imports in IMPORTS.values() for i in imports}
    assert set(KNOWN) <= edges, f"gone, remove from KNOWN: {sorted(set(KNOWN) - edges)}"


def test_no_cycle_between_packages():
    graph: dict[str, set[str]] = defaultdict(set)
    for imports in IMPORTS.values():
        for imp in imports:
            a, b = package_of(imp.source), package_of(imp.target)
            if a != b and (imp.source, imp.target) not in KNOWN:
                graph[a].add(b)
    assert not _cycles(graph), f"package cycles: {_cycles(graph)}"


def test_no_cycle_between_modules():
    graph: dict[str, set[str]] = defaultdict(set)
    where: dict[tuple[str, str], int] = {}
    for imports in IMPORTS.values():
        for imp in imports:
            if not imp.typing_only and imp.target in MODULES and imp.target != imp.source:
                graph[imp.source].add(imp.target)
                where.setdefault((imp.source, imp.target), imp.line)
    cycles = _cycles(graph)
    text = []
    for comp in cycles:
        edges = [f"  {a}:{where[a, b]} -> {b}" for a in sorted(comp) for b in sorted(graph[a]) if b in comp]
        text.append(f"{sorted(comp)}\n" + "\n".join(edges))
    assert not cycles, "module import cycles (function-level imports count):\n" + "\n".join(text)


def test_no_private_name_crosses_a_package():
    bad = [v for imports in IMPORTS.values() for imp in imports for v in _private_violations(imp)]
    # module attributes: ``from animkit.splines import rotation; rotation._helper(...)``
    for module, tree in TREES.items():
        bound = BOUND[module]
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in bound
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                target = bound[node.value.id]
                owner = target if MODULES[target][1] else target.rpartition(".")[0]
                if not _owner_ok(module, owner):
                    bad.append(f"{module}:{node.lineno} uses private {target}.{node.attr}")
    assert not bad, "private names used outside their package:\n" + "\n".join(sorted(set(bad)))


def _cycles(graph: dict[str, set[str]]) -> list[set[str]]:
    """Strongly connected components with more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[set[str]] = []
    counter = 0
    for start in sorted(set(graph) | {b for bs in graph.values() for b in bs}):
        if start in index:
            continue
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.add(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(comp)
    return out


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [{"a", "b", "c"}]),
    ({"a": {"b"}, "b": set()}, []),
    ({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}, [{"a", "b"}, {"c", "d"}]),
])
def test_the_cycle_finder_finds_cycles(graph, expected):
    assert sorted(map(sorted, _cycles(graph))) == sorted(map(sorted, expected))


def test_the_checker_sees_function_level_relative_and_dynamic_imports():
    """Spot checks against lines known to exist, so a parser slip cannot pass every rule by seeing nothing."""
    edges = {(i.source, i.target) for imports in IMPORTS.values() for i in imports}
    assert ("animkit.io", "animkit.io.rigjson") in edges  # the loader table's strings
    assert ("animkit.rig.fk", "animkit.rig.kernels") in edges  # a Kernel's module string
    assert ("animkit.ik.solve", "animkit.ik.solvers.dls") in edges  # f"animkit.ik.solvers.{name}"
    assert any(i.source == "animkit.io.gltf" and i.target == "animkit.io._gltf_write" for i in IMPORTS["animkit.io.gltf"])
    assert any(i.typing_only for imports in IMPORTS.values() for i in imports)
