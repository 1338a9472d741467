"""Fixed-point circuits of a belief update: ``B · G(a_1, b_1) · … · G(a_l, b_l)`` and their cost.

:class:`FixedPointCircuits` is the part of
:class:`~qbrl.compile.template.BeliefUpdateTemplate` that serves :mod:`qbrl.quantum.fixed_point`:
the phased reflections ``S_0(φ_0)`` and ``S_e(φ_e)`` are transpiled once per target and level with
their phases as Parameters (:data:`~qbrl.compile.parts.PHI_0`, :data:`~qbrl.compile.parts.PHI_E`)
and bound per phase, so a phase list costs no transpilation; the iterate
``G(a, b) = -B S_0(a) B† S_e(b)`` is composed from the transpiled pieces, as ``G`` is
(:func:`compose_iterate`), and its resources are composed from the pieces' profiles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from qiskit import QuantumCircuit

from ..guards import check_grover_power
from .parts import PHI_0, PHI_E, Pieces, cached_evidence_oracle, cached_zero_reflection
from .query import check_power
from .resources import Profile, Resources, count
from .targets import CompileTarget, as_target, check_opt

__all__ = ["FixedPointCircuits", "compose_iterate"]


def compose_iterate(num_qubits: int, pieces: Sequence[QuantumCircuit], name: str) -> QuantumCircuit:
    """The transpiled ``pieces`` (S_e, B†, S_0, B) in order on ``num_qubits`` qubits, global phase
    π added (Qiskit's ``grover_operator``)."""
    g = QuantumCircuit(num_qubits, name=name)
    for piece in pieces:
        g.compose(piece, qubits=range(num_qubits), inplace=True, copy=False)
    g.global_phase += math.pi
    return g


class FixedPointCircuits:
    """The fixed-point circuits of a belief-update template (a mixin of
    :class:`~qbrl.compile.template.BeliefUpdateTemplate`, whose pieces it composes)."""

    def _phased(self) -> tuple[Pieces, Pieces]:
        """``S_0(φ_0)`` and ``S_e(φ_e)`` with their phases as Parameters: transpiled once per
        target and level, then bound per phase (no transpilation per phase list)."""
        s0 = cached_zero_reflection(self.cache, self.ddn, self.layout, phased=True)
        se = cached_evidence_oracle(self.cache, self.ddn, self.layout, self.observation, self.evidence, phased=True)
        return s0, se

    def _iterate_profile(self, se: Pieces, s0: Pieces, tgt: CompileTarget, opt: int) -> Profile:
        """Profile of ``S_e``, ``B†``, ``S_0``, ``B`` in order (an iterate without its phase)."""
        return (se.profile(tgt, opt).then(self.part.profile("B_dg", tgt, opt)).then(s0.profile(tgt, opt))
                .then(self.part.profile("B", tgt, opt)))

    def _phased_iterate_profile(self, tgt: CompileTarget, opt: int) -> Profile:
        """Profile of ``G(a, b)``: the same for every phase pair (the phases are bound Parameters)."""
        s0, se = self._phased()
        return self._iterate_profile(se, s0, tgt, opt)

    def phased_iterate(self, phase_0: float, phase_e: float, *, target: Any = None, opt: int = 1) -> QuantumCircuit:
        """``G(a, b) = -B S_0(a) B† S_e(b)`` from transpiled pieces (S_e(b), B†, S_0(a), B; global
        phase π, so ``G(π, π)`` is the operator of :attr:`G`); belief Parameters free. For a
        routed target the pieces are basis-only (the measured circuit is routed as a whole)."""
        tgt, opt = as_target(target), check_opt(opt)
        base = tgt.basis_only() if tgt.routed else tgt
        s0, se = self._phased()
        pieces = (se.piece(base, opt).assign_parameters({PHI_E: float(phase_e)}),
                  self.part.piece("B_dg", base, opt),
                  s0.piece(base, opt).assign_parameters({PHI_0: float(phase_0)}),
                  self.part.piece("B", base, opt))
        return compose_iterate(self.layout.num_qubits, pieces, f"G({phase_0:.4g},{phase_e:.4g})")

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
        n_it = check_power(iterations)
        tgt, opt = as_target(target), check_opt(opt)
        if tgt.routed:
            if phases is None or len(phases) != n_it:
                raise ValueError("a routed target counts the built circuit: pass its phases")
            return count(self.fixed_point(phases, target=tgt, opt=opt))
        key = ("fixed_point", n_it, tgt.key, opt)
        if key not in self._profiles:
            series = self._power_series("G(phi)", tgt, opt, lambda: self._phased_iterate_profile(tgt, opt))
            self._profiles[key] = series.resources(n_it)
        return self._profiles[key]
