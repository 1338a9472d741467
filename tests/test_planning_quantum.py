"""The quantum belief estimator inside the planner: batching per depth, P̂ hand-off, accounting."""

from __future__ import annotations

import numpy as np
import pytest

import qbrl
import qbrl.quantum as quantum
from qbrl.planning import LookaheadPlanner
from qbrl.quantum.backends import IdealExecutor
from qbrl.quantum.schedules import Optimal


@pytest.fixture
def calls(monkeypatch):
    """Record every sample_many call the planner makes (and run the real one)."""
    seen = []
    real = quantum.sample_many

    def spy(queries, sampler, **kw):
        out = real(queries, sampler, **kw)
        seen.append((list(queries), sampler, out))
        return out

    monkeypatch.setattr(quantum, "sample_many", spy)
    return seen


def test_one_sampler_call_per_depth_with_the_planners_estimates(calls):
    tiger = qbrl.load("tiger")
    p = LookaheadPlanner.from_names(tiger, 3, reward="direct", observation="direct", belief="quantum", samples=4,
                         backend="ideal", schedule="optimal")
    rec = p.plan(tiger.initial_belief(), rng=3)
    assert len(calls) == 2  # depths 0 and 1 have belief updates; depth 2 is the leaves
    for d, (queries, sampler, _) in enumerate(calls):
        log = rec.updates.at_depth(d)
        assert len(queries) == len(log)
        # names were resolved once, when the planner was built: the one QuantumSampler reaches the engine
        assert isinstance(sampler.schedule, Optimal) and isinstance(sampler.executor, IdealExecutor)
        assert sampler is p.estimator.sampler and sampler.executor is p.estimator.executor
        np.testing.assert_allclose([q.p_estimate for q in queries], log.p_estimate)
        assert [q.action for q in queries] == log.action.tolist()
        assert [q.observation for q in queries] == log.observation.tolist()
        assert all(q.accepted == 4 and q.budget is None for q in queries)
    # the root P̂ are direct-sampling frequencies with m = 4
    assert set(np.round(rec.updates.at_depth(0).p_estimate * 4, 9)) <= {1.0, 2.0, 3.0, 4.0}


def test_quantum_record_accounting(calls):
    tiger = qbrl.load("tiger")
    p = LookaheadPlanner.from_names(tiger, 2, belief="quantum", samples=6, backend="ideal")
    rec = p.plan([0.7, 0.3], rng=4)
    b = rec.stats["belief"]
    assert b.backend == "ideal" and b.accepted == 6 * len(rec.updates)
    assert b.queries == int(rec.updates.queries.sum()) == b.shots + 2 * b.grover_iterations
    assert np.all(rec.updates.accepted == 6)
    # gates: Σ over queries of the sampler's own executed_resources (Σ over shots of B·G^k)
    [(queries, _, results)] = calls
    expected = sum(quantum.executed_resources(q, stats) for q, (_, stats) in zip(queries, results))
    assert rec.gates == expected
    assert rec.gates.cx > 0
    assert rec.stats["reward"].queries == rec.stats["observation"].queries == 0  # exact estimators


def test_quantum_budget_is_spent_exactly():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner.from_names(tiger, 2, belief="quantum", budget=13, backend="ideal").plan([0.6, 0.4], rng=5)
    assert np.all(rec.updates.queries == 13)


def test_quantum_on_aer_runs_circuits():
    tiger = qbrl.load("tiger")
    rec = LookaheadPlanner.from_names(tiger, 2, belief="quantum", samples=2, backend="aer").plan(tiger.initial_belief(), rng=6)
    b = rec.stats["belief"]
    assert b.backend == "aer" and b.sampler_jobs >= 1 and b.accepted == 2 * len(rec.updates)
    assert rec.gates.cx > 0
