"""Noisy execution (qbrl.quantum.noise, the noise-aware schedule): exact laws as references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sst
from test_sampling import ALPHA, assert_matches

import qbrl
import qbrl.exact as ex
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import (
    BeliefQuery,
    NoiseAware,
    NoiseCalibration,
    NoiseSpec,
    QuantumSampler,
    calibrate,
    make_schedule,
    noisy_backend,
    rejection_sample,
    sample_many,
    total_variation,
)
from qbrl.quantum.noise import empirical_distribution, measure_k, parse_noise


def test_zero_error_model_is_the_noiseless_law():
    # acceptance ~ Binomial(shots, sin²((2k+1)θ)) (two-sided binomial test) and accepted values
    # ~ the exact posterior (chi-square), each at ALPHA = 1e-3, fixed seeds
    d = evidence_chain(0.1)
    be = noisy_backend(error_2q=0.0, error_1q=0.0, readout=0.0)
    post = ex.belief_update(d, d.initial_belief(), 0, 1)
    for k in (0, 1, 2):
        q = BeliefQuery(d, d.initial_belief(), 0, 1, budget=3000 * (2 * k + 1))
        [(s, st)] = sample_many([q], QuantumSampler.from_names(be, k), rng=10 + k)
        assert st.shots == 3000 and st.backend == "aer+noise(e2=0,e1=0,ro=0)"
        p_acc = math.sin((2 * k + 1) * math.asin(math.sqrt(0.1))) ** 2
        assert sst.binomtest(st.accepted, st.shots, p_acc).pvalue > ALPHA, (k, st.accepted)
        counts = np.bincount(np.ravel_multi_index(tuple(s.T), d.state_shape), minlength=d.n_states)
        assert_matches(counts, post, f"zero-noise k={k}")


def test_noise_model_shape_and_spec_validation():
    nm = NoiseSpec(error_2q=2e-3, error_1q=2e-4, readout=1e-2).noise_model()
    assert {"cx", "sx", "x", "measure"} <= set(nm.noise_instructions)
    assert "rz" not in nm.noise_instructions  # virtual on IBM devices
    with pytest.raises(ValueError, match="error_2q"):
        NoiseSpec(error_2q=-1e-3)
    assert NoiseSpec.device_like(2e-3) == NoiseSpec(2e-3, 2e-4, 1e-2)
    assert parse_noise("e2=1e-3,e1=1e-4,ro=0.02") == NoiseSpec(1e-3, 1e-4, 0.02)
    with pytest.raises(ValueError, match="unknown key"):
        parse_noise("cz=1e-3")


def test_heavy_noise_departs_from_the_ideal_law():
    # at 5 % two-qubit error the acceptance of k = 5 (ideal ≈ 1 at p = 0.02) collapses
    d = evidence_chain(0.02)
    pt = measure_k(d, d.initial_belief(), 0, 1, k=5, shots=2000, backend=noisy_backend(error_2q=0.05), rng=3)
    assert pt.acceptance_ideal > 0.99
    assert sst.binomtest(pt.accepted, pt.shots, 0.8, alternative="less").pvalue < ALPHA


def test_tvd_estimator_against_exact_values():
    # hand values: ½ Σ|p − q|
    assert total_variation([0.75, 0.25], [0.5, 0.5]) == pytest.approx(0.25)
    assert total_variation([1, 0, 0], [0, 0, 1]) == pytest.approx(1.0)
    assert total_variation(np.eye(2)[0], [0.5, 0.5]) == pytest.approx(0.5)
    s = np.array([[0], [0], [0], [1]])
    assert empirical_distribution(s, (2,)).tolist() == [0.75, 0.25]
    # the estimator of TVD(q, p) from n samples of q: |TVD(emp, p) − TVD(q, p)| ≤ TVD(emp, q), and
    # by Bretagnolle–Huber–Carol P(Σ|emp − q| ≥ λ) ≤ 2^m exp(−nλ²/2): λ at ALPHA below
    gen = np.random.default_rng(5)
    q, p = np.array([0.1, 0.2, 0.3, 0.4]), np.array([0.25, 0.25, 0.25, 0.25])
    n = 20_000
    x = gen.choice(4, size=n, p=q)[:, None]
    lam = math.sqrt(2 * (4 * math.log(2) - math.log(ALPHA)) / n)
    emp = empirical_distribution(x, (4,))
    assert abs(total_variation(emp, p) - total_variation(q, p)) <= lam / 2
    assert total_variation(q, p) == pytest.approx(0.2)


def test_calibration_from_gate_counts():
    d = evidence_chain(0.02)
    assert calibrate(d, NoiseSpec()).fidelity_g == 1.0
    spec = NoiseSpec(error_2q=2e-3)
    cal = calibrate(d, spec)
    tpl = qbrl.compile.belief_update_template(d, 0, 1)
    n_cx = tpl.resources("BG^k", k=1).cx - tpl.resources("BG^k", k=0).cx
    assert cal.fidelity_g == pytest.approx((1 - 2e-3 * 4 / 3) ** n_cx)
    assert cal.evidence_bits == 1 and cal.query_bits == 1
    # noiseless calibration reproduces the ideal law and bound 0
    ideal = NoiseCalibration()
    ks = np.arange(6)
    assert np.allclose(ideal.acceptance(ks, 0.02), qbrl.quantum.acceptance_probability(ks, 0.02))
    assert np.allclose(ideal.tvd_bound(ks, 0.02), 0)


def test_noise_aware_is_optimal_without_noise_and_in_the_table():
    assert isinstance(make_schedule("noise-aware"), NoiseAware)
    na = NoiseAware()
    for p in (0.005, 0.02, 0.1, 0.5):
        assert na.choose(p) == qbrl.quantum.optimal_k(p)
    assert na.choose(None) == 0


def test_noise_aware_never_worse_than_classical_when_noise_is_large():
    # at 5 % two-qubit error nothing pays: k = 0 for every P(e), and its queries per accepted
    # sample are classical rejection's: accepted ~ Binomial(queries, p) (binomial test at ALPHA)
    d = evidence_chain(0.05)
    spec = NoiseSpec(error_2q=0.05)
    cal = calibrate(d, spec)
    na = NoiseAware(calibration=cal)
    for p in (0.005, 0.02, 0.05, 0.2):
        k = na.choose(p)
        assert k == 0 or (2 * k + 1) / float(cal.acceptance(k, p)) < 1 / p, (p, k)
    s, st = rejection_sample(d, d.initial_belief(), 0, 1, accepted=200, schedule=na,
                             backend=noisy_backend(spec=spec), rng=7)
    assert dict(st.k_histogram) == {0: st.shots}
    # stopping at the 200th acceptance: shots ~ NegBinomial; its upper tail at ALPHA
    hi = 200 + sst.nbinom.ppf(1 - ALPHA, 200, 0.05)
    assert st.queries <= hi


def test_noise_aware_backs_off_online():
    # no calibration (assumes an ideal device): starts at the ideal k* = 4 for p = 0.02, sees far
    # fewer acceptances under 3 % two-qubit error and refits its fidelity, choosing a lower k
    d = evidence_chain(0.02)
    s, st = rejection_sample(d, d.initial_belief(), 0, 1, accepted=300, schedule="noise-aware",
                             backend=noisy_backend(error_2q=0.03), rng=11)
    ks = dict(st.k_histogram)
    assert qbrl.quantum.optimal_k(0.02) == 4
    assert 4 in ks and min(ks) < 4 and len(s) == 300


def test_noise_aware_meets_the_bound_at_moderate_noise():
    # e2 = 2e-3 (device-like ratios): the chosen k amplifies, and the measured TVD from the exact
    # posterior stays below 0.05 (TVD sampling s.d. ≈ 0.006 at 4,000 samples)
    d = evidence_chain(0.02)
    spec = NoiseSpec.device_like(2e-3)
    na = NoiseAware(calibration=calibrate(d, spec))
    assert 2 <= na.choose(0.02) <= 5
    s, st = rejection_sample(d, d.initial_belief(), 0, 1, accepted=4000, schedule=na,
                             backend=noisy_backend(spec=spec), rng=13)
    post = ex.belief_update(d, d.initial_belief(), 0, 1)
    assert total_variation(empirical_distribution(s, d.state_shape), post) < 0.05
    assert st.queries / st.accepted < 50 / 3  # classical: 1/p = 50


def test_noisy_backend_in_the_planner():
    tiger = qbrl.load("tiger")
    from qbrl.planning import LookaheadPlanner

    pl = LookaheadPlanner.from_names(tiger, horizon=1, belief="quantum", samples={"belief": 5},
                          backend=noisy_backend(error_2q=1e-3), schedule="noise-aware")
    rec = pl.plan(tiger.initial_belief(), rng=0)
    assert rec.action in (0, 1, 2)


def test_fake_device_when_installed():
    pytest.importorskip("qiskit_ibm_runtime")
    d = qbrl.load("tiger")
    be = noisy_backend(device="fake_manila")
    assert be.qbrl_target is not None and be.qbrl_label == "aer+fake_manila"
    s, st = rejection_sample(d, [0.5, 0.5], 0, 0, accepted=50, backend=be, rng=0)
    assert len(s) == 50 and st.backend == "aer+fake_manila"
    cal = calibrate(d, be)
    assert 0 < cal.fidelity_g < 1 and cal.readout > 0


def test_fake_device_without_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "qiskit_ibm_runtime", None)
    with pytest.raises(ImportError, match=r"qbrl\[ibm\]"):
        noisy_backend(device="kingston")


def test_cli_noise_flag(capsys):
    import json

    from qbrl.cli import main

    rc = main(["run", "tiger", "--noise", "2e-3", "--schedule", "noise-aware", "--steps", "2", "--horizon", "1",
               "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["agents"][0]["planner"]["schedule"] == "noise-aware"  # the schedule's own name
    assert main(["run", "tiger", "--noise", "2e-3", "--backend", "ideal", "--steps", "1"]) == 2
    assert "cannot be combined" in capsys.readouterr().err
