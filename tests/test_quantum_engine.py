"""Quantum rejection sampling engine: schedules, batching, bounds (ideal backend; exact laws)."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy import stats as sst
from test_sampling import ALPHA, assert_matches

import qbrl
import qbrl.exact as ex
from qbrl import BudgetExhausted, ImpossibleEvidence
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import (
    BeliefQuery,
    Exponential,
    Optimal,
    QuantumSampler,
    Warm,
    cost_limit,
    expected_cost,
    optimal_k,
    rejection_sample,
    sample_many,
)

chain = evidence_chain  # S → S' → O with P(O=1) = p


def counts_of(ddn, samples):
    return np.bincount(np.ravel_multi_index(tuple(samples.T), ddn.state_shape), minlength=ddn.n_states)


def test_cost_laws():
    # k* = 0 (classical) above about 1/3; C*(p) ≈ 1.38/sqrt(p) for small p (ANCHORS)
    assert optimal_k(0.5) == 0 and optimal_k(0.34) == 0
    assert optimal_k(0.01) > 0
    assert cost_limit(1e-4) * math.sqrt(1e-4) == pytest.approx(1.38, abs=0.01)
    assert expected_cost(0, 0.2) == pytest.approx(5.0)
    assert cost_limit(0.5) == pytest.approx(2.0)


def test_ideal_matches_exact_everywhere(problem):
    b = problem.initial_belief()
    for a in range(problem.n_actions):
        pobs = ex.observation_probabilities(problem, b, a).reshape(-1)
        for o in np.flatnonzero(pobs > 0):
            s, st = rejection_sample(problem, b, a, int(o), accepted=1500, backend="ideal", rng=int(a * 10 + o))
            assert st.backend == "ideal" and st.accepted == 1500 and len(s) == 1500
            assert_matches(counts_of(problem, s), ex.belief_update(problem, b, a, int(o)), f"{problem.name} {a} {o}")


def test_exponential_grows_and_beats_classical():
    # P(e) = 0.01: BBHT (λ = 6/5) must use k > 2 and cost at most 9/sqrt(p) queries per sample
    # (BBHT's bound of 4.5/sqrt(p) iterations, 2 queries each); a schedule that never grows
    # costs about 1/p = 100.
    p = 0.01
    _, st = rejection_sample(chain(p), [0.5, 0.5], 0, 1, accepted=2000, backend="ideal", rng=3)
    assert max(st.k_counts) > 2
    assert st.queries / st.accepted < 9 / math.sqrt(p)
    assert st.queries / st.accepted < 2.5 * cost_limit(p)
    assert st.queries == sum((2 * k + 1) * c for k, c in st.k_histogram)
    assert st.grover_iterations == sum(k * c for k, c in st.k_histogram)


@pytest.mark.parametrize("schedule, bound", [("warm", 1.6), ("optimal", 1.1), (Optimal(p_estimate=0.3), None)])
def test_other_schedules_exact_and_efficient(schedule, bound):
    p = 0.005
    d = chain(p)
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, accepted=2000, backend="ideal", rng=4, schedule=schedule)
    assert_matches(counts_of(d, s), ex.belief_update(d, [0.5, 0.5], 0, 1), str(schedule))
    if bound:
        assert st.queries / st.accepted < bound * cost_limit(p)


def test_wrong_estimate_costs_only_efficiency():
    # p̂ = 0.9 gives k* = 0 at a true P(e) of 0.005: three failures are implausible under p̂
    # (0.1³ < 1e-3), so slots fall back to exponential search (k > 0 appear); samples stay exact
    d = chain(0.005)
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, accepted=300, backend="ideal", rng=5,
                             schedule="optimal", p_estimate=0.9)
    assert st.accepted == 300 and max(st.k_counts) > 2
    assert_matches(counts_of(d, s), ex.belief_update(d, [0.5, 0.5], 0, 1), "optimal, p̂ too high")
    # true P(e) = 0.75 (θ = π/3) but p̂ = 0.2 gives k* = 1, where sin²(3θ) = 0: never accepts;
    # the schedule must fall back to exponential search and still return exact samples
    assert optimal_k(0.2) == 1
    b = [0.5, 0.5]
    d3 = qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": [0, 1]}, "actions": {"a": ["x", "y"]}, "observations": {"o": [0, 1]},
        "parents": {"s'": ["s"], "o": ["s'"]}, "cpts": {"s'": np.eye(2), "o": [[0.5, 0.5], [0.0, 1.0]]},
    })
    assert ex.evidence_probability(d3, b, 0, 1) == pytest.approx(0.75)
    s3, st3 = rejection_sample(d3, b, 0, 1, accepted=500, backend="ideal", rng=6,
                               schedule=Optimal(p_estimate=0.2), max_queries=10**5)
    assert st3.accepted == 500 and 0 in st3.k_counts
    assert_matches(counts_of(d3, s3), ex.belief_update(d3, b, 0, 1), "optimal with a wrong estimate")


def test_fixed_k_acceptance_law_ideal():
    p = 0.05
    for k in range(4):
        _, st = rejection_sample(chain(p), [0.5, 0.5], 0, 1, budget=(2 * k + 1) * 3000, backend="ideal",
                                 rng=k, schedule=k)
        assert st.shots == 3000 and st.k_counts == {k: 3000}
        lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 3000, math.sin((2 * k + 1) * math.asin(math.sqrt(p))) ** 2)
        assert lo <= st.accepted <= hi


def test_batching_equals_per_sample_and_counts_jobs():
    d = qbrl.load("robot")
    b = d.initial_belief()
    queries = [BeliefQuery(d, b, a, o, accepted=400) for a in range(4) for o in range(2)]
    res = sample_many(queries, QuantumSampler.from_names("ideal"), rng=7)
    info = res.info
    assert info.jobs == info.rounds
    distinct_k = set().union(*(set(st.k_counts) for _, st in res))
    assert info.pubs <= info.rounds * len(queries) * len(distinct_k)
    assert all(st.sampler_jobs <= info.rounds for _, st in res)
    # per-sample execution: each sample alone, then compare distributions (chi-square homogeneity)
    q = queries[2]
    alone = [rejection_sample(d, b, q.action, q.observation, accepted=1, backend="ideal", rng=100 + i)
             for i in range(400)]
    s_alone = np.concatenate([s for s, _ in alone])
    table = np.stack([counts_of(d, res[2][0]), counts_of(d, s_alone)])
    table = table[:, table.sum(0) > 0]
    if table.shape[1] > 1:
        assert sst.chi2_contingency(table).pvalue > ALPHA
    k_alone = sum((st for _, st in alone), start=qbrl.SamplingStats()).k_counts
    ks = sorted(set(k_alone) | set(res[2][1].k_counts))
    kt = np.array([[res[2][1].k_counts.get(k, 0) for k in ks], [k_alone.get(k, 0) for k in ks]])
    kt = kt[:, kt.sum(0) >= 10]  # pool-free: drop sparse tail bins
    assert sst.chi2_contingency(kt).pvalue > ALPHA


def test_seeds_reproduce_ideal():
    d = qbrl.load("gridworld")
    b = d.initial_belief()
    r1 = rejection_sample(d, b, 1, 4, accepted=50, backend="ideal", rng=9)
    r2 = rejection_sample(d, b, 1, 4, accepted=50, backend="ideal", rng=9)
    r3 = rejection_sample(d, b, 1, 4, accepted=50, backend="ideal", rng=10)
    np.testing.assert_array_equal(r1[0], r2[0])
    assert r1[1].queries == r2[1].queries and r1[1].k_histogram == r2[1].k_histogram
    assert r1[1].k_histogram != r3[1].k_histogram or not np.array_equal(r1[0], r3[0])


def test_budget_mode_spends_exactly():
    d = chain(0.02)
    for sched in ("exponential", "warm", "optimal", 3):
        s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=777, backend="ideal", rng=1, schedule=sched)
        assert st.queries == 777 and st.accepted == len(s)


class _NeverRun(qbrl.quantum.backends.CircuitExecutor):
    def __init__(self):
        pass

    def run(self, groups):  # pragma: no cover - must not be reached
        raise AssertionError("a circuit was run")


def _sensor():
    return qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": [0, 1]}, "actions": {"a": ["x", "y"]}, "observations": {"o": [0, 1]},
        "parents": {"s'": ["s"], "o": ["s'"]}, "cpts": {"s'": np.eye(2), "o": np.eye(2)},
    })


def test_impossible_evidence_before_any_circuit():
    t0 = time.perf_counter()
    with pytest.raises(ImpossibleEvidence, match="no circuit was run"):
        rejection_sample(_sensor(), [1.0, 0.0], 0, 1, accepted=3, backend=_NeverRun(), rng=0)
    assert time.perf_counter() - t0 < 1.0


def test_budget_exhausted_fast():
    t0 = time.perf_counter()
    with pytest.raises(BudgetExhausted) as info:
        rejection_sample(chain(1e-5), [0.5, 0.5], 0, 1, accepted=50, backend="ideal", rng=0, max_queries=20_000)
    assert time.perf_counter() - t0 < 1.0
    assert info.value.stats.queries <= 20_000 and info.value.stats.backend == "ideal"


def test_schedule_arguments():
    with pytest.raises(ValueError, match="unknown schedule"):
        rejection_sample(chain(0.5), [0.5, 0.5], 0, 1, accepted=1, schedule="fast", backend="ideal")
    with pytest.raises(ValueError, match="lam"):
        Exponential(lam=1.0)
    with pytest.raises(ValueError, match="unknown backend"):
        rejection_sample(chain(0.5), [0.5, 0.5], 0, 1, accepted=1, backend="gpu")
    assert Warm().name == "warm"
