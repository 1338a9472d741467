"""Imports flow one way: model → problems → exact/sampling → compile → quantum → planning →
experiments/theory → cli/commands/plots. A module may import its own layer or lower ones only."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "qbrl"
LAYER = {
    "errors": 0, "rng": 0, "derived": 0, "stats": 0, "variables": 0, "model": 0, "validation": 0, "guards": 0,
    "io": 0,
    "problems": 1,
    "exact": 2, "evaluations": 2, "sampling": 3,
    "compile": 4,
    "quantum": 5,
    "planning": 6, "bn": 6,
    "theory": 7, "experiments": 7,
    "plots": 8, "commands": 9, "cli": 9,
}


def _top(module: str) -> str:
    return module.split(".")[0]


def test_import_direction():
    bad = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = rel.parts
        if parts == ("__init__",):
            continue
        own = parts[0]
        assert own in LAYER, f"module qbrl/{rel} is in no layer; add it to LAYER"
        pkg = list(parts[:-1]) if parts[-1] != "__init__" else list(parts[:-1])
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg[: len(pkg) - (node.level - 1)] if node.level > 1 else pkg
                    mod = ".".join(base + ([node.module] if node.module else []))
                    if not mod:  # "from .. import x" at the package root
                        targets = [a.name for a in node.names]
                    else:
                        targets = [mod] if node.module or base else [a.name for a in node.names]
                elif node.module and node.module.startswith("qbrl."):
                    targets = [node.module[5:]]
            elif isinstance(node, ast.Import):
                targets = [a.name[5:] for a in node.names if a.name.startswith("qbrl.")]
            for t in targets:
                top = _top(t)
                if top in LAYER and LAYER[top] > LAYER[own]:
                    bad.append(f"qbrl/{rel}.py imports {t} (layer {LAYER[top]} > {LAYER[own]})")
    assert not bad, "\n".join(bad)


def test_no_upper_layer_caches_on_the_model():
    """The network is a pure value: no layer stores derived data on it (each owns a
    qbrl.derived.DerivedCache or a CompileCache); only model.py touches its own ``_own`` values."""
    bad = []
    for path in ROOT.rglob("*.py"):
        if path.name == "model.py":
            continue
        text = path.read_text()
        for needle in (".memo(", "._own", "._memo", "setattr(ddn", "ddn.__dict__"):
            if needle in text:
                bad.append(f"qbrl/{path.relative_to(ROOT)} uses {needle!r}")
    assert not bad, "\n".join(bad)
    from qbrl.model import DynamicDecisionNetwork

    assert not hasattr(DynamicDecisionNetwork, "memo")


def _metrics():
    import importlib.util

    path = ROOT.parent / "scripts" / "arch_metrics.py"
    spec = importlib.util.spec_from_file_location("arch_metrics", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.metrics(ROOT)


METRICS = _metrics()
MAX_COMPLEX = 0  # functions above complexity 12 (issue 17: 53 -> none)


def test_no_import_circles_lazy_imports_included():
    """``python scripts/arch_metrics.py`` lists them; an import inside a function counts."""
    assert METRICS["circles"] == []


def test_no_module_over_400_lines():
    assert METRICS["long_modules"] == {}


def test_no_function_over_60_lines():
    assert METRICS["long_functions"] == []


def test_few_complex_functions():
    assert len(METRICS["complex_functions"]) <= MAX_COMPLEX, "\n".join(METRICS["complex_functions"])


def test_the_metric_counts_what_it_says():
    """The counter finds a known circle, a long and a complex function in a tree made for it."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        pkg = Path(tmp) / "pkg"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        (pkg / "a.py").write_text("def f():\n    from . import b\n    return b\n")
        (pkg / "b.py").write_text("from .a import f\n")
        branches = "".join(f"    if x == {i}:\n        return {i}\n" for i in range(13))
        (pkg / "c.py").write_text("def g(x):\n" + branches + "    return -1\n" + "\n" * 400)
        import importlib.util

        spec = importlib.util.spec_from_file_location("arch_metrics", ROOT.parent / "scripts" / "arch_metrics.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        m = mod.metrics(pkg)
    assert m["circles"] == [["pkg.a", "pkg.b"]]
    assert list(m["long_modules"]) == ["pkg/c.py"]
    assert m["complex_functions"] == ["pkg/c.py:1 g (complexity 14)"]
    assert m["long_functions"] == []  # 28 lines


STRING_DISPATCH = re.compile(r"\b(backend|schedule)\s*(==|!=)\s*[\"']|[\"'][\w-]+[\"']\s+in\s+[\w.]*backend\b"
                             r"|\.backend\s+(not\s+)?in\s*\(")
NAME_EDGES = {"commands", "cli.py", "quantum/registry.py", "planning/names.py"}  # where names become objects


def test_no_string_dispatch_below_the_edges():
    """Backend and schedule names are compared only where they enter (the CLI, the registry,
    the planner's names edge); below, code holds objects and reads their fields."""
    bad = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.split("/")[0] in NAME_EDGES or rel in NAME_EDGES:
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if STRING_DISPATCH.search(line.split("#")[0]):
                bad.append(f"qbrl/{rel}:{i}: {line.strip()}")
    assert not bad, "\n".join(bad)
