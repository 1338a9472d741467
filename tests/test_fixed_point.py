"""Fixed-point amplitude amplification (Yoder, Low & Chuang 2014): the paper's formulas against an
independent 2-D rotation algebra, the compiled circuits against a statevector, and the sampling
law and costs of the ``FixedPoint`` schedule on the ideal backend and on Aer.

Statistical checks: chi-square goodness of fit and binomial intervals at ALPHA = 1e-3 (two-sided
for the binomials), fixed seeds; no multiple-testing correction (each test makes at most a few).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest
from circuit_helpers import random_belief
from qiskit.quantum_info import Operator, Statevector
from scipy import stats as sst
from test_quantum_engine import chain, counts_of
from test_sampling import ALPHA, assert_matches

import qbrl
import qbrl.exact as ex
from qbrl.compile import belief_update_template, count
from qbrl.quantum import QuantumSampler, executed_resources, make_schedule, rejection_sample, sample_many
from qbrl.quantum.costs import cost_limit
from qbrl.quantum.fixed_point import (
    FixedPoint,
    FixedPointCircuit,
    chebyshev_t,
    fixed_point_length,
    fixed_point_phases,
    fixed_point_success,
    length_delta,
    optimal_length,
)

# --------------------------------------------------------------------------- the 2-D algebra


def _paper_success(alpha, beta, p):
    """|<T| G(α_l, β_l) … G(α_1, β_1) |s>|² in the span of |T> (good) and |T̄> (bad), written
    from the paper's definitions: S_s(α) = 1 − (1 − e^{−iα})|s><s|, S_t(β) = 1 − (1 − e^{iβ})|T><T|,
    G(α, β) = −S_s(α) S_t(β); G(α_1, β_1) acts first."""
    s = np.array([math.sqrt(p), math.sqrt(1 - p)], dtype=complex)
    v = s.copy()
    proj_s = np.outer(s, s.conj())
    for a, b in zip(alpha, beta):
        s_t = np.diag([np.exp(1j * b), 1.0])
        s_s = np.eye(2) - (1 - np.exp(-1j * a)) * proj_s
        v = -s_s @ s_t @ v
    return abs(v[0]) ** 2


def _our_amplitudes(phases, p):
    """(good, bad) amplitudes of B·Π G(a_j, b_j)|0> in our convention: G(a, b) = −B S_0(a) B† S_e(b)
    with S_0(a) = I + (e^{ia} − 1)|0><0| and S_e(b) = I + (e^{ib} − 1)Π_e."""
    s = np.array([math.sqrt(p), math.sqrt(1 - p)], dtype=complex)
    v = s.copy()
    for a, b in phases:
        s_e = np.diag([np.exp(1j * b), 1.0])
        refl = np.eye(2) + (np.exp(1j * a) - 1) * np.outer(s, s.conj())
        v = -refl @ s_e @ v
    return v


def test_chebyshev():
    x = np.linspace(-1, 1, 101)
    assert np.allclose(chebyshev_t(3, x), 4 * x ** 3 - 3 * x, atol=1e-12)
    xb = np.array([-3.0, -1.5, 1.2, 4.0])  # the polynomial outside [-1, 1] too
    assert np.allclose(chebyshev_t(3, xb), 4 * xb ** 3 - 3 * xb, rtol=1e-12)
    assert np.allclose(chebyshev_t(4, xb), 8 * xb ** 4 - 8 * xb ** 2 + 1, rtol=1e-12)
    for L in (1, 3, 7, 21):  # T_L(T_{1/L}(x)) = x for x >= 1
        assert chebyshev_t(L, chebyshev_t(1 / L, 2.5)) == pytest.approx(2.5, rel=1e-12)


@pytest.mark.parametrize("L", [1, 3, 5, 7, 11, 21, 41])
@pytest.mark.parametrize("delta", [0.05, 0.3, 0.62, 0.9])
def test_success_formula_is_the_rotation_algebra(L, delta):
    """P_L(p) = 1 − δ² T_L(T_{1/L}(1/δ) sqrt(1−p))² equals the 2-D product of the paper's operators
    for every p in [0, 1]; our convention (−α_j, β_j) gives the same success probability."""
    alpha, beta = fixed_point_phases(L, delta)
    n = (L - 1) // 2
    assert alpha.shape == beta.shape == (n,)
    assert np.allclose(alpha, -beta[::-1])  # α_j = −β_{l−j+1}
    gamma = 1 / math.cosh(math.acosh(1 / delta) / L)
    for j in range(1, n + 1):  # α_j = 2 cot⁻¹(tan(2πj/L) sqrt(1 − γ²)) modulo 2π
        x = math.tan(2 * math.pi * j / L) * math.sqrt(1 - gamma ** 2)
        assert np.isclose(np.exp(1j * alpha[j - 1]), np.exp(2j * math.atan(1 / x)), atol=1e-12)
    c = FixedPointCircuit(L, delta)
    for p in np.linspace(0, 1, 57):
        want = float(fixed_point_success(L, delta, p))
        assert _paper_success(alpha, beta, p) == pytest.approx(want, abs=1e-10)
        assert abs(_our_amplitudes(c.phases, p)[0]) ** 2 == pytest.approx(want, abs=1e-10)
        assert float(c.success(p)) == pytest.approx(want, abs=1e-12)


def test_sign_conventions_matter():
    """The relative sign of α and β (and which iterate acts first) is not free: the other
    choices do not give P_L (which is why the convention is pinned)."""
    alpha, beta = fixed_point_phases(7, 0.3)
    p = 0.3
    want = float(fixed_point_success(7, 0.3, p))
    assert abs(_paper_success(alpha, -beta, p) - want) > 0.1
    assert abs(_paper_success(alpha[::-1], beta[::-1], p) - want) > 0.1


@pytest.mark.parametrize("w", [1e-3, 1e-2, 0.1, 0.5])
@pytest.mark.parametrize("delta", [None, 0.1, 0.5, 0.9])
def test_success_at_least_one_minus_delta_squared_on_the_band(w, delta):
    """Dense grid of P(e) in [w, 1]: success ≥ 1 − δ_L² ≥ 1 − δ² (formula and 2-D algebra); L is
    the least odd length that does it and within the paper's L ≥ log(2/δ)/sqrt(w)."""
    fp = FixedPoint(lower_bound=w, delta=delta)
    c = fp.circuit
    assert c.lower_bound == pytest.approx(w, rel=1e-9)
    ps = np.concatenate([np.geomspace(w, 1, 400), np.linspace(w, 1, 400)])
    succ = fixed_point_success(c.L, c.delta, ps)
    assert succ.min() >= 1 - c.delta ** 2 - 1e-12
    if delta is not None:
        assert c.delta <= delta and succ.min() >= 1 - delta ** 2 - 1e-12
        assert c.L == fixed_point_length(w, delta)
        assert c.L == 1 or length_delta(c.L - 2, w) > delta  # the least odd length
        assert c.L <= math.log(2 / delta) / math.sqrt(w) + 2
    alpha, beta = fixed_point_phases(c.L, c.delta)
    for p in ps[::40]:
        assert _paper_success(alpha, beta, p) >= 1 - c.delta ** 2 - 1e-10


def test_optimal_length_minimises_the_worst_cost():
    for w in (1e-3, 1e-2, 0.1):
        L = optimal_length(w)
        worst = {n: n / (1 - length_delta(n, w) ** 2) for n in range(1, 4 * L, 2)}
        assert all(worst[L] <= v + 1e-12 for v in worst.values())
        # at p = w it costs about 1.24 C*(w) (δ ≈ 0.6): within the 1.5× goal
        assert worst[L] / cost_limit(w) < 1.3


def test_bad_arguments():
    for bad in (0, 2, -1, 2.5):
        with pytest.raises(ValueError):
            fixed_point_phases(bad, 0.5)
    with pytest.raises(ValueError):
        FixedPoint(lower_bound=0.0)
    with pytest.raises(ValueError):
        FixedPoint(lower_bound=0.1, delta=1.0)


# --------------------------------------------------------------------------- the compiled circuits

def _good_bad(tpl, belief):
    """|good> = Π_e B|0>/sqrt(p), |bad> = (1 − Π_e) B|0>/sqrt(1 − p) over all qubits, and p."""
    psi = Statevector(tpl.bind(tpl.transpiled("B"), belief)).data
    n = psi.size
    codes = tpl.layout.codes(np.arange(n), tpl.ddn.observations)
    wanted = np.array([tpl.evidence[o] for o in tpl.ddn.observations])
    good = np.all(codes == wanted, axis=1)
    p = float(np.sum(np.abs(psi[good]) ** 2))
    g, b = np.where(good, psi, 0), np.where(good, 0, psi)
    return g / math.sqrt(p), b / math.sqrt(1 - p), p


def _state(tpl, qc, belief):
    return Statevector(tpl.bind(qc.remove_final_measurements(inplace=False), belief)).data


@pytest.mark.parametrize("name,a,o,ancilla", [("tiger", 0, 0, None), ("tiger", 0, 1, True), ("tiger", 1, 0, None),
                                              ("robot", 0, 1, None), ("robot", 2, 0, False)])
def test_statevector_is_the_two_dimensional_prediction(name, a, o, ancilla):
    """The fixed-point circuit's state (global phase included) is c_good|good> + c_bad|bad> with
    (c_good, c_bad) from the 2-D algebra: the evidence component stays proportional to Π_e B|0>,
    whose query marginal is the exact posterior, so accepted samples are exact."""
    ddn = qbrl.load(name)
    tpl = belief_update_template(ddn, a, o, ancilla=ancilla)
    belief = random_belief(ddn, np.random.default_rng(a + 10 * o))
    good, bad, p = _good_bad(tpl, belief)
    assert p == pytest.approx(tpl.p_evidence(belief), abs=1e-9)
    for L, delta in ((5, 0.4), (9, 0.2)):
        c = FixedPointCircuit(L, delta)
        psi = _state(tpl, tpl.fixed_point(c.phases), belief)
        cg, cb = _our_amplitudes(c.phases, p)
        assert np.allclose(psi, cg * good + cb * bad, atol=1e-9)
        assert abs(cg) ** 2 == pytest.approx(float(c.success(p)), abs=1e-9)
    # the good component's query marginal is the exact posterior
    probs = np.abs(good) ** 2
    q = tpl.layout.codes(np.arange(probs.size), tpl.query)  # (2^n, |S'|) values per basis state
    valid = np.all(q < np.array(ddn.state_shape), axis=1)
    assert probs[~valid].sum() < 1e-9
    post = np.zeros(ddn.n_states)
    np.add.at(post, np.ravel_multi_index(tuple(q[valid].T), ddn.state_shape), probs[valid])
    assert np.allclose(post, ex.belief_update(ddn, belief, a, o).reshape(-1), atol=1e-9)


@pytest.mark.parametrize("name,a,o,ancilla", [("tiger", 0, 1, None), ("robot", 1, 0, None)])
def test_phases_pi_is_amplified(name, a, o, ancilla):
    """All phases π: the same state as B·G^l (the operator, global phase included); the π
    oracles are today's circuits gate for gate."""
    ddn = qbrl.load(name)
    tpl = belief_update_template(ddn, a, o, ancilla=ancilla)
    belief = random_belief(ddn, np.random.default_rng(3))
    for n in (0, 1, 3):
        fp = tpl.fixed_point([(math.pi, math.pi)] * n)
        assert np.allclose(_state(tpl, fp, belief), _state(tpl, tpl.amplified(n), belief), atol=1e-9)
    from qbrl.compile.oracles import evidence_oracle, zero_reflection

    lay = tpl.layout
    assert zero_reflection(lay, phase=math.pi) == zero_reflection(lay)
    assert evidence_oracle(lay, tpl.evidence, phase=math.pi) == evidence_oracle(lay, tpl.evidence)


@pytest.mark.parametrize("ancilla", [None, True])
def test_phased_oracles_and_iterate_operator(ancilla):
    """S_0(a), S_e(b) against their definitions, and G(a, b) = −B S_0(a) B† S_e(b) (the block with
    the ancilla in |0>)."""
    ddn = qbrl.load("tiger")
    tpl = belief_update_template(ddn, "listen", 1, ancilla=ancilla)
    lay = tpl.layout
    belief = [0.3, 0.7]
    from qbrl.compile.oracles import evidence_oracle, zero_reflection

    n = 1 << lay.num_qubits
    codes = lay.codes(np.arange(n), ddn.observations)
    good = np.all(codes == np.array([tpl.evidence[o] for o in ddn.observations]), axis=1)
    keep = np.ones(n, bool) if lay.ancilla is None else ((np.arange(n) >> lay.ancilla) & 1) == 0
    blk = lambda m: m[np.ix_(keep, keep)]  # noqa: E731
    a, b = 0.913, -2.05
    s_e = np.diag(np.where(good, np.exp(1j * b), 1.0))
    s_0 = np.eye(n, dtype=complex)
    s_0[0, 0] = np.exp(1j * a)
    assert np.allclose(blk(Operator(evidence_oracle(lay, tpl.evidence, phase=b)).data), blk(s_e), atol=1e-9)
    assert np.allclose(blk(Operator(zero_reflection(lay, phase=a)).data), blk(s_0), atol=1e-9)
    B = Operator(tpl.bind(tpl.transpiled("B"), belief)).data
    G = Operator(tpl.bind(tpl.phased_iterate(a, b), belief)).data
    assert np.allclose(blk(G), -blk(B @ s_0 @ B.conj().T @ s_e), atol=1e-9)


def test_fixed_point_circuit_cache_and_resources():
    ddn = qbrl.load("robot")
    tpl = belief_update_template(ddn, 0, 0)
    c = FixedPointCircuit(7, 0.5)
    qc = tpl.fixed_point(c.phases)
    assert tpl.fixed_point(list(c.phases)) is qc  # cached per phase list
    assert list(qc.parameters) == list(tpl.B.parameters) and [r.name for r in qc.cregs] == ["meas"]
    r, built = tpl.fixed_point_resources(3), count(qc)
    assert (r.cx, r.size, r.depth, r.two_qubit_depth, r.ops) == (built.cx, built.size, built.depth,
                                                                 built.two_qubit_depth, built.ops)


# --------------------------------------------------------------------------- the schedule and engine

def test_registered():
    fp = make_schedule("fixed-point")
    assert isinstance(fp, FixedPoint)
    if "options" in str(inspect.signature(make_schedule)) or len(inspect.signature(make_schedule).parameters) > 1:
        fp = make_schedule("fixed-point", lower_bound=0.05, delta=0.3)
        assert fp == FixedPoint(lower_bound=0.05, delta=0.3)


def _check_costs(st, c):
    """Every shot is one fixed-point circuit: L queries, l iterations, k_histogram at k = l."""
    assert st.queries == c.L * st.shots and st.grover_iterations == c.iterations * st.shots
    assert st.k_counts == {c.iterations: st.shots}


@pytest.mark.parametrize("w", [0.01, 0.1])
def test_ideal_acceptance_law_and_queries(w):
    d = chain(w)
    fp = FixedPoint(lower_bound=w)
    c = fp.circuit
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=c.L * 4000, schedule=fp, backend="ideal", rng=5)
    assert st.shots == 4000
    _check_costs(st, c)
    lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 4000, float(c.success(w)))
    assert lo <= st.accepted <= hi
    assert st.accepted >= sst.binom.ppf(ALPHA, 4000, 1 - c.delta ** 2)  # the guarantee, seen


def test_ideal_posterior_matches_exact():
    ddn = qbrl.load("robot")
    b = ddn.initial_belief()
    fp = FixedPoint(lower_bound=0.05, delta=0.3)
    for a, o in ((0, 0), (1, 1), (3, 0)):
        s, st = rejection_sample(ddn, b, a, o, accepted=2000, schedule=fp, backend="ideal", rng=a + 7 * o)
        assert st.accepted == 2000
        _check_costs(st, fp.circuit)
        assert_matches(counts_of(ddn, s), ex.belief_update(ddn, b, a, o), f"ideal fixed-point {a} {o}")


def test_aer_posterior_and_acceptance():
    ddn = qbrl.load("robot")
    b = ddn.initial_belief()
    fp = FixedPoint(lower_bound=0.05, delta=0.3)
    c = fp.circuit
    for a, o in ((0, 1), (2, 0)):
        s, st = rejection_sample(ddn, b, a, o, accepted=800, schedule=fp, backend="aer", rng=30 + a)
        assert st.backend == "aer" and st.accepted == 800
        _check_costs(st, c)
        assert_matches(counts_of(ddn, s), ex.belief_update(ddn, b, a, o), f"aer fixed-point {a} {o}")
        # executed CX: the fixed-point circuit's, per shot
        tpl = belief_update_template(ddn, a, o)
        assert st.cx == st.shots * tpl.fixed_point_resources(c.iterations).cx
    d = chain(0.05)
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=c.L * 2000, schedule=fp, backend="aer", rng=9)
    lo, hi = sst.binom.ppf([ALPHA / 2, 1 - ALPHA / 2], 2000, float(c.success(0.05)))
    assert st.shots == 2000 and lo <= st.accepted <= hi


def test_budget_clips_to_ordinary_circuits():
    """A budget that is not a multiple of L ends with one clipped ordinary B·G^k shot."""
    d = chain(0.1)
    fp = FixedPoint(lower_bound=0.1)
    c = fp.circuit
    s, st = rejection_sample(d, [0.5, 0.5], 0, 1, budget=c.L * 50 + 1, schedule=fp, backend="ideal", rng=1)
    assert st.queries == c.L * 50 + 1 and st.k_counts == {0: 1, c.iterations: 50}
    q = qbrl.quantum.BeliefQuery(d, [0.5, 0.5], 0, 1, budget=1)
    tpl = belief_update_template(d, 0, 1)
    want = 50 * tpl.fixed_point_resources(c.iterations).cx + tpl.amplified_resources(0).cx
    assert executed_resources(q, st, schedule=fp).cx == want == st.cx


def test_many_queries_one_call():
    ddn = qbrl.load("tiger")
    b = ddn.initial_belief()
    qs = [qbrl.quantum.BeliefQuery(ddn, b, 0, o, accepted=300) for o in range(2)]
    fp = FixedPoint(lower_bound=0.2)
    for _s, st in sample_many(qs, QuantumSampler.from_names("ideal", fp), rng=4):
        assert st.accepted == 300
        _check_costs(st, fp.circuit)


def test_statevector_sampler_runs_the_fixed_point_circuit():
    """The SamplerV2 path (Qiskit's StatevectorSampler) runs the same circuits: exact posterior."""
    ddn = qbrl.load("tiger")
    b = [0.3, 0.7]
    fp = FixedPoint(lower_bound=0.2, delta=0.2)
    s, st = rejection_sample(ddn, b, "listen", 0, accepted=600, schedule=fp, backend="statevector", rng=8)
    assert st.backend == "statevector" and st.accepted == 600
    _check_costs(st, fp.circuit)
    assert_matches(counts_of(ddn, s), ex.belief_update(ddn, b, "listen", 0), "statevector fixed-point")
