"""Circuits as plain gate lists: what resource counting and the gate-by-gate inverse read.

A :class:`GateList` holds, per instruction of a circuit, its name, the indices of its wires
(qubits, then ``num_qubits +`` clbit index) and whether it is counted (barriers and other
directives are not); reading a circuit into one is the only pass over Qiskit objects that
counting needs (:meth:`qbrl.compile.resources.Profile.of`).

:class:`InverseGates` is the inverse of a circuit built gate by gate, in reverse (see
:func:`qbrl.compile.targets.inverse_in_basis`), kept as such a list: its :class:`GateList` is
known without building the circuit, so the cost of ``B†`` is counted from it directly and the
circuit is built only when something runs it (:meth:`InverseGates.circuit`, gate for gate what
is counted).

>>> from qiskit import QuantumCircuit
>>> qc = QuantumCircuit(2, 1)
>>> _ = qc.sx(0), qc.cx(0, 1), qc.barrier(), qc.measure(1, 0)
>>> g = GateList.of(qc)
>>> g.names, g.wires, g.counted
(('sx', 'cx', 'barrier', 'measure'), ((0,), (0, 1), (0, 1), (1, 2)), (True, True, False, True))
>>> inv = InverseGates.of(qc.remove_final_measurements(inplace=False), ("cx", "rz", "sx", "x"))
>>> inv.gates().names
('cx', 'rz', 'sx', 'rz')
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass
from typing import Any

from qiskit import QuantumCircuit
from qiskit.circuit.library import RZGate

__all__ = ["GateList", "InverseGates", "SELF_INVERSE", "NEGATED", "inverts_gate_by_gate"]

SELF_INVERSE = frozenset({"cx", "cz", "ecr", "x", "y", "z", "h", "swap", "id", "measure_free", "ccx", "cy"})
NEGATED = frozenset({"rz", "rx", "ry", "p", "rzz", "rxx", "ryy", "crz", "crx", "cry", "cp"})
_INVERTIBLE = SELF_INVERSE | NEGATED | {"u", "sx", "sxdg", "barrier"}


@dataclass(frozen=True, eq=False)
class GateList:
    """The instructions of a circuit as plain data: ``names``, ``wires`` (qubit indices, then
    ``num_qubits +`` clbit indices), ``qubit_counts`` (how many of the wires are qubits) and
    ``counted`` (False for directives such as barriers)."""

    num_qubits: int
    num_clbits: int
    names: tuple[str, ...]
    wires: tuple[tuple[int, ...], ...]
    qubit_counts: tuple[int, ...]
    counted: tuple[bool, ...]

    @property
    def num_wires(self) -> int:
        return self.num_qubits + self.num_clbits

    @classmethod
    def of(cls, circuit: QuantumCircuit) -> GateList:
        """The gate list of ``circuit`` (one pass over its instructions)."""
        nq = circuit.num_qubits
        qidx = {q: i for i, q in enumerate(circuit.qubits)}
        cidx = {c: nq + i for i, c in enumerate(circuit.clbits)}
        names, wires, qcounts, counted = [], [], [], []
        for inst in circuit.data:
            qs = tuple(map(qidx.__getitem__, inst.qubits))
            qcounts.append(len(qs))
            if inst.clbits:
                qs += tuple(map(cidx.__getitem__, inst.clbits))
            names.append(inst.name)
            wires.append(qs)
            counted.append(not inst.is_directive())
        return cls(nq, circuit.num_clbits, tuple(names), tuple(wires), tuple(qcounts), tuple(counted))


def inverts_gate_by_gate(names: Collection[str], basis: Collection[str]) -> bool:
    """Whether a circuit of gates ``names`` inverts gate by gate within ``basis`` (else it is
    transpiled): every gate is self-inverse, a rotation, ``u``, ``sx``/``sxdg`` or a barrier,
    and an ``sx`` has ``sxdg`` or ``rz`` to become."""
    if set(names) - _INVERTIBLE:
        return False
    return "sx" not in names or "sxdg" in basis or {"rz", "sx"} <= set(basis)


def _is_turn(theta: Any) -> bool:
    """``rz(theta)`` is a global phase only: a float multiple of 2π (Parameters never are)."""
    return isinstance(theta, float) and abs(theta / (2 * math.pi) - round(theta / (2 * math.pi))) < 1e-12


class _Reverser:
    """Walks a circuit backwards and lists its inverse: gate names, qubits and payloads (an
    ``rz`` angle, the index of a source ``sx`` kept as it is, or an inverted operation), and the
    global-phase steps in the order they apply, holding back ``rz`` angles per qubit so that
    adjacent ones merge."""

    def __init__(self, basis: Collection[str]) -> None:
        self.rz, self.sxdg = "rz" in basis, "sxdg" in basis
        self.names: list[str] = []
        self.wires: list[tuple[int, ...]] = []
        self.payloads: list[Any] = []
        self.phases: list[float] = []
        self.pending: dict[int, Any] = {}  # qubit -> rz angle not yet emitted

    def emit(self, name: str, qs: tuple[int, ...], payload: Any) -> None:
        self.names.append(name)
        self.wires.append(qs)
        self.payloads.append(payload)

    def flush(self, q: int) -> None:
        theta = self.pending.pop(q, None)
        if theta is None:
            return
        if _is_turn(theta):  # rz(2πn) = (-1)^n: a phase, no gate
            self.phases.append(-theta / 2)
            return
        self.emit("rz", (q,), theta)

    def hold_rz(self, q: int, angle: Any) -> None:
        angle = float(angle) if isinstance(angle, (int, float)) else angle  # Parameters stay symbolic
        self.pending[q] = self.pending.get(q, 0.0) - angle

    def sx_dagger(self, qs: tuple[int, ...], index: int) -> None:
        """``sxdg = e^{iπ/2} rz(π) sx rz(π)``, the outer ``rz`` merged with their neighbours."""
        q = qs[0]
        self.pending[q] = self.pending.get(q, 0.0) + math.pi
        self.flush(q)
        self.emit("sx", qs, index)
        self.pending[q] = math.pi
        self.phases.append(math.pi / 2)

    def add(self, name: str, qs: tuple[int, ...], inst: Any, index: int) -> None:
        """The inverse of instruction ``index`` (``inst``, named ``name``, on qubits ``qs``)."""
        if name == "rz" and self.rz:
            self.hold_rz(qs[0], inst.params[0])
            return
        if name == "sx" and not self.sxdg:
            self.sx_dagger(qs, index)
            return
        for q in qs:
            self.flush(q)
        op = inst.operation if name == "barrier" else inst.operation.inverse()
        self.emit(op.name, qs, op)

    def finish(self) -> None:
        for q in list(self.pending):
            self.flush(q)


@dataclass(frozen=True, eq=False)
class InverseGates:
    """The gate-by-gate inverse of a circuit as a gate list; :meth:`circuit` builds it."""

    source: QuantumCircuit
    names: tuple[str, ...]
    wires: tuple[tuple[int, ...], ...]
    payloads: tuple[Any, ...]
    phases: tuple[float, ...]

    @classmethod
    def of(cls, circuit: QuantumCircuit, basis: Collection[str], gates: GateList | None = None) -> InverseGates:
        """The inverse of ``circuit`` (whose gates :func:`inverts_gate_by_gate` accepts) in
        ``basis``; ``gates``: its :class:`GateList`, when already read."""
        gates = GateList.of(circuit) if gates is None else gates
        data = list(circuit.data)
        rev = _Reverser(basis)
        for i in range(len(data) - 1, -1, -1):
            rev.add(gates.names[i], gates.wires[i], data[i], i)
        rev.finish()
        return cls(circuit, tuple(rev.names), tuple(rev.wires), tuple(rev.payloads), tuple(rev.phases))

    def gates(self) -> GateList:
        """The :class:`GateList` of :meth:`circuit`, without building it (no clbits are used)."""
        return GateList(self.source.num_qubits, self.source.num_clbits, self.names, self.wires,
                        tuple(map(len, self.wires)), tuple(n != "barrier" for n in self.names))

    def circuit(self) -> QuantumCircuit:
        """The inverse circuit, named ``<name>_dg``, on the source's registers."""
        src = self.source
        out = QuantumCircuit(*src.qregs, *src.cregs, name=f"{src.name}_dg")
        out.global_phase = -src.global_phase
        qubits, data = out.qubits, src.data
        for name, qs, payload in zip(self.names, self.wires, self.payloads):
            if name == "rz":
                op = RZGate(payload)
            elif name == "sx" and isinstance(payload, int):
                op = data[payload].operation  # a source sx, kept as it is
            else:
                op = payload
            out._append(op, tuple(qubits[q] for q in qs), ())
        for step in self.phases:
            out.global_phase += step
        return out
