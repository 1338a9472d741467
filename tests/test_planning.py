"""LookaheadPlanner: exact values against hand-derived references, configuration, records, batching."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import qbrl
from qbrl import DynamicDecisionNetwork
from qbrl.exact import belief_update, expected_reward, observation_probabilities
from qbrl.planning import LookaheadPlanner, PlanTotals
from qbrl.planning import planner as planner_mod
from qbrl.stats import tree_factors

PROBLEMS_DIR = Path(__file__).resolve().parents[1] / "qbrl" / "problems" / "data"

# Exact H-step lookahead values of the textbook tiger at b = (0.5, 0.5) (shared/reference/ANCHORS.md).
TEXTBOOK_VALUES = {1: -1.0, 2: -1.95, 3: 2.31, 4: 1.80, 5: 2.76, 6: 4.43}


def textbook_tiger() -> DynamicDecisionNetwork:
    """Kaelbling et al.'s tiger: listen -1, tiger -100, treasure +10, accuracy 0.85, γ = 0.95."""
    t = np.zeros((2, 3, 2))  # (tiger, action, tiger')
    t[:, 0, :] = np.eye(2)
    t[:, 1:, :] = 0.5  # opening a door resets uniformly
    z = np.zeros((3, 2, 2))  # (action, tiger', hear)
    z[0] = [[0.85, 0.15], [0.15, 0.85]]
    z[1:] = 0.5  # after opening the observation is uniform
    values = [-100.0, -1.0, 10.0]
    r = np.zeros((2, 3, 3))  # (tiger, action, reward)
    r[:, 0, 1] = 1.0
    r[0, 1, 0] = r[1, 1, 2] = 1.0  # open-left: tiger left -100, right +10
    r[0, 2, 2] = r[1, 2, 0] = 1.0
    return DynamicDecisionNetwork.from_dict({
        "name": "textbook-tiger",
        "states": {"tiger": ["left", "right"]},
        "actions": {"action": ["listen", "open-left", "open-right"]},
        "observations": {"hear": ["left", "right"]},
        "rewards": {"reward": values},
        "parents": {"tiger'": ["tiger", "action"], "hear": ["action", "tiger'"], "reward": ["tiger", "action"]},
        "cpts": {"tiger'": t, "hear": z, "reward": r},
        "discount": 0.95,
    })


def reference_q(ddn, belief, horizon, gamma):
    """Plain recursive §3.3 lookahead with qbrl.exact, one node at a time (the reference)."""
    b = np.asarray(belief, dtype=float)
    q = np.array([expected_reward(ddn, b, a) for a in range(ddn.n_actions)])
    if horizon == 1:
        return q
    for a in range(ddn.n_actions):
        p = observation_probabilities(ddn, b, a).reshape(-1)
        for o in np.flatnonzero(p > 0):
            child = belief_update(ddn, b, a, int(o))
            q[a] += gamma * p[o] * reference_q(ddn, child, horizon - 1, gamma).max()
    return q


@pytest.mark.parametrize("horizon", sorted(TEXTBOOK_VALUES))
def test_textbook_tiger_values(horizon):
    rec = LookaheadPlanner(textbook_tiger(), horizon).plan([0.5, 0.5])
    assert round(rec.value, 2) == pytest.approx(TEXTBOOK_VALUES[horizon], abs=1e-9)
    assert rec.action == 0  # listening is optimal at the uniform belief for every H <= 6


def test_textbook_tiger_file_matches():
    path = PROBLEMS_DIR / "tiger.95.POMDP"
    ddn = qbrl.load(path)
    for horizon, value in TEXTBOOK_VALUES.items():
        rec = LookaheadPlanner(ddn, horizon).plan(ddn.initial_belief())
        assert round(rec.value, 2) == pytest.approx(value, abs=1e-9)


def test_paper_tiger_listens_first():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner(tiger, 2).plan(tiger.initial_belief())
    assert tiger.action_labels[rec.action] == "listen"
    # hand calculation (γ = 0.9): listen -1 + 0.9 (0.85·5 + 0.15·(-10)) = 1.475; opening -2.5 + 0.9·(-1)
    np.testing.assert_allclose(rec.q_values, [1.475, -3.4, -3.4], atol=1e-12)


@pytest.mark.parametrize("name", ["tiger", "robot", "gridworld"])
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_exact_planner_matches_recursive_reference(name, horizon):
    ddn = qbrl.load(name)
    rng = np.random.default_rng(3)
    for b in [ddn.initial_belief().reshape(-1), rng.dirichlet(np.ones(ddn.n_states))]:
        rec = LookaheadPlanner(ddn, horizon).plan(b)
        np.testing.assert_allclose(rec.q_values, reference_q(ddn, b, horizon, ddn.discount), atol=1e-10)


def test_generic_path_matches_dense(monkeypatch):
    from tests.conftest import random_network

    ddn = random_network(5, n_states=2, n_obs=2, n_actions=1)
    b = ddn.initial_belief()
    dense = LookaheadPlanner(ddn, 3).plan(b)
    monkeypatch.setattr(planner_mod, "dense_tables", lambda d: None)
    generic = LookaheadPlanner(ddn, 3).plan(b)
    np.testing.assert_allclose(dense.q_values, generic.q_values, atol=1e-10)
    np.testing.assert_allclose(dense.q_values, reference_q(ddn, b, 3, ddn.discount), atol=1e-10)
    # the sampled estimators run on the generic path too, with the same accounting
    rec = LookaheadPlanner.from_names(ddn, 2, reward="direct", observation="direct", belief="classical",
                           samples=4).plan(b, rng=0)
    assert rec.stats["reward"].queries == 4 * ddn.n_actions * (1 + len(rec.updates))
    assert rec.stats["belief"].accepted == 4 * len(rec.updates)


def test_ties_go_to_the_lowest_action():
    tiger = qbrl.load("tiger")
    # H = 1 at the uniform belief: opening either door has Q = -2.5 exactly; listening wins outright
    assert expected_reward(tiger, [0.5, 0.5], 1) == expected_reward(tiger, [0.5, 0.5], 2)
    rec = LookaheadPlanner(tiger, 1).plan([0.5, 0.5])
    assert rec.action == 0 and rec.q_values[0] > rec.q_values[1]
    # listening -5: the two doors tie for the best Q
    worse_listen = DynamicDecisionNetwork.from_dict({
        "states": {"s": ["l", "r"]}, "actions": {"a": ["listen", "open-1", "open-2"]},
        "observations": {"o": ["x", "y"]}, "rewards": {"r": [-10.0, -5.0, 5.0]},
        "parents": {"s'": ["s"], "o": ["s'"], "r": ["s", "a"]},
        "cpts": {"s'": np.eye(2), "o": [[0.9, 0.1], [0.1, 0.9]],
                 "r": np.stack([np.eye(3)[[1, 0, 2]], np.eye(3)[[1, 2, 0]]])},
    })
    rec = LookaheadPlanner(worse_listen, 1).plan([0.5, 0.5])
    np.testing.assert_allclose(rec.q_values, [-5.0, -2.5, -2.5])
    assert rec.action == 1
    # all equal: action 0
    flat = DynamicDecisionNetwork.from_dict({
        "states": {"s": ["a", "b"]}, "actions": {"a": ["x", "y", "z"]}, "observations": {"o": ["p", "q"]},
        "rewards": {"r": [1.0]}, "parents": {"s'": ["s", "a"], "o": ["s'"], "r": ["s"]},
        "cpts": {"s'": np.full((2, 3, 2), 0.5), "o": [[0.3, 0.7], [0.6, 0.4]], "r": [[1.0], [1.0]]},
    })
    assert LookaheadPlanner(flat, 3).plan([0.2, 0.8]).action == 0


def test_zero_probability_branch_gets_no_update():
    ddn = DynamicDecisionNetwork.from_dict({  # a perfect sensor: from a certain belief one observation is impossible
        "states": {"s": ["l", "r"]}, "actions": {"a": ["stay", "shuffle"]}, "observations": {"o": ["l", "r"]},
        "rewards": {"r": [0.0, 1.0]}, "parents": {"s'": ["s", "a"], "o": ["s'"], "r": ["s", "a"]},
        "cpts": {"s'": np.stack([np.stack([np.eye(2)[i], [0.5, 0.5]]) for i in range(2)]),
                 "o": np.eye(2), "r": [[[1, 0], [0, 1]], [[0, 1], [1, 0]]]},
    })
    for belief in ("exact", "classical"):
        rec = LookaheadPlanner.from_names(ddn, 2, belief=belief, samples=3).plan([1.0, 0.0], rng=0)
        # 'stay' from s = l: o = r has probability 0 -> 3 branches, not 4
        assert len(rec.updates) == 3
        assert not np.any((rec.updates.action == 0) & (rec.updates.observation == 1))
        assert np.all(rec.updates.p_exact > 0)


def test_record_accounting_classical():
    tiger = qbrl.load("tiger")
    p = LookaheadPlanner.from_names(tiger, 3, reward="direct", observation="direct", belief="classical",
                         samples={"reward": 7, "observation": 11, "belief": 4})
    rec = p.plan(tiger.initial_belief(), rng=5)
    n_depth1 = int(np.sum(rec.updates.depth == 0))
    n_depth2 = int(np.sum(rec.updates.depth == 1))
    n_nodes = 1 + n_depth1 + n_depth2
    assert rec.stats["reward"].queries == 7 * 3 * n_nodes
    assert rec.stats["observation"].queries == 11 * 3 * (1 + n_depth1)
    assert rec.stats["belief"].queries == int(rec.updates.queries.sum())
    assert np.all(rec.updates.accepted == 4)
    assert np.all(rec.updates.queries >= 4)
    c, q = tree_factors(rec.updates.p_estimate)
    assert (rec.c_l, rec.q_l) == (c, q)
    assert rec.c_l_exact == pytest.approx(np.sum(1 / rec.updates.p_exact))
    assert 1 <= rec.c_l / rec.q_l <= rec.q_l
    assert rec.gates is None or rec.gates.size == 0
    assert rec.wall_s > 0
    assert rec.root_observation.shape == (3, 2)
    total = rec.totals() + rec.totals()
    assert isinstance(total, PlanTotals) and total.decisions == 2
    assert total.stats["belief"].queries == 2 * rec.stats["belief"].queries
    assert sum([rec.totals()] * 3).c_l == pytest.approx(3 * rec.c_l)


def test_exact_tree_factors_tiger():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner(tiger, 2).plan(tiger.initial_belief())
    # six branches, all with P(o | b, a) = 1/2 (hand calculation)
    assert rec.c_l == rec.c_l_exact == pytest.approx(12.0)
    assert rec.q_l == pytest.approx(6 * np.sqrt(2))
    assert all(s.queries == 0 for s in rec.stats.values())


def test_same_seed_same_decision():
    robot = qbrl.load("robot")
    p = LookaheadPlanner.from_names(robot, 2, reward="direct", observation="direct", belief="classical", samples=5)
    a, b = p.plan(robot.initial_belief(), rng=11), p.plan(robot.initial_belief(), rng=11)
    np.testing.assert_array_equal(a.q_values, b.q_values)
    np.testing.assert_array_equal(a.updates.queries, b.updates.queries)
    c = p.plan(robot.initial_belief(), rng=12)
    assert not np.array_equal(a.updates.queries, c.updates.queries) or not np.array_equal(a.q_values, c.q_values)


def test_budget_spends_exactly_the_budget():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner.from_names(tiger, 2, belief="classical", budget=9).plan(tiger.initial_belief(), rng=0)
    assert np.all(rec.updates.queries == 9)
    auto = LookaheadPlanner.from_names(tiger, 2, belief="classical", samples=5, budget="auto").plan([0.8, 0.2], rng=0)
    np.testing.assert_array_equal(auto.updates.queries, np.ceil(5 / auto.updates.p_estimate - 1e-9))


@pytest.mark.parametrize("kwargs, match", [
    ({"reward": "sampled"}, "reward estimator"),
    ({"belief": "magic"}, "belief estimator"),
    ({"reward": "direct"}, "samples="),
    ({"belief": "classical"}, "samples="),
    ({"belief": "exact", "budget": 10}, "budget"),
    ({"belief": "classical", "samples": 0}, "positive int"),
    ({"belief": "classical", "samples": {"beleif": 3}}, "unknown keys"),
    ({"horizon": 0}, "horizon"),
    ({"discount": 1.5}, "discount"),
    ({"belief": "classical", "budget": 10**8}, "max_queries"),
    ({"belief": "classical", "samples": 5, "budget": "half"}, "positive int"),
    ({"belief": "quantum", "samples": 5, "backend": "qpu"}, "unknown quantum backend"),
    ({"belief": "quantum", "samples": 5, "schedule": "fastest"}, "unknown schedule"),
])
def test_bad_configuration(kwargs, match):
    tiger = qbrl.load("tiger")
    horizon = kwargs.pop("horizon", 2)
    with pytest.raises(ValueError, match=match):
        LookaheadPlanner.from_names(tiger, horizon, **kwargs)


def test_bad_belief_names_the_problem():
    tiger = qbrl.load("tiger")
    with pytest.raises(qbrl.ModelError, match="belief"):
        LookaheadPlanner(tiger, 2).plan([0.7, 0.7])


def test_large_counts_agree_with_exact_classical():
    """With 20 000 samples per estimate the classical planner picks the exact planner's action.

    The beliefs are chosen with an exact Q gap of at least 1 between the best and second action;
    with n = m = l = 20 000 each Q estimate has a standard error below 0.1 (rewards within
    [-10, 5], probabilities within ±0.004, beliefs within ±0.004), so a wrong choice would need a
    deviation of more than 5 standard errors (fixed seeds; p < 1e-6 per belief).
    """
    for name in ("tiger", "robot"):
        ddn = qbrl.load(name)
        exact = LookaheadPlanner(ddn, 2)
        sampled = LookaheadPlanner.from_names(ddn, 2, reward="direct", observation="direct", belief="classical",
                                   samples=20_000)
        for b in _separated_beliefs(ddn, exact, 4):
            assert sampled.plan(b, rng=1).action == exact.plan(b).action


def _separated_beliefs(ddn, exact, count):
    rng = np.random.default_rng(0)
    out = [ddn.initial_belief().reshape(-1)]
    while len(out) < count:
        b = rng.dirichlet(np.full(ddn.n_states, 0.5))
        q = np.sort(exact.plan(b).q_values)
        if q[-1] - q[-2] >= 1.0:
            out.append(b)
    return out


def test_large_counts_agree_with_exact_quantum_ideal():
    """The quantum planner on the ideal backend, l = 2000: same margin argument as above."""
    ddn = qbrl.load("tiger")
    exact = LookaheadPlanner(ddn, 2)
    sampled = LookaheadPlanner.from_names(ddn, 2, reward="direct", observation="direct", belief="quantum",
                               samples={"reward": 20_000, "observation": 20_000, "belief": 2000},
                               backend="ideal")
    for b in _separated_beliefs(ddn, exact, 4):
        rec = sampled.plan(b, rng=2)
        assert rec.action == exact.plan(b).action
        assert rec.stats["belief"].backend == "ideal"
        assert np.all(rec.updates.accepted == 2000)
