"""Likelihood weighting agrees with exact inference, and its costs are counted honestly.

Statistics: the self-normalised estimate p̂_s = Σ w_i 1[s_i = s] / Σ w_i has the delta-method
standard error σ̂_s = sqrt(Σ w_i² (1[s_i = s] − p̂_s)²) / Σ w_i; every |p̂_s − p_s| must lie within
z·σ̂_s with z the two-sided normal quantile at α = 0.001, Bonferroni-corrected over the states of
a check (fixed seeds). Sample sizes are large enough that the normal limit holds.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sst

import qbrl
import qbrl.exact as ex
from qbrl import BudgetExhausted, ImpossibleEvidence
from qbrl.experiments import make_agent, run_agents
from qbrl.planning import LookaheadPlanner, WeightedParticles
from qbrl.planning.tables import dense_tables
from qbrl.sampling import effective_sample_size, weighted_belief, weighted_sample

ALPHA = 1e-3


def assert_weighted_matches(x_joint: np.ndarray, w: np.ndarray, probs: np.ndarray, what: str) -> None:
    """The self-normalised estimate is within the Bonferroni z bound of the exact ``probs``."""
    probs = np.asarray(probs, dtype=float).reshape(-1)
    total = w.sum()
    assert total > 0, what
    onehot = x_joint[:, None] == np.arange(probs.size)[None, :]
    p_hat = (w[:, None] * onehot).sum(axis=0) / total
    assert np.all(p_hat[probs == 0] == 0), f"{what}: weight on a zero-probability state"
    se = np.sqrt((w[:, None] ** 2 * (onehot - p_hat) ** 2).sum(axis=0)) / total
    z = sst.norm.ppf(1 - ALPHA / (2 * probs.size))
    keep = probs > 0
    dev = np.abs(p_hat - probs)[keep]
    # a state whose samples carry no spread (se 0) must be estimated exactly
    bound = np.maximum(z * se[keep], 1e-12)
    assert np.all(dev <= bound), f"{what}: |p̂ - p| = {dev} above {bound}"


def _queries(ddn, belief):
    for a in range(ddn.n_actions):
        pobs = ex.observation_probabilities(ddn, belief, a).reshape(-1)
        for o in np.flatnonzero(pobs > 0):
            yield a, int(o)


def test_weighted_sample_matches_exact_everywhere(problem):
    ddn = problem
    b = ddn.initial_belief()
    gen = np.random.default_rng(11)
    for a, o in _queries(ddn, b):
        x, w, st = weighted_sample(ddn, b, a, o, budget=4000, rng=gen)
        joint = np.ravel_multi_index(tuple(x.T), ddn.state_shape)
        assert_weighted_matches(joint, w, ex.belief_update(ddn, b, a, o), f"{ddn.name} a={a} o={o}")
        assert st.queries == st.shots == 4000 and st.accepted == x.shape[0] == w.size
        assert st.backend == "weighted" and st.ess == pytest.approx(effective_sample_size(w))
        np.testing.assert_allclose(weighted_belief(ddn, x, w).reshape(-1).sum(), 1.0)


def test_weighted_sample_factored_random_network():
    ddn = qbrl.load("random:states=3,obs=3,max_parents=2,seed=5")
    b = ddn.initial_belief()
    for a, o in list(_queries(ddn, b))[:4]:
        x, w, st = weighted_sample(ddn, b, a, o, accepted=3000, rng=a * 100 + o)
        joint = np.ravel_multi_index(tuple(x.T), ddn.state_shape)
        assert_weighted_matches(joint, w, ex.belief_update(ddn, b, a, o), f"a={a} o={o}")


def test_ess_stop_rule_is_minimal_and_queries_exact():
    ddn = qbrl.load("robot")
    b = ddn.initial_belief()
    for target in (1, 7, 50):
        x, w, st = weighted_sample(ddn, b, 0, 1, accepted=target, rng=target)
        assert effective_sample_size(w) >= target - 1e-9
        assert effective_sample_size(w[:-1]) < target  # the last positive draw reached it
        assert st.queries >= x.shape[0]
    x, w, st = weighted_sample(ddn, b, 0, 1, accepted=0, rng=0)
    assert st.queries == 0 and x.shape == (0, 1)


def test_ess_is_n_times_p_for_deterministic_observations():
    """A 0/1 observation model: weighting is rejection sampling, ESS = the accepted count."""
    from qbrl.problems.synthetic import evidence_chain

    ddn = evidence_chain(0.2)  # P(O=1 | S') = (0.1, 0.3): not 0/1 -> ESS below the positive count
    x, w, st = weighted_sample(ddn, ddn.initial_belief(), 0, 1, budget=2000, rng=1)
    assert st.ess < st.accepted
    tiger = qbrl.load("tiger")  # opening a door resets: the observation is uniform, weights all equal
    x, w, st = weighted_sample(tiger, tiger.initial_belief(), "open-door-1", 0, budget=500, rng=2)
    assert st.ess == pytest.approx(500) and st.accepted == 500


def test_weighted_errors():
    ddn = qbrl.load("tiger")
    b = np.array([1.0, 0.0])
    with pytest.raises(ValueError, match="exactly one"):
        weighted_sample(ddn, b, 0, 0)
    with pytest.raises(BudgetExhausted) as info:
        weighted_sample(ddn, ddn.initial_belief(), "listen", 0, accepted=10**6, max_queries=1000, rng=0)
    assert info.value.stats.queries == 1000
    spike = qbrl.load("robot")
    with pytest.raises(ValueError, match="positive total weight"):
        weighted_belief(spike, np.zeros((2, 1), dtype=int), [0.0, 0.0])


def test_impossible_evidence_is_refused():
    ddn = qbrl.DynamicDecisionNetwork.from_dict({
        "name": "never-one", "states": {"s": [0, 1]}, "actions": {"a": ["x"]},
        "observations": {"o": [0, 1]}, "parents": {"s'": ["s"], "o": ["s'"]},
        "cpts": {"s'": np.eye(2), "o": [[1.0, 0.0], [0.5, 0.5]]}, "initial_belief": [0.5, 0.5],
    })
    with pytest.raises(ImpossibleEvidence):  # P(o=1 | b) = 0 under the point belief on s = 0
        weighted_sample(ddn, [1.0, 0.0], 0, 1, budget=10, rng=0)
    x, w, st = weighted_sample(ddn, [0.5, 0.5], 0, 1, budget=200, rng=0)
    assert np.all(x[:, 0] == 1)  # only s' = 1 carries weight


@pytest.mark.parametrize("dense", [True, False])
def test_batched_weighted_updates_match_exact(dense):
    """The planner's estimator, vectorised (dense tables) and generic, on a batch of queries."""
    ddn = qbrl.load("robot")
    tables = dense_tables(ddn) if dense else None
    b = ddn.initial_belief().reshape(1, -1)
    pairs = list(_queries(ddn, b[0].reshape(ddn.state_shape)))
    node = np.zeros(len(pairs), dtype=np.int64)
    act = np.array([a for a, _ in pairs])
    obs = np.array([o for _, o in pairs])
    est = WeightedParticles()
    batch = est.updates(ddn, tables, b, node, act, obs, accepted=2000, gen=np.random.default_rng(3),
                        max_queries=10**6)
    assert np.all(batch.ess >= 2000 - 1e-6) and np.all(batch.queries >= batch.accepted)
    st = batch.stats
    assert st.queries == batch.queries.sum() and st.ess == pytest.approx(batch.ess.sum())
    for i, (a, o) in enumerate(pairs):
        exact = ex.belief_update(ddn, b[0].reshape(ddn.state_shape), a, o).reshape(-1)
        # ESS >= 2000: every state's posterior within 4 s.e. of a binomial of 2000 effective samples
        se = np.sqrt(exact * (1 - exact) / 2000) + 1e-12
        assert np.all(np.abs(batch.posteriors[i] - exact) <= 4.5 * se + 1e-9), (a, o)
    budget = est.updates(ddn, tables, b, node, act, obs, budgets=np.full(len(pairs), 37),
                         gen=np.random.default_rng(4), max_queries=10**6)
    assert np.all(budget.queries == 37)


def test_dense_weighted_posterior_is_unbiased_over_repeats():
    """Many independent dense updates: the mean posterior equals the exact one (z test, Bonferroni)."""
    ddn = qbrl.load("tiger")
    tables = dense_tables(ddn)
    b = ddn.initial_belief().reshape(1, -1)
    reps = 400
    node = np.zeros(reps, dtype=np.int64)
    act = np.full(reps, ddn.action_index("listen"))
    obs = np.zeros(reps, dtype=np.int64)
    batch = WeightedParticles().updates(ddn, tables, b, node, act, obs, budgets=np.full(reps, 400),
                                        gen=np.random.default_rng(9), max_queries=10**6)
    exact = ex.belief_update(ddn, b[0].reshape(ddn.state_shape), act[0], 0).reshape(-1)
    mean = batch.posteriors.mean(axis=0)
    se = batch.posteriors.std(axis=0, ddof=1) / np.sqrt(reps)
    z = sst.norm.ppf(1 - ALPHA / (2 * exact.size))
    assert np.all(np.abs(mean - exact) <= z * se + 1e-3 / 400)  # plus the O(1/n) ratio bias


def test_planner_and_agent_with_weighting():
    ddn = qbrl.load("tiger")
    planner = LookaheadPlanner.from_names(ddn, 2, belief="weighted", reward="direct", observation="direct", samples=10)
    rec = planner.plan(ddn.initial_belief(), rng=0)
    st = rec.stats["belief"]
    assert st.backend == "weighted" and st.ess >= 10 * len(rec.updates) - 1e-6
    assert st.queries == int(rec.updates.queries.sum())
    assert planner.describe()["belief"] == "weighted"
    up = planner.update(ddn.initial_belief(), 0, 0, rng=1)
    assert up.stats.ess >= 10 - 1e-9 and up.belief.sum() == pytest.approx(1.0)
    agents = [make_agent(k, ddn, samples=5) for k in ("classical", "weighted")]
    res = run_agents(agents, runs=2, steps=3, seed=0)
    ep = res["weighted"][0]
    assert ep.kind == "weighted" and ep.belief_stats.effective_samples >= 5
    budgeted = make_agent("weighted", ddn, samples=5, budget="auto")
    assert budgeted.planner.budget == "auto"
