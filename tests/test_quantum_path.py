"""The quantum path at the cost of its queries: composed resources, shared templates, lazy P(e),
typed strategies (executors, schedule states, belief estimators), leaner Aer rounds.

Statistical checks: chi-square at ALPHA (test_sampling) against exact inference, fixed seeds.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_network
from qiskit import QuantumCircuit
from qiskit.quantum_info import Operator
from test_quantum_engine import counts_of
from test_sampling import assert_matches

import qbrl
import qbrl.exact as ex
import qbrl.quantum.queries as queries
from qbrl.compile import CompileCache, belief_update_template, count
from qbrl.compile.resources import Profile, _is_op
from qbrl.compile.targets import as_target, inverse_in_basis, transpile_to
from qbrl.planning import (
    ClassicalRejection,
    ExactBelief,
    LookaheadPlanner,
    QuantumRejection,
    make_belief_estimator,
)
from qbrl.planning.tables import dense_tables
from qbrl.quantum import (
    AerExecutor,
    BeliefQuery,
    IdealExecutor,
    QuantumSampler,
    SampleBatch,
    SamplerExecutor,
    StatevectorExecutor,
    make_executor,
    make_schedule,
    sample_many,
)
from qbrl.quantum.schedules import Exponential, ExponentialState, OptimalState, WarmState

BUNDLED = ("tiger", "robot", "gridworld")


# ---------------------------------------------------------------------------------- resources
def _random_circuit(seed: int, n: int = 4, size: int = 60) -> QuantumCircuit:
    rng = np.random.default_rng(seed)
    qc = QuantumCircuit(n, 2)
    for _ in range(size):
        r = rng.integers(5)
        a, b = (int(x) for x in rng.choice(n, 2, replace=False))
        if r == 0:
            qc.cx(a, b)
        elif r == 1:
            qc.rz(float(rng.random()), a)
        elif r == 2:
            qc.sx(a)
        elif r == 3:
            qc.barrier(a, b)
        else:
            qc.x(a)
    qc.measure([0, 1], [0, 1])
    return qc


@pytest.mark.parametrize("seed", range(6))
def test_profile_depth_is_qiskits_depth_and_composes_exactly(seed):
    a, b = _random_circuit(seed), _random_circuit(seed + 100)
    for qc in (a, b):
        r = Profile.of(qc).resources()
        assert r.depth == qc.depth(_is_op)
        assert r.two_qubit_depth == qc.depth(lambda i: _is_op(i) and len(i.qubits) == 2)
    ab = a.compose(b)
    assert Profile.of(a).then(Profile.of(b)).resources() == count(ab)


@pytest.mark.parametrize("name", BUNDLED)
def test_composed_counts_equal_direct_counts_bundled(name):
    ddn = qbrl.load(name)
    cache = CompileCache()
    for a in range(ddn.n_actions):
        for o in range(ddn.n_observations):
            if name == "gridworld" and (a, o) not in ((0, 5), (3, 3)):
                continue
            tpl = belief_update_template(ddn, a, o, cache=cache)
            assert tpl.resources("G") == count(tpl.transpiled("G"))
            for k in range(5):
                built = tpl.amplified(k)
                assert tpl.amplified_resources(k) == count(built), (name, a, o, k)
                assert tpl.resources("BG^k", k=k) == count(built)


@pytest.mark.parametrize("seed", (1, 4, 7))
def test_composed_counts_equal_direct_counts_random(seed):
    ddn = random_network(seed, n_states=2, n_obs=2, n_actions=2, max_card=3, max_parents=2)
    for o in (0, ddn.n_observations - 1):
        tpl = belief_update_template(ddn, 1, o, cache=CompileCache())
        for k in range(5):
            assert tpl.amplified_resources(k) == count(tpl.amplified(k))
        for tgt in (["cx", "u"],):
            assert tpl.amplified_resources(3, target=tgt) == count(tpl.amplified(3, target=tgt))


def test_counting_builds_no_circuit():
    tpl = belief_update_template(qbrl.load("robot"), 0, 1, cache=CompileCache())
    tpl.amplified_resources(40)
    assert not any(key[0] == "amplified" for key in tpl._circuits)  # only profiles were composed


@pytest.mark.parametrize("name", ("tiger", "robot"))
def test_inverse_in_basis_and_composed_g_are_exact(name):
    ddn = qbrl.load(name)
    tpl = belief_update_template(ddn, 0, 1, cache=CompileCache())
    vals = tpl.belief_parameter_values(ddn.initial_belief())
    tgt = as_target(None)
    b = tpl.part.piece("B", tgt, 1).assign_parameters(vals)
    bdg = tpl.part.piece("B_dg", tgt, 1).assign_parameters(vals)
    assert set(bdg.count_ops()) <= {"cx", "rz", "sx", "x"}
    n = tpl.layout.num_qubits
    assert Operator(b).compose(Operator(bdg)).equiv(Operator(np.eye(2**n)))
    # the composed G is the logical G = grover_operator(S_e, B, S_0), global phase included
    g_t = Operator(tpl.transpiled("G").assign_parameters(vals))
    g_l = Operator(tpl.G.assign_parameters(vals))
    np.testing.assert_allclose(g_t.data, g_l.data, atol=1e-8)
    # the gate-by-gate inverse costs the same two-qubit gates as B
    assert count(bdg).cx == count(b).cx


def test_inverse_in_basis_falls_back_to_transpiling_other_gates():
    qc = QuantumCircuit(2)
    qc.h(0)
    qc.t(1)
    qc.cx(0, 1)
    inv = inverse_in_basis(transpile_to(qc, ["cx", "u"]), ["cx", "u"])
    assert Operator(qc).compose(Operator(inv)).equiv(Operator(np.eye(4)))


# ---------------------------------------------------------------------------------- templates
def test_network_part_is_shared_per_action_and_built_lazily():
    ddn = qbrl.load("tiger")
    cache = CompileCache()
    t00 = belief_update_template(ddn, 0, 0, cache=cache)
    t01 = belief_update_template(ddn, 0, 1, cache=cache)
    t10 = belief_update_template(ddn, 1, 0, cache=cache)
    assert t00.part is t01.part and t00.part is not t10.part  # B per action, S_e per observation
    assert t00._s0 is t10._s0  # S_0 does not depend on the action
    assert belief_update_template(ddn, 0, 0, cache=cache) is t00
    assert not t00._circuits  # nothing composed until asked
    kinds = {k[0] for k in cache.entries(ddn)}
    assert kinds == {"layout", "part", "S_0", "S_e", "belief_update"}


def test_parameter_table_is_the_per_belief_values():
    ddn = qbrl.load("gridworld")
    tpl = belief_update_template(ddn, 0, 0)
    rng = np.random.default_rng(0)
    beliefs = rng.dirichlet(np.ones(ddn.n_states), size=5)
    table = tpl.parameter_table(beliefs)
    assert table.shape == (5, len(tpl.B.parameters))
    for b, row in zip(beliefs, table):
        np.testing.assert_allclose(row, tpl.belief_parameter_values(b), atol=1e-12)


def test_the_model_keeps_no_upper_layer_caches():
    ddn = qbrl.load("tiger")
    before = set(vars(ddn))
    LookaheadPlanner.from_names(ddn, 2, belief="quantum", samples=3, backend="aer", reward="direct",
                     observation="direct").plan(ddn.initial_belief(), rng=0)
    assert set(vars(ddn)) == before and not hasattr(ddn, "memo")
    assert {k if isinstance(k, str) else k[0] for k in ddn._own} <= {"state_shape", "action_labels",
                                                                       "observation_labels", "cpt_given_action"}


# ---------------------------------------------------------------------------------- queries
def test_belief_query_runs_no_inference(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("exact inference in the query path")

    monkeypatch.setattr(queries, "evidence_probability", boom)
    d = qbrl.load("robot")
    qs = [BeliefQuery(d, d.initial_belief(), a, o, accepted=3) for a in range(2) for o in range(2)]
    out = sample_many(qs, QuantumSampler.from_names("ideal"), rng=0)
    assert all(r.stats.accepted == 3 for r in out)


def test_ideal_laws_are_computed_once_per_call_vectorised(monkeypatch):
    import qbrl.quantum.backends as be

    calls = []
    real = be.batch_updates

    def spy(ddn, beliefs, actions, observations):
        calls.append(len(actions))
        return real(ddn, beliefs, actions, observations)

    monkeypatch.setattr(be, "batch_updates", spy)
    d = qbrl.load("tiger")
    qs = [BeliefQuery(d, [0.5, 0.5], 0, o, accepted=50) for o in range(2)] * 3  # repeated queries
    sample_many(qs, QuantumSampler.from_names("ideal"), rng=1)
    assert calls == [2]  # one vectorised call for the two distinct (belief, action, observation)


def test_batch_updates_equal_exact():
    d = qbrl.load("gridworld")
    rng = np.random.default_rng(3)
    beliefs = rng.dirichlet(np.ones(d.n_states), size=6)
    acts, obs = np.array([0, 1, 2, 3, 0, 1]), np.array([5, 5, 3, 3, 1, 0])
    p, post = ex.batch_updates(d, beliefs, acts, obs)
    for i in range(6):
        assert p[i] == pytest.approx(ex.evidence_probability(d, beliefs[i], acts[i], obs[i]), abs=1e-12)
        if p[i] > 0:
            np.testing.assert_allclose(post[i], ex.belief_update(d, beliefs[i], acts[i], obs[i]).reshape(-1), atol=1e-12)


def test_sample_many_returns_one_result_type():
    d = qbrl.load("tiger")
    batch = sample_many([BeliefQuery(d, [0.5, 0.5], 0, 0, accepted=4)], QuantumSampler.from_names("ideal"), rng=2)
    assert isinstance(batch, SampleBatch) and len(batch) == 1 and batch.info.rounds >= 1
    [(s, st)] = batch
    assert batch[0].samples is s and batch.stats == st
    b2 = sample_many([BeliefQuery(d, [0.5, 0.5], 0, 0, accepted=4)], QuantumSampler.from_names("ideal"), rng=2)
    info = b2.info
    assert info == b2.info and np.array_equal(b2[0].samples, s)


# ---------------------------------------------------------------------------------- executors
def test_make_executor_builds_every_kind():
    ideal = make_executor("ideal")
    assert isinstance(ideal, IdealExecutor) and make_executor(ideal) is ideal
    assert isinstance(make_executor("aer"), AerExecutor)
    assert isinstance(make_executor("statevector"), StatevectorExecutor)
    from qiskit_aer.primitives import SamplerV2

    assert isinstance(make_executor(SamplerV2()), SamplerExecutor)
    with pytest.raises(ValueError, match="unknown backend"):
        make_executor("qpu")


@pytest.mark.parametrize("backend", ["aer", "statevector"])
def test_beliefs_as_parameter_sets_of_one_circuit_match_exact(backend):
    # two beliefs, same (template, k): one circuit per k with two parameter rows in every round
    d = qbrl.load("robot")
    rng = np.random.default_rng(5)
    b1, b2 = (rng.dirichlet(np.ones(d.n_states)).reshape(d.state_shape) for _ in range(2))
    qs = [BeliefQuery(d, b, 1, 1, accepted=800) for b in (b1, b2)]
    ex_ = AerExecutor(ladder=False) if backend == "aer" else make_executor(backend)  # the counts path merges
    circuits = []
    real = ex_._merge

    def spy(groups):
        merged = real(groups)
        circuits.append([(None if table is None else table.shape[0]) for _, _, table, _ in merged])
        return merged

    ex_._merge = spy
    out = sample_many(qs, QuantumSampler.from_names(ex_, 1), rng=7)
    assert circuits and all(c == [2] for c in circuits)  # every round: ONE circuit carrying both beliefs
    for q, (s, st) in zip(qs, out):
        assert st.accepted == 800
        assert_matches(counts_of(d, s), ex.belief_update(d, q.belief, 1, 1), f"{backend} parameter sets")


def test_aer_lookahead_keeps_the_law_with_fewer_rounds():
    from test_quantum_engine import chain

    d = chain(0.05)
    q = BeliefQuery(d, [0.5, 0.5], 0, 1, accepted=600)
    out = sample_many([q], QuantumSampler.from_names("aer"), rng=3)
    ideal = sample_many([q], QuantumSampler.from_names("ideal"), rng=3)
    assert out.info.rounds < ideal.info.rounds  # look-ahead: several attempts per sample a round
    assert out[0].stats.accepted == 600
    assert_matches(counts_of(d, out[0].samples), ex.belief_update(d, [0.5, 0.5], 0, 1), "aer look-ahead")
    assert out.info.simulation_s > 0 and out[0].stats.simulation_s <= out[0].stats.wall_s


def test_lookahead_cost_law_matches_sequential_exponential_search():
    # the queries per accepted sample of look-ahead rounds (Aer) and one-attempt rounds (ideal)
    # have the same law; compare their means over 3,000 samples each (4 s.e. tolerance)
    from test_quantum_engine import chain

    d = chain(0.03)
    q = BeliefQuery(d, [0.5, 0.5], 0, 1, accepted=3000)
    a = sample_many([q], QuantumSampler.from_names("aer"), rng=11)[0].stats
    b = sample_many([q], QuantumSampler.from_names("ideal"), rng=12)[0].stats
    qa, qb = a.queries / a.accepted, b.queries / b.accepted
    # difference of two means of 3,000 costs whose coefficient of variation is below 1.5: 4 s.e.
    assert abs(qa - qb) < 4 * np.sqrt(2) * 1.5 * qb / np.sqrt(3000), (qa, qb)


# ---------------------------------------------------------------------------------- schedules
def test_schedule_states_are_dataclasses():
    assert isinstance(Exponential().start(3, None), ExponentialState)
    assert isinstance(make_schedule("warm").start(3, None), WarmState)
    st = make_schedule("optimal").start(3, 0.1)
    assert isinstance(st, OptimalState) and st.k >= 1 and not st.lost
    assert make_schedule("optimal").start(2, None).lost


def test_exponential_draw_ahead_follows_the_growth_of_failures():
    s = Exponential(lam=2.0)
    st = s.start(4, None)
    k = s.draw_ahead(st, np.arange(4), 5, np.random.default_rng(0))
    assert k.shape == (4, 5) and np.all(k < np.ceil(2.0 ** np.arange(5)))  # k < ceil(m_j)
    s.update_ahead(st, np.arange(4), np.array([0, 2, 5, 5]), np.array([True, True, False, False]))
    np.testing.assert_allclose(st.m, [1, 1, 32, 32])
    assert s.ahead_limit(st, np.arange(4), 64.0) == 2 and s.ahead_limit(st, np.arange(2), 4.0) == 3


# ---------------------------------------------------------------------------------- belief estimators
def test_belief_estimators_on_their_own():
    d = qbrl.load("tiger")
    tables = dense_tables(d)
    beliefs = np.array([[0.5, 0.5], [0.8, 0.2]])
    node, act, obs = np.array([0, 1]), np.array([0, 0]), np.array([0, 1])
    gen = np.random.default_rng(0)
    e = ExactBelief().updates(d, tables, beliefs, node, act, obs)
    np.testing.assert_allclose(e.posteriors[0], [0.85, 0.15])
    c = ClassicalRejection().updates(d, tables, beliefs, node, act, obs, accepted=50, gen=gen, max_queries=10**6)
    assert np.all(c.accepted == 50) and c.stats.backend == "classical"
    q = QuantumRejection.from_names("ideal", "exponential").updates(d, tables, beliefs, node, act, obs, accepted=50,
                                                                   gen=gen, max_queries=10**6)
    assert np.all(q.accepted == 50) and q.stats.backend == "ideal" and q.gates.cx > 0
    assert make_belief_estimator("classical") == ClassicalRejection()
    est = QuantumRejection(make_executor("ideal"), make_schedule("warm"))
    p = LookaheadPlanner.from_names(d, 2, belief=est, samples=4)
    assert p.belief == "quantum" and p.estimator is est
    assert p.plan(d.initial_belief(), rng=1).stats["belief"].accepted > 0
    with pytest.raises(ValueError, match="unknown belief estimator"):
        make_belief_estimator("quantumish")


# ---------------------------------------------------------------------------------- end to end
def _cassandra(path, n_states=60, n_actions=3, n_obs=12, seed=0):
    from qbrl.problems.synthetic import sparse_pomdp_text

    path.write_text(sparse_pomdp_text(n_states, n_actions, n_obs, seed=seed))
    return path


def test_planner_on_a_60_state_network_with_the_ideal_backend(tmp_path):
    ddn = qbrl.load(_cassandra(tmp_path / "sixty.pomdp"))
    assert ddn.n_states == 60
    p = LookaheadPlanner.from_names(ddn, 2, belief="quantum", backend="ideal", reward="direct", observation="direct",
                         samples=5)
    rec = p.plan(ddn.initial_belief(), rng=0)
    b = rec.stats["belief"]
    assert b.accepted == 5 * len(rec.updates) and b.queries == b.shots + 2 * b.grover_iterations
    # gates are Σ shots(k) · resources(B·G^k), composed; one template checked against a built circuit
    tpl = belief_update_template(ddn, int(rec.updates.action[0]), int(rec.updates.observation[0]))
    assert tpl.amplified_resources(1) == count(tpl.amplified(1))
    assert rec.gates.cx > 0 and rec.gates.qubits == tpl.layout.num_qubits
