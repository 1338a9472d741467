"""Classical sampling agrees with exact inference (chi-square at α = 0.001, fixed seeds)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy import stats as sst

import qbrl
import qbrl.exact as ex
from qbrl import BudgetExhausted, ImpossibleEvidence
from qbrl.sampling import direct_sample, empirical_belief, rejection_sample, sample_columns

ALPHA = 1e-3


def assert_matches(counts: np.ndarray, probs: np.ndarray, what: str) -> None:
    """Chi-square goodness of fit at ALPHA; bins of probability 0 must stay empty."""
    counts = np.asarray(counts, dtype=float).reshape(-1)
    probs = np.asarray(probs, dtype=float).reshape(-1)
    assert counts[probs == 0].sum() == 0, f"{what}: samples in a zero-probability bin"
    keep = probs > 0
    if keep.sum() < 2:
        return
    exp = probs[keep] * counts.sum()
    p = sst.chisquare(counts[keep], exp).pvalue
    assert p > ALPHA, f"{what}: chi-square p = {p:.2e}"


def _queries(ddn, belief):
    for a in range(ddn.n_actions):
        pobs = ex.observation_probabilities(ddn, belief, a).reshape(-1)
        for o in np.flatnonzero(pobs > 0):
            yield a, int(o)


def test_rejection_matches_exact_everywhere(problem):
    ddn = problem
    b = ddn.initial_belief()
    for i, (a, o) in enumerate(_queries(ddn, b)):
        samples, stats = rejection_sample(ddn, b, a, o, accepted=2000, rng=1000 + i)
        assert samples.shape == (2000, len(ddn.next_states)) and stats.accepted == 2000
        assert stats.queries >= 2000 and stats.shots == stats.queries
        counts = np.bincount(np.ravel_multi_index(tuple(samples.T), ddn.state_shape), minlength=ddn.n_states)
        assert_matches(counts, ex.belief_update(ddn, b, a, o), f"{ddn.name} a={a} o={o}")


def test_direct_sampling_matches_observations_and_rewards(problem):
    ddn = problem
    b = ddn.initial_belief()
    cols = {c: i for i, c in enumerate(sample_columns(ddn))}
    for a in range(ddn.n_actions):
        x, stats = direct_sample(ddn, b, a, 4000, rng=a)
        assert x.shape == (4000, len(cols)) and stats.queries == 4000
        o = x[:, cols[ddn.observations[0]]]
        assert_matches(np.bincount(o, minlength=ddn.n_observations),
                       ex.observation_probabilities(ddn, b, a), f"{ddn.name} obs a={a}")
        r = x[:, cols[ddn.rewards[0]]]
        assert_matches(np.bincount(r, minlength=ddn.card(ddn.rewards[0])),
                       ex.reward_probabilities(ddn, b, a), f"{ddn.name} reward a={a}")


def test_factored_network_rejection(seed=7):
    from conftest import random_network

    ddn = random_network(seed, n_states=2, n_obs=2, n_actions=2)
    b = ddn.initial_belief()
    a, o = 1, int(np.argmax(ex.observation_probabilities(ddn, b, 1)))
    s, _ = rejection_sample(ddn, b, a, o, accepted=3000, rng=3)
    counts = np.bincount(np.ravel_multi_index(tuple(s.T), ddn.state_shape), minlength=ddn.n_states)
    assert_matches(counts, ex.belief_update(ddn, b, a, o), "random factored")


def test_seeds_reproduce_and_differ():
    ddn = qbrl.load("robot")
    b = ddn.initial_belief()
    s1, st1 = rejection_sample(ddn, b, 1, 1, accepted=50, rng=5)
    s2, st2 = rejection_sample(ddn, b, 1, 1, accepted=50, rng=5)
    s3, _ = rejection_sample(ddn, b, 1, 1, accepted=50, rng=6)
    np.testing.assert_array_equal(s1, s2)
    assert st1.queries == st2.queries
    assert not np.array_equal(s1, s3)
    d1, _ = direct_sample(ddn, b, 0, 30, rng=np.random.default_rng(9))
    d2, _ = direct_sample(ddn, b, 0, 30, rng=np.random.default_rng(9))
    np.testing.assert_array_equal(d1, d2)


def test_query_count_law():
    # accepted=l counts queries up to the l-th acceptance: negative binomial, mean l/p,
    # sd sqrt(l(1-p))/p; tiger listen from (.5,.5): p = 0.5. Bound: 4 sd (two-sided α ≈ 6e-5).
    ddn = qbrl.load("tiger")
    _, stats = rejection_sample(ddn, [0.5, 0.5], 0, 0, accepted=2000, rng=11)
    assert abs(stats.queries - 4000) < 4 * np.sqrt(2000 * 0.5) / 0.5


def test_budget_rule():
    ddn = qbrl.load("tiger")
    s, stats = rejection_sample(ddn, [0.5, 0.5], 0, 1, budget=1000, rng=2)
    assert stats.queries == 1000 and stats.accepted == len(s)
    lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 1000, 0.5)
    assert lo <= len(s) <= hi
    s0, st0 = rejection_sample(ddn, [0.5, 0.5], 0, 1, budget=0, rng=2)
    assert s0.shape == (0, 1) and st0.queries == 0


def test_stop_rule_arguments():
    ddn = qbrl.load("tiger")
    with pytest.raises(ValueError, match="exactly one"):
        rejection_sample(ddn, [0.5, 0.5], 0, 1)
    with pytest.raises(ValueError, match="exactly one"):
        rejection_sample(ddn, [0.5, 0.5], 0, 1, accepted=3, budget=4)
    with pytest.raises(ValueError, match="exceeds max_queries"):
        rejection_sample(ddn, [0.5, 0.5], 0, 1, budget=100, max_queries=10)


def _sensor_net():
    return qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": [0, 1]}, "actions": {"a": ["x", "y"]}, "observations": {"o": [0, 1]},
        "parents": {"s'": ["s"], "o": ["s'"]},
        "cpts": {"s'": np.eye(2), "o": np.eye(2)},
    })


def test_impossible_evidence_fast():
    t0 = time.perf_counter()
    with pytest.raises(ImpossibleEvidence):
        rejection_sample(_sensor_net(), [1.0, 0.0], 0, 1, accepted=10, rng=0)
    assert time.perf_counter() - t0 < 1.0


def test_budget_exhausted_without_a_dense_kernel(monkeypatch):
    monkeypatch.setattr(ex, "DENSE_LIMIT", 0)  # as for a big network: P(e) by contraction, no kernel
    with pytest.raises(ImpossibleEvidence):  # P(e) = 0 is known at once, no draw is made
        rejection_sample(_sensor_net(), [1.0, 0.0], 0, 1, accepted=10, rng=0, max_queries=200_000)
    t0 = time.perf_counter()
    with pytest.raises(BudgetExhausted) as info:  # P(e) ~ 1e-12: the cap stops it
        rejection_sample(_sensor_net(), [1.0 - 1e-12, 1e-12], 0, 1, accepted=10, rng=0, max_queries=200_000)
    assert time.perf_counter() - t0 < 1.0
    assert info.value.stats.queries == 200_000 and info.value.stats.accepted == 0
    assert info.value.samples.shape == (0, 1)


def test_empirical_belief():
    ddn = qbrl.load("robot")
    b = empirical_belief(ddn, np.array([[0], [1], [1], [3]]))
    np.testing.assert_allclose(b, [0.25, 0.5, 0, 0.25])
    with pytest.raises(ValueError, match="at least one"):
        empirical_belief(ddn, np.empty((0, 1), dtype=int))
