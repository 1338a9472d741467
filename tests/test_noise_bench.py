"""scripts/bench_noise.py --quick runs end to end and reports the issue's JSON keys."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_noise.py"
ROW_KEYS = {"backend", "error_2q", "p", "k", "acceptance", "acceptance_ideal", "tvd", "queries_per_sample"}
SUMMARY_KEYS = {"error_2q", "p", "gain_vs_classical", "tvd", "aware_vs_best_fixed"}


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
