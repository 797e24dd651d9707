"""The package's architecture: floors without upward imports, no import cycle, no private name
imported from another module.

- The floors (core below features below the CLI) are import-linter contracts in pyproject.toml
  (``[tool.importlinter]``): a ``layers`` contract and an ``acyclic_siblings`` contract, run
  here through import-linter's own entry point (``lint-imports`` does the same).
- A cycle anywhere among pp3rss's modules (a package's ``__init__`` included, function-local
  imports included: grimp reads every import statement) fails :func:`test_no_import_cycle`,
  which looks for the strongly connected components of grimp's import graph (the contracts
  above see cycles between siblings only, not one between a package and its own child).
- :func:`test_no_private_name_imported` reads every ``from pp3rss.x import _y``.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import grimp        # import-linter's graph; both are in the test extra (missing: this fails)
from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]
SRC = Path(__import__("pp3rss").__file__).resolve().parent


#: private names one module may import from another, and why (none but the CLI's helpers)
PRIVATE_ALLOWED = {
    # the CLI's shared argument helpers, imported by every command module of pp3rss.cli
    ("pp3rss.cli.common", name) for name in
    ("_about", "_add_robot", "_info", "_robot", "_writable", "_writable_data")
}


def cycles(graph):
    """The import cycles of a grimp graph: its strongly connected components of more than one
    module (Tarjan's algorithm, iterative), each a sorted list, sorted."""
    modules = sorted(graph.modules)
    succ = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in modules}
    index, low, on, stack, out, counter = {}, {}, set(), [], [], 0
    for root in modules:
        if root in index:
            continue
        work = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = counter
                counter += 1
                stack.append(v)
                on.add(v)
            for j in range(i, len(succ[v])):
                w = succ[v][j]
                if w not in index:
                    work += [(v, j + 1), (w, 0)]
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[v])
    return sorted(out)


def describe(graph, comp):
    """One line per import of a cycle: importer -> imported (line numbers)."""
    lines = []
    members = set(comp)
    for m in comp:
        for w in sorted(graph.find_modules_directly_imported_by(m) & members):
            where = graph.get_import_details(importer=m, imported=w)
            lines.append(f"  {m} -> {w} (line {', '.join(str(d['line_number']) for d in where)})")
    return "\n".join(lines) + "\n"


def test_import_contracts():
    """The import-linter contracts of pyproject.toml hold (floors, acyclic siblings)."""
    code = lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True,
                        no_logo=True)
    assert code == 0, "import-linter: a contract of pyproject.toml is broken (output above)"


def test_no_import_cycle():
    graph = grimp.build_graph("pp3rss", cache_dir=None)
    found = cycles(graph)
    assert not found, "import cycles among pp3rss's modules:\n" + "\n".join(
        describe(graph, c) for c in found)


def test_cycle_check_can_fail(tmp_path, monkeypatch):
    """The cycle check finds a cycle hidden in a function-local import, and one between a
    package and its child (a copy of a tiny package, not pp3rss)."""
    pkg = tmp_path / "cyc"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from .b import f\n")
    (pkg / "a.py").write_text("X = 1\n")
    (pkg / "b.py").write_text("from .a import X\n\ndef f():\n    from .c import g\n    return g()\n")
    (pkg / "c.py").write_text("from . import b\n\ndef g():\n    return 2\n")
    (pkg / "sub" / "__init__.py").write_text("from .d import Y\n")
    (pkg / "sub" / "d.py").write_text("import cyc.sub\nY = 3\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    graph = grimp.build_graph("cyc", cache_dir=None)
    assert cycles(graph) == [["cyc.b", "cyc.c"], ["cyc.sub", "cyc.sub.d"]]


def _module_name(path):
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts), path.name == "__init__.py"


def private_imports():
    """(importer, line, module, name) of every private name imported from another module."""
    out = []
    for path in sorted(SRC.rglob("*.py")):
        module, is_pkg = _module_name(path)
        package = module if is_pkg else module.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "pp3rss":
                continue
            for alias in node.names:
                name = alias.name
                if name.startswith("_") and not name.startswith("__") \
                        and (target, name) not in PRIVATE_ALLOWED:
                    out.append((module, node.lineno, target, name))
    return out


def test_no_private_name_imported():
    found = private_imports()
    assert not found, "private names imported from another module:\n" + "\n".join(
        f"  {m}:{line}: from {t} import {n}" for m, line, t, n in found)


if __name__ == "__main__":          # pragma: no cover - a quick look at the graph
    g = grimp.build_graph("pp3rss", cache_dir=None)
    for c in cycles(g):
        print(c)
    sys.exit(0)
