"""scripts/bench_noise.py's advantage rows: the exact per-effective-sample costs of the classical
estimators against Monte Carlo, the typical observation, and the error budget's bisection."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import qbrl
from qbrl.planning.tables import dense_tables
from qbrl.sampling import weighted_sample

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_noise.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_noise_adv", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _mc_ess_per_query(draw, runs: int, n: int) -> tuple[float, float]:
    """Mean and standard error over ``runs`` of ESS/n, ``draw(i)`` giving run i's weights or ESS."""
    vals = np.array([draw(i) / n for i in range(runs)])
    return float(vals.mean()), float(vals.std(ddof=1) / math.sqrt(runs))


@pytest.mark.parametrize("problem, belief, action, observation", [
    ("tiger", [0.3, 0.7], "listen", "hear-door-1"),
    ("search:bits=2,noise=0.1,mix=0.5", None, 0, None),  # s' ~ T matters here: weighting != proposal
])
def test_per_ess_formulas_match_monte_carlo(bench, problem, belief, action, observation):
    ddn = qbrl.load(problem)
    tables = dense_tables(ddn)
    b = np.asarray(ddn.initial_belief() if belief is None else belief, dtype=float).reshape(-1)
    a = ddn.action_index(action)
    o = bench.typical_observation(b @ tables.O[a]) if observation is None else ddn.observation_index(observation)
    costs = bench.per_ess_costs(tables, b, a, o)
    assert costs["proposal"] <= costs["weighting"] + 1e-12 <= costs["rejection"] + 2e-12
    assert costs["p"] == pytest.approx(float(b @ tables.O[a, :, o]))
    runs, n = 24, 4000

    def lw(i):  # the library's likelihood weighting at a fixed budget: ESS / N
        _, _, st = weighted_sample(ddn, b.reshape(ddn.state_shape), a, o, budget=n, rng=1000 + i)
        assert st.queries == n
        return st.ess

    mean, se = _mc_ess_per_query(lw, runs, n)
    assert se > 0
    assert abs(mean - 1 / costs["weighting"]) <= 3 * se, (mean, se, 1 / costs["weighting"])

    gen = np.random.default_rng(7)

    def proposal(i):  # s ~ b, w = P(o | s, a)
        w = tables.O[a, gen.choice(b.size, size=n, p=b), o]
        return w.sum() ** 2 / np.dot(w, w)

    mean, se = _mc_ess_per_query(proposal, runs, n)
    assert abs(mean - 1 / costs["proposal"]) <= 3 * max(se, 1e-12), (mean, se, 1 / costs["proposal"])


def test_typical_observation_is_the_weighted_median(bench):
    assert bench.typical_observation([0.1, 0.6, 0.3]) == 1  # sorted 0.1, 0.3 | 0.6: 0.6 reaches 1/2
    assert bench.typical_observation([0.4, 0.05, 0.3, 0.25]) == 2  # 0.05, 0.25, 0.3 -> 0.6 >= 0.5
    assert bench.typical_observation([0.25] * 4) == 1  # ties in index order: cumulative 0.5 at the 2nd


def test_error_budget_is_consistent(bench):
    row = bench.advantage_row("search:bits=2,noise=0.01,mix=1.0")
    rej, p = row["queries_classical"], row["p_evidence"]
    lo, hi = row["error_budget_2q"], row["error_budget_2q_above"]
    assert lo is not None and hi is not None and 1 < hi / lo <= 1 + bench.BUDGET_REL + 1e-9
    ddn = qbrl.load(row["problem"])
    at, above = bench.quantum_point(ddn, lo, p), bench.quantum_point(ddn, hi, p)
    assert bench.beats(at, rej)
    assert not bench.beats(above, rej)  # just above the budget: not better than rejection at TVD <= 0.05
    for pt in row["grid"]:
        assert pt["beats_rejection"] == (pt["error_2q"] <= lo)
    # best classical: the evidence-aware proposal needs 1 query per effective sample here
    assert row["best_classical"]["name"] == "proposal" and row["best_classical"]["queries"] == pytest.approx(1.0)
    assert row["error_budget_2q_best"] is None and "quantum needs >= 1" in row["why_best"]
