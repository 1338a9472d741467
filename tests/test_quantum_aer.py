"""Quantum rejection sampling executed on Aer (and Qiskit's StatevectorSampler): exact laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sst
from test_quantum_engine import chain, counts_of
from test_sampling import ALPHA, assert_matches

import qbrl
import qbrl.exact as ex
from qbrl.quantum import BeliefQuery, QuantumSampler, executed_resources, rejection_sample, sample_many


def _all_queries(ddn, n):
    b = ddn.initial_belief()
    return [BeliefQuery(ddn, b, a, int(o), accepted=n)
            for a in range(ddn.n_actions)
            for o in np.flatnonzero(ex.observation_probabilities(ddn, b, a).reshape(-1) > 0)]


@pytest.mark.parametrize("name, n, schedule", [("tiger", 1500, "exponential"), ("robot", 1500, "exponential"),
                                               ("gridworld", 300, "optimal")])
def test_aer_matches_exact_every_action_and_observation(name, n, schedule):
    # gridworld's 24 queries run 12-qubit circuits: the cost-optimal schedule keeps the PUB count
    # (one simulation each) small; its acceptance law is exercised below on tiger and robot
    ddn = qbrl.load(name)
    qs = _all_queries(ddn, n)
    res = sample_many(qs, QuantumSampler.from_names("aer", schedule), rng=11)
    info = res.info
    assert info.jobs == info.rounds
    for q, (s, st) in zip(qs, res):
        assert st.backend == "aer" and st.accepted == n
        assert_matches(counts_of(ddn, s), ex.belief_update(ddn, q.belief, q.action, q.observation), q.label)


def test_aer_acceptance_law_per_k():
    # binomial 99.9% interval for the acceptance count of 2,000 shots at each fixed k
    d = chain(0.05)
    th = math.asin(math.sqrt(0.05))
    for k in range(5):
        s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=(2 * k + 1) * 2000, schedule=k, backend="aer", rng=k)
        assert st.shots == 2000 and st.queries == (2 * k + 1) * 2000 and st.grover_iterations == 2000 * k
        lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 2000, math.sin((2 * k + 1) * th) ** 2)
        assert lo <= st.accepted <= hi, f"k={k}: {st.accepted} not in [{lo}, {hi}]"


def test_aer_exponential_grows_on_small_evidence():
    d = chain(0.01)
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, accepted=500, backend="aer", rng=2)
    assert max(st.k_counts) > 2 and st.queries / st.accepted < 9 / math.sqrt(0.01)
    assert_matches(counts_of(d, s), ex.belief_update(d, [0.5, 0.5], 0, 1), "aer exponential p=0.01")


def test_aer_same_seed_same_samples_and_stats():
    d = qbrl.load("robot")
    b = d.initial_belief()
    r1 = rejection_sample(d, b, 1, 1, accepted=40, backend="aer", rng=21)
    r2 = rejection_sample(d, b, 1, 1, accepted=40, backend="aer", rng=21)
    np.testing.assert_array_equal(r1[0], r2[0])
    assert r1[1].k_histogram == r2[1].k_histogram and r1[1].queries == r2[1].queries


def test_statevector_backend_and_user_sampler():
    from qiskit_aer.primitives import SamplerV2

    d = qbrl.load("tiger")
    s, st = rejection_sample(d, [0.5, 0.5], 0, 0, accepted=600, backend="statevector", rng=3)
    assert st.backend == "statevector"
    assert_matches(counts_of(d, s), [0.85, 0.15], "statevector")
    s2, st2 = rejection_sample(d, [0.5, 0.5], 0, 0, accepted=300, backend=SamplerV2(), rng=3)
    assert st2.backend == "SamplerV2" and len(s2) == 300
    assert_matches(counts_of(d, s2), [0.85, 0.15], "user Aer sampler")
    # a sampler with a fixed seed repeats its random numbers on every job: refused
    with pytest.raises(ValueError, match="fixed integer seed"):
        rejection_sample(d, [0.5, 0.5], 0, 0, accepted=3, backend=SamplerV2(seed=4), rng=3)


def test_executed_resources_add_up():
    d = qbrl.load("tiger")
    q = BeliefQuery(d, [0.5, 0.5], 0, 0, accepted=20)
    [(_, st)] = sample_many([q], QuantumSampler.from_names("ideal"), rng=1)
    from qbrl.compile import belief_update_template

    tpl = belief_update_template(d, 0, 0)
    r = executed_resources(q, st)
    want = sum(c * tpl.resources("BG^k", k=k).cx for k, c in st.k_histogram)
    assert r.cx == want and r.cx > 0


def test_routed_target_on_aer_is_exact():
    # circuits transpiled for a line-coupled generic device (layout + routing), executed noiselessly
    from qbrl.compile import generic_backend

    d = qbrl.load("robot")
    b = d.initial_belief()
    s, st = rejection_sample(d, b, 1, 1, accepted=800, backend="aer", rng=5, target=generic_backend("line", 8))
    assert_matches(counts_of(d, s), ex.belief_update(d, b, 1, 1), "routed on a line device")


def test_backend_failure_names_the_circuit():
    from qiskit.primitives import BaseSamplerV2

    class Broken(BaseSamplerV2):  # isolates the error path: a sampler whose job fails
        def run(self, pubs, *, shots=None):
            raise OSError("device offline")

    with pytest.raises(RuntimeError, match=r"Broken sampler job failed on circuits \['tiger\[a=0,o=0,k=0\]"):
        rejection_sample(qbrl.load("tiger"), [0.5, 0.5], 0, 0, accepted=2, backend=Broken(), rng=1)


def test_fake_ibm_backend_runs_when_installed():
    # the documented device path: circuits transpiled for a fake IBM device, run by Aer with the
    # device's noise model (samples are then no longer exact: only the accounting is checked)
    fake_provider = pytest.importorskip("qiskit_ibm_runtime.fake_provider")
    from qiskit_aer.primitives import SamplerV2

    fake = fake_provider.FakeManilaV2()
    d = qbrl.load("tiger")
    s, st = rejection_sample(d, [0.5, 0.5], 0, 0, accepted=50, backend=SamplerV2.from_backend(fake),
                             target=fake, rng=0)
    assert len(s) == 50 and st.backend == "SamplerV2"
    assert st.queries == sum((2 * k + 1) * c for k, c in st.k_histogram)
