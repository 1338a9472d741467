"""The planner's batched estimators against exact inference (chi-square tests at α = 1e-3, fixed seeds)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as st

import qbrl
from qbrl.exact import belief_update, expected_reward, observation_probabilities
from qbrl.planning import make_belief_estimator
from qbrl.planning.estimators import observation_estimates, reward_estimates
from qbrl.planning.tables import RowSampler, dense_tables
from tests.conftest import random_network

ALPHA = 1e-3


def belief_updates(ddn, tables, beliefs, node, action, observation, *, method, **kw):
    """One batch of updates with the estimator of ``method`` (built once, as the planner does)."""
    kw.setdefault("max_queries", 10**7)
    return make_belief_estimator(method).updates(ddn, tables, beliefs, node, action, observation, **kw)


def test_the_older_functional_form_is_deprecated():
    from qbrl.planning.names import belief_updates as old

    tiger = qbrl.load("tiger")
    with pytest.warns(DeprecationWarning, match="make_belief_estimator"):
        batch = old(tiger, dense_tables(tiger), np.array([[0.5, 0.5]]), np.array([0]), np.array([0]), np.array([1]),
                    method="exact", gen=np.random.default_rng(0))
    np.testing.assert_allclose(batch.posteriors[0], belief_update(tiger, [0.5, 0.5], 0, 1))


def chi2_ok(counts, probs):
    counts = np.asarray(counts, dtype=float)
    probs = np.asarray(probs, dtype=float)
    assert counts[probs == 0].sum() == 0, "a zero-probability outcome was drawn"
    keep = probs > 0
    expected = probs[keep] / probs[keep].sum() * counts.sum()
    if keep.sum() < 2:
        return True
    return st.chisquare(counts[keep], expected).pvalue > ALPHA


def test_row_sampler_distribution_and_zeros():
    probs = np.array([[0.0, 0.3, 0.0, 0.7, 0.0], [0.5, 0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0]])
    rs = RowSampler(probs)
    gen = np.random.default_rng(0)
    rows = np.repeat(np.arange(3), 20_000)
    x = rs.draw(rows, gen.random(rows.size))
    for i in range(3):
        counts = np.bincount(x[rows == i], minlength=5)
        assert chi2_ok(counts, probs[i])
    # uniforms within an ulp of 1 never land on a trailing zero-probability category
    top = np.full(3, np.nextafter(1.0, 0.0))
    np.testing.assert_array_equal(rs.draw(np.arange(3), top), [3, 2, 4])
    np.testing.assert_array_equal(rs.draw(np.arange(3), np.zeros(3)), [1, 0, 4])


@pytest.mark.parametrize("spec", ["tiger", "robot", "random"])
def test_direct_reward_samples_follow_the_exact_law(spec):
    ddn = random_network(2, n_states=2, n_actions=1) if spec == "random" else qbrl.load(spec)
    tables = dense_tables(ddn)
    b = np.random.default_rng(1).dirichlet(np.ones(ddn.n_states))
    rows = np.repeat(b[None, :], 30_000, axis=0)
    est, stats = reward_estimates(ddn, tables, rows, n=1, gen=np.random.default_rng(2))
    assert stats.queries == rows.shape[0] * ddn.n_actions
    vals = tables.reward_values
    for a in range(ddn.n_actions):
        counts = np.array([(est[:, a] == v).sum() for v in vals])
        assert counts.sum() == rows.shape[0]
        assert chi2_ok(counts, b @ tables.R[a])
        assert (b @ tables.R[a]) @ vals == pytest.approx(expected_reward(ddn, b, a))


@pytest.mark.parametrize("spec", ["tiger", "gridworld", "random"])
def test_direct_observation_samples_follow_the_exact_law(spec):
    ddn = random_network(4, n_states=2, n_obs=2, n_actions=1) if spec == "random" else qbrl.load(spec)
    tables = dense_tables(ddn)
    b = np.random.default_rng(3).dirichlet(np.ones(ddn.n_states))
    rows = np.repeat(b[None, :], 20_000, axis=0)
    est, stats = observation_estimates(ddn, tables, rows, m=1, gen=np.random.default_rng(4))
    assert stats.queries == rows.shape[0] * ddn.n_actions
    for a in range(ddn.n_actions):
        counts = est[:, a, :].sum(axis=0)
        assert chi2_ok(counts, observation_probabilities(ddn, b, a).reshape(-1))
    exact, zero = observation_estimates(ddn, tables, b[None, :], m=None, gen=np.random.default_rng(0))
    assert zero.queries == 0
    for a in range(ddn.n_actions):
        np.testing.assert_allclose(exact[0, a], observation_probabilities(ddn, b, a).reshape(-1))


@pytest.mark.parametrize("spec", ["tiger", "robot", "random"])
def test_classical_rejection_posterior_and_cost_law(spec):
    ddn = random_network(7, n_states=2, n_obs=1, n_actions=1) if spec == "random" else qbrl.load(spec)
    tables = dense_tables(ddn)
    b = np.random.default_rng(5).dirichlet(np.ones(ddn.n_states))
    a = 0
    p_obs = observation_probabilities(ddn, b, a).reshape(-1)
    o = int(np.argmin(np.where(p_obs > 0, p_obs, 2)))  # the least likely possible observation
    p = p_obs[o]
    q = 4000
    batch = belief_updates(ddn, tables, b[None, :], np.zeros(q, dtype=np.int64), np.full(q, a),
                           np.full(q, o), method="classical", accepted=1, gen=np.random.default_rng(6))
    assert np.all(batch.accepted == 1)
    counts = batch.posteriors.sum(axis=0)  # each row is one accepted sample (one-hot)
    assert chi2_ok(counts, belief_update(ddn, b, a, o).reshape(-1))
    # queries up to the first acceptance are Geometric(p): bins 1, 2, 3, >= 4
    k = batch.queries
    pmf = [p, (1 - p) * p, (1 - p) ** 2 * p, (1 - p) ** 3]
    observed = [np.sum(k == 1), np.sum(k == 2), np.sum(k == 3), np.sum(k >= 4)]
    assert chi2_ok(observed, pmf)
    assert batch.stats.queries == k.sum() and batch.stats.accepted == q


def test_classical_rejection_budget_law():
    tiger = qbrl.load("tiger")
    tables = dense_tables(tiger)
    b = np.array([0.9, 0.1])
    q, budget = 3000, 4
    p = observation_probabilities(tiger, b, 0).reshape(-1)[1]  # hear door 2 after listening: 0.21
    batch = belief_updates(tiger, tables, b[None, :], np.zeros(q, dtype=np.int64), np.zeros(q, dtype=np.int64),
                           np.ones(q, dtype=np.int64), method="classical", budgets=np.full(q, budget),
                           gen=np.random.default_rng(8))
    assert np.all(batch.queries == budget)
    observed = np.bincount(batch.accepted, minlength=budget + 1)
    assert chi2_ok(observed, st.binom.pmf(np.arange(budget + 1), budget, p))
    # an update that accepted nothing carries the parent belief over
    np.testing.assert_allclose(batch.posteriors[batch.accepted == 0], np.tile(b, (observed[0], 1)))


def test_exact_updates_and_impossible_evidence():
    tiger = qbrl.load("tiger")
    tables = dense_tables(tiger)
    beliefs = np.array([[0.5, 0.5], [0.9, 0.1]])
    node, act, obs = np.array([0, 1, 1]), np.array([0, 0, 2]), np.array([1, 0, 1])
    batch = belief_updates(tiger, tables, beliefs, node, act, obs, method="exact", gen=np.random.default_rng(0))
    for i in range(3):
        np.testing.assert_allclose(batch.posteriors[i], belief_update(tiger, beliefs[node[i]], act[i], obs[i]))
    assert batch.stats.queries == 0
    certain = dense_tables(_perfect_sensor())
    for method in ("exact", "classical"):
        with pytest.raises(qbrl.ImpossibleEvidence, match="probability 0"):
            belief_updates(_perfect_sensor(), certain, np.array([[1.0, 0.0]]), np.array([0]), np.array([0]),
                           np.array([1]), method=method, accepted=2, gen=np.random.default_rng(0))


def test_rejection_cap_raises_budget_exhausted():
    tiger = qbrl.load("tiger")
    with pytest.raises(qbrl.BudgetExhausted, match="max_queries=50"):
        belief_updates(tiger, dense_tables(tiger), np.array([[0.999, 0.001]]), np.array([0]), np.array([0]),
                       np.array([1]), method="classical", accepted=100, gen=np.random.default_rng(0),
                       max_queries=50)


def _perfect_sensor():
    return qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": ["l", "r"]}, "actions": {"a": ["stay", "go"]}, "observations": {"o": ["l", "r"]},
        "rewards": {"r": [0.0]}, "parents": {"s'": ["s"], "o": ["s'"], "r": ["s"]},
        "cpts": {"s'": np.eye(2), "o": np.eye(2), "r": [[1.0], [1.0]]},
    })


def test_dense_tables_match_the_cpts():
    for ddn in (qbrl.load("robot"), random_network(9, n_states=2, n_obs=2, n_actions=2)):
        t = dense_tables(ddn)
        np.testing.assert_allclose(t.T.sum(axis=2), 1.0)
        np.testing.assert_allclose(t.R.sum(axis=2), 1.0)
        for a in range(ddn.n_actions):
            onehots = np.eye(ddn.n_states)
            for s in range(ddn.n_states):
                assert t.reward_mean[a, s] == pytest.approx(expected_reward(ddn, onehots[s], a))
                np.testing.assert_allclose(t.O[a, s], observation_probabilities(ddn, onehots[s], a).reshape(-1),
                                           atol=1e-12)
        assert dense_tables(ddn) is t  # cached on the network
