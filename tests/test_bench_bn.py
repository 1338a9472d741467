"""scripts/bench_bn.py --quick runs every method on one tiny query and writes the keys docs/peers.md reads.

The peers are the ``peers`` extra (pyAgrum, qiskit-machine-learning, pgmpy); without one of them
the script would still run (the row says why), but this smoke test wants every row filled, so it
skips with the missing package named.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "bench_bn.py"
METHODS = {"qbrl", "pyagrum-qbn", "qbayesian", "pgmpy-rejection", "pgmpy-exact"}
ROW_KEYS = {"network", "query", "method", "status", "error", "tvd", "tvd_floor", "samples", "samples_requested",
            "queries_per_sample", "simulator_calls", "sampler_calls", "wall_s", "qubits", "post_selected",
            "posterior"}


def test_bench_bn_quick(tmp_path):
    for mod in ("pgmpy", "pyagrum", "qiskit_machine_learning"):
        pytest.importorskip(mod, reason=f"{mod} (the 'peers' extra) is not installed")
    out = tmp_path / "bn.json"
    proc = subprocess.run([sys.executable, str(SCRIPT), "--quick", "--json", str(out)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    data = json.loads(out.read_text())
    assert set(data) >= {"config", "machine", "versions", "queries", "rows", "summary", "goals"}
    assert data["config"]["quick"] and data["machine"]["cpu_count"] >= 1
    assert {"qiskit", "qiskit-aer", "pyagrum", "qiskit-machine-learning", "pgmpy"} <= set(data["versions"])
    (q,) = data["queries"]
    assert q["p_evidence"] >= 1e-3 and math.isclose(sum(q["exact"].values()), 1.0, abs_tol=1e-9)
    rows = {r["method"]: r for r in data["rows"]}
    assert set(rows) == METHODS
    for r in rows.values():
        assert ROW_KEYS <= set(r), r["method"]
        # the quick query is binary with every method applicable: each row has a TVD (pyAgrum's may
        # be over the few samples its 3 s budget allows, "partial")
        assert r["status"] in ("ok", "partial"), (r["method"], r["status"], r["error"])
        assert isinstance(r["tvd"], float) and 0.0 <= r["tvd"] <= 1.0, r
    assert rows["pgmpy-exact"]["tvd"] == 0.0
    assert rows["qbrl"]["samples"] == data["config"]["samples"]
    for m in ("qbrl", "pyagrum-qbn", "qbayesian"):
        assert rows[m]["simulator_calls"] >= 1 and rows[m]["qubits"] >= 1
    net = data["config"]["networks"][0]
    assert set(data["summary"][net]["methods"]) == METHODS
    assert set(data["summary"][net]["qbrl_vs"]) == {"pyagrum-qbn", "qbayesian"}
