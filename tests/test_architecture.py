"""Imports flow one way: model → problems → exact/sampling → compile → quantum → planning →
experiments/theory → cli/commands/plots. A module may import its own layer or lower ones only."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "qbrl"
LAYER = {
    "errors": 0, "rng": 0, "derived": 0, "stats": 0, "variables": 0, "model": 0, "guards": 0, "io": 0,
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
