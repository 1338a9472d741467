"""Compiled pieces shared between templates (see :mod:`qbrl.compile.cache`).

- :class:`NetworkPart`: ``B`` for (network, action, layout), built once, transpiled once per
  (target, level), its inverse ``B†`` derived gate by gate, exact cost profiles of both; shared by
  every observation of the action;
- ``Pieces``: one circuit (``S_0`` per layout, ``S_e`` per observation) transpiled and profiled
  once per (target, level);
- the cached layout (with the clean-ancilla choice) and the cache lookups.
"""

from __future__ import annotations

import numpy as np
from qiskit import QuantumCircuit

from ..model import DynamicDecisionNetwork
from .cache import CompileCache
from .layout import Layout
from .oracles import wants_ancilla
from .resources import Profile
from .stateprep import (
    belief_codes,
    belief_states,
    belief_vectors,
    network_layout,
    parameter_values,
    state_preparation,
)
from .targets import CompileTarget, inverse_in_basis, transpile_to

__all__ = ["NetworkPart", "PartView", "Pieces", "cached_layout", "cached_network_part"]


class NetworkPart:
    """``B`` for (network, action, layout): built once, transpiled once per (target, level).

    Shared by every template of the action over the same layout (every observation of a belief
    update). ``piece("B")`` is the transpiled ``B``; ``piece("B_dg")`` its inverse, derived gate
    by gate (:func:`~qbrl.compile.targets.inverse_in_basis`); ``profile(name)`` their exact
    cost profiles.
    """

    def __init__(self, ddn: DynamicDecisionNetwork, action: int, layout: Layout) -> None:
        self.ddn, self.action, self.layout = ddn, int(action), layout
        self.B = state_preparation(ddn, self.action, layout)
        self.belief_states = belief_states(ddn, layout)
        self._codes = belief_codes(ddn, layout)
        self._pieces: dict[tuple, QuantumCircuit] = {}
        self._profiles: dict[tuple, Profile] = {}

    def piece(self, name: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        key = (name, tgt.key, opt)
        if key not in self._pieces:
            if name == "B":
                self._pieces[key] = transpile_to(self.B, tgt, opt)
            elif name == "B_dg":
                self._pieces[key] = inverse_in_basis(self.piece("B", tgt, opt), tgt, opt)
            else:  # pragma: no cover - internal
                raise KeyError(name)
        return self._pieces[key]

    def profile(self, name: str, tgt: CompileTarget, opt: int) -> Profile:
        key = (name, tgt.key, opt)
        if key not in self._profiles:
            self._profiles[key] = Profile.of(self.piece(name, tgt, opt))
        return self._profiles[key]

    def parameter_table(self, beliefs: np.ndarray) -> np.ndarray:
        """``(n, len(B.parameters))`` Parameter values for ``n`` validated beliefs (vectorised)."""
        vec = belief_vectors(self.ddn, self.layout, beliefs, codes=self._codes)
        return parameter_values(vec)


def cached_network_part(cache: CompileCache, ddn: DynamicDecisionNetwork, action: int, layout: Layout) -> NetworkPart:
    key = ("part", action, layout.variables, layout.ancilla is not None)
    return cache.get(ddn, key, lambda: NetworkPart(ddn, action, layout))


def cached_layout(cache: CompileCache, ddn: DynamicDecisionNetwork, targets: tuple[str, ...], ancilla: bool | None) -> Layout:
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
