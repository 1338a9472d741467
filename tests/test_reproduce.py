"""``qbrl reproduce --quick`` end to end: every output file, and the table recomputed from the CSV.

The recomputation below uses only ``csv`` and ``statistics`` on the raw rows (no numpy, no code
of ``qbrl.commands.reproduce``): an independent path to the same numbers.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import statistics
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

from qbrl.cli import main

pytest.importorskip("matplotlib")

ROOT = Path(__file__).resolve().parents[1]
FIGS = ["fig1_cost_vs_p", "fig2_reward_difference", "fig3_cost_difference", "fig4_cost_vs_reward"]


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rc = main(["reproduce", "--quick", "--out", str(out), "--figures", str(out / "figs"), "--workers", "2",
               "--no-progress"])
    assert rc == 0
    return out


def _runs(rows, label):
    """{run: [rows ordered by t]} of one configuration label."""
    by = defaultdict(list)
    for r in rows:
        if r["label"] == label:
            by[int(r["run"])].append(r)
    assert by, label
    return {k: sorted(v, key=lambda r: int(r["t"])) for k, v in sorted(by.items())}


def _mean_sem(xs):
    return statistics.fmean(xs), (statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else None)


def _cost(rs, steps=None):
    rs = rs[:steps] if steps else rs
    q = sum(int(r["belief_queries"]) + int(r["update_queries"]) for r in rs)
    a = sum(int(r["belief_accepted"]) + int(r["update_accepted"]) for r in rs)
    return q / a


def test_quick_writes_every_output(quick):
    for name in ("table.md", "table.json", "sweep.csv", "sweep.runs.csv"):
        assert (quick / name).stat().st_size > 0, name
    for fig in FIGS:
        for suffix in ("", "_emulated"):
            png = quick / "figs" / f"{fig}{suffix}.png"
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png
    md = (quick / "table.md").read_text()
    assert "| tiger | 2 | 3 | 2 | 3 | 2 | 5 | 1.5 |" in md and "| robot | 4 | 4 | 2 | 4 | 2 | 50 | 2.7 |" in md
    meta = json.loads((quick / "table.json").read_text())
    assert meta["sweep"]["runs_total"] == len(list(csv.DictReader(open(quick / "sweep.runs.csv"))))
    assert meta["sweep"]["run_wall_s_aer"] > 0


def test_table_recomputed_from_csv(quick):
    rows = list(csv.DictReader(open(quick / "sweep.csv", newline="")))
    table = json.loads((quick / "table.json").read_text())["table"]
    for pr, l0 in (("tiger", 5), ("robot", 50)):
        got = table[pr]["measured"]
        lab = lambda proto, agent, extra="", pr=pr, l0=l0: f"{pr}/{proto}/{agent}{extra}/l={l0}"
        # final cumulative rewards: the last row of each run; and their sum re-added from per-step rewards
        for key, label in (("reward_classical", lab("budget", "classical")),
                           ("reward_quantum", lab("budget", "quantum", "-ideal")),
                           ("reward_emulated", lab("samples", "emulated")),
                           ("reward_exact", lab("samples", "exact")),
                           ("reward_quantum_aer", lab("budget", "quantum", "-aer"))):
            runs = _runs(rows, label)
            finals = [sum(float(r["reward"]) for r in rs) for rs in runs.values()]
            mean, sem = _mean_sem(finals)
            assert got[key]["n"] == len(finals)
            assert math.isclose(got[key]["mean"], mean, abs_tol=1e-9), (pr, key)
            assert (got[key]["sem"] is None) == (sem is None)
            if sem is not None:
                assert math.isclose(got[key]["sem"], sem, abs_tol=1e-9), (pr, key)
        classical = _runs(rows, lab("samples", "classical"))
        ideal = [sum(float(r["c_l_exact"]) for r in rs) / sum(float(r["q_l_exact"]) for r in rs)
                 for rs in classical.values()]
        assert math.isclose(got["ideal_ratio"]["mean"], statistics.fmean(ideal), rel_tol=1e-12)
        for key, extra in (("cost_ratio", "-ideal"), ("cost_ratio_other_schedule", "-ideal+optimal"),
                           ("cost_ratio_aer", "-aer")):
            mine = _runs(rows, lab("samples", "quantum", extra))
            steps = len(next(iter(mine.values())))
            ratios = [_cost(classical[r], steps) / _cost(rs) for r, rs in mine.items()]
            assert got[key]["n"] == len(ratios)
            assert math.isclose(got[key]["mean"], statistics.fmean(ratios), rel_tol=1e-12), (pr, key)
        # paired differences: A − B per run on their common runs and steps (same environment stream)
        for key, a, b in (("reward_diff_quantum_classical", lab("budget", "quantum", "-ideal"), lab("budget", "classical")),
                          ("reward_diff_emulated_classical_samples", lab("samples", "emulated"), lab("samples", "classical")),
                          ("reward_diff_quantum_aer_classical", lab("budget", "quantum", "-aer"), lab("budget", "classical")),
                          ("reward_diff_quantum_aer_ideal", lab("budget", "quantum", "-aer"), lab("budget", "quantum", "-ideal"))):
            ra, rb = _runs(rows, a), _runs(rows, b)
            steps = min(len(next(iter(ra.values()))), len(next(iter(rb.values()))))
            diffs = [sum(float(r["reward"]) for r in ra[k][:steps]) - sum(float(r["reward"]) for r in rb[k][:steps])
                     for k in sorted(set(ra) & set(rb))]
            mean, sem = _mean_sem(diffs)
            assert got[key]["n"] == len(diffs)
            assert math.isclose(got[key]["mean"], mean, abs_tol=1e-9), (pr, key)
            if sem is not None:
                assert math.isclose(got[key]["sem"], sem, abs_tol=1e-9), (pr, key)
        # the paper's values are reproduced verbatim beside ours
        assert table[pr]["paper"]["ratio"] == {"tiger": 1.5, "robot": 2.7}[pr]


def test_rerun_resumes_everything(quick, capsys):
    before = (quick / "sweep.csv").read_bytes()
    rc = main(["reproduce", "--quick", "--out", str(quick), "--figures", str(quick / "figs"),
               "--scheduler", "serial", "--bench-json", str(_bench_json(quick))])
    assert rc == 0
    assert "0 runs now" in capsys.readouterr().out
    assert (quick / "sweep.csv").read_bytes() == before


def _bench_json(out: Path) -> Path:
    path = out / "bench.json"
    path.write_text(json.dumps({"backend": "aer", "points": [
        {"method": "classical", "p": 0.5, "queries_per_accepted": 2.0, "stderr": 0.1, "limit": 2.0},
        {"method": "classical", "p": 0.1, "queries_per_accepted": 10.0, "stderr": 0.5, "limit": 4.44}]}))
    return path


def test_bad_input_is_one_clean_error(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce_paper.py"), "--quick",
                           "--problems", "gridworld", "--out", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "unknown problem 'gridworld'" in proc.stderr and "Traceback" not in proc.stderr
    assert main(["reproduce", "--quick", "--runs", "0", "--out", str(tmp_path)]) == 2


def _args(argv):
    import argparse

    from qbrl.commands.reproduce import add_arguments

    p = argparse.ArgumentParser()
    add_arguments(p)
    return p.parse_args(argv)


def test_settings_are_frozen_presets_replaced_by_flags():
    from qbrl.commands.reproduce import FULL, QUICK, settings

    s = settings(_args(["--quick", "--runs", "2", "--aer-runs", "9", "--seed", "3"]))
    assert s == dataclasses.replace(QUICK, runs=2, aer_runs=2, seed=3)  # the Aer subset is clipped to runs
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.runs = 5  # type: ignore[misc]
    assert FULL.to_json()["fig2_samples"] == [5, 15, 50, 100]
    for bad in (["--runs", "0"], ["--problems", "gridworld"], ["--backend", "aer"], ["--seed", "-1"]):
        with pytest.raises(ValueError):
            settings(_args(["--quick", *bad]))


def test_configurations_are_keys_with_the_sweeps_labels():
    from qbrl.commands.reproduce_data import FULL, QUICK, Config, configurations

    cfgs = configurations(FULL)
    assert len(cfgs) == len(set(cfgs)) == 42  # the full sweep's 42 configurations, each once
    labels = [c.label for c in cfgs]
    assert len(set(labels)) == len(labels)
    assert Config("tiger", "samples", "quantum", 5, "ideal", "optimal").label == "tiger/samples/quantum-ideal+optimal/l=5"
    assert Config("robot", "budget", "classical", 50).label == "robot/budget/classical/l=50"
    assert cfgs[0] == Config("tiger", "samples", "quantum", 5, "aer")  # the Aer subset first
    assert {c for c in configurations(QUICK) if c.aer} == {
        Config(p, proto, "quantum", n, "aer") for p, n in (("tiger", 5), ("robot", 50)) for proto in ("samples", "budget")}
    with pytest.raises(ValueError, match="backend"):
        Config("tiger", "samples", "classical", 5, "ideal")


def test_reproduction_modules_import_one_way():
    """reproduce_data is the shared typed data (standard library and the import-light names
    registry only); the table and figure modules import it, never the command module (no circle)."""
    import ast

    pkg = ROOT / "qbrl" / "commands"
    for name in ("reproduce_data", "reproduce_table", "reproduce_figures"):
        tree = ast.parse((pkg / f"{name}.py").read_text())
        mods = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level}
        assert "reproduce" not in mods, name
        if name == "reproduce_data":
            assert mods <= {"quantum.registry"} and not any(isinstance(n, ast.Import) for n in ast.walk(tree))
