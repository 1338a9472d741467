"""The evidence-aware proposal agrees with exact inference; every cost unit is counted honestly.

Statistics as in ``test_weighted.py``: the self-normalised estimate of each state's posterior lies
within the delta-method z bound at α = 0.001, Bonferroni-corrected over the states of a check
(fixed seeds). The cost check against an independent implementation compares the mean draws per
effective sample of many seeded fixed-budget updates within 10 %.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats as sst
from test_weighted import ALPHA, _queries, assert_weighted_matches

import qbrl
import qbrl.exact as ex
from qbrl import BudgetExhausted, ImpossibleEvidence
from qbrl.compile import belief_update_template, count
from qbrl.evaluations import draw_evaluations, exact_update_evaluations, proposal_evaluations
from qbrl.experiments import make_agent, run_agents
from qbrl.planning import LookaheadPlanner, ProposalParticles
from qbrl.planning.tables import dense_tables
from qbrl.sampling import (
    effective_sample_size,
    proposal_sample,
    rejection_sample,
    weighted_belief,
    weighted_sample,
)
from qbrl.stats import SamplingStats


def _joint(ddn, x):
    return np.ravel_multi_index(tuple(x.T), ddn.state_shape)


def test_proposal_matches_exact_everywhere(problem):
    ddn = problem
    b = ddn.initial_belief()
    gen = np.random.default_rng(21)
    for a, o in _queries(ddn, b):
        x, w, st = proposal_sample(ddn, b, a, o, budget=4000, rng=gen)
        assert_weighted_matches(_joint(ddn, x), w, ex.belief_update(ddn, b, a, o), f"{ddn.name} a={a} o={o}")
        assert st.queries == st.shots == 4000 and st.accepted == x.shape[0] == w.size
        assert st.backend == "proposal" and st.ess == pytest.approx(effective_sample_size(w))
        assert st.effective_samples == pytest.approx(st.ess)


def test_proposal_factored_network():
    ddn = qbrl.load("random:states=3,obs=3,max_parents=2,seed=5")
    b = np.random.default_rng(4).dirichlet(np.ones(ddn.n_states)).reshape(ddn.state_shape)
    for a, o in list(_queries(ddn, b))[:4]:
        x, w, st = proposal_sample(ddn, b, a, o, accepted=3000, rng=a * 100 + o)
        assert st.ess >= 3000 - 1e-6
        assert_weighted_matches(_joint(ddn, x), w, ex.belief_update(ddn, b, a, o), f"a={a} o={o}")


def test_proposal_without_a_dense_kernel_is_unbiased():
    """128 states, no dense kernel (the batched contraction path): the mean of 100 independent
    fixed-budget estimates equals the exact posterior (z test, Bonferroni over the states with at
    least 10 expected draws in all; rarer states carry heavy-tailed weights)."""
    ddn = qbrl.load("search:bits=7,noise=0.1,mix=0.3")
    assert ex.transition_kernel(ddn, 0) is None
    b = np.random.default_rng(4).dirichlet(np.ones(ddn.n_states)).reshape(ddn.state_shape)
    exact = ex.belief_update(ddn, b, 0, 0).reshape(-1)
    reps, n = 100, 2000
    est = np.array([weighted_belief(ddn, *proposal_sample(ddn, b, 0, 0, budget=n, rng=s)[:2]).reshape(-1)
                    for s in range(reps)])
    keep = exact * reps * n >= 10
    se = est.std(axis=0, ddof=1)[keep] / np.sqrt(reps)
    z = sst.norm.ppf(1 - ALPHA / (2 * int(keep.sum())))
    assert np.all(np.abs(est.mean(axis=0)[keep] - exact[keep]) <= z * se + 1e-12)


def test_weights_are_the_observation_likelihood():
    """w(s) = P(o | s, a): constant when the next state forgets s (mix = 1: one draw per effective
    sample), P(o | b, a)'s rate when the state is static and the sensor noiseless."""
    cube = qbrl.load("search:bits=4,noise=0.05,mix=1.0")
    x, w, st = proposal_sample(cube, cube.initial_belief(), 0, 5, accepted=50, rng=0)
    assert np.allclose(w, w[0]) and st.queries == 50 and st.ess == pytest.approx(50)
    static = qbrl.load("static:bits=4,read=3,noise=0.0,actions=4")
    b = static.initial_belief()
    p = ex.evidence_probability(static, b, 0, 3)
    n = 20000
    x, w, st = proposal_sample(static, b, 0, 3, budget=n, rng=1)
    assert set(np.unique(w)) <= {0.0, 1.0}  # a 0/1 likelihood: the proposal is rejection here
    se = np.sqrt(p * (1 - p) / n)
    assert abs(st.ess / n - p) <= 4 * se  # ESS per draw = P(o | b, a), binomial 4 s.e.


def _independent_proposal_rate(ddn, belief, a, o, draws, rng):
    """Draws per effective sample of the optimal proposal, written from scratch: P(o | s, a) by
    brute-force enumeration over every next-slice assignment with the CPTs read one by one."""
    names = ex.slice_variables(ddn)
    obs = ddn.observation_values(o)
    free = [n for n in names if n not in obs]
    b = np.asarray(belief, dtype=float).reshape(-1)
    states = list(itertools.product(*[range(ddn.card(s)) for s in ddn.states]))
    weight = np.zeros(len(states))
    for i, s in enumerate(states):
        value = dict(zip(ddn.states, s))
        total = 0.0
        for assign in itertools.product(*[range(ddn.card(n)) for n in free]):
            value.update(zip(free, assign))
            value.update(obs)
            pr = 1.0
            for n in names:
                parents, table = ddn.cpt_given_action(n, a)
                pr *= table[tuple(value[p] for p in parents) + (value[n],)]
            total += pr
        weight[i] = total
    s_idx = rng.choice(len(states), size=draws, p=b)
    w = weight[s_idx]
    return draws / effective_sample_size(w)


def test_cost_matches_an_independent_implementation():
    """On a network neither implementation was written for, the proposal's draws per effective
    sample agree within 10 % (means over 40 seeded updates of 300 draws each)."""
    ddn = qbrl.load("random:states=4,obs=3,max_parents=2,concentration=0.1,seed=1")  # 1.76 draws per ESS
    b = np.random.default_rng(0).dirichlet(np.ones(ddn.n_states)).reshape(ddn.state_shape)
    pobs = ex.observation_probabilities(ddn, b, 1).reshape(-1)
    o = int(np.argsort(pobs)[len(pobs) // 2])
    mine, theirs = [], []
    for seed in range(40):
        _, w, st = proposal_sample(ddn, b, 1, o, budget=300, rng=seed)
        mine.append(st.queries / st.ess)
        theirs.append(_independent_proposal_rate(ddn, b, 1, o, 300, np.random.default_rng(1000 + seed)))
    assert np.mean(mine) == pytest.approx(np.mean(theirs), rel=0.10)


@pytest.mark.parametrize("dense", [True, False])
def test_batched_proposal_updates_match_exact(dense):
    ddn = qbrl.load("robot")
    tables = dense_tables(ddn) if dense else None
    b = ddn.initial_belief().reshape(1, -1)
    pairs = list(_queries(ddn, b[0].reshape(ddn.state_shape)))
    node = np.zeros(len(pairs), dtype=np.int64)
    act = np.array([a for a, _ in pairs])
    obs = np.array([o for _, o in pairs])
    batch = ProposalParticles().updates(ddn, tables, b, node, act, obs, accepted=2000,
                                        gen=np.random.default_rng(3), max_queries=10**6)
    assert np.all(batch.ess >= 2000 - 1e-6) and np.all(batch.evaluations > 0)
    for i, (a, o) in enumerate(pairs):
        exact = ex.belief_update(ddn, b[0].reshape(ddn.state_shape), a, o).reshape(-1)
        se = np.sqrt(exact * (1 - exact) / 2000) + 1e-12
        assert np.all(np.abs(batch.posteriors[i] - exact) <= 4.5 * se + 1e-9), (a, o)
    st = batch.stats
    assert st.backend == "proposal" and st.evaluations == batch.evaluations.sum()
    budget = ProposalParticles().updates(ddn, tables, b, node, act, obs, budgets=np.full(len(pairs), 37),
                                         gen=np.random.default_rng(4), max_queries=10**6)
    assert np.all(budget.queries == 37)


def test_evaluation_counts():
    """Draws read one entry per variable; the proposal adds one elimination per distinct s; the
    exact filter's count is at most the dense product plus the normalisation."""
    ddn = qbrl.load("gridworld")
    b = ddn.initial_belief()
    n_vars = len(ex.slice_variables(ddn))
    assert draw_evaluations(ddn, 0) == 1 + n_vars
    _, st = rejection_sample(ddn, b, 0, 0, accepted=20, rng=0)
    assert st.evaluations == st.queries * (1 + n_vars)
    _, _, st = weighted_sample(ddn, b, 0, 0, budget=100, rng=0)
    assert st.evaluations == 100 * (1 + n_vars)
    x, w, st = proposal_sample(ddn, b, 0, 0, budget=100, rng=0)
    distinct = st.evaluations - 100 * draw_evaluations(ddn, 0, "proposal")
    assert distinct > 0 and distinct % proposal_evaluations(ddn, 0) == 0
    assert distinct // proposal_evaluations(ddn, 0) <= ddn.n_states
    assert exact_update_evaluations(ddn, 0) <= ddn.n_states ** 2 + 2 * ddn.n_states
    with pytest.raises(ValueError, match="draw kind"):
        draw_evaluations(ddn, 0, "magic")


def test_exact_filter_and_quantum_cx_are_recorded():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner.from_names(tiger, 2, belief="exact", reward="direct", observation="direct", samples=5).plan(
        tiger.initial_belief(), rng=0)
    per = [exact_update_evaluations(tiger, int(a)) for a in rec.updates.action]
    assert rec.stats["belief"].evaluations == sum(per) and rec.stats["belief"].queries == 0
    from qbrl import quantum

    s, st = quantum.rejection_sample(tiger, [0.5, 0.5], "listen", "hear-door-1", accepted=8, backend="ideal", rng=0)
    tpl = belief_update_template(tiger, 0, 0)
    direct = sum(c * count(tpl.amplified(k)).cx for k, c in st.k_histogram)  # count the circuits as built
    assert st.cx == direct > 0
    rec = LookaheadPlanner.from_names(tiger, 2, belief="quantum", backend="ideal", reward="direct", observation="direct",
                           samples=5).plan(tiger.initial_belief(), rng=1)
    assert rec.stats["belief"].cx == rec.gates.cx  # the per-query CX add up to the tree's executed gates


def test_merged_effective_samples_count_every_record():
    """Issue 17's bug: classical (5 accepted) + weighted (ESS 4) is 9 effective samples, not 4."""
    merged = SamplingStats.classical(queries=20, accepted=5) + SamplingStats.weighted(queries=10, nonzero=8, ess=4.0)
    assert merged.effective_samples == pytest.approx(9.0)
    with pytest.raises(ValueError, match="effective"):
        SamplingStats(queries=3, accepted=2, shots=3, effective=3.0)


def test_planner_and_agents_with_proposal_and_filter():
    ddn = qbrl.load("tiger")
    planner = LookaheadPlanner.from_names(ddn, 2, belief="proposal", reward="direct", observation="direct", samples=10)
    rec = planner.plan(ddn.initial_belief(), rng=0)
    st = rec.stats["belief"]
    assert st.backend == "proposal" and st.ess >= 10 * len(rec.updates) - 1e-6 and st.evaluations > 0
    assert planner.describe()["belief"] == "proposal"
    agents = [make_agent(k, ddn, samples=5) for k in ("classical", "proposal", "filter")]
    res = run_agents(agents, runs=2, steps=3, seed=0)
    assert res["proposal"][0].belief_stats.effective_samples >= 5
    filt = res["filter"][0]
    assert filt.belief_stats.queries == 0 and filt.belief_stats.evaluations > 0
    with pytest.raises(ValueError, match="no query budget"):
        make_agent("filter", ddn, samples=5, budget="auto")


def test_proposal_errors():
    ddn = qbrl.load("tiger")
    with pytest.raises(ValueError, match="exactly one"):
        proposal_sample(ddn, ddn.initial_belief(), 0, 0)
    with pytest.raises(BudgetExhausted) as info:
        proposal_sample(ddn, ddn.initial_belief(), "listen", 0, accepted=10**6, max_queries=1000, rng=0)
    assert info.value.stats.queries == 1000 and info.value.stats.backend == "proposal"
    never = qbrl.DynamicDecisionNetwork.from_dict({
        "name": "never-one", "states": {"s": [0, 1]}, "actions": {"a": ["x"]},
        "observations": {"o": [0, 1]}, "parents": {"s'": ["s"], "o": ["s'"]},
        "cpts": {"s'": np.eye(2), "o": [[1.0, 0.0], [0.5, 0.5]]}, "initial_belief": [0.5, 0.5],
    })
    with pytest.raises(ImpossibleEvidence):
        proposal_sample(never, [1.0, 0.0], 0, 1, budget=10, rng=0)
    x, w, _ = proposal_sample(never, [0.5, 0.5], 0, 1, budget=200, rng=0)
    assert np.all(x[:, 0] == 1) and np.all(w[x[:, 0] == 1] == 0.5)
    assert ALPHA == 1e-3


@pytest.mark.parametrize("spec", ["search:bits=4,noise=0.1,mix=0.3", "gridworld", "robot",
                                  "random:states=4,obs=3,max_parents=3,obs_noise=0.2,mix=0.3,seed=17",
                                  "parity:bits=5,obs=3,order=4,noise=0.02,actions=3"])
def test_factored_conditional_rows_equal_the_dense_kernel(spec):
    """The no-joint-table path of next_given_states equals the dense kernel's rows exactly."""
    ddn = qbrl.load(spec)
    for a in range(ddn.n_actions):
        k = ex.transition_kernel(ddn, a)
        for o in range(ddn.n_observations):
            rows = ex._next_given_states_factored(ddn, a, o, np.arange(ddn.n_states))
            np.testing.assert_allclose(rows, k[:, :, o], atol=1e-15)


def test_agent_resets_when_its_update_hits_the_cap_and_pays_for_it():
    """A real observation so unlikely under the belief that l samples exceed max_queries: the agent
    restarts from the uniform belief, records the reset and counts the exhausted attempt."""
    tiger = qbrl.load("tiger")
    agent = make_agent("classical", tiger, samples=5, max_queries=20)
    belief = np.array([0.999, 0.001])  # hear-door-2 after listen: P = 0.15, ~33 queries for 5 samples
    up, reset = agent.update(agent.planner, belief, 0, 1, None, rng=0)
    assert reset and up.stats.queries > 20 and up.stats.accepted >= 5
    assert up.belief.reshape(-1)[1] > 0.5  # updated from the uniform belief
