"""Guards before work (issue 12, item 1): each refuses in milliseconds with a message naming the
quantity, its estimate and the limit; the bundled problems pass every guard."""

from __future__ import annotations

import time

import numpy as np
import pytest

import qbrl
from qbrl import guards
from qbrl.errors import BudgetExhausted, LimitExceeded
from qbrl.problems.random_ddn import random_ddn_dict


def _big_state(values: int) -> qbrl.DynamicDecisionNetwork:
    """One state variable with ``values`` values, a noisy identity sensor."""
    eye = np.full((values, values), 0.1 / (values - 1))
    np.fill_diagonal(eye, 0.9)
    return qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": list(range(values))}, "actions": {"a": ["stay", "go"]},
        "observations": {"o": list(range(values))}, "rewards": {"r": [0.0]},
        "parents": {"s'": ["s"], "o": ["s'"], "r": ["s"]},
        "cpts": {"s'": eye, "o": eye, "r": np.ones((values, 1))},
    })


def test_statevector_bytes_formula():
    # 16 bytes per complex128 amplitude, times the overhead factor
    assert guards.statevector_bytes(10) == int(16 * guards.AER_OVERHEAD * 1024)
    assert guards.check_statevector_memory(27) == 4 * 2**30  # exactly at the default limit: accepted


def test_statevector_memory_refused_names_qubits_memory_limit():
    with pytest.raises(LimitExceeded, match=r"31 qubits.*64 GiB.*memory limit of 4 GiB") as info:
        guards.check_statevector_memory(31)
    assert info.value.option == "memory_limit" and info.value.value > info.value.limit
    guards.check_statevector_memory(31, limit="64GiB")  # the option raises the limit
    with pytest.raises(LimitExceeded):
        guards.check_statevector_memory(20, limit=2**20)


@pytest.mark.parametrize("text, expected", [("8", 8 * 2**30), ("512MiB", 512 * 2**20), ("2GB", 2 * 10**9),
                                            (1024, 1024), ("1.5g", int(1.5 * 2**30))])
def test_parse_bytes(text, expected):
    assert guards.parse_bytes(text) == expected


@pytest.mark.parametrize("bad", ["", "lots", "-1", "0", "5 parsecs", True, 0, float("nan")])
def test_parse_bytes_refuses(bad):
    with pytest.raises(ValueError, match="memory size"):
        guards.parse_bytes(bad)


def test_bundled_problems_pass_every_guard():
    for name in ("tiger", "robot", "gridworld"):
        d = qbrl.load(name)
        guards.check_belief_update_circuit(d)
        guards.check_tree_size(d.n_actions, d.n_observations, 2)


def test_qubit_estimate_matches_compiled_layout():
    from qbrl.compile.template import belief_update_template

    for name in ("tiger", "robot", "gridworld"):
        d = qbrl.load(name)
        tpl = belief_update_template(d, 0, 0)
        # the estimate is an upper bound that is off by the optional ancilla at most
        assert guards.belief_update_qubits(d) - 1 <= tpl.layout.num_qubits <= guards.belief_update_qubits(d)


def test_state_preparation_cx_hand_count():
    # tiger: belief 1 qubit (2^1 - 1 = 1 CX); tiger' (1 qubit, parent tiger: 2^1) ; obs (parent tiger': 2^1)
    d = qbrl.load("tiger")
    assert guards.state_preparation_cx(d, d.next_states + d.observations) == 1 + 2 + 2


def test_big_cardinality_refused_before_compiling():
    d = _big_state(4096)  # 12 + 12 + 12 qubits; s' bit j has 12 + j controls
    t0 = time.perf_counter()
    with pytest.raises(LimitExceeded, match=r"CX gates.*'s'.* 4096 values.*limit"):
        guards.check_belief_update_circuit(d)
    from qbrl.compile.template import belief_update_template

    with pytest.raises(LimitExceeded, match="refused before compiling"):
        belief_update_template(d, 0, 0)
    assert time.perf_counter() - t0 < 2.0


def test_wide_random_network_refused_by_memory_before_compiling():
    spec = random_ddn_dict(15, 2, 2, seed=0)
    d = qbrl.DynamicDecisionNetwork.from_dict(spec)
    with pytest.raises(LimitExceeded, match=r"qubits: simulating it needs about .*memory limit"):
        guards.check_belief_update_circuit(d)


def test_quantum_sampler_refuses_wide_network_in_seconds():
    from qbrl.quantum import rejection_sample

    d = qbrl.DynamicDecisionNetwork.from_dict(random_ddn_dict(15, 2, 2, seed=0))
    t0 = time.perf_counter()
    with pytest.raises(LimitExceeded, match="memory limit"):
        rejection_sample(d, d.initial_belief(), 0, 0, accepted=1, backend="aer", rng=0)
    assert time.perf_counter() - t0 < 5.0


def test_memory_limit_option_reaches_the_executor():
    from qbrl.quantum import rejection_sample

    tiger = qbrl.load("tiger")
    with pytest.raises(LimitExceeded, match="memory limit of 256 B"):
        rejection_sample(tiger, tiger.initial_belief(), 0, 0, accepted=1, backend="aer", rng=0, memory_limit=256)
    s, _ = rejection_sample(tiger, tiger.initial_belief(), 0, 0, accepted=2, backend="aer", rng=0,
                            memory_limit="1GiB")
    assert s.shape == (2, 1)


def test_grover_power_caps():
    assert guards.check_grover_power(5, instructions_per_iteration=100) == 5
    with pytest.raises(LimitExceeded, match="k=100000 is above the limit"):
        guards.check_grover_power(100_000)
    with pytest.raises(LimitExceeded, match="instructions"):
        guards.check_grover_power(20_000, instructions_per_iteration=1000)
    with pytest.raises(ValueError, match="non-negative integer"):
        guards.check_grover_power(-1)
    with pytest.raises(ValueError, match="non-negative integer"):
        guards.check_grover_power(1.5)


def test_amplified_refuses_huge_k_in_milliseconds():
    from qbrl.compile.template import belief_update_template

    tpl = belief_update_template(qbrl.load("tiger"), 0, 0)
    t0 = time.perf_counter()
    with pytest.raises(LimitExceeded):
        tpl.amplified(100_000)
    assert time.perf_counter() - t0 < 2.0


def test_tree_size():
    assert guards.tree_size(3, 2, 2) == 36
    assert guards.check_tree_size(4, 6, 4) == 24**4
    with pytest.raises(LimitExceeded, match=r"\(4·6\)\^5 = 7.96e\+06 nodes.*max_tree_size"):
        guards.check_tree_size(4, 6, 5)
    guards.check_tree_size(4, 6, 5, limit=10**7)


def test_planner_refuses_big_tree_before_planning():
    from qbrl.planning import LookaheadPlanner

    grid = qbrl.load("gridworld")
    t0 = time.perf_counter()
    with pytest.raises(LimitExceeded, match="lookahead tree"):
        LookaheadPlanner(grid, horizon=6).plan(grid.initial_belief())
    assert time.perf_counter() - t0 < 1.0
    with pytest.raises(ValueError, match="max_tree_size"):
        LookaheadPlanner(grid, horizon=1, max_tree_size=0)
    assert LookaheadPlanner(grid, horizon=1, max_tree_size=24).plan(grid.initial_belief()).action in range(4)


def test_min_expected_queries_is_a_lower_bound():
    # the bound must not exceed the true optimum min_k (2k+1)/sin²((2k+1)θ) at any p
    for p in (1.0, 0.5, 0.1, 1e-3, 1e-6, 1e-9):
        theta = np.arcsin(np.sqrt(p))
        k = np.arange(0, int(2 / theta) + 2)
        best = np.min((2 * k + 1) / np.sin((2 * k + 1) * theta) ** 2)
        bound = guards.min_expected_queries(p, 1)
        assert bound <= best * (1 + 1e-9)
        assert bound >= 0.7 * best  # and it is tight to a small factor (not a vacuous check)


def test_tiny_evidence_refused_at_once_on_aer():
    # issue 12: P(e) = 1e-9 on Aer with max_queries = 1e5 took 126 s to fail; now it fails at once
    from qbrl.problems.synthetic import evidence_chain
    from qbrl.quantum import rejection_sample

    d = evidence_chain(1e-9)
    t0 = time.perf_counter()
    with pytest.raises(BudgetExhausted, match=r"need at least .* queries .* max_queries=100000") as info:
        rejection_sample(d, [0.5, 0.5], 0, 1, accepted=5, backend="aer", rng=0, max_queries=10**5)
    assert time.perf_counter() - t0 < 2.0
    assert info.value.stats.queries == 0 and info.value.samples.shape == (0, 1)


def test_no_round_is_submitted_past_max_queries():
    """A round whose queries would pass what is left of max_queries is not submitted."""
    from qbrl.problems.synthetic import evidence_chain
    from qbrl.quantum import rejection_sample
    from qbrl.quantum.backends import IdealExecutor

    spent = []

    class Counting(IdealExecutor):
        def run(self, groups, gen):
            spent.append(sum((2 * g.k + 1) * g.shots for g in groups))
            return super().run(groups, gen)

    d = evidence_chain(1e-4)  # expected best cost about 138 per sample: 20 samples pass 500 queries
    with pytest.raises(BudgetExhausted) as info:
        rejection_sample(d, [0.5, 0.5], 0, 1, accepted=3, backend=Counting(), rng=1,
                         max_queries=500)
    assert sum(spent) == info.value.stats.queries <= 500


def test_memory_guard_is_off_for_samplers_that_simulate_nothing():
    assert guards.check_statevector_memory(127, limit=float("inf")) == guards.statevector_bytes(127)
    from qiskit.primitives import BaseSamplerV2

    from qbrl.quantum import make_executor

    class Device(BaseSamplerV2):  # stands for a real backend: 127 routed qubits, no statevector
        def run(self, pubs, *, shots=None):  # pragma: no cover - never called here
            raise NotImplementedError

    ex = make_executor(Device())
    assert ex.memory_limit == float("inf")
    assert make_executor("aer").memory_limit is None
