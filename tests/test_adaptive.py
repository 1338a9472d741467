"""The adaptive schedule (qbrl.quantum.adaptive) and observation="shots" (qbrl.planning).

Exact in law: accepted samples against the exact posterior by a chi-square test (p-value above
1e-3, fixed seeds) on ideal and Aer. Cost: queries per accepted sample against C*(p) at unknown
P(e). The planner: P̂(o | b, a) read from the belief updates' shots.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

import qbrl
from qbrl.exact import belief_update, observation_probabilities
from qbrl.experiments import make_agent
from qbrl.planning import LookaheadPlanner
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import (
    Adaptive,
    BeliefQuery,
    QuantumSampler,
    cost_limit,
    make_schedule,
    rejection_sample,
    sample_many,
)

SIGNIFICANCE = 1e-3
RICH = "random:states=4,obs=3,max_parents=2,concentration=0.1,seed=1"  # 16 states, P(o=4 | b0, a=0) = 0.021


def test_make_schedule_passes_options():
    s = make_schedule("adaptive", growth=0.5, min_round=2)
    assert isinstance(s, Adaptive) and s.growth == 0.5 and s.min_round == 2
    assert make_schedule("exponential", lam=1.5).lam == 1.5
    with pytest.raises(ValueError, match="unknown schedule"):
        make_schedule("fastest")
    with pytest.raises(ValueError):
        Adaptive(lam=1.0)


def _chi2(samples: np.ndarray, ddn, exact: np.ndarray) -> float:
    idx = np.ravel_multi_index(tuple(samples.T), ddn.state_shape)
    counts = np.bincount(idx, minlength=exact.size).astype(float)
    exp = exact * counts.sum()
    big = exp >= 5  # cells with expected counts below 5 are pooled into one
    obs_c = np.append(counts[big], counts[~big].sum())
    exp_c = np.append(exp[big], exp[~big].sum())
    keep = exp_c > 0
    return float(sps.chisquare(obs_c[keep], exp_c[keep]).pvalue)


@pytest.mark.parametrize(("backend", "n"), [("ideal", 3000), ("aer", 400)])
def test_adaptive_samples_are_exact(backend, n):
    d = qbrl.load(RICH)
    b = d.initial_belief()
    s, st = rejection_sample(d, b, 0, 4, accepted=n, schedule="adaptive", backend=backend, rng=11)
    assert s.shape[0] == n and st.accepted == n
    assert max(st.k_counts) >= 1  # it did amplify
    assert st.queries == sum((2 * k + 1) * c for k, c in st.k_histogram)  # every shot charged
    exact = belief_update(d, b, 0, 4).reshape(-1)
    assert _chi2(s, d, exact) > SIGNIFICANCE


def test_adaptive_budget_mode_spends_exactly_and_stays_exact():
    d = qbrl.load(RICH)
    b = d.initial_belief()
    qs = [BeliefQuery(d, b, 0, 4, budget=3000) for _ in range(8)]
    res = sample_many(qs, QuantumSampler.from_names("ideal", "adaptive"), rng=4)
    assert all(st.queries == 3000 for _, st in res)
    s = np.concatenate([x for x, _ in res])
    assert _chi2(s, d, belief_update(d, b, 0, 4).reshape(-1)) > SIGNIFICANCE


@pytest.mark.parametrize("p", [1e-3, 1e-2, 0.1])
def test_adaptive_cost_near_the_limit(p):
    """Measured ratio of queries per accepted sample to C*(p), l = 10 per query, P(e) not given:
    the goal is <= 1.3; the mean over 200 queries plus 3 standard errors must stay below it."""
    d = evidence_chain(p)
    qs = [BeliefQuery(d, d.initial_belief(), 0, 1, accepted=10) for _ in range(200)]
    res = sample_many(qs, QuantumSampler.from_names("ideal", "adaptive"), rng=7)
    per = np.array([st.queries / st.accepted for _, st in res]) / cost_limit(p)
    assert per.mean() + 3 * per.std(ddof=1) / math.sqrt(per.size) < 1.3


def test_adaptive_carries_its_state_across_samples():
    # exploration (exponential search from m = 1) happens once per query, not once per sample:
    # later samples run as a stream at the planned k
    d = evidence_chain(1e-3)
    _, st = rejection_sample(d, d.initial_belief(), 0, 1, accepted=40, schedule="adaptive", backend="ideal", rng=2)
    hist = st.k_counts
    assert hist.get(0, 0) < 10  # exponential search restarted per sample would spend ~40 shots at k = 0
    k_star = max(hist, key=hist.get)
    assert 10 <= k_star <= 30  # optimal_k(1e-3) = 18


# ---------------------------------------------------------------------------------- observation="shots"
@pytest.mark.parametrize("belief", ["quantum", "classical"])
def test_planner_reads_observation_probabilities_from_shots(belief):
    d = qbrl.load("tiger")
    kw = {"backend": "ideal", "schedule": "adaptive"} if belief == "quantum" else {}
    pl = LookaheadPlanner.from_names(d, 2, observation="shots", belief=belief, samples={"belief": 20}, **kw)
    r = pl.plan(d.initial_belief(), rng=0)
    assert r.stats["observation"].queries == 0
    np.testing.assert_allclose(r.root_observation.sum(axis=1), 1.0)
    exact = np.stack([observation_probabilities(d, d.initial_belief(), a).reshape(-1) for a in range(d.n_actions)])
    assert np.all((r.root_observation > 0) == (exact > 0))
    assert pl.update(d.initial_belief(), 0, 0, rng=1).observation_stats.queries == 0


def test_shots_observation_refuses_what_has_no_shots():
    d = qbrl.load("tiger")
    with pytest.raises(ValueError, match="shots"):
        LookaheadPlanner.from_names(d, 2, observation="shots", belief="weighted", samples=5)
    with pytest.raises(ValueError, match="auto"):
        LookaheadPlanner.from_names(d, 2, observation="shots", belief="quantum", backend="ideal", samples=5, budget="auto")
    with pytest.raises(ValueError, match="shots"):
        make_agent("weighted", d, observation="shots")
    agent = make_agent("quantum", d, backend="ideal", schedule="adaptive", samples=5, observation="shots")
    assert agent.planner.observation == "shots" and agent.planner.samples["observation"] is None


def test_cli_accepts_shots_and_adaptive(capsys):
    from qbrl.cli import main

    rc = main(["run", "tiger", "--backend", "ideal", "--schedule", "adaptive", "--observation", "shots",
               "--steps", "2", "--horizon", "1", "--samples", "3", "--json", "--no-progress"])
    assert rc == 0
