"""scripts/bench_noise.py --quick runs end to end and reports the issue's JSON keys."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_noise.py"
ROW_KEYS = {"backend", "error_2q", "p", "k", "acceptance", "acceptance_ideal", "tvd", "queries_per_sample"}
SUMMARY_KEYS = {"error_2q", "p", "gain_vs_classical", "tvd", "aware_vs_best_fixed"}
ADV_KEYS = {"model", "problem", "qubits", "cx_b", "cx_per_iteration", "p_evidence", "queries_classical",
            "queries_weighted", "queries_proposal", "best_classical", "grid", "error_budget_2q",
            "error_budget_2q_best"}
GRID_KEYS = {"error_2q", "fidelity_g", "k", "queries_per_sample", "tvd_bound", "beats_rejection", "beats_best"}
AER_KEYS = {"model", "problem", "error_2q", "k", "acceptance", "acceptance_model", "tvd", "tvd_bound_model",
            "queries_per_sample", "queries_per_sample_model"}


def test_bench_noise_quick(capsys, tmp_path):
    spec = importlib.util.spec_from_file_location("bench_noise", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    png = tmp_path / "noise.png"
    assert mod.main(["--quick", "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rows"] and all(ROW_KEYS <= set(r) for r in out["rows"])
    assert SUMMARY_KEYS <= set(out["summary"])
    s = out["summary"]
    assert s["error_2q"] == 2e-3 and s["p"] == 0.02
    # the noiseless rows follow the ideal law (loosely here; tests/test_noise.py tests it exactly)
    for r in out["rows"]:
        if r["error_2q"] == 0 and r["schedule"] == "fixed":
            assert abs(r["acceptance"] - r["acceptance_ideal"]) < 0.05
    assert png.stat().st_size > 10_000

    # advantage rows (the calibration model and its Aer-noise check on the quick 10-qubit problem)
    cal = [r for r in out["advantage_rows"] if r["model"] == "calibration"]
    aer = [r for r in out["advantage_rows"] if r["model"] == "aer-noise"]
    assert len(cal) == 1 and cal[0]["qubits"] == 10 and ADV_KEYS <= set(cal[0])
    assert aer and all(AER_KEYS <= set(r) for r in aer)
    row = cal[0]
    assert all(GRID_KEYS <= set(pt) for pt in row["grid"]) and row["grid"][0]["error_2q"] == 0
    assert row["queries_proposal"] <= row["queries_weighted"] <= row["queries_classical"]
    assert abs(row["queries_classical"] * row["p_evidence"] - 1) < 1e-9
    budget = row["error_budget_2q"]
    assert budget is not None and row["error_budget_2q_above"] / budget <= 1.05 + 1e-9
    for pt in row["grid"]:  # monotone-consistent: wins up to the budget, no win above it
        assert pt["beats_rejection"] == (pt["error_2q"] <= budget)
        if pt["error_2q"] > budget:
            assert not (pt["k"] >= 1 and pt["tvd_bound"] <= 0.05 and pt["queries_per_sample"] < row["queries_classical"])
    assert row["error_budget_2q_best"] is None and row["why_best"]
    adv = out["advantage_summary"]
    assert set(adv["problems"]) == {row["problem"]} and "any_keeps_2x_at_1e-3" in adv
    s = adv["problems"][row["problem"]]
    assert s["error_budget_2q"] == budget and ("why" in s) == (not s["keeps_2x_at_1e-3"])
    for d in adv["devices"]:  # present when the ibm extra is installed
        assert {"name", "median_2q_error", "within_budget"} <= set(d)
        assert d["within_budget"][row["problem"]] == (d["median_2q_error"] <= budget)
