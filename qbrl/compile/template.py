"""Compiled query templates: one per (network, action[, observation]), serving every belief.

- :func:`belief_update_template` (b, a, o -> S_{t+1}): ``B``, ``S_e``, ``S_0``, ``G`` and
  :meth:`BeliefUpdateTemplate.amplified` (B·G^k plus measurement of the query and evidence qubits
  into one register ``"meas"``), :meth:`~BeliefUpdateTemplate.decode` of measured integers.
- :func:`observation_template` (b, a -> O_{t+1}) and :func:`reward_template` (b, a -> R_{t+1}):
  ``B`` over the pruned network and :meth:`~QueryTemplate.measured` (B plus measurement of the
  query qubits into ``"meas"``); no evidence, no amplification.

Transpiled pieces are cached per (target, optimisation level); ``amplified(k)`` composes the
transpiled ``B`` and ``k`` copies of the transpiled ``G`` (never re-synthesising ``G^k``) and is
cached per ``(k, target, opt)``. For a target with connectivity (a ``BackendV2``), the pieces are
translated to the backend's gate set once and only layout and routing run on the composition.
Every compiled circuit keeps the belief Parameters: bind them with
:meth:`~QueryTemplate.belief_parameter_values` (values in ``circuit.parameters`` order).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from qiskit import ClassicalRegister, QuantumCircuit, QuantumRegister

from ..exact import evidence_probability
from ..guards import check_circuit_size, check_grover_power
from ..model import DynamicDecisionNetwork
from .layout import Layout
from .oracles import amplification_operator, evidence_oracle, wants_ancilla, zero_reflection
from .resources import Resources, count
from .stateprep import belief_parameter_values, belief_states, network_layout, state_preparation
from .targets import CompileTarget, as_target, check_opt, transpile_to

__all__ = [
    "QueryTemplate",
    "BeliefUpdateTemplate",
    "belief_update_template",
    "observation_template",
    "reward_template",
    "MEAS",
    "bitarray_ints",
]

MEAS = "meas"  # name of the one classical register of every measured circuit


def bitarray_ints(values: Any) -> np.ndarray:
    """Per-shot integers (clbit 0 least significant) of a Qiskit ``BitArray``, flattened; any
    other input is returned as an array unchanged."""
    if hasattr(values, "array") and hasattr(values, "num_bits"):
        arr = np.asarray(values.array).reshape(-1, np.asarray(values.array).shape[-1])
        if arr.shape[1] > 7:
            raise ValueError(f"register of {values.num_bits} bits is too wide to decode as int64")
        out = np.zeros(arr.shape[0], dtype=np.int64)
        for i in range(arr.shape[1]):  # big-endian bytes: the last byte holds bits 0-7
            out |= arr[:, -1 - i].astype(np.int64) << (8 * i)
        return out
    return np.asarray(values)


class QueryTemplate:
    """B for ``query`` given (belief, action), on the pruned network; the belief is Parameters."""

    kind = "query"

    def __init__(self, ddn: DynamicDecisionNetwork, action: Any, query: tuple[str, ...], *,
                 targets: tuple[str, ...] | None = None, ancilla: bool = False) -> None:
        self.ddn = ddn
        self.action = ddn.action_index(action)
        self.query = tuple(query)
        self.layout: Layout = network_layout(ddn, targets or self.query, ancilla=ancilla)
        self.belief_states = belief_states(ddn, self.layout)
        self.B = state_preparation(ddn, self.action, self.layout)
        self.measured_variables: tuple[str, ...] = self.query
        self._pieces: dict[tuple, QuantumCircuit] = {}
        self._circuits: dict[tuple, QuantumCircuit] = {}
        self._backends: dict[tuple, Any] = {}  # keeps backends alive: cache keys use their id()

    # ------------------------------------------------------------------ belief binding
    def belief_parameter_values(self, belief: Any) -> np.ndarray:
        """Values for ``B.parameters`` (in that order) that prepare ``belief``."""
        return belief_parameter_values(self.ddn, self.layout, belief)

    def bind(self, circuit: QuantumCircuit, belief: Any) -> QuantumCircuit:
        """``circuit`` (any of this template's) with ``belief`` bound into its Parameters."""
        return circuit.assign_parameters(self.belief_parameter_values(belief)) if circuit.parameters else circuit

    # ------------------------------------------------------------------ compiled pieces
    def components(self) -> dict[str, QuantumCircuit]:
        """Logical (untranspiled) circuits by component name."""
        return {"B": self.B}

    def transpiled(self, component: str, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """``component`` transpiled for ``target`` at level ``opt`` (cached)."""
        return self._piece(component, as_target(target), check_opt(opt))

    def _piece(self, component: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        key = (component, tgt.key, opt)
        if tgt.routed:
            self._backends[tgt.key] = tgt.backend
        if key not in self._pieces:
            comps = self.components()
            if component not in comps:
                raise ValueError(f"unknown component {component!r}; this template has {sorted(comps)}")
            self._pieces[key] = transpile_to(comps[component], tgt, opt)
        return self._pieces[key]

    def _measure(self, body: QuantumCircuit, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        """``body`` followed by measurement of :attr:`measured_variables` into register "meas"."""
        qubits = self.layout.qubits_of(self.measured_variables)
        qc = QuantumCircuit(QuantumRegister(self.layout.num_qubits, "q"), ClassicalRegister(len(qubits), MEAS),
                            name=body.name)
        qc.compose(body, qubits=range(self.layout.num_qubits), inplace=True)
        qc.measure(list(qubits), list(range(len(qubits))))
        if tgt.routed:
            self._backends[tgt.key] = tgt.backend
            qc = transpile_to(qc, tgt, opt)
        self._check_parameters(qc)
        return qc

    def _check_parameters(self, qc: QuantumCircuit) -> None:
        if list(qc.parameters) != list(self.B.parameters):
            raise RuntimeError(
                f"compiled circuit lost belief parameters ({len(qc.parameters)} of {len(self.B.parameters)})"
            )

    def measured(self, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """B followed by measurement of the query qubits into register ``"meas"`` (cached)."""
        tgt, opt = as_target(target), check_opt(opt)
        key = ("measured", tgt.key, opt)
        if key not in self._circuits:
            piece = self._piece("B", tgt.basis_only() if tgt.routed else tgt, opt)
            self._circuits[key] = self._measure(piece, tgt, opt)
        return self._circuits[key]

    def decode(self, values: Any) -> np.ndarray:
        """Measured integers of register "meas" ``(n,)`` (or the register's ``BitArray``) -> query
        value indices ``(n, len(query))``."""
        lay = self.layout.packed(self.measured_variables)
        codes = lay.codes(bitarray_ints(values))
        lay.check_codes(codes)
        return codes

    def resources(self, component: str, *, k: int | None = None, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of a component (transpiled alone) or of ``"measured"``."""
        if component == "measured":
            return count(self.measured(target=target, opt=opt))
        return count(self.transpiled(component, target=target, opt=opt))

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.ddn.name!r}, action={self.ddn.action_labels[self.action]!r}, "
                f"qubits={self.layout.num_qubits})")


class ObservationTemplate(QueryTemplate):
    """P(O_{t+1} | b, a): B over the observations' ancestors; measure the observation qubits."""

    kind = "observation"


class RewardTemplate(QueryTemplate):
    """P(R_{t+1} | b, a): B over the rewards' ancestors; measure the reward qubits."""

    kind = "reward"

    def reward_sums(self, decoded: np.ndarray) -> np.ndarray:
        """Total reward of each decoded shot ``(n, n_rewards)`` -> ``(n,)`` floats."""
        vals = [np.asarray(self.ddn.variables[r].values, dtype=float) for r in self.query]
        decoded = np.asarray(decoded)
        return sum((v[decoded[:, j]] for j, v in enumerate(vals)), np.zeros(len(decoded)))


class BeliefUpdateTemplate(QueryTemplate):
    """Rejection-sampling circuits for b' = τ(b, a, o): query S_{t+1}, evidence O_{t+1} = o."""

    kind = "belief_update"

    def __init__(self, ddn: DynamicDecisionNetwork, action: Any, observation: Any, *,
                 ancilla: bool | None = None) -> None:
        targets = ddn.next_states + ddn.observations
        if ancilla is None:
            n = network_layout(ddn, targets).num_qubits
            ancilla = wants_ancilla(n)
        super().__init__(ddn, action, ddn.next_states, targets=targets, ancilla=bool(ancilla))
        self.observation = ddn.observation_index(observation)
        self.evidence: dict[str, int] = ddn.observation_values(self.observation)
        self.measured_variables = self.query + ddn.observations
        self.S_e = evidence_oracle(self.layout, self.evidence)
        self.S_0 = zero_reflection(self.layout)
        self.G = amplification_operator(self.B, self.S_e, self.S_0)

    @property
    def evidence_qubits(self) -> tuple[int, ...]:
        """Qubits of the evidence (observation) variables, in ``ddn.observations`` order."""
        return self.layout.qubits_of(self.ddn.observations)

    @property
    def evidence_bits(self) -> tuple[int, ...]:
        """Wanted bit on each of :attr:`evidence_qubits`."""
        return tuple(b for o in self.ddn.observations for b in self.layout.bits(o, self.evidence[o]))

    def components(self) -> dict[str, QuantumCircuit]:
        return {"B": self.B, "S_e": self.S_e, "S_0": self.S_0, "G": self.G}

    def p_evidence(self, belief: Any) -> float:
        """Exact P(e) = P(o | b, a) (:func:`qbrl.exact.evidence_probability`); sin²θ of the law."""
        return evidence_probability(self.ddn, belief, self.action, self.observation)

    def amplified(self, k: int, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """B·G^k, then measurement of the query and evidence qubits into register ``"meas"``.

        Composed from the transpiled ``B`` and ``G`` (cached per target and level); the result is
        cached per ``(k, target, opt)``. Belief Parameters are left free.
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
            raise ValueError(f"Grover power k must be a non-negative integer, got {k!r}")
        k = int(k)
        tgt, opt = as_target(target), check_opt(opt)
        key = ("amplified", k, tgt.key, opt)
        if key not in self._circuits:
            base = tgt.basis_only() if tgt.routed else tgt
            b, g = self._piece("B", base, opt), self._piece("G", base, opt)
            check_grover_power(k, instructions_per_iteration=len(g.data))  # guard: before composing
            body = QuantumCircuit(self.layout.num_qubits, name=f"BG^{k}")
            body.compose(b, inplace=True)
            for _ in range(k):
                body.compose(g, inplace=True)
            self._circuits[key] = self._measure(body, tgt, opt)
        return self._circuits[key]

    def decode(self, values: Any) -> tuple[np.ndarray, np.ndarray]:
        """Measured integers of "meas" ``(n,)`` (or its ``BitArray``) -> ``(accept (n,) bool,
        next states (n, |S'|) int64)``.

        A shot is accepted when its evidence bits equal the observation; next-state values are in
        ``ddn.next_states`` order. Raises ``ValueError`` on codes ``>= card`` (a broken circuit).
        """
        codes = super().decode(values)
        nq = len(self.query)
        wanted = np.array([self.evidence[o] for o in self.ddn.observations], dtype=np.int64)
        accept = np.all(codes[:, nq:] == wanted, axis=1)
        return accept, np.ascontiguousarray(codes[:, :nq])

    def resources(self, component: str, *, k: int | None = None, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of ``"B"``, ``"S_e"``, ``"S_0"``, ``"G"`` (each transpiled alone) or of
        ``"BG^k"`` with ``k=...`` (also written ``"BG^3"``): the measured circuit that runs."""
        m = re.fullmatch(r"BG\^(\d+|k)", component)
        if m:
            if m.group(1) != "k":
                if k is not None and int(m.group(1)) != k:
                    raise ValueError(f"component {component!r} contradicts k={k}")
                k = int(m.group(1))
            if k is None:
                raise ValueError("component 'BG^k' needs k=...")
            return count(self.amplified(k, target=target, opt=opt))
        if k is not None:
            raise ValueError(f"k applies to 'BG^k' only, not to {component!r}")
        return super().resources(component, target=target, opt=opt)

    def __repr__(self) -> str:
        return (f"BeliefUpdateTemplate({self.ddn.name!r}, action={self.ddn.action_labels[self.action]!r}, "
                f"observation={self.ddn.observation_labels[self.observation]!r}, qubits={self.layout.num_qubits})")


def belief_update_template(ddn: DynamicDecisionNetwork, action: Any, observation: Any, *,
                           ancilla: bool | None = None) -> BeliefUpdateTemplate:
    """The (cached) belief-update template for ``(action, observation)``.

    ``ancilla``: ``True``/``False`` forces one clean ancilla for the multi-controlled Z gates;
    ``None`` adds it only when it lowers the CX count of ``S_0``.
    """
    a, o = ddn.action_index(action), ddn.observation_index(observation)
    if ancilla is not None and not isinstance(ancilla, bool):
        raise ValueError(f"ancilla must be True, False or None, got {ancilla!r}")
    check_circuit_size(ddn, ddn.next_states + ddn.observations)  # guard: before compiling
    return ddn.memo(("compile.belief_update", a, o, ancilla),
                    lambda: BeliefUpdateTemplate(ddn, a, o, ancilla=ancilla))


def observation_template(ddn: DynamicDecisionNetwork, action: Any) -> ObservationTemplate:
    """The (cached) template sampling P(O_{t+1} | b, a); ``decode`` gives ``(n, |observations|)``."""
    a = ddn.action_index(action)
    return ddn.memo(("compile.observation", a), lambda: ObservationTemplate(ddn, a, ddn.observations))


def reward_template(ddn: DynamicDecisionNetwork, action: Any) -> RewardTemplate:
    """The (cached) template sampling P(R_{t+1} | b, a); ``decode`` gives ``(n, |rewards|)``."""
    a = ddn.action_index(action)
    if not ddn.rewards:
        raise ValueError(f"network {ddn.name!r} has no reward variable")
    return ddn.memo(("compile.reward", a), lambda: RewardTemplate(ddn, a, ddn.rewards))
