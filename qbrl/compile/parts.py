"""Compiled pieces shared between templates, and their lookups in a :mod:`~qbrl.compile.cache`.

- :class:`NetworkPart`: ``B`` for (network, action, layout), built once, transpiled once per
  (target, level), its inverse ``B†`` derived gate by gate, exact cost profiles of both; shared by
  every observation of the action (:func:`cached_network_part`);
- ``Pieces``: one circuit (``S_0`` per layout, ``S_e`` per observation, each also with its phase
  as a Parameter) transpiled and profiled once per (target, level) (:func:`cached_zero_reflection`,
  :func:`cached_evidence_oracle`);
- :func:`cached_layout`: the layout of a pruned target set, with the clean-ancilla choice.

Each lookup chooses its key and builds its value on a miss; the cache itself only stores.
"""

from __future__ import annotations

import numpy as np
from qiskit import ClassicalRegister, QuantumCircuit, QuantumRegister
from qiskit.circuit import Parameter

from ..model import DynamicDecisionNetwork
from .cache import CompileCache
from .gates import GateList, InverseGates
from .layout import Layout
from .oracles import evidence_oracle, wants_ancilla, zero_reflection
from .resources import Profile
from .stateprep import (
    belief_codes,
    belief_states,
    belief_vectors,
    network_layout,
    parameter_values,
    state_preparation,
)
from .targets import CompileTarget, inverse_gates, transpile_to

__all__ = [
    "NetworkPart",
    "PartView",
    "Pieces",
    "PHI_0",
    "PHI_E",
    "MEAS",
    "cached_layout",
    "cached_network_part",
    "cached_zero_reflection",
    "cached_evidence_oracle",
    "cached_measure_profile",
    "measure_circuit",
]

PHI_0, PHI_E = Parameter("phi_0"), Parameter("phi_e")  # the phases of S_0(φ_0) and S_e(φ_e)
MEAS = "meas"  # name of the one classical register of every measured circuit


class NetworkPart:
    """``B`` for (network, action, layout): built once, transpiled once per (target, level).

    Shared by every template of the action over the same layout (every observation of a belief
    update). ``piece("B")`` is the transpiled ``B``; ``piece("B_dg")`` its inverse, derived gate
    by gate (:func:`~qbrl.compile.targets.inverse_in_basis`); ``profile(name)`` their exact
    cost profiles. The profile of ``B†`` is counted from its gate list
    (:class:`~qbrl.compile.gates.InverseGates`): its circuit is built only when asked for.
    """

    def __init__(self, ddn: DynamicDecisionNetwork, action: int, layout: Layout) -> None:
        self.ddn, self.action, self.layout = ddn, int(action), layout
        self.B = state_preparation(ddn, self.action, layout)
        self.belief_states = belief_states(ddn, layout)
        self._codes = belief_codes(ddn, layout)
        self._pieces: dict[tuple, QuantumCircuit] = {}
        self._gate_lists: dict[tuple, GateList] = {}
        self._inverses: dict[tuple, InverseGates | QuantumCircuit] = {}
        self._profiles: dict[tuple, Profile] = {}

    def _gates(self, tgt: CompileTarget, opt: int) -> GateList:
        """The :class:`~qbrl.compile.gates.GateList` of the transpiled ``B`` (read once: its
        profile and its inverse both use it)."""
        key = (tgt.key, opt)
        if key not in self._gate_lists:
            self._gate_lists[key] = GateList.of(self.piece("B", tgt, opt))
        return self._gate_lists[key]

    def _inverse(self, tgt: CompileTarget, opt: int) -> InverseGates | QuantumCircuit:
        key = (tgt.key, opt)
        if key not in self._inverses:
            self._inverses[key] = inverse_gates(self.piece("B", tgt, opt), tgt, opt, gates=self._gates(tgt, opt))
        return self._inverses[key]

    def piece(self, name: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        key = (name, tgt.key, opt)
        if key not in self._pieces:
            if name == "B":
                self._pieces[key] = transpile_to(self.B, tgt, opt)
            elif name == "B_dg":
                inv = self._inverse(tgt, opt)
                self._pieces[key] = inv if isinstance(inv, QuantumCircuit) else inv.circuit()
            else:  # pragma: no cover - internal
                raise KeyError(name)
        return self._pieces[key]

    def profile(self, name: str, tgt: CompileTarget, opt: int) -> Profile:
        key = (name, tgt.key, opt)
        if key not in self._profiles:
            self._profiles[key] = Profile.of_gates(self._piece_gates(name, tgt, opt))
        return self._profiles[key]

    def _piece_gates(self, name: str, tgt: CompileTarget, opt: int) -> GateList:
        if name == "B":
            return self._gates(tgt, opt)
        inv = self._inverse(tgt, opt)
        return inv.gates() if isinstance(inv, InverseGates) else GateList.of(inv)

    def parameter_table(self, beliefs: np.ndarray) -> np.ndarray:
        """``(n, len(B.parameters))`` Parameter values for ``n`` validated beliefs (vectorised)."""
        vec = belief_vectors(self.ddn, self.layout, beliefs, codes=self._codes)
        return parameter_values(vec)


def _layout_key(layout: Layout) -> tuple:
    """The part of a cache key that names a layout: its variables and whether it has the ancilla."""
    return (layout.variables, layout.ancilla is not None)


def cached_network_part(cache: CompileCache, ddn: DynamicDecisionNetwork, action: int, layout: Layout) -> NetworkPart:
    """The :class:`NetworkPart` of (``action``, ``layout``), built on a miss."""
    return cache.get(ddn, ("part", action) + _layout_key(layout), lambda: NetworkPart(ddn, action, layout))


def cached_layout(cache: CompileCache, ddn: DynamicDecisionNetwork, targets: tuple[str, ...], ancilla: bool | None) -> Layout:
    """The layout of the pruned network for ``targets``; ``ancilla=None``: with the clean ancilla
    only when it lowers the CX count of ``S_0``."""
    def build():
        anc = ancilla
        if anc is None:
            anc = wants_ancilla(network_layout(ddn, targets).num_qubits)
        return network_layout(ddn, targets, ancilla=bool(anc))

    return cache.get(ddn, ("layout", targets, ancilla), build)


class Pieces:
    """Circuits transpiled once per (target, level) and their profiles, for S_e and S_0."""

    def __init__(self, circuit: QuantumCircuit) -> None:
        self.circuit = circuit
        self._t: dict[tuple, QuantumCircuit] = {}
        self._p: dict[tuple, Profile] = {}

    def piece(self, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        key = (tgt.key, opt)
        if key not in self._t:
            self._t[key] = transpile_to(self.circuit, tgt, opt)
        return self._t[key]

    def profile(self, tgt: CompileTarget, opt: int) -> Profile:
        key = (tgt.key, opt)
        if key not in self._p:
            self._p[key] = Profile.of(self.piece(tgt, opt))
        return self._p[key]


class PartView:
    """One named piece of a :class:`NetworkPart` with the ``piece``/``profile`` interface of ``Pieces``."""

    def __init__(self, part: NetworkPart, name: str) -> None:
        self.part, self.name = part, name

    def piece(self, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        return self.part.piece(self.name, tgt, opt)

    def profile(self, tgt: CompileTarget, opt: int) -> Profile:
        return self.part.profile(self.name, tgt, opt)


def cached_zero_reflection(cache: CompileCache, ddn: DynamicDecisionNetwork, layout: Layout, *,
                           phased: bool = False) -> Pieces:
    """``S_0`` of ``layout`` (one per layout); ``phased``: ``S_0(φ_0)`` with its phase the
    Parameter :data:`PHI_0`, transpiled once and bound per phase."""
    if phased:
        return cache.get(ddn, ("S_0(phi)",) + _layout_key(layout),
                         lambda: Pieces(zero_reflection(layout, phase=PHI_0, name="S_0(phi)")))
    return cache.get(ddn, ("S_0",) + _layout_key(layout), lambda: Pieces(zero_reflection(layout)))


def cached_evidence_oracle(cache: CompileCache, ddn: DynamicDecisionNetwork, layout: Layout, observation: int,
                           evidence: dict[str, int], *, phased: bool = False) -> Pieces:
    """``S_e`` of ``observation`` (whose variable values are ``evidence``) on ``layout``;
    ``phased``: ``S_e(φ_e)`` with its phase the Parameter :data:`PHI_E`."""
    if phased:
        return cache.get(ddn, ("S_e(phi)",) + _layout_key(layout) + (observation,),
                         lambda: Pieces(evidence_oracle(layout, evidence, phase=PHI_E, name="S_e(phi)")))
    return cache.get(ddn, ("S_e",) + _layout_key(layout) + (observation,),
                     lambda: Pieces(evidence_oracle(layout, evidence)))


def measure_circuit(layout: Layout, variables: tuple[str, ...]) -> QuantumCircuit:
    """Measurement of ``variables``' qubits, in order, into bits 0.. of the register :data:`MEAS`."""
    qubits = layout.qubits_of(variables)
    qc = QuantumCircuit(QuantumRegister(layout.num_qubits, "q"), ClassicalRegister(len(qubits), MEAS))
    qc.measure(list(qubits), list(range(len(qubits))))
    return qc


def cached_measure_profile(cache: CompileCache, ddn: DynamicDecisionNetwork, layout: Layout,
                           variables: tuple[str, ...]) -> Profile:
    """The :class:`~qbrl.compile.resources.Profile` of :func:`measure_circuit` (one per layout and
    measured variables)."""
    return cache.get(ddn, ("measure",) + _layout_key(layout) + (tuple(variables),),
                     lambda: Profile.of(measure_circuit(layout, variables)))
