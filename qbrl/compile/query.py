"""The query template: ``B`` for a query given (belief, action), its measurement and decoding.

:class:`QueryTemplate` holds what every compiled query shares: the pruned layout, the
:class:`~qbrl.compile.parts.NetworkPart` (``B`` with the belief as Parameters, transpiled once
per target and level), the belief binding, the measured circuit ``B`` + measurement of the query
qubits into the one register ``"meas"`` (:data:`MEAS`) and the decoding of measured integers.
:class:`ObservationTemplate` and :class:`RewardTemplate` are such templates;
:class:`~qbrl.compile.template.BeliefUpdateTemplate` adds evidence and amplification.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from qiskit import ClassicalRegister, QuantumCircuit, QuantumRegister

from .. import guards
from ..guards import check_grover_power
from ..model import DynamicDecisionNetwork
from .cache import DEFAULT_CACHE, CompileCache
from .layout import Layout
from .parts import MEAS, cached_layout, cached_measure_profile, cached_network_part
from .resources import PowerSeries, Profile, Resources, count
from .targets import CompileTarget, as_target, check_opt, transpile_to

__all__ = ["MEAS", "QueryTemplate", "ObservationTemplate", "RewardTemplate", "bitarray_ints", "check_power"]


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


def check_power(k: Any) -> int:
    """A Grover power (or a number of iterates) ``k`` as an int: a non-negative integer within
    the cap :data:`qbrl.guards.MAX_GROVER_POWER`."""
    if type(k) is int and 0 <= k <= guards.MAX_GROVER_POWER:  # the common case, checked at once
        return k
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

    def _check_component(self, component: str) -> None:
        if component not in self.components():
            raise ValueError(f"unknown component {component!r}; this template has {sorted(self.components())}")

    def _piece(self, component: str, tgt: CompileTarget, opt: int) -> QuantumCircuit:
        self._remember(tgt)
        self._check_component(component)
        return self.part.piece("B", tgt, opt)

    def _piece_profile(self, component: str, tgt: CompileTarget, opt: int) -> Profile:
        self._check_component(component)
        return self.part.profile("B", tgt, opt)

    def _measure_profile(self) -> Profile:
        """Profile of the measurement of :attr:`measured_variables` (shared by the templates of
        the layout that measure the same variables)."""
        if "measure" not in self._profiles:
            self._profiles["measure"] = cached_measure_profile(self.cache, self.ddn, self.layout,
                                                               self.measured_variables)
        return self._profiles["measure"]

    def _power_series(self, step: str, tgt: CompileTarget, opt: int, step_profile: Callable[[], Profile]
                      ) -> PowerSeries:
        """The :class:`~qbrl.compile.resources.PowerSeries` of ``B · step^k`` + measurement
        (``step_profile()`` gives the step's profile, asked for once per target and level)."""
        key = ("series", step, tgt.key, opt)
        if key not in self._profiles:
            m = self._measure_profile()
            b = self.part.profile("B", tgt, opt).padded(m.wires)
            self._profiles[key] = PowerSeries(b, step_profile().padded(m.wires), m)
        return self._profiles[key]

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
