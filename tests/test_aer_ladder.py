"""Aer's ladder mode (one B·G^K simulation per template and belief, shots of B·G^k drawn from the
distribution saved after the k-th G) samples the same laws as running every B·G^k with shots."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sst
from test_quantum_engine import chain, counts_of
from test_sampling import ALPHA, assert_matches

import qbrl
import qbrl.exact as ex
import qbrl.quantum.aer as aer_mod
from qbrl.compile import belief_update_template
from qbrl.quantum import BeliefQuery, QuantumSampler, rejection_sample, sample_many
from qbrl.quantum.aer import AerExecutor


def _all_queries(ddn, n):
    b = ddn.initial_belief()
    return [BeliefQuery(ddn, b, a, int(o), accepted=n)
            for a in range(ddn.n_actions)
            for o in np.flatnonzero(ex.observation_probabilities(ddn, b, a).reshape(-1) > 0)]


@pytest.mark.parametrize("name", ["tiger", "robot"])
def test_ladder_matches_exact_every_action_and_observation(name):
    ddn = qbrl.load(name)
    qs = _all_queries(ddn, 1500)
    res = sample_many(qs, QuantumSampler.from_names(AerExecutor(ladder=True), "exponential"), rng=5)
    for q, (s, st) in zip(qs, res):
        assert st.backend == "aer" and st.accepted == 1500
        assert_matches(counts_of(ddn, s), ex.belief_update(ddn, q.belief, q.action, q.observation), q.label)


def test_ladder_acceptance_law_per_k():
    """Binomial 99.9 % interval of the acceptance count of 2,000 shots at each fixed k."""
    d = chain(0.05)
    th = math.asin(math.sqrt(0.05))
    ex_ = AerExecutor(ladder=True)
    for k in range(5):
        s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=(2 * k + 1) * 2000, schedule=k, backend=ex_, rng=k)
        assert st.shots == 2000 and st.queries == (2 * k + 1) * 2000 and st.grover_iterations == 2000 * k
        lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 2000, math.sin((2 * k + 1) * th) ** 2)
        assert lo <= st.accepted <= hi, f"k={k}: {st.accepted} not in [{lo}, {hi}]"


def test_saved_distributions_are_the_exact_amplified_laws():
    """The ladder's distribution at k has acceptance sin²((2k+1)θ) to 1e-9 (exact maths)."""
    ddn = qbrl.load("robot")
    b = ddn.initial_belief()
    a, o = 0, 1
    tpl = belief_update_template(ddn, a, o)
    th = math.asin(math.sqrt(ex.evidence_probability(ddn, b, a, o)))
    exe = AerExecutor(ladder=True)
    q = BeliefQuery(ddn, b, a, o, budget=(2 * 6 + 1) * 10)
    rejection_sample(ddn, b, a, o, budget=13 * 10, schedule=6, backend=exe, rng=0)
    (cdfs,) = [v for k, v in exe._ladders.items() if k[0] == id(tpl)]
    assert len(cdfs) == 7
    nq = len(tpl.query)
    codes = np.arange(cdfs[0].size)
    accept, _ = tpl.decode(codes)
    for k, cdf in enumerate(cdfs):
        p = np.diff(np.concatenate(([0.0], cdf)))
        assert p[accept].sum() == pytest.approx(math.sin((2 * k + 1) * th) ** 2, abs=1e-9)
    assert q.p_dense == pytest.approx(math.sin(th) ** 2) and nq == 1


def test_ladder_same_seed_same_samples_and_mixed_widths(monkeypatch):
    tiger, robot = qbrl.load("tiger"), qbrl.load("robot")
    wt = belief_update_template(tiger, 0, 0).layout.num_qubits
    wr = belief_update_template(robot, 0, 0).layout.num_qubits
    assert wt < wr
    monkeypatch.setattr(aer_mod, "LADDER_QUBITS", wr)  # robot by ladder, tiger by counts, one call
    qs = [BeliefQuery(tiger, tiger.initial_belief(), 0, 0, accepted=800),
          BeliefQuery(robot, robot.initial_belief(), 0, 1, accepted=800)]
    r1 = sample_many(qs, QuantumSampler.from_names(AerExecutor()), rng=3)
    r2 = sample_many(qs, QuantumSampler.from_names(AerExecutor()), rng=3)
    for (s1, st1), (s2, st2), q in zip(r1, r2, qs):
        np.testing.assert_array_equal(s1, s2)
        assert st1.k_histogram == st2.k_histogram
        assert_matches(counts_of(q.ddn, s1), ex.belief_update(q.ddn, q.belief, q.action, q.observation), q.label)


def test_ladder_flag_is_checked():
    with pytest.raises(TypeError, match="ladder"):
        AerExecutor(ladder="yes")


def test_ladder_on_the_matrix_product_state_method():
    """``backend="aer-mps"``: Aer's exact MPS method behind the same ladder, same laws."""
    from qbrl.quantum import make_executor

    exe = make_executor("aer-mps")
    assert exe.label == "aer-mps"
    d = chain(0.05)
    th = math.asin(math.sqrt(0.05))
    for k in (0, 3):
        s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=(2 * k + 1) * 2000, schedule=k,
                                 backend=AerExecutor(ladder=True, method="matrix_product_state"), rng=10 + k)
        lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 2000, math.sin((2 * k + 1) * th) ** 2)
        assert lo <= st.accepted <= hi, f"k={k}: {st.accepted} not in [{lo}, {hi}]"
    ddn = qbrl.load("robot")
    qs = _all_queries(ddn, 800)[:3]
    for q, (x, st) in zip(qs, sample_many(qs, QuantumSampler.from_names(exe), rng=4)):
        assert st.backend == "aer-mps"
        assert_matches(counts_of(ddn, x), ex.belief_update(ddn, q.belief, q.action, q.observation), q.label)
