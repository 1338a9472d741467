"""Strategies are values: one registry of names, objects below the edges, descriptions from the
objects themselves (issue 17)."""

from __future__ import annotations

import subprocess
import sys
import warnings

import numpy as np
import pytest

import qbrl
from qbrl.planning import (
    ClassicalRejection,
    DirectObservation,
    DirectReward,
    ExactBelief,
    LookaheadPlanner,
    ProposalParticles,
    QuantumRejection,
    ShotObservation,
    WeightedParticles,
)
from qbrl.quantum import (
    BeliefQuery,
    IdealExecutor,
    QuantumSampler,
    Schedule,
    Warm,
    make_executor,
    make_schedule,
    registry,
    sample_many,
)
from qbrl.stats import SamplingStats


def test_registry_lists_each_name_once_and_builds_it():
    assert registry.BACKEND_NAMES == ("aer", "aer-mps", "ideal", "statevector")
    assert set(registry.backend_names("aer")) == {"aer", "aer-mps"}
    assert "fixed-point" in registry.SCHEDULE_NAMES and "fixed-point" not in registry.schedule_names("cli")
    for name in registry.BACKEND_NAMES:
        exe = make_executor(name)
        assert exe.label == name  # aer-mps is labelled by its constructor, not overwritten afterwards
    for name in registry.schedule_names("cli"):
        assert make_schedule(name).name == name
    assert make_schedule("fixed-point", lower_bound=0.1).name == "fixed-point"
    with pytest.raises(ValueError, match=r"unknown backend 'qpu'.*'aer-mps'"):
        make_executor("qpu")
    with pytest.raises(ValueError, match=r"unknown schedule 'fastest'.*'noise-aware'"):
        make_schedule("fastest")


def test_cli_choices_are_the_registry():
    from qbrl.commands import run

    assert tuple(run.BACKENDS) == registry.backend_names("cli")
    assert tuple(run.SCHEDULES) == registry.schedule_names("cli")


def test_registry_and_the_cli_parser_import_no_qiskit():
    code = ("import sys, qbrl.quantum.registry, qbrl.cli as c; c.build_parser(); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('qiskit', 'qiskit_aer')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stderr


def test_quantum_sampler_is_a_frozen_pair_of_objects():
    s = QuantumSampler.from_names("ideal", "warm")
    assert isinstance(s.executor, IdealExecutor) and isinstance(s.schedule, Warm)
    assert s.describe() == {"backend": "ideal", "schedule": "warm"}
    with pytest.raises(AttributeError):
        s.schedule = make_schedule("optimal")  # frozen
    for bad in (("aer", Warm()), (IdealExecutor(), "warm"), (IdealExecutor(), 1)):
        with pytest.raises(TypeError, match="from_names"):
            QuantumSampler(*bad)


def test_sample_many_takes_a_sampler_and_deprecates_names():
    tiger = qbrl.load("tiger")
    q = [BeliefQuery(tiger, [0.5, 0.5], 0, 0, accepted=20)]
    new = sample_many(q, QuantumSampler.from_names("ideal", "exponential"), rng=3)
    with pytest.warns(DeprecationWarning, match="QuantumSampler"):
        old = sample_many(q, backend="ideal", schedule="exponential", rng=3)
    np.testing.assert_array_equal(new[0].samples, old[0].samples)
    assert new[0].stats.queries == old[0].stats.queries
    with pytest.raises(TypeError, match="QuantumSampler"):
        sample_many(q, "ideal", rng=3)
    with pytest.raises(TypeError, match="not both"):
        sample_many(q, QuantumSampler.from_names("ideal"), backend="aer", rng=3)


def test_a_user_schedule_is_checked_by_the_protocol():
    class Constant:  # structural: everything the engine asks of a schedule
        name, exact_p = "constant", False

        def start(self, n, p):
            return None

        def draw(self, state, idx, gen):
            return np.zeros(len(idx), dtype=np.int64)

        def update(self, state, idx, k, success):
            pass

        def draw_ahead(self, state, idx, depth, gen):
            return None

        def update_ahead(self, state, idx, failures, success):
            pass

        def ahead_limit(self, state, idx, m_cap):
            return 1

        def concurrency(self, state, pending):
            return pending

        def stream_k(self, state):
            return None

        def update_stream(self, state, attempts, successes):
            pass

        def circuit_for(self, k):
            return None

        def stream_limit(self, state):
            return None

        def stream_acceptance(self, state):
            return None

    assert isinstance(Constant(), Schedule)
    s = QuantumSampler(IdealExecutor(), Constant())
    tiger = qbrl.load("tiger")
    [(x, st)] = sample_many([BeliefQuery(tiger, [0.5, 0.5], 0, 0, accepted=10)], s, rng=1)
    assert st.accepted == 10 and dict(st.k_histogram) == {0: st.shots}


def test_describe_is_the_estimators_own():
    tiger = qbrl.load("tiger")
    quantum = LookaheadPlanner(tiger, 2, belief=QuantumRejection(IdealExecutor(), Warm()), samples=5)
    d = quantum.describe()
    assert (d["belief"], d["backend"], d["schedule"], d["samples"]["belief"]) == ("quantum", "ideal", "warm", 5)
    for est in (ExactBelief(), ClassicalRejection(), WeightedParticles(), ProposalParticles()):
        p = LookaheadPlanner(tiger, 2, belief=est, samples=5 if est.sampled else None,
                             reward=DirectReward(3), observation=DirectObservation(4))
        d = p.describe()
        assert d["belief"] == est.name and d["backend"] is None and d["schedule"] is None
        assert (d["reward"], d["observation"], d["samples"]["reward"], d["samples"]["observation"]) == \
            ("direct", "direct", 3, 4)
    shots = LookaheadPlanner(tiger, 2, belief=ClassicalRejection(), samples=5, observation=ShotObservation())
    assert shots.describe()["observation"] == "shots" and shots.samples["observation"] is None
    with pytest.raises(TypeError, match="QuantumRejection.from_names"):
        QuantumRejection("aer", "exponential")
    with pytest.raises(ValueError, match="rejection sampling's shots"):
        LookaheadPlanner(tiger, 2, belief=WeightedParticles(), samples=5, observation=ShotObservation())


def test_the_planner_resolves_names_once(monkeypatch):
    """from_names builds the executor once; planning and updating never build another."""
    tiger = qbrl.load("tiger")
    planner = LookaheadPlanner.from_names(tiger, 2, belief="quantum", backend="aer", samples=3)
    exe = planner.estimator.executor
    calls = []
    real = registry.make_executor
    monkeypatch.setattr(registry, "make_executor", lambda *a, **k: calls.append(a) or real(*a, **k))
    for seed in range(2):
        rec = planner.plan(tiger.initial_belief(), rng=seed)
        planner.update(tiger.initial_belief(), rec.action, 0, rng=seed)
    assert calls == [] and planner.estimator.executor is exe


def test_names_in_the_constructor_are_deprecated_but_identical():
    tiger = qbrl.load("tiger")
    kw = dict(belief="quantum", backend="ideal", schedule="warm", samples=4, reward="direct", observation="direct")
    with pytest.warns(DeprecationWarning, match="from_names"):
        old = LookaheadPlanner(tiger, 2, **kw).plan(tiger.initial_belief(), rng=9)
    new = LookaheadPlanner.from_names(tiger, 2, **kw).plan(tiger.initial_belief(), rng=9)
    np.testing.assert_array_equal(old.q_values, new.q_values)
    assert old.stats["belief"].queries == new.stats["belief"].queries
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        LookaheadPlanner(tiger, 2, belief=ClassicalRejection(), samples=4)  # objects: no warning
    with pytest.raises(TypeError, match="RewardEstimator"):
        LookaheadPlanner(tiger, 2, reward=3)


def test_records_carry_their_semantics_not_a_label():
    """A weighted record's effective samples are its ESS whatever its backend label says."""
    classical = SamplingStats.classical(queries=10, accepted=5)
    weighted = SamplingStats.weighted(queries=10, nonzero=8, ess=4.0)
    assert (classical + weighted).effective_samples == pytest.approx(9.0)
    relabelled = SamplingStats.weighted(queries=10, nonzero=8, ess=4.0, backend="my-particles")
    assert (classical + relabelled).effective_samples == pytest.approx(9.0)


@pytest.mark.parametrize("get", [
    lambda: __import__("qbrl.planning.estimators", fromlist=["x"]).merge_stats,
    lambda: __import__("qbrl.planning.estimators", fromlist=["x"]).empty_resources,
    lambda: __import__("qbrl.planning.estimators", fromlist=["x"]).QuantumRejection,
    lambda: __import__("qbrl.planning.estimators", fromlist=["x"]).belief_updates,
    lambda: __import__("qbrl.planning", fromlist=["x"]).tree_factors,
    lambda: BeliefQuery(qbrl.load("tiger"), [0.5, 0.5], 0, 0, accepted=1).p_exact,
], ids=["merge_stats", "empty_resources", "estimators.QuantumRejection", "estimators.belief_updates",
        "planning.tree_factors", "BeliefQuery.p_exact"])
def test_dead_names_warn_for_one_release(get):
    with pytest.warns(DeprecationWarning):
        assert get() is not None


def test_return_info_is_deprecated_but_kept():
    tiger = qbrl.load("tiger")
    q = [BeliefQuery(tiger, [0.5, 0.5], 0, 0, accepted=3)]
    with pytest.warns(DeprecationWarning):
        batch, info = sample_many(q, backend="ideal", rng=0, return_info=True)
    assert info is batch.info and info.rounds >= 1


def test_names_share_one_executor_per_process():
    """A name given to rejection_sample again and again resolves to one executor (warm caches)."""
    a = make_executor("aer", shared=True)
    assert make_executor("aer", shared=True) is a and make_executor("aer") is not a
    assert make_executor("aer", shared=True, threads=2) is not a
