"""Compiled query templates: one per (network, action[, observation]), serving every belief.

- :func:`belief_update_template` (b, a, o -> S_{t+1}): ``B``, ``S_e``, ``S_0``, ``G`` and
  :meth:`BeliefUpdateTemplate.amplified` (B·G^k plus measurement of the query and evidence qubits
  into one register ``"meas"``), :meth:`~BeliefUpdateTemplate.decode` of measured integers.
- :func:`observation_template` (b, a -> O_{t+1}) and :func:`reward_template` (b, a -> R_{t+1}):
  ``B`` over the pruned network and :meth:`~QueryTemplate.measured` (B plus measurement of the
  query qubits into ``"meas"``); no evidence, no amplification.

What is shared (see :mod:`qbrl.compile.parts`): ``B`` depends on the action and the pruned
layout only, so one :class:`NetworkPart` (``B`` transpiled once per target and level, ``B†`` derived
from it gate by gate) serves every observation of an action; ``S_0`` and ``S_e`` do not depend on
the action. A belief-update template adds ``S_e`` and the decoding. The transpiled ``G`` is the
composition ``S_e · B† · S_0 · B`` of the transpiled pieces (global phase π, as Qiskit's
``grover_operator``), never a fresh transpilation, and ``amplified(k)`` is ``B`` then ``k``
copies of that ``G`` then the measurement. Resources come from the pieces' exact
:class:`~qbrl.compile.resources.Profile` (counts add, depth by max-plus products), so counting
``B·G^k`` for any ``k`` builds no circuit. For a target with connectivity (a ``BackendV2``), the
pieces are translated to the backend's gate set once and only layout and routing run on the
composition; such circuits are counted as built.

The common part of every template (layout, ``B``, belief binding, measurement, decoding) is
:class:`~qbrl.compile.query.QueryTemplate`; the fixed-point circuits of a belief update are
:class:`~qbrl.compile.phased.FixedPointCircuits`.

Every compiled circuit keeps the belief Parameters: bind them with
:meth:`~QueryTemplate.belief_parameter_values` (values in ``circuit.parameters`` order), or many
beliefs at once with :meth:`~QueryTemplate.parameter_table`.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
from qiskit import QuantumCircuit

from ..exact import evidence_probability
from ..guards import check_circuit_size, check_grover_power
from ..model import DynamicDecisionNetwork
from .cache import DEFAULT_CACHE, CompileCache
from .oracles import amplification_operator
from .parts import NetworkPart, PartView, cached_evidence_oracle, cached_zero_reflection
from .phased import FixedPointCircuits, compose_iterate
from .query import MEAS, ObservationTemplate, QueryTemplate, RewardTemplate, bitarray_ints, check_power
from .resources import Profile, Resources, count
from .targets import CompileTarget, as_target, check_opt, transpile_to

__all__ = [
    "NetworkPart",  # from .parts
    "QueryTemplate",  # from .query, with ObservationTemplate, RewardTemplate, MEAS, bitarray_ints
    "BeliefUpdateTemplate",
    "ObservationTemplate",
    "RewardTemplate",
    "belief_update_template",
    "observation_template",
    "reward_template",
    "MEAS",
    "bitarray_ints",
]


class BeliefUpdateTemplate(FixedPointCircuits, QueryTemplate):
    """Rejection-sampling circuits for b' = τ(b, a, o): query S_{t+1}, evidence O_{t+1} = o."""

    kind = "belief_update"

    def __init__(self, ddn: DynamicDecisionNetwork, action: Any, observation: Any, *,
                 ancilla: bool | None = None, cache: CompileCache | None = None) -> None:
        targets = ddn.next_states + ddn.observations
        super().__init__(ddn, action, ddn.next_states, targets=targets, ancilla=ancilla, cache=cache)
        self.observation = ddn.observation_index(observation)
        self.evidence: dict[str, int] = ddn.observation_values(self.observation)
        self.measured_variables = self.query + ddn.observations
        self._s0 = cached_zero_reflection(self.cache, ddn, self.layout)
        self._se = cached_evidence_oracle(self.cache, ddn, self.layout, self.observation, self.evidence)

    @property
    def S_e(self) -> QuantumCircuit:
        return self._se.circuit

    @property
    def S_0(self) -> QuantumCircuit:
        return self._s0.circuit

    @property
    def G(self) -> QuantumCircuit:
        """The logical ``G = B S_0 B† S_e`` (Qiskit's ``grover_operator``; built on first use)."""
        if "G" not in self._circuits:
            self._circuits["G"] = amplification_operator(self.B, self.S_e, self.S_0)
        return self._circuits["G"]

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

    _NAMES = ("B", "S_e", "S_0", "G")

    def _sources(self) -> dict:
        """The pieces that are transpiled alone: component -> object with ``piece``/``profile``."""
        return {"B": PartView(self.part, "B"), "S_e": self._se, "S_0": self._s0}

    def _unknown(self, component: str) -> ValueError:
        return ValueError(f"unknown component {component!r}; this template has {sorted(self._NAMES)}")

    def _piece(self, component: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        self._remember(tgt)
        src = self._sources().get(component)
        if src is not None:
            return src.piece(tgt, opt)
        if component == "G":
            key = ("G", tgt.key, opt)
            if key not in self._circuits:
                self._circuits[key] = self._compose_g(tgt, opt)
            return self._circuits[key]
        raise self._unknown(component)

    def _compose_g(self, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        """``G`` from transpiled pieces: S_e, then B†, S_0, B; global phase π (grover_operator's)."""
        base = tgt.basis_only() if tgt.routed else tgt
        g = compose_iterate(self.layout.num_qubits, (self._se.piece(base, opt), self.part.piece("B_dg", base, opt),
                                                      self._s0.piece(base, opt), self.part.piece("B", base, opt)), "G")
        if tgt.routed:  # pieces of a device target are basis-only; G alone is routed as a whole
            g = transpile_to(g, tgt, opt)
        return g

    def _piece_profile(self, component: str, tgt: CompileTarget, opt: int) -> Profile:
        if tgt.routed:
            key = ("profile", component, tgt.key, opt)
            if key not in self._profiles:
                self._profiles[key] = Profile.of(self._piece(component, tgt, opt))
            return self._profiles[key]
        src = self._sources().get(component)
        if src is not None:
            return src.profile(tgt, opt)
        if component == "G":
            key = ("profile", "G", tgt.key, opt)
            if key not in self._profiles:
                self._profiles[key] = self._iterate_profile(self._se, self._s0, tgt, opt)
            return self._profiles[key]
        raise self._unknown(component)

    def p_evidence(self, belief: Any) -> float:
        """Exact P(e) = P(o | b, a) (:func:`qbrl.exact.evidence_probability`); sin²θ of the law."""
        return evidence_probability(self.ddn, belief, self.action, self.observation)

    def amplified(self, k: int, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """B·G^k, then measurement of the query and evidence qubits into register ``"meas"``.

        Composed from the transpiled ``B`` and ``G`` (cached per target and level); the result is
        cached per ``(k, target, opt)``. Belief Parameters are left free.
        """
        k = check_power(k)
        tgt, opt = as_target(target), check_opt(opt)
        key = ("amplified", k, tgt.key, opt)
        if key not in self._circuits:
            base = tgt.basis_only() if tgt.routed else tgt
            b, g = self._piece("B", base, opt), self._piece("G", base, opt)
            check_grover_power(k, instructions_per_iteration=len(g.data))  # guard: before composing
            self._circuits[key] = self._measure([b] + [g] * k, tgt, opt, f"BG^{k}")
        return self._circuits[key]

    def grover_pieces(self, *, target: Any = None, opt: int = 1) -> tuple[QuantumCircuit, QuantumCircuit]:
        """The transpiled ``(B, G)`` that :meth:`amplified` composes, for a target without routing
        (for executors that simulate B·G^k for several k in one circuit). Belief Parameters free."""
        tgt, opt = as_target(target), check_opt(opt)
        if tgt.routed:
            raise ValueError("grover_pieces: a routed device target composes G as a whole; use amplified(k)")
        return self._piece("B", tgt, opt), self._piece("G", tgt, opt)

    @property
    def measured_qubits(self) -> tuple[int, ...]:
        """The qubits :meth:`amplified` measures, in the order of the "meas" bits (bit j <- qubit j)."""
        return tuple(self.layout.qubits_of(self.measured_variables))

    def decode(self, values: Any) -> tuple[np.ndarray, np.ndarray]:
        """Measured integers of "meas" ``(n,)`` (or its ``BitArray``) -> ``(accept (n,) bool,
        next states (n, |S'|) int64)``.

        A shot is accepted when its evidence bits equal the observation; next-state values are in
        ``ddn.next_states`` order. Raises ``ValueError`` on codes ``>= card`` (a broken circuit).
        """
        table = self._decode_table()
        if table is not None:  # small registers: one lookup per shot
            ints = np.asarray(bitarray_ints(values))
            acc, vals, bad = table
            if ints.ndim == 1 and ints.size and np.issubdtype(ints.dtype, np.integer) and ints.min() >= 0 \
                    and ints.max() < acc.size and not bad[ints].any():
                return acc[ints], vals[ints]
            if ints.size == 0:
                return acc[:0], vals[:0]
        return self._decode_codes(super().decode(values))  # checks and raises as it always did

    def _decode_codes(self, codes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nq = len(self.query)
        wanted = np.array([self.evidence[o] for o in self.ddn.observations], dtype=np.int64)
        accept = np.all(codes[:, nq:] == wanted, axis=1)
        return accept, np.ascontiguousarray(codes[:, :nq])

    _TABLE_BITS = 16  # registers up to this many measured bits decode through a lookup table

    def _decode_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(accept, next states, invalid)`` of every measured integer, built once (None: too wide)."""
        table = self._profiles.get("decode")
        if table is None:
            bits = len(self.measured_qubits)
            if bits > self._TABLE_BITS:
                return None
            lay = self._profiles.get("packed")
            if lay is None:
                lay = self._profiles["packed"] = self.layout.packed(self.measured_variables)
            codes = lay.codes(np.arange(1 << bits, dtype=np.int64))
            cards = np.array([lay.card(v) for v in self.measured_variables], dtype=np.int64)
            bad = np.any(codes >= cards, axis=1)
            acc, vals = self._decode_codes(codes)
            table = self._profiles["decode"] = (acc, vals, bad)
        return table

    def amplified_resources(self, k: int, *, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of the measured ``B·G^k`` (what one shot runs), composed from the
        pieces' profiles without building the circuit (for a routed target: counted as built)."""
        k = check_power(k)
        tgt, opt = as_target(target), check_opt(opt)
        if tgt.routed:
            return count(self.amplified(k, target=tgt, opt=opt))
        key = ("amplified", k, tgt.key, opt)
        if key not in self._profiles:
            series = self._power_series("G", tgt, opt, lambda: self._piece_profile("G", tgt, opt))
            self._profiles[key] = series.resources(k)
        return self._profiles[key]

    def resources(self, component: str, *, k: int | None = None, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of ``"B"``, ``"S_e"``, ``"S_0"``, ``"G"`` (each transpiled alone) or of
        ``"BG^k"`` with ``k=...`` (also written ``"BG^3"``): the measured circuit that runs."""
        m = re.fullmatch(r"BG\^(\d+|k)", component)
        if m:
            return self.amplified_resources(_power_of(component, m.group(1), k), target=target, opt=opt)
        if k is not None:
            raise ValueError(f"k applies to 'BG^k' only, not to {component!r}")
        return super().resources(component, target=target, opt=opt)

    def __repr__(self) -> str:
        return (f"BeliefUpdateTemplate({self.ddn.name!r}, action={self.ddn.action_labels[self.action]!r}, "
                f"observation={self.ddn.observation_labels[self.observation]!r}, qubits={self.layout.num_qubits})")


def _power_of(component: str, written: str, k: int | None) -> int:
    """The ``k`` of component ``"BG^<written>"`` given ``k=...``: they must agree; one is needed."""
    if written != "k":
        if k is not None and int(written) != k:
            raise ValueError(f"component {component!r} contradicts k={k}")
        k = int(written)
    if k is None:
        raise ValueError("component 'BG^k' needs k=...")
    return k


def _build_belief_update(cache: CompileCache, ddn: DynamicDecisionNetwork, a: int, o: int,
                         ancilla: bool | None) -> BeliefUpdateTemplate:
    check_circuit_size(ddn, ddn.next_states + ddn.observations)  # guard: before compiling
    return BeliefUpdateTemplate(ddn, a, o, ancilla=ancilla, cache=cache)


def belief_update_template(ddn: DynamicDecisionNetwork, action: Any, observation: Any, *,
                           ancilla: bool | None = None, cache: CompileCache | None = None) -> BeliefUpdateTemplate:
    """The (cached) belief-update template for ``(action, observation)``.

    ``ancilla``: ``True``/``False`` forces one clean ancilla for the multi-controlled Z gates;
    ``None`` adds it only when it lowers the CX count of ``S_0``. ``cache``: the
    :class:`~qbrl.compile.cache.CompileCache` to use (default: the module's shared one).
    """
    store = DEFAULT_CACHE if cache is None else cache
    a, o = ddn.action_index(action), ddn.observation_index(observation)
    if ancilla is not None and not isinstance(ancilla, bool):
        raise ValueError(f"ancilla must be True, False or None, got {ancilla!r}")
    return store.get(ddn, ("belief_update", a, o, ancilla), lambda: _build_belief_update(store, ddn, a, o, ancilla))


def observation_template(ddn: DynamicDecisionNetwork, action: Any, *, cache: CompileCache | None = None
                         ) -> ObservationTemplate:
    """The (cached) template sampling P(O_{t+1} | b, a); ``decode`` gives ``(n, |observations|)``."""
    store = DEFAULT_CACHE if cache is None else cache
    a = ddn.action_index(action)
    return store.get(ddn, ("observation", a), lambda: ObservationTemplate(ddn, a, ddn.observations, cache=store))


def reward_template(ddn: DynamicDecisionNetwork, action: Any, *, cache: CompileCache | None = None) -> RewardTemplate:
    """The (cached) template sampling P(R_{t+1} | b, a); ``decode`` gives ``(n, |rewards|)``."""
    store = DEFAULT_CACHE if cache is None else cache
    a = ddn.action_index(action)
    if not ddn.rewards:
        raise ValueError(f"network {ddn.name!r} has no reward variable")
    return store.get(ddn, ("reward", a), lambda: RewardTemplate(ddn, a, ddn.rewards, cache=store))
