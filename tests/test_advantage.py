"""``qbrl advantage --quick`` end to end (the JSON contract, ratios recomputed from the CSV) and
the law fit on synthetic rows with a known answer."""

from __future__ import annotations

import csv
import json
import math
from collections import defaultdict

import numpy as np
import pytest

from qbrl.cli import main
from qbrl.experiments import advantage as adv

SMALL = "search:bits=2,noise=0.05,mix=1.0"
ROW_KEYS = {"problem", "states", "observations", "qubits", "backend", "runs", "steps", "cost_ratio",
            "weighted_ratio", "c_l_over_q_l", "reward"}


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("advantage")
    rc = main(["advantage", "--quick", "--suite", f"tiger;{SMALL}", "--aer-problems", SMALL, "--runs", "3",
               "--steps", "2", "--aer-runs", "2", "--aer-steps", "2", "--out", str(out), "--workers", "2"])
    assert rc == 0
    return out


def test_json_contract(quick):
    doc = json.loads((quick / "advantage.json").read_text())
    assert set(doc) >= {"rows", "law", "verdict", "statistics", "reward_tests"}
    assert set(doc["law"]) >= {"slope", "slope_sem"}
    assert doc["reward_tests"]["method"] == "holm" and "t_test_holm" in doc["reward_tests"]
    inv = doc["sweep"]["invocations"]
    assert inv[-1]["runs_done"] == doc["sweep"]["runs_done_now"] and doc["sweep"]["wall_s_all"] >= doc["sweep"]["wall_s"]
    rows = doc["rows"]
    assert [(r["problem"], r["backend"]) for r in rows] == [("tiger", "ideal"), (SMALL, "ideal"), (SMALL, "aer")]
    for r in rows:
        assert ROW_KEYS <= set(r)
        assert set(r["cost_ratio"]) == {"exponential", "warm", "optimal", "ceiling"}
        assert set(r["reward"]) == {"classical", "weighted", "proposal", "quantum"}
        assert set(r["cost"]) == {"rejection", "weighting", "proposal", "exact", "quantum"}
        assert r["cost"]["exact"]["queries"] is None and r["cost"]["quantum"]["evaluations"] is None
        assert r["cost"]["quantum"]["cx"] > r["cost"]["quantum"]["queries"] > 0  # every query has CX
        assert r["best_classical"]["estimator"] in ("rejection", "weighting", "proposal")
        best = min(r["cost"][e]["queries"] for e in ("rejection", "weighting", "proposal"))
        assert r["best_classical"]["queries"] == best
        for unit in ("queries", "operations"):
            assert r["verdict"][unit] in ("quantum wins", "quantum loses", "tie")
        for d in r["reward_difference"].values():
            if d["p_value"] is not None:  # None: every paired difference the same (no test)
                assert 0 < d["p_value"] <= 1 and d["p_adjusted"] >= d["p_value"]
        for v in r["reward"].values():
            assert set(v) == {"mean", "sem"}
    tiger, small, aer = rows
    assert (tiger["states"], tiger["observations"], tiger["qubits"]) == (2, 2, 3)
    assert (small["states"], small["observations"], small["qubits"]) == (4, 4, 7)  # + ancilla
    assert (aer["runs"], aer["steps"], small["runs"], small["steps"]) == (2, 2, 3, 2)
    assert aer["cost_ratio"]["warm"] is None and aer["cost_ratio"]["exponential"] > 0
    assert set(aer["ideal_same_runs"]) == {"exponential", "weighted"} and "ideal_same_runs" not in small
    assert aer["executed"]["quantum_samples"]["circuits"] > 0 and aer["executed"]["quantum_samples"]["shots"] > 0
    assert aer["executed"]["quantum_samples"]["simulation_s"] > 0  # Aer reported simulating them
    assert small["omega_eff"] == pytest.approx(small["c_l_over_q_l"] ** 2)
    assert small["c_l_over_q_l"] == pytest.approx(2.0, rel=1e-9)  # 4 equiprobable observations: √4
    for name in ("advantage.md", "advantage.csv", "advantage_ratio_vs_omega.png", "advantage_reward.png"):
        assert (quick / name).stat().st_size > 0


def _per_run(rows, label):
    runs = defaultdict(list)
    for r in rows:
        if r["label"] == label:
            runs[int(r["run"])].append(r)
    return {k: sorted(v, key=lambda r: int(r["t"])) for k, v in sorted(runs.items())}


def _qpe(rs, steps=None):
    rs = rs[:steps] if steps else rs
    q = sum(float(r["belief_queries"]) + float(r["update_queries"]) for r in rs)
    e = sum(float(r["belief_effective"]) + float(r["update_effective"]) for r in rs)
    return q / e


def test_ratios_recomputed_from_csv(quick):
    doc = json.loads((quick / "advantage.json").read_text())
    rows = list(csv.DictReader(open(quick / "advantage.csv", newline="")))
    lab = lambda proto, tag: f"advantage/{SMALL}/{proto}/{tag}"  # noqa: E731
    cl = _per_run(rows, lab("samples", "classical"))
    for row, qtag, steps in ((doc["rows"][1], "quantum-exponential-ideal", None),
                             (doc["rows"][2], "quantum-exponential-aer", 2)):
        qu = _per_run(rows, lab("samples", qtag))
        ratios = [_qpe(cl[r], steps) / _qpe(qu[r], steps) for r in qu]
        assert row["cost_ratio"]["exponential"] == pytest.approx(np.mean(ratios), rel=1e-12)
        assert row["cost_ratio_sem"]["exponential"] == pytest.approx(np.std(ratios, ddof=1) / math.sqrt(len(ratios)))
        we = _per_run(rows, lab("samples", "weighted"))
        w = [_qpe(we[r], steps) / _qpe(qu[r], steps) for r in qu]
        assert row["weighted_ratio"] == pytest.approx(np.mean(w), rel=1e-12)
        pr = _per_run(rows, lab("samples", "proposal"))
        p = [_qpe(pr[r], steps) / _qpe(qu[r], steps) for r in qu]
        assert row["proposal_ratio"] == pytest.approx(np.mean(p), rel=1e-12)
        best = row["best_classical"]["estimator"]
        tag = {"rejection": "classical", "weighting": "weighted", "proposal": "proposal"}[best]
        b = _per_run(rows, lab("samples", tag))
        v = [_qpe(b[r], steps) / _qpe(qu[r], steps) for r in qu]
        assert row["verdict"]["queries_ratio"]["mean"] == pytest.approx(np.mean(v), rel=1e-12)
    # the weighting agent's effective samples are ESS values, not counts: below its positive draws
    we = _per_run(rows, lab("samples", "weighted"))
    eff = sum(float(r["belief_effective"]) for rs in we.values() for r in rs)
    acc = sum(float(r["belief_accepted"]) for rs in we.values() for r in rs)
    assert 0 < eff < acc


def test_fit_law_recovers_a_known_power_law():
    rng = np.random.default_rng(0)
    omega = np.geomspace(2, 2000, 12)
    true = np.sqrt(omega) / 1.9
    rows = [{"backend": "ideal", "omega_eff": o, "cost_ratio": {"exponential": t * math.exp(rng.normal(0, 0.02))},
             "cost_ratio_sem": {"exponential": 0.02 * t}} for o, t in zip(omega, true)]
    law = adv.fit_law(rows)
    assert law["points"] == 12
    assert abs(law["slope"] - 0.5) < 4 * law["slope_sem"] and law["slope_sem"] < 0.02
    assert law["overhead"] == pytest.approx(1.9, rel=0.03)
    assert adv.predicted_ratio(law, 10.0) == pytest.approx(10.0 / 1.9, rel=0.05)
    assert adv.fit_law(rows[:2])["slope"] is None  # two points give no error
    rows.append({"backend": "aer", "omega_eff": 5.0, "cost_ratio": {"exponential": 100.0},
                 "cost_ratio_sem": {"exponential": 1.0}})
    assert adv.fit_law(rows)["points"] == 12  # Aer rows confirm; they are not fitted


def test_suites_and_settings():
    assert adv.suite_problems(["bundled"]) == ("tiger", "robot", "gridworld")
    assert adv.suite_problems(["tiger", "bundled", "x.pomdp"]) == ("tiger", "robot", "gridworld", "x.pomdp")
    assert adv.suite_problems([], quick=True) == adv.QUICK_SUITE
    with pytest.raises(ValueError, match="runs"):
        adv.AdvantageSettings(problems=("tiger",), runs=0)
    with pytest.raises(ValueError, match="fit inside"):
        adv.AdvantageSettings(problems=("tiger",), runs=2, aer_problems=("tiger",), aer_runs=3)
    with pytest.raises(ValueError, match="backend"):
        adv.AdvantageSettings(problems=("tiger",), backend="gpu")
    sweep = adv.advantage_sweep(adv.QUICK)
    labels = [c.label for c in sweep.configs]
    assert len(labels) == len(set(labels))
    assert sweep.configs[0].backend == "aer"  # Aer first: it takes longest


def test_backend_and_schedule_names_come_from_the_registry():
    from qbrl.quantum.registry import backend_names, schedule_names

    assert adv.AER_BACKENDS == backend_names("aer") == ("aer", "aer-mps")
    assert set(adv.SCHEDULES) <= set(schedule_names())  # the map's ratio columns: registered schedules
    assert set(adv.RATIO_KEYS) == set(adv.SCHEDULES)
    with pytest.raises(ValueError, match=r"aer_backend must be one of \('aer', 'aer-mps'\)"):
        adv.AdvantageSettings(problems=("tiger",), aer_backend="ideal")
    assert adv.AdvantageSettings(problems=("tiger",), backend="aer-mps").backend == "aer-mps"


def test_bad_suite_problem_is_named(tmp_path, capsys):
    rc = main(["advantage", "--suite", "no-such-problem", "--out", str(tmp_path / "o")])
    assert rc == 2  # bad input, never an internal error (1)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown problem 'no-such-problem'" in err


def test_script_quick_prints_the_json(tmp_path):
    """``scripts/advantage_map.py --quick --json`` as CI runs it: the default quick map."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "advantage_map.py"
    out = subprocess.run([sys.executable, str(script), "--quick", "--json", "--no-figures", "--workers", "2",
                          "--out", str(tmp_path / "q")], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert [r["problem"] for r in doc["rows"] if r["backend"] == "ideal"] == list(adv.QUICK_SUITE)
    assert [r["backend"] for r in doc["rows"]].count("aer") == 1
    assert doc["law"]["points"] >= 3 and doc["law"]["slope"] is not None


def test_big_problems_run_fewer_runs():
    s = adv.AdvantageSettings(problems=("tiger", "search:bits=9,noise=0.01,mix=1.0"), runs=8, big_states=300,
                              big_runs=3)
    sweep = adv.advantage_sweep(s, {"tiger": 2, "search:bits=9,noise=0.01,mix=1.0": 512})
    runs = {c.problem: c.runs for c in sweep.configs}
    assert runs == {"tiger": None, "search:bits=9,noise=0.01,mix=1.0": 3}
    assert len({c.hash() for c in sweep.configs}) == len(sweep.configs)


def test_verdict_rule_and_held_out_rows(quick):
    from qbrl.experiments.verdict import _interval_verdict

    assert _interval_verdict(np.array([2.1, 2.3, 1.9, 2.2]))[0] == "quantum wins"
    assert _interval_verdict(np.array([0.2, 0.25, 0.3]))[0] == "quantum loses"
    word, iv = _interval_verdict(np.array([0.5, 1.6, 1.1]))
    assert word == "tie" and iv["dof"] == 2 and iv["low"] < 1 < iv["high"]
    assert adv.held_out("static:bits=4,read=3") and adv.held_out("x/y.POMDP") and not adv.held_out("search:bits=3")
    doc = json.loads((quick / "advantage.json").read_text())
    fitted = [r for r in doc["rows"] if r["backend"] == "ideal" and not adv.held_out(r["problem"])
              and r["omega_eff"] > 1 and r["cost_ratio"]["exponential"]]
    assert doc["law"]["points"] == len(fitted)  # the held-out rows are predicted, never fitted
