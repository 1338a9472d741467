"""Drift test of the committed ``circuits/`` folder: recompile everything and compare with
``circuits/manifest.json`` (resources, exact P(e), layout) and the committed OpenQASM 3 text.

When this fails after an intended change, regenerate with
``python scripts/inspect_circuits.py --write circuits/`` and review the diff.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
import qiskit

from qbrl.compile.inspect import MANIFEST, PAPER_ANCHOR, WRITE_PROBLEMS, write_circuits

ROOT = Path(__file__).resolve().parents[1] / "circuits"
REGEN = "python scripts/inspect_circuits.py --write circuits/"


_FLOAT = re.compile(r"-?\d+\.\d+(?:[eE][-+]?\d+)?")


def _same_qasm(a: str, b: str, rel: float = 1e-12) -> bool:
    """Equal text, with every decimal number equal to ``rel`` (the last digits of an angle depend
    on the machine's floating point, e.g. its BLAS or instruction set)."""
    if _FLOAT.sub("#", a) != _FLOAT.sub("#", b):
        return False
    xs, ys = _FLOAT.findall(a), _FLOAT.findall(b)
    return all(math.isclose(float(x), float(y), rel_tol=rel, abs_tol=1e-13) for x, y in zip(xs, ys))


def _committed():
    return json.loads((ROOT / MANIFEST).read_text())


def test_folder_is_small_and_complete():
    entries = _committed()
    files = {p.name for p in ROOT.glob("*.qasm")}
    assert files == {e["file"] for e in entries}, f"stale or missing .qasm files; run {REGEN}"
    assert sum(p.stat().st_size for p in ROOT.iterdir()) < 2 * 1024 * 1024
    assert {e["problem"] for e in entries} == set(WRITE_PROBLEMS)
    assert len(entries) == 3 * 2 + 4 * 2 + 4 * 6  # every (action, observation) of the three
    for e in entries:
        assert set(e) >= {"file", "problem", "action", "observation", "k", "p_evidence", "evidence_qubits",
                          "evidence_value", "query_qubits", "resources"}
        assert set(e["resources"]) == {"B", "S_e", "S_0", "G", "BG^k"} and e["k"] == 1


@pytest.mark.parametrize("problem", WRITE_PROBLEMS)
def test_recompiled_circuits_match_manifest(problem, tmp_path):
    old = {e["file"]: e for e in _committed() if e["problem"] == problem}
    new = {e["file"]: e for e in write_circuits(tmp_path, problems=(problem,))}
    assert set(new) == set(old), f"queries changed; run {REGEN}"
    hint = ""
    versions = {e["qiskit"] for e in old.values()}
    if versions != {qiskit.__version__}:
        hint = f" (manifest made with qiskit {sorted(versions)}, running {qiskit.__version__})"
    for f, e in new.items():
        o = old[f]
        assert abs(e["p_evidence"] - o["p_evidence"]) < 1e-12, f"{f}: P(e) changed"
        for key in ("evidence_qubits", "evidence_value", "query_qubits", "layout", "ancilla", "num_qubits"):
            assert e[key] == o[key], f"{f}: {key} drifted; run {REGEN}"
        for comp in e["resources"]:
            assert e["resources"][comp] == o["resources"][comp], f"{f}: resources of {comp} drifted{hint}; run {REGEN}"
        assert _same_qasm((tmp_path / f).read_text(), (ROOT / f).read_text()), \
            f"{f}: QASM text drifted{hint}; run {REGEN}"


def test_manifest_records_the_tiger_anchor():
    for e in _committed():
        if e["problem"] == "tiger" and e["action"] == "listen":
            assert e["paper_anchor"]["G"] == PAPER_ANCHOR["G"]
            g = e["resources"]["G"]
            assert e["paper_anchor"]["G_size_ratio"] == round(6373 / g["size"], 1) >= 50


def test_qasm_comparison_tolerates_last_digits_only():
    a = "rz(0.7853981632362490184) q[0];\nrz(-1.5e-3) q[1];"
    assert _same_qasm(a, "rz(0.7853981632362490186) q[0];\nrz(-1.5e-3) q[1];")
    assert not _same_qasm(a, "rz(0.785398163) q[0];\nrz(-1.5e-3) q[1];")
    assert not _same_qasm(a, "rz(0.7853981632362490184) q[1];\nrz(-1.5e-3) q[1];")
