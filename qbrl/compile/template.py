"""Compiled query templates: one per (network, action[, observation]), serving every belief.

- :func:`belief_update_template` (b, a, o -> S_{t+1}): ``B``, ``S_e``, ``S_0``, ``G`` and
  :meth:`BeliefUpdateTemplate.amplified` (B·G^k plus measurement of the query and evidence qubits
  into one register ``"meas"``), :meth:`~BeliefUpdateTemplate.decode` of measured integers.
- :func:`observation_template` (b, a -> O_{t+1}) and :func:`reward_template` (b, a -> R_{t+1}):
  ``B`` over the pruned network and :meth:`~QueryTemplate.measured` (B plus measurement of the
  query qubits into ``"meas"``); no evidence, no amplification.

What is shared (see :mod:`qbrl.compile.cache`): ``B`` depends on the action and the pruned layout
only, so one :class:`NetworkPart` (``B`` transpiled once per target and level, ``B†`` derived
from it gate by gate) serves every observation of an action; ``S_0`` and ``S_e`` do not depend on
the action. A belief-update template adds ``S_e`` and the decoding. The transpiled ``G`` is the
composition ``S_e · B† · S_0 · B`` of the transpiled pieces (global phase π, as Qiskit's
``grover_operator``), never a fresh transpilation, and ``amplified(k)`` is ``B`` then ``k``
copies of that ``G`` then the measurement. Resources come from the pieces' exact
:class:`~qbrl.compile.resources.Profile` (counts add, depth by max-plus products), so counting
``B·G^k`` for any ``k`` builds no circuit. For a target with connectivity (a ``BackendV2``), the
pieces are translated to the backend's gate set once and only layout and routing run on the
composition; such circuits are counted as built.

Every compiled circuit keeps the belief Parameters: bind them with
:meth:`~QueryTemplate.belief_parameter_values` (values in ``circuit.parameters`` order), or many
beliefs at once with :meth:`~QueryTemplate.parameter_table`.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from qiskit import ClassicalRegister, QuantumCircuit, QuantumRegister
from qiskit.circuit import Parameter

from ..exact import evidence_probability
from ..guards import check_circuit_size, check_grover_power
from ..model import DynamicDecisionNetwork
from .cache import DEFAULT_CACHE, CompileCache
from .layout import Layout
from .oracles import amplification_operator, evidence_oracle, zero_reflection
from .parts import NetworkPart, PartView, Pieces, cached_layout, cached_network_part
from .resources import Profile, Resources, count, powers_depths
from .targets import CompileTarget, as_target, check_opt, transpile_to

__all__ = [
    "NetworkPart",  # from .parts
    "QueryTemplate",
    "BeliefUpdateTemplate",
    "ObservationTemplate",
    "RewardTemplate",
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


def _check_k(k: Any) -> int:
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise ValueError(f"Grover power k must be a non-negative integer, got {k!r}")
    check_grover_power(k)  # the cap (qbrl.guards.MAX_GROVER_POWER)
    return int(k)


class QueryTemplate:
    """B for ``query`` given (belief, action), on the pruned network; the belief is Parameters."""

    kind = "query"

    def __init__(self, ddn: DynamicDecisionNetwork, action: Any, query: tuple[str, ...], *,
                 targets: tuple[str, ...] | None = None, ancilla: bool | None = False,
                 cache: CompileCache | None = None) -> None:
        self.ddn = ddn
        self.action = ddn.action_index(action)
        self.query = tuple(query)
        self.cache = DEFAULT_CACHE if cache is None else cache
        self.layout: Layout = cached_layout(self.cache, ddn, tuple(targets or self.query), ancilla)
        self.part = cached_network_part(self.cache, ddn, self.action, self.layout)
        self.belief_states = self.part.belief_states
        self.B = self.part.B
        self.measured_variables: tuple[str, ...] = self.query
        self._circuits: dict[tuple, QuantumCircuit] = {}
        self._profiles: dict[tuple, Any] = {}
        self._backends: dict[tuple, Any] = {}  # keeps backends alive: cache keys use their id()

    # ------------------------------------------------------------------ belief binding
    def belief_parameter_values(self, belief: Any) -> np.ndarray:
        """Values for ``B.parameters`` (in that order) that prepare ``belief``."""
        return self.part.parameter_table(self.ddn.validate_belief(belief)[None])[0]

    def parameter_table(self, beliefs: np.ndarray) -> np.ndarray:
        """``(n, len(B.parameters))`` values for ``n`` beliefs ``(n, *state_shape)`` or ``(n, S)``,
        already valid (vectorised: one call binds every belief of a PUB)."""
        return self.part.parameter_table(beliefs)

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

    def _remember(self, tgt: CompileTarget) -> None:
        if tgt.routed:
            self._backends[tgt.key] = tgt.backend

    def _piece(self, component: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        self._remember(tgt)
        if component not in self.components():
            raise ValueError(f"unknown component {component!r}; this template has {sorted(self.components())}")
        return self.part.piece("B", tgt, opt)

    def _piece_profile(self, component: str, tgt: CompileTarget, opt: int) -> Profile:
        if component not in self.components():
            raise ValueError(f"unknown component {component!r}; this template has {sorted(self.components())}")
        return self.part.profile("B", tgt, opt)

    def _measure_circuit(self) -> QuantumCircuit:
        qubits = self.layout.qubits_of(self.measured_variables)
        qc = QuantumCircuit(QuantumRegister(self.layout.num_qubits, "q"), ClassicalRegister(len(qubits), MEAS))
        qc.measure(list(qubits), list(range(len(qubits))))
        return qc

    def _measure_profile(self) -> Profile:
        if "measure" not in self._profiles:
            self._profiles["measure"] = Profile.of(self._measure_circuit())
        return self._profiles["measure"]

    def _measure(self, bodies: list[QuantumCircuit], tgt: CompileTarget, opt: int, name: str) -> QuantumCircuit:
        """``bodies`` in order, then measurement of :attr:`measured_variables` into "meas"."""
        qubits = self.layout.qubits_of(self.measured_variables)
        n = self.layout.num_qubits
        qc = QuantumCircuit(QuantumRegister(n, "q"), ClassicalRegister(len(qubits), MEAS), name=name)
        for body in bodies:
            qc.compose(body, qubits=range(n), inplace=True, copy=False)
        qc.measure(list(qubits), list(range(len(qubits))))
        if tgt.routed:
            self._remember(tgt)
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
            base = tgt.basis_only() if tgt.routed else tgt
            self._circuits[key] = self._measure([self.part.piece("B", base, opt)], tgt, opt, "B")
        return self._circuits[key]

    def decode(self, values: Any) -> np.ndarray:
        """Measured integers of register "meas" ``(n,)`` (or the register's ``BitArray``) -> query
        value indices ``(n, len(query))``."""
        lay = self._profiles.get("packed")
        if lay is None:
            lay = self._profiles["packed"] = self.layout.packed(self.measured_variables)
        codes = lay.codes(bitarray_ints(values))
        lay.check_codes(codes)
        return codes

    def resources(self, component: str, *, k: int | None = None, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of a component (transpiled alone) or of ``"measured"``."""
        tgt, opt = as_target(target), check_opt(opt)
        if component == "measured":
            if tgt.routed:
                return count(self.measured(target=tgt, opt=opt))
            body = self.part.profile("B", tgt, opt)
            m = self._measure_profile()
            return body.padded(m.wires).then(m).resources()
        return self._piece_profile(component, tgt, opt).resources()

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
                 ancilla: bool | None = None, cache: CompileCache | None = None) -> None:
        targets = ddn.next_states + ddn.observations
        super().__init__(ddn, action, ddn.next_states, targets=targets, ancilla=ancilla, cache=cache)
        self.observation = ddn.observation_index(observation)
        self.evidence: dict[str, int] = ddn.observation_values(self.observation)
        self.measured_variables = self.query + ddn.observations
        lay = self.layout
        self._s0 = self.cache.get(ddn, ("S_0", lay.variables, lay.ancilla is not None),
                                  lambda: Pieces(zero_reflection(lay)))
        self._se = self.cache.get(ddn, ("S_e", lay.variables, lay.ancilla is not None, self.observation),
                                  lambda: Pieces(evidence_oracle(lay, self.evidence)))
        self._depths: dict[tuple, list[tuple[int, int]]] = {}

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
        n = self.layout.num_qubits
        g = QuantumCircuit(n, name="G")
        base = tgt.basis_only() if tgt.routed else tgt
        for piece in (self._se.piece(base, opt), self.part.piece("B_dg", base, opt),
                      self._s0.piece(base, opt), self.part.piece("B", base, opt)):
            g.compose(piece, qubits=range(n), inplace=True, copy=False)
        g.global_phase += math.pi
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
                self._profiles[key] = (self._se.profile(tgt, opt).then(self.part.profile("B_dg", tgt, opt))
                                       .then(self._s0.profile(tgt, opt)).then(self.part.profile("B", tgt, opt)))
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
        k = _check_k(k)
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

    # ------------------------------------------------------------------ fixed-point circuits
    _PHI_0, _PHI_E = Parameter("phi_0"), Parameter("phi_e")

    def _phased(self) -> tuple[Pieces, Pieces]:
        """``S_0(φ_0)`` and ``S_e(φ_e)`` with their phases as Parameters: transpiled once per
        target and level, then bound per phase (no transpilation per phase list)."""
        lay, anc = self.layout, self.layout.ancilla is not None
        s0 = self.cache.get(self.ddn, ("S_0(phi)", lay.variables, anc),
                            lambda: Pieces(zero_reflection(lay, phase=self._PHI_0, name="S_0(phi)")))
        se = self.cache.get(self.ddn, ("S_e(phi)", lay.variables, anc, self.observation),
                            lambda: Pieces(evidence_oracle(lay, self.evidence, phase=self._PHI_E, name="S_e(phi)")))
        return s0, se

    def phased_iterate(self, phase_0: float, phase_e: float, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """``G(a, b) = -B S_0(a) B† S_e(b)`` from transpiled pieces (S_e(b), B†, S_0(a), B; global
        phase π, so ``G(π, π)`` is the operator of :attr:`G`); belief Parameters free. For a
        routed target the pieces are basis-only (the measured circuit is routed as a whole)."""
        tgt, opt = as_target(target), check_opt(opt)
        base = tgt.basis_only() if tgt.routed else tgt
        s0, se = self._phased()
        n = self.layout.num_qubits
        g = QuantumCircuit(n, name=f"G({phase_0:.4g},{phase_e:.4g})")
        for piece in (se.piece(base, opt).assign_parameters({self._PHI_E: float(phase_e)}),
                      self.part.piece("B_dg", base, opt),
                      s0.piece(base, opt).assign_parameters({self._PHI_0: float(phase_0)}),
                      self.part.piece("B", base, opt)):
            g.compose(piece, qubits=range(n), inplace=True, copy=False)
        g.global_phase += math.pi
        return g

    @staticmethod
    def _check_phases(phases: Any) -> tuple[tuple[float, float], ...]:
        out = tuple((float(a), float(b)) for a, b in phases)
        if not all(math.isfinite(a) and math.isfinite(b) for a, b in out):
            raise ValueError("fixed-point phases must be finite")
        return out

    def fixed_point(self, phases: Any, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """``B · G(a_1, b_1) · … · G(a_l, b_l)`` (G(a_1, b_1) applied first), then measurement of
        the query and evidence qubits into ``"meas"``: the fixed-point circuit of
        :mod:`qbrl.quantum.fixed_point` (``FixedPointCircuit.phases`` gives the ``(a_j, b_j)``:
        the phases of S_0 and S_e). ``l`` iterates apply B and B† 2l + 1 times. Cached per
        ``(phases, target, opt)``; all phases π give the operator of :meth:`amplified` (l)."""
        phases = self._check_phases(phases)
        tgt, opt = as_target(target), check_opt(opt)
        key = ("fixed_point", phases, tgt.key, opt)
        if key not in self._circuits:
            base = tgt.basis_only() if tgt.routed else tgt
            b = self._piece("B", base, opt)
            if phases:
                check_grover_power(len(phases), instructions_per_iteration=len(self._piece("G", base, opt).data))
            gs = [self.phased_iterate(a, e, target=base, opt=opt) for a, e in phases]
            self._circuits[key] = self._measure([b] + gs, tgt, opt, f"FP^{len(phases)}")
        return self._circuits[key]

    def fixed_point_resources(self, iterations: int, *, target: Any = None, opt: int = 1,
                              phases: Any = None) -> Resources:
        """:class:`Resources` of the measured fixed-point circuit with ``iterations`` iterates,
        composed from the pieces' profiles (the phased pieces are Parameter-bound, so every phase
        list of that length costs the same); for a routed target the circuit of ``phases`` is
        counted as built."""
        n_it = _check_k(iterations)
        tgt, opt = as_target(target), check_opt(opt)
        if tgt.routed:
            if phases is None or len(phases) != n_it:
                raise ValueError("a routed target counts the built circuit: pass its phases")
            return count(self.fixed_point(phases, target=tgt, opt=opt))
        key = ("fixed_point", n_it, tgt.key, opt)
        if key in self._profiles:
            return self._profiles[key]
        s0, se = self._phased()
        m = self._measure_profile()
        b = self.part.profile("B", tgt, opt).padded(m.wires)
        g = (se.profile(tgt, opt).then(self.part.profile("B_dg", tgt, opt)).then(s0.profile(tgt, opt))
             .then(self.part.profile("B", tgt, opt))).padded(m.wires)
        depth, depth2 = powers_depths(b, g, m, n_it)[n_it]
        ops = dict(b.ops)
        for name, v in g.ops.items():
            ops[name] = ops.get(name, 0) + n_it * v
        for name, v in m.ops.items():
            ops[name] = ops.get(name, 0) + v
        touched = b.touched | m.touched | (g.touched if n_it else frozenset())
        r = Resources(ops, sum(ops.values()), b.cx + n_it * g.cx + m.cx, depth, depth2, len(touched))
        self._profiles[key] = r
        return r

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
        codes = super().decode(values)
        nq = len(self.query)
        wanted = np.array([self.evidence[o] for o in self.ddn.observations], dtype=np.int64)
        accept = np.all(codes[:, nq:] == wanted, axis=1)
        return accept, np.ascontiguousarray(codes[:, :nq])

    def amplified_resources(self, k: int, *, target: Any = None, opt: int = 1) -> Resources:
        """:class:`Resources` of the measured ``B·G^k`` (what one shot runs), composed from the
        pieces' profiles without building the circuit (for a routed target: counted as built)."""
        k = _check_k(k)
        tgt, opt = as_target(target), check_opt(opt)
        if tgt.routed:
            return count(self.amplified(k, target=tgt, opt=opt))
        key = ("amplified", k, tgt.key, opt)
        if key in self._profiles:
            return self._profiles[key]
        m = self._measure_profile()
        b = self.part.profile("B", tgt, opt).padded(m.wires)
        g = self._piece_profile("G", tgt, opt).padded(m.wires)
        dkey = (tgt.key, opt)
        depths = self._depths.setdefault(dkey, [])
        if len(depths) <= k:
            top = max(k, 2 * len(depths))
            depths[:] = powers_depths(b, g, m, top)
        ops = dict(b.ops)
        for name, v in g.ops.items():
            ops[name] = ops.get(name, 0) + k * v
        for name, v in m.ops.items():
            ops[name] = ops.get(name, 0) + v
        touched = b.touched | m.touched | (g.touched if k else frozenset())
        depth, depth2 = depths[k]
        r = Resources(ops, sum(ops.values()), b.cx + k * g.cx + m.cx, depth, depth2, len(touched))
        self._profiles[key] = r
        return r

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
            return self.amplified_resources(k, target=target, opt=opt)
        if k is not None:
            raise ValueError(f"k applies to 'BG^k' only, not to {component!r}")
        return super().resources(component, target=target, opt=opt)

    def __repr__(self) -> str:
        return (f"BeliefUpdateTemplate({self.ddn.name!r}, action={self.ddn.action_labels[self.action]!r}, "
                f"observation={self.ddn.observation_labels[self.observation]!r}, qubits={self.layout.num_qubits})")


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
    return (DEFAULT_CACHE if cache is None else cache).belief_update(ddn, action, observation, ancilla=ancilla)


def observation_template(ddn: DynamicDecisionNetwork, action: Any, *, cache: CompileCache | None = None
                         ) -> ObservationTemplate:
    """The (cached) template sampling P(O_{t+1} | b, a); ``decode`` gives ``(n, |observations|)``."""
    return (DEFAULT_CACHE if cache is None else cache).observation(ddn, action)


def reward_template(ddn: DynamicDecisionNetwork, action: Any, *, cache: CompileCache | None = None) -> RewardTemplate:
    """The (cached) template sampling P(R_{t+1} | b, a); ``decode`` gives ``(n, |rewards|)``."""
    return (DEFAULT_CACHE if cache is None else cache).reward(ddn, action)
