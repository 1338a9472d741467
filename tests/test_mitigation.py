"""Readout mitigation (qbrl.quantum.mitigation), sampler options (qbrl.quantum.sampler_options) and
the fake-device lookup (qbrl.quantum.noise.fake_devices): known answers, fixed seeds."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import qbrl.exact as ex
from qbrl.compile import belief_update_template
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import acceptance_probability, noisy_backend, total_variation
from qbrl.quantum.sampler_options import apply_sampler_options

mthree = pytest.importorskip("mthree")

from qbrl.quantum.mitigation import (  # noqa: E402
    measured_physical_qubits,
    mitigated_posterior,
    project_to_simplex,
    readout_matrices,
    readout_mitigator,
    run_counts,
)

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # mthree.utils on qiskit 2

R = 0.05  # readout error of the synthetic model (no gate error)
BELIEF = [0.5, 0.5]


def _noisy_raw_posterior(d, k: int, r: float) -> np.ndarray:
    """The exact law of the raw accepted shots under readout error r alone: the ideal B·G^k
    distribution of (S', O) (weight sin²((2k+1)θ) on O = e, split as the posterior; the rest as
    P(S' | O ≠ e)), each bit flipped with probability r, then post-selected on O read as e."""
    b = d.validate_belief(BELIEF)
    p = ex.evidence_probability(d, b, 0, 1)
    s = float(acceptance_probability(k, p))
    joint = np.zeros((2, 2))  # [s', o]
    joint[:, 1] = s * ex.belief_update(d, b, 0, 1)
    joint[:, 0] = (1 - s) * ex.belief_update(d, b, 0, 0)
    flip = np.array([[1 - r, r], [r, 1 - r]])
    noisy = flip @ joint @ flip.T
    return noisy[:, 1] / noisy[:, 1].sum()


@pytest.mark.parametrize("k", [0, 1])
def test_readout_only_model_known_answer(k):
    # readout error only (5 %), P(e) = 0.05: the raw accepted law is the analytic noisy law (its
    # TVD from the posterior 0.13 at k = 0, 0.05 at k = 1), mitigation brings it to the sampling
    # floor: fixed seeds, 20,000 shots; tolerances ~4x the sampling error of each estimate
    d = evidence_chain(0.05)
    tpl = belief_update_template(d, 0, 1)
    post = ex.belief_update(d, d.validate_belief(BELIEF), 0, 1)
    be = noisy_backend(readout=R)
    counts, circ = run_counts(tpl, k, BELIEF, shots=20_000, backend=be, rng=7 + k)
    m = mitigated_posterior(tpl, counts, be, circuit=circ, rng=11)
    raw_pred = _noisy_raw_posterior(d, k, R)
    floor = 0.5 * np.sum(np.sqrt(2 * post * (1 - post) / (math.pi * m.accepted)))
    assert m.shots == 20_000 and m.qubits == (1, 2)
    assert abs(total_variation(m.raw, post) - total_variation(raw_pred, post)) < 0.03
    tvd_raw, tvd_mit = total_variation(m.raw, post), total_variation(m.posterior, post)
    assert tvd_raw > (0.10 if k == 0 else 0.035)
    assert tvd_mit < (0.04 if k == 0 else 0.015) and tvd_mit < tvd_raw / 3
    assert tvd_mit < 6 * floor
    # the mitigated acceptance is the noiseless sin²((2k+1)θ), the raw one is not
    p_acc = float(acceptance_probability(k, 0.05))
    assert abs(m.acceptance_mitigated - p_acc) < 0.01 < abs(m.acceptance_raw - p_acc)
    # exact readout matrices instead of M3's calibration shots: the same answer
    mm = mitigated_posterior(tpl, counts, be, circuit=circ, calibration="model")
    assert total_variation(mm.posterior, post) < (0.04 if k == 0 else 0.015)
    assert np.isclose(m.posterior.sum(), 1) and (m.posterior >= 0).all()


def test_postselecting_first_leaves_the_misread_rejections():
    # mitigating only the accepted shots' query bits cannot remove rejections whose evidence bit
    # was misread (the larger error at k = 0 and small P(e)); the joint order does
    d = evidence_chain(0.05)
    tpl = belief_update_template(d, 0, 1)
    post = ex.belief_update(d, d.validate_belief(BELIEF), 0, 1)
    be = noisy_backend(readout=R)
    counts, circ = run_counts(tpl, 0, BELIEF, shots=20_000, backend=be, rng=3)
    joint = mitigated_posterior(tpl, counts, be, circuit=circ, calibration="model")
    first = mitigated_posterior(tpl, counts, be, circuit=circ, calibration="model", order="accepted")
    assert total_variation(first.posterior, post) > 0.08 > 0.04 > total_variation(joint.posterior, post)
    with pytest.raises(ValueError, match="order"):
        mitigated_posterior(tpl, counts, be, circuit=circ, order="later")


def test_calibration_matrices():
    be = noisy_backend(error_2q=1e-3, readout=0.03)
    mats = readout_matrices(be, [0, 4])
    assert all(np.allclose(m, [[0.97, 0.03], [0.03, 0.97]]) for m in mats.values())
    mit = readout_mitigator(be, [1, 2], shots=20_000, rng=5)  # M3's own circuits on the noisy simulator
    for q in (1, 2):  # P(read 1 | 0) and P(read 0 | 1) within 5 s.e. of 3 %
        cal = mit.single_qubit_cals[q]
        se = math.sqrt(0.03 * 0.97 / 20_000)
        assert abs(cal[1, 0] - 0.03) < 5 * se and abs(cal[0, 1] - 0.03) < 5 * se
    assert be._backend.options.seed_simulator is None  # the sampler's own seed option is restored
    with pytest.raises(ValueError, match="calibration"):
        readout_mitigator(be, [1], calibration="guess")


def test_input_errors():
    d = evidence_chain(0.05)
    tpl = belief_update_template(d, 0, 1)
    be = noisy_backend(readout=R)
    with pytest.raises(ValueError, match="give k"):
        mitigated_posterior(tpl, {"10": 5, "01": 5}, be)
    with pytest.raises(ValueError, match="3 bits"):
        mitigated_posterior(tpl, {"101": 5}, be, k=0)
    with pytest.raises(ValueError, match="bitstrings"):
        mitigated_posterior(tpl, {2: 5}, be, k=0)
    np.testing.assert_allclose(project_to_simplex([0.7, 0.4, -0.1]), [0.65, 0.35, 0.0])


def test_missing_mthree_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "mthree", None)
    with pytest.raises(ImportError, match=r"pip install 'qbrl\[mitigation\]'"):
        readout_mitigator(noisy_backend(readout=R), [1, 2], calibration="model")


# --- a fake device: routed circuits measure physical qubits ------------------------------------------


def test_fake_device_measured_qubits_and_model_matrices():
    pytest.importorskip("qiskit_ibm_runtime")
    be = noisy_backend(device="kingston")
    tpl = belief_update_template(evidence_chain(0.02), 0, 1)
    circ = tpl.amplified(1, target=be.qbrl_target)
    qubits = measured_physical_qubits(circ)
    assert len(qubits) == 2 and qubits == tuple(mthree.utils.final_measurement_mapping(circ).values())
    mats = readout_matrices(be, qubits)
    for q in qubits:  # Aer's from_backend model: the device's measure error, both directions
        err = be.noise.target["measure"][(q,)].error
        np.testing.assert_allclose(mats[q], [[1 - err, err], [err, 1 - err]], atol=1e-9)


# --- sampler options ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def runtime_sampler():
    rt = pytest.importorskip("qiskit_ibm_runtime")
    from qiskit_ibm_runtime.fake_provider import FakeKingston

    return rt.SamplerV2(mode=FakeKingston())  # local mode: nothing runs here


def test_options_reach_a_runtime_sampler(runtime_sampler):
    s = apply_sampler_options(runtime_sampler, {
        "twirling": {"enable_gates": True, "num_randomizations": 16},
        "dynamical_decoupling.enable": True,
        "dynamical_decoupling": {"sequence_type": "XY4"},
        "default_shots": 2048,
    })
    assert s is runtime_sampler
    o = s.options
    assert o.twirling.enable_gates is True and o.twirling.num_randomizations == 16
    assert o.dynamical_decoupling.enable is True and o.dynamical_decoupling.sequence_type == "XY4"
    assert o.default_shots == 2048


def test_options_pass_through_make_executor(runtime_sampler):
    from qbrl.quantum import make_executor

    try:
        exe = make_executor(runtime_sampler, options={"twirling.enable_measure": True})
    except TypeError:
        pytest.skip("make_executor has no options= yet")
    assert exe.sampler is runtime_sampler and runtime_sampler.options.twirling.enable_measure is True
    with pytest.raises(ValueError, match="options= sets"):
        make_executor("aer", options={"twirling.enable_gates": True})


@pytest.mark.parametrize("bad, match", [
    ({"twirling.enable_gatez": True}, r"unknown option 'twirling.enable_gatez'.*twirling has: enable_gates"),
    ({"twirlng": {"enable_gates": True}}, r"unknown option 'twirlng.enable_gates'.*options has: .*twirling"),
    ({"twirling.enable_gates": "sometimes"}, r"invalid value 'sometimes' for option 'twirling.enable_gates'"),
    ({"default_shots.value": 3}, r"'default_shots' is a value"),
    ({"simulator.seed_simulator": 1}, r"fix the simulator seed"),
    ({"twirling": {"enable_gates": True}, "twirling.enable_gates": False}, r"given twice"),
])
def test_bad_options_are_clear_errors(runtime_sampler, bad, match):
    before = runtime_sampler.options.twirling.enable_gates
    with pytest.raises(ValueError, match=match):
        apply_sampler_options(runtime_sampler, bad)
    assert runtime_sampler.options.twirling.enable_gates == before  # nothing was set


def test_aer_sampler_options():
    be = noisy_backend(readout=R)
    apply_sampler_options(be, {"run_options": {"max_parallel_threads": 1}})
    assert be.options.run_options["max_parallel_threads"] == 1
    with pytest.raises(ValueError, match="backend_options only when it is built"):
        apply_sampler_options(be, {"backend_options.method": "statevector"})
    with pytest.raises(ValueError, match="unknown option 'twirling"):
        apply_sampler_options(be, {"twirling.enable_gates": True})
    with pytest.raises(TypeError):
        apply_sampler_options(be, ["twirling"])


# --- the newest fake devices ------------------------------------------------------------------------


def test_newest_fake_devices_lookup():
    pytest.importorskip("qiskit_ibm_runtime")
    from qbrl.quantum.noise import fake_device, fake_devices

    spec = importlib.util.spec_from_file_location(
        "bench_noise_mit", Path(__file__).resolve().parents[1] / "scripts" / "bench_noise.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    heron3, night = fake_devices("heron", 3), fake_devices("Nighthawk")
    assert {"FakeAachen", "FakeBoston", "FakePittsburgh"} <= {d["name"] for d in heron3}
    assert {"FakeNighthawk", "FakeMiami", "FakeBerlin"} <= {d["name"] for d in night}
    assert all(d["family"] == "Heron" and d["revision"] == "3" for d in heron3)
    # the bench names the newest of each (by online_date)
    assert fake_device(bench.NEWEST_DEVICES["Heron r3"]).__class__.__name__ == heron3[0]["name"]
    assert fake_device(bench.NEWEST_DEVICES["Nighthawk r1"]).__class__.__name__ == night[0]["name"]
    pt = fake_device("aachen").configuration().processor_type
    assert pt == {"family": "Heron", "revision": "3"}
    assert fake_devices("no-such-family") == []


def test_bench_merges_mitigation_rows_in_place(tmp_path):
    # scripts/bench_noise.py --mitigation --merge FILE: only the new keys change
    import json

    spec = importlib.util.spec_from_file_location(
        "bench_noise_merge", Path(__file__).resolve().parents[1] / "scripts" / "bench_noise.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    path = tmp_path / "noise.json"
    before = {"rows": [{"k": 0}], "summary": {"tvd": 0.03}, "config": {"seed": 0}}
    path.write_text(json.dumps(before))
    rows = [{"device": "FakeKingston", "processor": "Heron r2", "median_2q_error": 1.8e-3,
             "median_readout_error": 9.5e-3, "k": k, "tvd_raw": 0.04, "tvd_mitigated": 0.01 * (k + 1),
             "tvd_no_readout_error": 0.01} for k in range(4)]
    summary = bench.mitigation_summary(rows)
    assert summary["devices"]["FakeKingston"]["halved_at"] == [0, 1] and summary["goal_met"] is False
    bench.merge_mitigation(str(path), rows, summary, {"seed": 0})
    after = json.loads(path.read_text())
    assert after["rows"] == before["rows"] and after["summary"] == before["summary"]
    assert after["mitigation"] == rows and after["config"] == {"seed": 0, "mitigation": {"seed": 0}}
