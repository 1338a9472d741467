"""Compilation targets: a basis-gate list (no connectivity) or a Qiskit ``BackendV2``.

``None`` means the basis ``cx, rz, sx, x``, which Qiskit Aer runs natively and which avoids the
Aer traps noted in DESIGN.md (no ``ucry`` / ``StatePreparation`` reaches the simulator). Every
transpilation here passes ``seed_transpiler=0``, so compiled circuits (and their resource counts)
are reproducible.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from qiskit import QuantumCircuit, transpile
from qiskit.circuit import Gate
from qiskit.transpiler import generate_preset_pass_manager

from .gates import GateList, InverseGates, inverts_gate_by_gate

__all__ = ["DEFAULT_BASIS", "CompileTarget", "as_target", "generic_backend", "transpile_to", "inverse_in_basis",
           "inverse_gates", "SEED"]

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


_DEFAULT_TARGET = CompileTarget(DEFAULT_BASIS, None, "basis " + ",".join(DEFAULT_BASIS))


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
        return _DEFAULT_TARGET
    if isinstance(target, str):
        raise TypeError(f"target {target!r}: give a list of basis gate names, e.g. {list(DEFAULT_BASIS)}, "
                        "or a BackendV2 (see qbrl.compile.generic_backend)")
    if isinstance(target, Sequence):
        basis = _basis_names(target)
        return CompileTarget(basis, None, "basis " + ",".join(basis))
    if hasattr(target, "target") and hasattr(target, "num_qubits"):
        return CompileTarget(_backend_gates(target), target, str(getattr(target, "name", "backend")))
    raise TypeError(f"cannot use {type(target).__name__} as a target: give None, basis gate names or a BackendV2")


@functools.cache
def _known_gates() -> frozenset[str]:
    """Qiskit's standard gate names (building the mapping instantiates every gate: once)."""
    from qiskit.circuit.library import get_standard_gate_name_mapping

    return frozenset(get_standard_gate_name_mapping()) | {"measure", "reset", "delay", "barrier"}


def _basis_names(target: Sequence) -> tuple[str, ...]:
    """A list of basis gate names, checked: non-empty names of Qiskit's standard gates."""
    basis = tuple(str(g).strip() for g in target)
    if not basis or any(not g for g in basis):
        raise ValueError(f"basis gate list must name gates, got {list(target)!r}")
    unknown = [g for g in basis if g not in _known_gates()]
    if unknown:
        raise ValueError(f"unknown basis gate{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))}: "
                         f"use Qiskit's standard gate names, e.g. {','.join(DEFAULT_BASIS)} or cz,rz,sx,x")
    return basis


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


_THREAD = threading.local()  # pass managers are not shared between threads (their passes hold state)


def _basis_pass_manager(basis: tuple[str, ...], opt: int) -> Any:
    """The preset pass manager that ``transpile(basis_gates=basis, optimization_level=opt,
    seed_transpiler=SEED)`` builds, built once per thread: the same circuits, without generating
    the pass manager (milliseconds of plugin lookups) for every piece."""
    cache = getattr(_THREAD, "pass_managers", None)
    if cache is None:
        cache = _THREAD.pass_managers = {}
    if (basis, opt) not in cache:
        cache[basis, opt] = generate_preset_pass_manager(opt, basis_gates=list(basis), seed_transpiler=SEED)
    return cache[basis, opt]


def transpile_to(circuit: QuantumCircuit, target: Any = None, opt: int = 1) -> QuantumCircuit:
    """Transpile ``circuit`` for ``target`` at optimisation level ``opt`` (seeded)."""
    t = as_target(target)
    opt = check_opt(opt)
    if t.backend is None:
        out = _basis_pass_manager(t.basis, opt).run(circuit)
        out.name = circuit.name  # as transpile() names its output
        return out
    if circuit.num_qubits > t.backend.num_qubits:
        raise ValueError(f"circuit needs {circuit.num_qubits} qubits; backend {t.label!r} has {t.backend.num_qubits}")
    return transpile(circuit, backend=t.backend, optimization_level=opt, seed_transpiler=SEED)


def inverse_in_basis(circuit: QuantumCircuit, target: Any = None, opt: int = 1) -> QuantumCircuit:
    """The inverse of ``circuit`` (already in ``target``'s gates), in the same gate set.

    Gate by gate, in reverse: self-inverse gates stay, rotations negate, ``u(θ, φ, λ)`` becomes
    ``u(-θ, -λ, -φ)``, and ``sx`` becomes ``sxdg`` or, where the basis lacks ``sxdg``, the exact
    ``rz(π) sx rz(π)`` (global phase π/2), with adjacent ``rz`` on a qubit merged. So the inverse
    of a transpiled ``B`` costs no transpilation and has the same two-qubit gates. Circuits with
    other gates fall back to transpiling ``circuit.inverse()``. :func:`inverse_gates` gives the
    same inverse as a gate list, counted without building it.
    """
    inv = inverse_gates(circuit, target, opt)
    return inv if isinstance(inv, QuantumCircuit) else inv.circuit()


def inverse_gates(circuit: QuantumCircuit, target: Any = None, opt: int = 1, *, gates: GateList | None = None
                  ) -> InverseGates | QuantumCircuit:
    """The inverse of :func:`inverse_in_basis` as :class:`~qbrl.compile.gates.InverseGates` (not
    yet built), or, where ``circuit`` does not invert gate by gate, the transpiled inverse.
    ``gates``: the circuit's :class:`~qbrl.compile.gates.GateList`, when already read."""
    t = as_target(target)
    gates = GateList.of(circuit) if gates is None else gates
    if not inverts_gate_by_gate(set(gates.names), t.basis):
        return transpile_to(circuit.inverse(), t, opt)
    return InverseGates.of(circuit, t.basis, gates)
