"""The reflections of amplitude amplification (Low, Yoder & Chuang 2014; paper app. A).

- ``S_e`` (:func:`evidence_oracle`): X on every evidence qubit whose wanted bit is 0, a
  multi-controlled Z over the evidence qubits, X again: ``S_e = I - 2 Π_e`` (phase -1 on the
  states that agree with the evidence).
- ``S_0`` (:func:`zero_reflection`): X on all variable qubits, multi-controlled Z, X:
  ``S_0 = I - 2 |0><0|``.
- ``G`` (:func:`amplification_operator`): Qiskit's ``grover_operator(oracle=S_e,
  state_preparation=B, zero_reflection=S_0)``. It sets the circuit's global phase to π, so
  ``Operator(G) = -B S_0 B† S_e = B (2|0><0| - I) B† S_e`` exactly.

Phase-generalised forms (fixed-point amplification, :mod:`qbrl.quantum.fixed_point`):
``evidence_oracle(layout, e, phase=b)`` multiplies the evidence subspace by e^{ib} and
``zero_reflection(layout, phase=a)`` multiplies |0...0> by e^{ia}, with a multi-controlled phase
(:func:`mcphase`) in place of the multi-controlled Z. ``phase=π`` (the default) builds exactly the
circuits above, gate for gate; ``phase`` may be a float or a circuit ``Parameter``. With such
oracles :func:`amplification_operator` gives ``G(a, b) = -B S_0(a) B† S_e(b)`` (global phase π,
so ``G(π, π)`` is ``G``).

The multi-controlled Z is synthesised here, not left to the transpiler, so that its ancilla use is
explicit: with ``c`` controls we take the cheapest (in CX after transpiling to cx/rz/sx/x) of
Qiskit's ancilla-free syntheses, the one-clean-ancilla synthesis (when the layout has its clean
ancilla) and the dirty-ancilla syntheses (idle qubits of the register, in any state, are
restored). S_0 acts on every variable qubit, so only the clean ancilla can help it; that ancilla
turns the quadratic ancilla-free CX count into a linear one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from functools import cache
from typing import Any

from qiskit import QuantumCircuit
from qiskit.circuit import ParameterExpression
from qiskit.circuit.library import MCPhaseGate, grover_operator

from .layout import Layout
from .targets import transpile_to

__all__ = ["mcz", "mcz_cost", "mcphase", "mcphase_cost", "evidence_oracle", "zero_reflection", "amplification_operator", "wants_ancilla"]

_BASIS = ["cx", "rz", "sx", "x"]


@cache
def _synthesis(n_ctrl: int, kind: str) -> QuantumCircuit:
    """MCX on ``n_ctrl`` controls: qubits (controls..., target, ancillas...)."""
    from qiskit import synthesis as syn

    return {
        "noaux_v24": syn.synth_mcx_noaux_v24,
        "noaux_hp24": syn.synth_mcx_noaux_hp24,
        "1_clean_kg24": syn.synth_mcx_1_clean_kg24,
        "1_dirty_kg24": syn.synth_mcx_1_dirty_kg24,
        "n_dirty_i15": syn.synth_mcx_n_dirty_i15,
    }[kind](n_ctrl)


@cache
def _cx_count(n_ctrl: int, kind: str) -> int:
    qc = transpile_to(_synthesis(n_ctrl, kind), _BASIS, 1)
    return int(qc.count_ops().get("cx", 0))


def _options(n_ctrl: int, clean: int, dirty: int) -> list[tuple[str, int]]:
    """Applicable syntheses as ``(kind, number of ancillas)``."""
    out = [("noaux_v24", 0), ("noaux_hp24", 0)]
    if clean >= 1:
        out.append(("1_clean_kg24", 1))
    if clean + dirty >= 1:
        out.append(("1_dirty_kg24", 1))
    if n_ctrl >= 3 and clean + dirty >= n_ctrl - 2:
        out.append(("n_dirty_i15", n_ctrl - 2))
    return out


def _best(n_ctrl: int, clean: int, dirty: int) -> tuple[str, int]:
    return min(_options(n_ctrl, clean, dirty), key=lambda o: (_cx_count(n_ctrl, o[0]), o[1]))


def mcz_cost(n_qubits: int, *, clean: int = 0, dirty: int = 0) -> int:
    """CX count of the cheapest multi-controlled Z on ``n_qubits`` qubits."""
    if n_qubits <= 1:
        return 0
    if n_qubits == 2:
        return 1
    if n_qubits == 3:
        return 6
    return _cx_count(n_qubits - 1, _best(n_qubits - 1, clean, dirty)[0])


def mcz(qc: QuantumCircuit, qubits: Sequence[int], *, clean: Sequence[int] = (), dirty: Sequence[int] = ()) -> None:
    """Append Z controlled on all of ``qubits`` (phase -1 on |1...1>).

    ``clean`` qubits are in |0> and are returned to it; ``dirty`` qubits may be in any state and
    are restored.
    """
    qubits = list(qubits)
    n = len(qubits)
    if n == 0:
        return
    if n == 1:
        qc.z(qubits[0])
        return
    if n == 2:
        qc.cz(qubits[0], qubits[1])
        return
    target, controls = qubits[-1], qubits[:-1]
    qc.h(target)
    if n == 3:
        qc.ccx(controls[0], controls[1], target)
    else:
        kind, n_anc = _best(n - 1, len(clean), len(dirty))
        helpers = (list(clean) + list(dirty))[:n_anc]  # a clean qubit also serves as a dirty one
        qc.compose(_synthesis(n - 1, kind), controls + [target] + helpers, inplace=True)
    qc.h(target)


def _is_pi(phase: Any) -> bool:
    return not isinstance(phase, ParameterExpression) and float(phase) == math.pi


@cache
def _mcp_cx(n_qubits: int) -> int:
    """CX of Qiskit's ancilla-free multi-controlled phase on ``n_qubits`` (cx/rz/sx/x, level 1)."""
    qc = QuantumCircuit(n_qubits)
    qc.append(MCPhaseGate(0.7, n_qubits - 1), range(n_qubits))
    return int(transpile_to(qc, _BASIS, 1).count_ops().get("cx", 0))


def _mcp_options(n: int, clean: int, dirty: int) -> list[tuple[int, str, tuple[str, int] | None]]:
    """``(cx, how, mcx synthesis)``: Qiskit's ancilla-free MCPhase, or (with a clean ancilla) the
    AND of the first n-1 qubits computed into it by an MCX (the last qubit and the dirty ones as
    helpers), a CP(phase) between it and the last qubit, and the MCX again."""
    out: list[tuple[int, str, tuple[str, int] | None]] = [(_mcp_cx(n), "qiskit", None)]
    if clean >= 1 and n >= 4:
        kind = _best(n - 1, 0, 1 + dirty)
        out.append((2 * _cx_count(n - 1, kind[0]) + 2, "ancilla", kind))
    return out


def mcphase_cost(n_qubits: int, *, clean: int = 0, dirty: int = 0) -> int:
    """CX count of the cheapest multi-controlled phase (phase ≠ π) on ``n_qubits`` qubits."""
    if n_qubits <= 1:
        return 0
    if n_qubits == 2:
        return 2
    return min(o[0] for o in _mcp_options(n_qubits, clean, dirty))


def mcphase(qc: QuantumCircuit, qubits: Sequence[int], phase: Any, *, clean: Sequence[int] = (),
            dirty: Sequence[int] = ()) -> None:
    """Append the phase e^{i phase} on |1...1> of ``qubits`` (``phase`` a float or Parameter).

    ``phase == π`` is exactly :func:`mcz`. Otherwise the cheaper (in CX) of Qiskit's ancilla-free
    ``MCPhaseGate`` and, with a ``clean`` qubit, an MCX of the first n-1 qubits into it, a
    controlled phase with the last qubit, and the MCX again (``dirty`` qubits help the MCX and are
    restored; the clean one is returned to |0>).
    """
    if _is_pi(phase):
        mcz(qc, qubits, clean=clean, dirty=dirty)
        return
    qubits = list(qubits)
    n = len(qubits)
    if n == 0:
        return
    if n == 1:
        qc.p(phase, qubits[0])
        return
    if n == 2:
        qc.cp(phase, qubits[0], qubits[1])
        return
    _, how, kind = min(_mcp_options(n, len(clean), len(dirty)), key=lambda o: (o[0], o[1] != "qiskit"))
    if how == "qiskit":
        qc.append(MCPhaseGate(phase, n - 1), qubits)
        return
    anc, last, controls = clean[0], qubits[-1], qubits[:-1]
    helpers = ([last] + list(clean[1:]) + list(dirty))[: kind[1]]
    mcx = _synthesis(n - 1, kind[0])
    qc.compose(mcx, controls + [anc] + helpers, inplace=True)
    qc.cp(phase, anc, last)
    qc.compose(mcx.inverse(), controls + [anc] + helpers, inplace=True)


def evidence_oracle(layout: Layout, evidence: Mapping[str, int], *, phase: Any = math.pi,
                    name: str = "S_e") -> QuantumCircuit:
    """``S_e``: phase -1 on every basis state whose evidence variables hold ``evidence``;
    ``phase=b``: multiply them by e^{ib} instead (``S_e(b) = I + (e^{ib} - 1) Π_e``).

    The other variable qubits serve as dirty ancillas; the layout's ancilla as a clean one.
    """
    qc = QuantumCircuit(layout.num_qubits, name=name)
    qubits, zeros = [], []
    for var, value in evidence.items():
        for q, bit in zip(layout.qubits(var), layout.bits(var, value)):
            qubits.append(q)
            if bit == 0:
                zeros.append(q)
    if not qubits:
        raise ValueError("evidence oracle needs at least one evidence variable")
    others = [q for q in range(layout.num_variable_qubits) if q not in qubits]
    clean = [layout.ancilla] if layout.ancilla is not None else []
    if zeros:
        qc.x(zeros)
    mcphase(qc, qubits, phase, clean=clean, dirty=others)
    if zeros:
        qc.x(zeros)
    return qc


def zero_reflection(layout: Layout, *, phase: Any = math.pi, name: str = "S_0") -> QuantumCircuit:
    """``S_0 = I - 2|0><0|`` over the variable qubits (the ancilla, if any, helps and stays |0>);
    ``phase=a``: ``S_0(a) = I + (e^{ia} - 1)|0><0|``."""
    qc = QuantumCircuit(layout.num_qubits, name=name)
    qubits = list(range(layout.num_variable_qubits))
    clean = [layout.ancilla] if layout.ancilla is not None else []
    qc.x(qubits)
    mcphase(qc, qubits, phase, clean=clean)
    qc.x(qubits)
    return qc


def wants_ancilla(n_variable_qubits: int) -> bool:
    """Whether one clean ancilla lowers the CX count of ``S_0`` on this many qubits."""
    return mcz_cost(n_variable_qubits, clean=1) < mcz_cost(n_variable_qubits)


def amplification_operator(b: QuantumCircuit, s_e: QuantumCircuit, s_0: QuantumCircuit, *, name: str = "G"
                           ) -> QuantumCircuit:
    """``G = B S_0 B† S_e`` via ``qiskit.circuit.library.grover_operator`` (global phase π):
    ``Operator(G) = -B S_0 B† S_e``, for the phase-generalised ``S_0(a)``, ``S_e(b)`` too."""
    return grover_operator(oracle=s_e, state_preparation=b, zero_reflection=s_0, name=name)
