"""Compilation targets: a basis-gate list (no connectivity) or a Qiskit ``BackendV2``.

``None`` means the basis ``cx, rz, sx, x``, which Qiskit Aer runs natively and which avoids the
Aer traps noted in DESIGN.md (no ``ucry`` / ``StatePreparation`` reaches the simulator). Every
transpilation here passes ``seed_transpiler=0``, so compiled circuits (and their resource counts)
are reproducible.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from qiskit import QuantumCircuit, transpile
from qiskit.circuit import Gate

__all__ = ["DEFAULT_BASIS", "CompileTarget", "as_target", "generic_backend", "transpile_to", "inverse_in_basis", "SEED"]

DEFAULT_BASIS: tuple[str, ...] = ("cx", "rz", "sx", "x")
SEED = 0
OPT_LEVELS = (0, 1, 2, 3)


@dataclass(frozen=True, eq=False)
class CompileTarget:
    """A normalised target: ``basis`` gate names and, for a device, its ``backend``."""

    basis: tuple[str, ...]
    backend: Any = None
    label: str = ""

    @property
    def key(self) -> tuple:
        """Cache key: the basis, or the backend object's identity."""
        return ("basis", self.basis) if self.backend is None else ("backend", id(self.backend))

    @property
    def routed(self) -> bool:
        """True when the target has connectivity (layout and routing are needed)."""
        return self.backend is not None

    def basis_only(self) -> CompileTarget:
        """The same gate set without connectivity."""
        return CompileTarget(self.basis, None, f"basis {','.join(self.basis)}")


def _backend_gates(backend: Any) -> tuple[str, ...]:
    tgt = backend.target
    names = []
    for name in tgt.operation_names:
        op = tgt.operation_from_name(name)
        if isinstance(op, Gate):
            names.append(name)
    return tuple(sorted(names))


def as_target(target: Any = None) -> CompileTarget:
    """Normalise ``None`` | a list of basis gate names | a ``BackendV2`` | a :class:`CompileTarget`."""
    if isinstance(target, CompileTarget):
        return target
    if target is None:
        return CompileTarget(DEFAULT_BASIS, None, "basis " + ",".join(DEFAULT_BASIS))
    if isinstance(target, str):
        raise TypeError(f"target {target!r}: give a list of basis gate names, e.g. {list(DEFAULT_BASIS)}, "
                        "or a BackendV2 (see qbrl.compile.generic_backend)")
    if isinstance(target, Sequence):
        basis = tuple(str(g).strip() for g in target)
        if not basis or any(not g for g in basis):
            raise ValueError(f"basis gate list must name gates, got {list(target)!r}")
        from qiskit.circuit.library import get_standard_gate_name_mapping

        known = set(get_standard_gate_name_mapping()) | {"measure", "reset", "delay", "barrier"}
        unknown = [g for g in basis if g not in known]
        if unknown:
            raise ValueError(f"unknown basis gate{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}: "
                             f"use Qiskit's standard gate names, e.g. {','.join(DEFAULT_BASIS)} or cz,rz,sx,x")
        return CompileTarget(basis, None, "basis " + ",".join(basis))
    if hasattr(target, "target") and hasattr(target, "num_qubits"):
        return CompileTarget(_backend_gates(target), target, str(getattr(target, "name", "backend")))
    raise TypeError(f"cannot use {type(target).__name__} as a target: give None, basis gate names or a BackendV2")


def generic_backend(kind: str, num_qubits: int) -> Any:
    """A seeded ``GenericBackendV2`` with basis cx, rz, sx, x and a ``"line"`` of ``num_qubits``
    qubits or a ``"heavyhex"`` lattice (distance 3, 19 qubits; distance 5, 57, if more are needed)."""
    from qiskit.providers.fake_provider import GenericBackendV2
    from qiskit.transpiler import CouplingMap

    if kind == "line":
        cmap = CouplingMap.from_line(max(2, int(num_qubits)))
    elif kind == "heavyhex":
        d = 3
        while CouplingMap.from_heavy_hex(d).size() < num_qubits:
            d += 2
        cmap = CouplingMap.from_heavy_hex(d)
    else:
        raise ValueError(f"unknown generic backend kind {kind!r}; use 'line' or 'heavyhex'")
    return GenericBackendV2(cmap.size(), basis_gates=list(DEFAULT_BASIS), coupling_map=cmap, seed=SEED)


def check_opt(opt: int) -> int:
    if isinstance(opt, bool) or int(opt) not in OPT_LEVELS or int(opt) != opt:
        raise ValueError(f"optimisation level must be one of {OPT_LEVELS}, got {opt!r}")
    return int(opt)


def transpile_to(circuit: QuantumCircuit, target: Any = None, opt: int = 1) -> QuantumCircuit:
    """Transpile ``circuit`` for ``target`` at optimisation level ``opt`` (seeded)."""
    t = as_target(target)
    opt = check_opt(opt)
    if t.backend is None:
        return transpile(circuit, basis_gates=list(t.basis), optimization_level=opt, seed_transpiler=SEED)
    if circuit.num_qubits > t.backend.num_qubits:
        raise ValueError(f"circuit needs {circuit.num_qubits} qubits; backend {t.label!r} has {t.backend.num_qubits}")
    return transpile(circuit, backend=t.backend, optimization_level=opt, seed_transpiler=SEED)


_SELF_INVERSE = frozenset({"cx", "cz", "ecr", "x", "y", "z", "h", "swap", "id", "measure_free", "ccx", "cy"})
_NEGATE = frozenset({"rz", "rx", "ry", "p", "rzz", "rxx", "ryy", "crz", "crx", "cry", "cp"})


def inverse_in_basis(circuit: QuantumCircuit, target: Any = None, opt: int = 1) -> QuantumCircuit:
    """The inverse of ``circuit`` (already in ``target``'s gates), in the same gate set.

    Gate by gate, in reverse: self-inverse gates stay, rotations negate, ``u(θ, φ, λ)`` becomes
    ``u(-θ, -λ, -φ)``, and ``sx`` becomes ``sxdg`` or, where the basis lacks ``sxdg``, the exact
    ``rz(π) sx rz(π)`` (global phase π/2), with adjacent ``rz`` on a qubit merged. So the inverse
    of a transpiled ``B`` costs no transpilation and has the same two-qubit gates. Circuits with
    other gates fall back to transpiling ``circuit.inverse()``.
    """
    import math

    from qiskit.circuit.library import RZGate

    t = as_target(target)
    basis = set(t.basis)
    names = {inst.operation.name for inst in circuit.data}
    if names - _SELF_INVERSE - _NEGATE - {"u", "sx", "sxdg", "barrier"} or ("sx" in names and "sxdg" not in basis
                                                                          and not {"rz", "sx"} <= basis):
        return transpile_to(circuit.inverse(), t, opt)
    out = QuantumCircuit(*circuit.qregs, *circuit.cregs, name=f"{circuit.name}_dg")
    out.global_phase = -circuit.global_phase
    pending_rz: dict[int, float] = {}  # qubit -> rz angle not yet emitted
    qubits = out.qubits

    def flush(q: int) -> None:
        theta = pending_rz.pop(q, None)
        if theta is None:
            return
        if isinstance(theta, float) and abs(theta / (2 * math.pi) - round(theta / (2 * math.pi))) < 1e-12:
            # rz(2πn) = (-1)^n: a phase, no gate
            out.global_phase -= theta / 2
            return
        out._append(RZGate(theta), (qubits[q],), ())

    index = {q: i for i, q in enumerate(circuit.qubits)}
    for inst in reversed(circuit.data):
        op, qs = inst.operation, [index[q] for q in inst.qubits]
        name = op.name
        if name == "rz" and "rz" in basis:
            angle = op.params[0]
            angle = float(angle) if isinstance(angle, (int, float)) else angle  # Parameters stay symbolic
            pending_rz[qs[0]] = pending_rz.get(qs[0], 0.0) - angle
            continue
        if name == "sx" and "sxdg" not in basis:  # sxdg = e^{iπ/2} rz(π) sx rz(π)
            pending_rz[qs[0]] = pending_rz.get(qs[0], 0.0) + math.pi
            flush(qs[0])
            out._append(op, (qubits[qs[0]],), ())
            pending_rz[qs[0]] = math.pi
            out.global_phase += math.pi / 2
            continue
        for q in qs:
            flush(q)
        if name == "barrier":
            out._append(op, tuple(qubits[q] for q in qs), ())
        else:
            out._append(op.inverse(), tuple(qubits[q] for q in qs), ())
    for q in list(pending_rz):
        flush(q)
    return out
