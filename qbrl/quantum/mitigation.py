"""Readout-error mitigation of a belief update's posterior with M3 (``mthree``; the ``mitigation``
extra: ``pip install 'qbrl[mitigation]'``).

A shot of B·G^k measures the query *and* the evidence qubits (register ``"meas"``); the sampler
keeps the shots whose evidence bits read as the observation. A readout error on an evidence qubit
therefore does two things at once: it throws away good shots, and it makes rejected shots (evidence
≠ o) *look accepted*, so they enter the posterior as contamination. Mitigation must undo both, so
the order is

1. **mitigate the full measured distribution** (all shots, accepted or not, over every measured
   bit: query and evidence) with M3, calibrated on the physical qubits that were measured;
2. **then post-select** on the evidence: the posterior is the mitigated quasi-probability of the
   bitstrings whose evidence bits equal o, normalised; a quasi-distribution can have small
   negative entries, so the conditional is projected onto the probability simplex (the nearest
   distribution in L2, Smolin, Gambetta & Smith 2012, as M3's ``nearest_probability_distribution``).

Post-selecting first and mitigating only the accepted shots' query bits (``order="accepted"``,
kept for comparison) corrects the query readout but not the misread rejections, which are most
of the error when P(e) is small (at k = 0, P(e) = 0.02 and 1 % readout, a third of the accepted
shots are misread rejections).

Calibration (:func:`readout_mitigator`, in :mod:`qbrl.quantum.aer_readout`): ``"shots"``
(default) runs M3's own calibration circuits (``M3Mitigation.cals_from_system``, method
``"independent"``: prepare 0 and 1 on each qubit) on an Aer simulator that carries the backend's
noise model, seeded from ``rng``: what M3 does on hardware. ``"model"`` takes the exact per-qubit
readout matrices of the Aer noise model (``NoiseModel.to_dict()``'s readout errors; for a fake
device those of ``AerSimulator.from_backend``): the limit of infinitely many calibration shots.

Physical qubits: a circuit routed to a device measures physical qubits chosen by the layout
(:func:`measured_physical_qubits` reads them from the circuit's final measurements, clbit j of
``"meas"`` ← the qubit measured into it), and each routed B·G^k may have its own layout, so the
qubits are taken from the circuit of that k. Unrouted circuits (the ``NoiseSpec`` model) measure
the logical qubits, which is what the simulator's all-qubit readout error sees.

Not in the sampler: ``rejection_sample`` and ``sample_many`` return individual accepted samples,
and readout mitigation gives quasi-probabilities of the whole measured distribution, not samples;
drawing "mitigated samples" from the corrected law would hide its variance. Mitigation is a
post-processing of counts: run B·G^k for a fixed k (:func:`run_counts`), then
:func:`mitigated_posterior`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..compile.template import MEAS
from ..rng import RngLike, as_generator, seed_int
from .aer_readout import INSTALL, readout_matrices, readout_mitigator  # noqa: F401 (INSTALL: re-exported)

__all__ = [
    "MitigatedPosterior",
    "measured_physical_qubits",
    "readout_matrices",
    "readout_mitigator",
    "mitigated_posterior",
    "run_counts",
    "project_to_simplex",
]

ORDERS = ("joint", "accepted")


def measured_physical_qubits(circuit) -> tuple[int, ...]:
    """The qubit measured into each bit of register ``"meas"`` (bit 0 first): physical qubits for a
    circuit routed to a device, the circuit's own qubits otherwise. The last measurement of a bit
    counts; every bit must be measured."""
    reg = next((r for r in circuit.cregs if r.name == MEAS), None)
    if reg is None:
        raise ValueError(f"circuit {circuit.name!r} has no {MEAS!r} register")
    pos = {bit: j for j, bit in enumerate(reg)}
    found: dict[int, int] = {}
    for inst in circuit.data:
        if inst.operation.name == "measure" and inst.clbits[0] in pos:
            found[pos[inst.clbits[0]]] = circuit.find_bit(inst.qubits[0]).index
    missing = [j for j in range(len(reg)) if j not in found]
    if missing:
        raise ValueError(f"bits {missing} of {MEAS!r} are never measured in {circuit.name!r}")
    return tuple(found[j] for j in range(len(reg)))


# --- the posterior ---------------------------------------------------------------------------


def project_to_simplex(v: Any) -> np.ndarray:
    """The probability vector nearest to ``v`` in L2 (Euclidean projection onto the simplex)."""
    v = np.asarray(v, dtype=float).reshape(-1)
    u = np.sort(v)[::-1]
    css = np.cumsum(u) - 1.0
    idx = np.arange(1, v.size + 1)
    rho = np.nonzero(u - css / idx > 0)[0][-1]
    return np.maximum(v - css[rho] / (rho + 1.0), 0.0)


@dataclass(frozen=True)
class MitigatedPosterior:
    """The posterior of one (template, k) run, raw and readout-mitigated (arrays of
    ``ddn.state_shape`` over the next-state variables)."""

    posterior: np.ndarray  # mitigated, then post-selected and projected onto the simplex
    raw: np.ndarray  # the accepted shots' empirical law (what the sampler returns)
    shots: int
    accepted: int  # raw accepted shots
    acceptance_mitigated: float  # mitigated quasi-probability of the evidence
    negative_mass: float  # |negative part| of the normalised conditional before projection
    invalid_mass: float  # mitigated mass on codes >= a variable's cardinality (dropped)
    qubits: tuple[int, ...]  # physical qubit of each "meas" bit
    order: str = "joint"
    mitigation_overhead: float | None = None

    @property
    def acceptance_raw(self) -> float:
        return self.accepted / self.shots if self.shots else math.nan


def _as_counts(counts) -> dict[str, int]:
    if hasattr(counts, "get_counts") and hasattr(counts, "num_bits"):  # a BitArray
        counts = counts.get_counts()
    if not isinstance(counts, Mapping) or not counts:
        raise ValueError("counts must be a non-empty {bitstring: count} mapping or a BitArray of 'meas'")
    out: dict[str, int] = {}
    for key, n in counts.items():
        if isinstance(key, (int, np.integer)):
            raise ValueError("counts keys must be bitstrings (clbit 0 rightmost), as BitArray.get_counts() gives")
        out[str(key).replace(" ", "")] = out.get(str(key).replace(" ", ""), 0) + int(n)
    widths = {len(k) for k in out}
    if len(widths) != 1:
        raise ValueError(f"counts keys of different lengths {sorted(widths)}")
    return out


def _law(template, dist: Mapping[str, float], bits: int):
    """``(mass on accepted valid codes as a state_shape array, total mass, invalid mass)``."""
    ddn = template.ddn
    shape = ddn.state_shape
    lay = template.layout.packed(template.measured_variables)
    nq = len(template.query)
    wanted = np.array([template.evidence[o] for o in ddn.observations], dtype=np.int64)
    cards = np.array([lay.card(v) for v in template.measured_variables], dtype=np.int64)
    keys = list(dist)
    if not keys:
        return np.zeros(shape), 0.0, 0.0
    ints = np.array([int(k, 2) for k in keys], dtype=np.int64)
    w = np.array([float(dist[k]) for k in keys])
    codes = lay.codes(ints)
    valid = np.all(codes < cards, axis=1)
    acc = valid & np.all(codes[:, nq:] == wanted, axis=1)
    out = np.zeros(int(np.prod(shape)))
    if acc.any():
        idx = np.ravel_multi_index(tuple(codes[acc, :nq].T), tuple(shape))
        np.add.at(out, idx, w[acc])
    return out.reshape(shape), float(w.sum()), float(w[~valid].sum())


def mitigated_posterior(template, counts, backend: Any = None, *, k: int | None = None, circuit: Any = None,
                        qubits: Sequence[int] | None = None, target: Any = None, mitigator: Any = None,
                        calibration: str = "shots", cal_shots: int = 10_000, order: str = "joint",
                        distance: int | None = None, rng: RngLike = None) -> MitigatedPosterior:
    """Readout-mitigated posterior of a belief update from the counts of its measured register.

    ``template``: the :class:`~qbrl.compile.BeliefUpdateTemplate` that ran; ``counts``: the
    ``{bitstring: count}`` of register ``"meas"`` over *all* shots of one belief (accepted or not;
    ``BitArray.get_counts()``, clbit 0 rightmost) or that ``BitArray``. The measured physical
    qubits come from ``qubits``, else from ``circuit``, else from ``template.amplified(k,
    target=...)`` (``target`` defaults to ``backend.qbrl_target``, the device a
    :func:`~qbrl.quantum.noise.noisy_backend` routes to). ``mitigator``: a calibrated
    ``M3Mitigation`` (:func:`readout_mitigator`; calibrate once, reuse); else one is calibrated on
    ``backend`` (``calibration``, ``cal_shots``, ``rng``). ``order``: "joint" (mitigate all measured
    bits, then post-select; the correct order) or "accepted" (post-select, then mitigate the
    query bits; for comparison). ``distance``: M3's Hamming distance (None: all bits).
    """
    if order not in ORDERS:
        raise ValueError(f"order must be one of {ORDERS}, got {order!r}")
    cnt = _as_counts(counts)
    nbits = len(next(iter(cnt)))
    n_meas = len(template.measured_qubits)
    if nbits != n_meas:
        raise ValueError(f"counts have {nbits} bits, the template measures {n_meas}")
    qubits = _measured_qubits(template, nbits, backend, k=k, circuit=circuit, qubits=qubits, target=target)
    if mitigator is None:
        if backend is None:
            raise ValueError("give backend= (to calibrate on) or a calibrated mitigator=")
        mitigator = readout_mitigator(backend, qubits, calibration=calibration, shots=cal_shots, rng=rng)
    shots = sum(cnt.values())
    raw_acc, _, _ = _law(template, cnt, nbits)
    accepted = int(round(raw_acc.sum()))
    raw = raw_acc / raw_acc.sum() if accepted else np.full(raw_acc.shape, np.nan)
    if order == "joint":
        quasi, mass, total, invalid = _mitigate_joint(template, cnt, mitigator, qubits, nbits, shots, distance)
        acc_m = float(mass.sum()) / (total if total else 1.0)
    else:  # post-select the raw shots on the evidence, then mitigate the query bits only
        quasi, mass, total, invalid = _mitigate_accepted(template, cnt, mitigator, qubits, nbits, distance)
        acc_m = accepted / shots
    post, neg = _conditional(mass)
    gamma = getattr(quasi, "mitigation_overhead", None)
    return MitigatedPosterior(posterior=post, raw=raw, shots=int(shots), accepted=accepted,
                              acceptance_mitigated=acc_m, negative_mass=neg, invalid_mass=invalid / max(total, 1e-300),
                              qubits=qubits, order=order,
                              mitigation_overhead=None if gamma is None else float(gamma))


def _measured_qubits(template, nbits: int, backend, *, k, circuit, qubits, target) -> tuple[int, ...]:
    """The physical qubit of each measured bit: ``qubits``, else those ``circuit`` measures, else
    those of ``template.amplified(k, target=...)`` (``target`` defaults to ``backend.qbrl_target``)."""
    if qubits is None:
        if circuit is None:
            if k is None:
                raise ValueError("give k (or circuit= or qubits=): the measured physical qubits depend on the "
                                 "routed circuit of that k")
            if target is None:
                target = getattr(backend, "qbrl_target", None)
            circuit = template.amplified(int(k), target=target)
        qubits = measured_physical_qubits(circuit)
    qubits = tuple(int(q) for q in qubits)
    if len(qubits) != nbits:
        raise ValueError(f"{len(qubits)} qubits for {nbits} measured bits")
    return qubits


def _mitigate_joint(template, cnt: dict[str, int], mitigator, qubits, nbits: int, shots: int, distance):
    """``order="joint"``: mitigate every measured bit of all shots, then post-select:
    ``(quasi-distribution, accepted mass, total mass, invalid mass)`` (:func:`_law`)."""
    quasi = mitigator.apply_correction(cnt, list(qubits), distance=nbits if distance is None else distance,
                                       return_mitigation_overhead=True)
    mass, total, invalid = _law(template, {kk: v * shots for kk, v in quasi.items()}, nbits)
    return quasi, mass, total, invalid


def _mitigate_accepted(template, cnt: dict[str, int], mitigator, qubits, nbits: int, distance):
    """``order="accepted"``: post-select the raw shots on the evidence, then mitigate their query
    bits only; returns what :func:`_mitigate_joint` does."""
    nq_bits = nbits - len(template.evidence_qubits)
    ev = nbits - nq_bits
    evid = "".join(str(b) for b in reversed(_evidence_bits(template)))  # the high clbits: leftmost
    sub: dict[str, int] = {}
    for kk, v in cnt.items():
        if kk[:ev] == evid:
            sub[kk[ev:]] = sub.get(kk[ev:], 0) + v
    if not sub:
        raise ValueError("no accepted shots to mitigate")
    quasi = mitigator.apply_correction(sub, list(qubits[:nq_bits]),
                                       distance=nq_bits if distance is None else distance,
                                       return_mitigation_overhead=True)
    mass, total, invalid = _law(template, {evid + kk: v for kk, v in quasi.items()}, nbits)
    return quasi, mass, total, invalid


def _conditional(mass: np.ndarray) -> tuple[np.ndarray, float]:
    """``(posterior, negative mass)``: the accepted mass normalised, its negative part's size,
    and its projection onto the simplex; NaNs when there is no positive mass."""
    s = float(mass.sum())
    if not s > 0:
        return np.full(mass.shape, np.nan), math.nan
    cond = mass.reshape(-1) / s
    neg = float(np.clip(-cond, 0.0, None).sum())
    return project_to_simplex(cond).reshape(mass.shape), neg


def _evidence_bits(template) -> list[int]:
    """The wanted values of the evidence bits of "meas", in clbit order."""
    lay = template.layout.packed(template.measured_variables)
    nq = len(template.query)
    bits: list[int] = []
    for v in template.measured_variables[nq:]:
        val = template.evidence[v]
        bits += [(val >> i) & 1 for i in range(len(lay.qubits(v)))]
    return bits


def run_counts(template, k: int, belief: Any, *, shots: int, backend: Any, target: Any = None,
               rng: RngLike = None) -> tuple[dict[str, int], Any]:
    """Run ``shots`` shots of the measured B·G^k at ``belief`` on a ``SamplerV2`` ``backend``
    (seeded from ``rng`` when it is Aer's) and return ``(counts of "meas", the circuit run)``; the
    circuit names the measured physical qubits (:func:`measured_physical_qubits`)."""
    from qiskit_aer.primitives import SamplerV2 as AerSamplerV2

    if target is None:
        target = getattr(backend, "qbrl_target", None)
    circ = template.amplified(int(k), target=target)
    b = template.ddn.validate_belief(belief)
    table = template.parameter_table(np.asarray(b, dtype=float).reshape(1, -1)) if circ.num_parameters else None
    if isinstance(backend, AerSamplerV2):
        backend.options.run_options["seed_simulator"] = seed_int(as_generator(rng))
    res = backend.run([(circ, table, int(shots)) if table is not None else (circ, None, int(shots))]).result()[0]
    arr = getattr(res.data, MEAS)
    if table is not None:
        arr = arr[0]
    return dict(arr.get_counts()), circ
