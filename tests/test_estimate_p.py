"""P(e) from a query's own shots (qbrl.quantum.estimate): the per-k acceptance record, the MLE
against closed forms and a brute-force maximum, and the interval's coverage on simulated
experiments at known P(e) (exact binomial test, Bonferroni-corrected, fixed seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import BeliefQuery, PEstimate, QuantumSampler, estimate_p, rejection_sample, sample_many
from qbrl.quantum.estimate import estimate_p_counts, log_likelihood, shot_counts
from qbrl.stats import SamplingStats


# ---------------------------------------------------------------------------------- the record
def test_k_accepted_validates_merges_and_serialises():
    a = SamplingStats(queries=9, accepted=2, shots=3, grover_iterations=3, k_histogram={0: 1, 2: 1, 1: 1},
                      k_accepted={2: 1, 0: 1})
    assert a.k_accepted == ((0, 1), (2, 1)) and a.k_accepted_counts == {0: 1, 2: 1}
    b = SamplingStats(queries=3, accepted=1, shots=1, grover_iterations=1, k_histogram={1: 1}, k_accepted={1: 1})
    s = a + b
    assert s.k_accepted == ((0, 1), (1, 1), (2, 1)) and s.accepted == 3
    assert s.to_dict()["k_accepted"] == {"0": 1, "1": 1, "2": 1}
    with pytest.raises(ValueError, match="k_accepted"):  # more accepted at k than shots at k
        SamplingStats(queries=3, accepted=1, shots=1, grover_iterations=1, k_histogram={1: 1}, k_accepted={0: 1})
    with pytest.raises(ValueError, match="k_accepted"):  # more than accepted in all
        SamplingStats(queries=3, accepted=1, shots=2, grover_iterations=0, k_histogram={0: 3}, k_accepted={0: 2})


@pytest.mark.parametrize("backend", ["ideal", "aer", "statevector"])
def test_engine_records_acceptances_per_k(backend):
    d = evidence_chain(0.05)
    _, st = rejection_sample(d, d.initial_belief(), 0, 1, accepted=6, backend=backend, rng=3)
    hist, acc = st.k_counts, st.k_accepted_counts
    assert sum(acc.values()) == st.accepted == 6
    assert all(0 < c <= hist[k] for k, c in acc.items())


def test_engine_records_acceptances_in_streams_lookahead_and_budgets():
    d = evidence_chain(0.02)
    for kw in ({"schedule": 3, "accepted": 20}, {"schedule": "optimal", "accepted": 20},
               {"schedule": "exponential", "budget": 400}, {"schedule": "adaptive", "accepted": 20}):
        for backend in ("ideal", "aer"):  # aer looks ahead under exponential search
            _, st = rejection_sample(d, d.initial_belief(), 0, 1, backend=backend, rng=5, **kw)
            assert sum(st.k_accepted_counts.values()) == st.accepted, (kw, backend)
            assert all(c <= st.k_counts[k] for k, c in st.k_accepted), (kw, backend)


# ---------------------------------------------------------------------------------- the MLE
def test_edge_cases():
    assert math.isnan(estimate_p(SamplingStats()).p) and tuple(estimate_p(SamplingStats()))[1:] == (0.0, 1.0)
    p, lo, hi = estimate_p_counts([0], [8], [8])  # all accepted at k = 0
    assert p == pytest.approx(1.0) and hi == pytest.approx(1.0) and 0 < lo < 1
    p, lo, hi = estimate_p_counts([0, 3], [8, 4], [0, 0])  # none accepted
    assert p == pytest.approx(0.0, abs=1e-9) and lo == 0.0 and 0 < hi < 1
    assert isinstance(estimate_p_counts([0], [5], [2]), PEstimate)
    with pytest.raises(ValueError, match="confidence"):
        estimate_p_counts([0], [5], [2], confidence=1.0)
    with pytest.raises(ValueError):
        estimate_p_counts([0], [5], [6])


def test_classical_counts_give_the_binomial_mle_and_interval():
    # k = 0 only: p̂ = a/n, and the interval's ends are where 2(ℓ̂ − ℓ) equals the χ²₁ cut
    p, lo, hi = estimate_p_counts([0], [200], [30], conservative=False)
    assert p == pytest.approx(30 / 200, rel=1e-6)
    for end in (lo, hi):
        t = math.asin(math.sqrt(end))
        drop = 2 * (log_likelihood(math.asin(math.sqrt(p)), [0], [200], [30])[0]
                    - log_likelihood(t, [0], [200], [30])[0])
        assert drop == pytest.approx(sps.chi2.ppf(0.95, 1), rel=1e-4)
    st = SamplingStats.classical(queries=200, accepted=30)  # a classical record: no k_accepted needed
    assert estimate_p(st, conservative=False).p == pytest.approx(0.15, rel=1e-6)
    with pytest.raises(ValueError, match="weighted"):
        shot_counts(SamplingStats.weighted(queries=10, nonzero=5, ess=3.0))


def test_mle_is_the_global_maximum_of_a_multimodal_likelihood():
    g = np.random.default_rng(0)
    for _ in range(10):
        ks = np.sort(g.choice(40, size=4, replace=False))
        p = 10 ** g.uniform(-3, -0.5)
        n = g.integers(1, 30, size=4)
        a = g.binomial(n, np.sin((2 * ks + 1) * math.asin(math.sqrt(p))) ** 2)
        est = estimate_p_counts(ks, n, a)
        brute = np.linspace(0, math.pi / 2, 400_001)
        best = log_likelihood(brute, ks, n, a).max()
        got = log_likelihood(math.asin(math.sqrt(est.p)), ks, n, a)[0]
        assert got >= best - 1e-6
        assert est.low <= est.p <= est.high


# ---------------------------------------------------------------------------------- coverage
CONFIGS = [(p, mix) for p in (1e-3, 1e-2, 0.1, 0.5) for mix in ("exponential", "adaptive", "classical")]
N_EXPERIMENTS = 300
ALPHA = 0.01  # family-wise, over all configurations (Bonferroni)


@pytest.mark.parametrize(("p", "mix"), CONFIGS)
def test_interval_covers_p_at_the_stated_level(p, mix):
    """N seeded experiments (one query of l = 10 accepted samples each, ideal backend) at known
    P(e) = p; H0: coverage >= 95 %, rejected when P(Bin(N, 0.95) <= covered) < ALPHA / configs
    (one-sided exact binomial test)."""
    d = evidence_chain(p)
    schedule = 0 if mix == "classical" else mix
    qs = [BeliefQuery(d, d.initial_belief(), 0, 1, accepted=10) for _ in range(N_EXPERIMENTS)]
    res = sample_many(qs, QuantumSampler.from_names("ideal", schedule), rng=100 + CONFIGS.index((p, mix)))
    covered = 0
    for _, st in res:
        e = estimate_p(st, 0.95)
        covered += e.low <= p <= e.high
    p_value = sps.binom.cdf(covered, N_EXPERIMENTS, 0.95)
    assert p_value >= ALPHA / len(CONFIGS), f"coverage {covered / N_EXPERIMENTS:.3f} at p={p}, {mix}"
