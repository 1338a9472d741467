"""Structure metrics of the qbrl package: import circles, module and function sizes, complexity.

    python scripts/arch_metrics.py [--json] [--root qbrl]

- **import circles**: strongly connected components (more than one module) of the graph of every
  ``import`` in ``qbrl/`` between qbrl modules, lazy imports inside functions included; a
  ``from pkg import name`` where ``pkg/name.py`` exists is an edge to that module as well as
  to ``pkg/__init__``; imports under ``if TYPE_CHECKING:`` (typing only) are not edges;
- **long modules**: more than 400 lines; **long functions**: more than 60 lines (``def`` to
  its last line, docstring and nested functions included);
- **complex functions**: cyclomatic complexity above 12, counted as McCabe does (1 + one per
  ``if``/``elif``/``for``/``while``/``except``/``with``... branch, ternary, comprehension ``if``
  and ``for``, ``assert``, and each extra operand of ``and``/``or``, ``match`` case); a nested
  function is counted on its own.

The tests (``tests/test_architecture.py``) hold the limits; this script prints where they stand.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
from pathlib import Path

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60
COMPLEXITY = 12


def module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_package(root: Path, name: str) -> bool:
    return (root.parent / Path(*name.split(".")) / "__init__.py").exists()


def _exists(root: Path, name: str) -> bool:
    base = root.parent / Path(*name.split("."))
    return base.with_suffix(".py").exists() or (base / "__init__.py").exists()


def _runtime_nodes(tree: ast.AST):
    """Every node of ``tree`` but the bodies of ``if TYPE_CHECKING:`` (imports for typing only)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child.test):
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def imports_of(root: Path, path: Path) -> set[str]:
    """qbrl modules ``path`` imports anywhere in its body (lazy imports included)."""
    me = module_name(root, path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    top = root.name
    out: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == top or a.name.startswith(top + "."):
                    out.add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not (mod == top or mod.startswith(top + ".")):
                continue
            out.add(mod)
            if _is_package(root, mod):
                for a in node.names:
                    sub = f"{mod}.{a.name}"
                    if _exists(root, sub):
                        out.add(sub)
    # importing a.b.c runs a/__init__ and a/b/__init__ too, but those edges are not circles of
    # this module's making; the graph keeps the named modules only
    out.discard(me)
    return {m for m in out if _exists(root, m)}


def circles(root: Path) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), sorted."""
    graph = {module_name(root, p): imports_of(root, p) for p in sorted(root.rglob("*.py"))}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # iterative enough for a package of a few hundred modules
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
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

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in graph:
        if v not in index:
            visit(v)
    return sorted(out)


class _Complexity(ast.NodeVisitor):
    """McCabe complexity of one function body, nested functions and classes left out."""

    def __init__(self) -> None:
        self.n = 1

    def generic_visit(self, node):
        if isinstance(node, (ast.If, ast.For, ast.AsyncFor, ast.While, ast.IfExp, ast.Assert)):
            self.n += 1
        elif isinstance(node, ast.ExceptHandler):
            self.n += 1
        elif isinstance(node, ast.BoolOp):
            self.n += len(node.values) - 1
        elif isinstance(node, ast.comprehension):
            self.n += 1 + len(node.ifs)
        elif isinstance(node, ast.match_case):
            self.n += 1
        elif isinstance(node, (ast.Try,)) and node.orelse:
            self.n += 1
        super().generic_visit(node)

    def visit_FunctionDef(self, node):  # nested: counted on its own
        return

    visit_AsyncFunctionDef = visit_FunctionDef
    visit_Lambda = generic_visit

    def visit_ClassDef(self, node):
        return


def complexity(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    v = _Complexity()
    for stmt in fn.body:
        v.visit(stmt)
    return v.n


def functions(root: Path):
    """``(path, qualified name, line, lines, complexity)`` of every function in the package."""
    def walk(node, prefix, rel):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                yield rel, name, child.lineno, child.end_lineno - child.lineno + 1, complexity(child)
                yield from walk(child, name + ".", rel)
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.", rel)
            else:
                yield from walk(child, prefix, rel)

    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        yield from walk(tree, "", str(path.relative_to(root.parent)))


def metrics(root: Path) -> dict:
    fns = list(functions(root))
    modules = {str(p.relative_to(root.parent)): len(p.read_text(encoding="utf-8").splitlines())
               for p in sorted(root.rglob("*.py"))}
    return {
        "circles": circles(root),
        "long_modules": {m: n for m, n in sorted(modules.items(), key=lambda kv: -kv[1]) if n > MAX_MODULE_LINES},
        "long_functions": [f"{p}:{line} {name} ({n} lines)" for p, name, line, n, _ in
                           sorted(fns, key=lambda f: -f[3]) if n > MAX_FUNCTION_LINES],
        "complex_functions": [f"{p}:{line} {name} (complexity {c})" for p, name, line, _, c in
                              sorted(fns, key=lambda f: -f[4]) if c > COMPLEXITY],
        "limits": {"module_lines": MAX_MODULE_LINES, "function_lines": MAX_FUNCTION_LINES,
                   "complexity": COMPLEXITY},
        "functions": len(fns),
        "modules": len(modules),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1] / "qbrl"))
    ap.add_argument("--json", action="store_true", help="print the metrics as JSON")
    args = ap.parse_args(argv)
    m = metrics(Path(args.root).resolve())
    if args.json:
        print(json.dumps(m, indent=1))
        return 0
    print(f"{m['modules']} modules, {m['functions']} functions")
    for key in ("circles", "long_modules", "long_functions", "complex_functions"):
        items = m[key]
        print(f"{key}: {len(items)}")
        for it in (items.items() if isinstance(items, dict) else items):
            print(f"  {it}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
