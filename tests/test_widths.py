"""One definition of register widths and pruning: the guards' estimates (layer 0, no qiskit) and
the compiler's layout agree on every network, a variable of cardinality 1 included (one qubit:
``qbrl.guards.qubit_width`` is ``qbrl.compile.layout.width``)."""

from __future__ import annotations

import numpy as np
import pytest

import qbrl
from qbrl import guards
from qbrl.compile import network_layout, pruned_variables, width
from qbrl.compile.template import belief_update_template


def _with_constant_reward() -> qbrl.DynamicDecisionNetwork:
    """A network with a one-value variable (only rewards and actions may have one value): the
    reward ``r0`` beside a two-value reward ``r1``."""
    move = np.array([[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]])
    return qbrl.DynamicDecisionNetwork.from_dict({
        "states": {"s": ["a", "b", "c"], "t": ["u", "v"]}, "actions": {"act": ["stay", "go"]},
        "observations": {"o": ["x", "y"]}, "rewards": {"r0": [0.0], "r1": [1.0, -1.0]},
        "parents": {"s'": ["s", "act"], "t'": ["t"], "o": ["s'", "t'"], "r0": ["s"], "r1": ["s", "t"]},
        "cpts": {
            "s'": np.stack([move, move[::-1]], axis=1),
            "t'": [[0.7, 0.3], [0.4, 0.6]],
            "o": [[[0.9, 0.1], [0.6, 0.4]], [[0.5, 0.5], [0.3, 0.7]], [[0.2, 0.8], [0.1, 0.9]]],
            "r0": np.ones((3, 1)),
            "r1": [[[0.5, 0.5], [1.0, 0.0]], [[0.0, 1.0], [0.2, 0.8]], [[0.6, 0.4], [0.9, 0.1]]],
        },
    })


def _networks() -> list[qbrl.DynamicDecisionNetwork]:
    return [qbrl.load("tiger"), qbrl.load("robot"), qbrl.load("gridworld"), qbrl.load("network"),
            _with_constant_reward()]


def _target_sets(d: qbrl.DynamicDecisionNetwork) -> list[tuple[str, ...]]:
    return [tuple(d.next_states) + tuple(d.observations), tuple(d.observations), tuple(d.rewards),
            tuple(d.next_states)]


@pytest.mark.parametrize("card", list(range(1, 70)) + [127, 128, 129, 4096])
def test_one_width_rule(card):
    assert guards.qubit_width(card) == width(card) == max(1, int(np.ceil(np.log2(card))))


def test_width_refuses_no_values_in_both_layers():
    for f in (guards.qubit_width, width):
        with pytest.raises(ValueError, match="at least one value"):
            f(0)


def test_a_one_value_variable_takes_one_qubit():
    d = _with_constant_reward()
    lay = network_layout(d, d.rewards)
    assert guards.qubit_width(1) == len(lay.qubits("r0")) == 1
    assert guards.circuit_qubits(d, d.rewards) == lay.num_qubits == 2 + 1 + 1 + 1  # s, t, r0, r1
    assert guards.circuit_qubits(d, ("r0",)) == network_layout(d, ("r0",)).num_qubits == 2 + 1


@pytest.mark.parametrize("ddn", _networks(), ids=lambda d: d.name)
def test_guards_and_layout_agree(ddn):
    for targets in _target_sets(ddn):
        if not targets:
            continue
        assert set(guards.pruned_names(ddn, targets)) == set(pruned_variables(ddn, targets))
        for ancilla in (False, True):
            lay = network_layout(ddn, targets, ancilla=ancilla)
            assert guards.circuit_qubits(ddn, targets, ancilla=ancilla) == lay.num_qubits, (targets, ancilla)


@pytest.mark.parametrize("ddn", _networks(), ids=lambda d: d.name)
def test_belief_update_estimate_brackets_the_compiled_register(ddn):
    tpl = belief_update_template(ddn, 0, 0, cache=qbrl.compile.CompileCache())
    # the estimate counts the optional clean ancilla: off by it at most, never below
    assert guards.belief_update_qubits(ddn) - 1 <= tpl.layout.num_qubits <= guards.belief_update_qubits(ddn)
    assert tpl.layout.num_variable_qubits == guards.belief_update_qubits(ddn) - 1
