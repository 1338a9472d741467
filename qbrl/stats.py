"""Cost records of samplers: frozen, self-validating, and mergeable with ``+``.

Cost units (``docs/nomenclature.md``), recorded separately so no ratio is ever computed from a
guess:

- ``queries``: generative draws, or applications of the state preparation B or its inverse (the
  paper's unit). A classical ancestral sample is one query (a k = 0 attempt); a quantum shot
  with k Grover iterations costs 2k + 1 queries.
- ``evaluations``: elementary operations on CPT and belief values of the classical kernels (one
  table lookup per variable drawn or weighted; the multiply-adds of an elimination);
- ``cx``: two-qubit gates executed by the quantum sampler, Σ over shots of the CX count of the
  transpiled B·G^k.

Shots, accepted samples, Grover iterations and effective samples are recorded beside them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields

import numpy as np

__all__ = ["SamplingStats", "tree_factors"]


@dataclass(frozen=True)
class SamplingStats:
    """What one or many sampling calls spent.

    Attributes
    ----------
    queries: applications of B or B† (classical: samples generated).
    accepted: samples that matched the evidence and were returned.
    shots: attempts (classical: equal to ``queries``; quantum: circuit shots).
    grover_iterations: total Grover iterations over all shots (Σ k).
    sampler_jobs: Sampler ``run`` calls (quantum only).
    circuits: circuits (PUBs) executed (quantum only).
    wall_s: wall-clock seconds spent.
    k_histogram: sorted ``(k, shots)`` pairs; see :attr:`k_counts` for a dict.
    simulation_s: seconds the backend itself reported simulating (Aer's result metadata), a
        part of ``wall_s``; 0 where nothing was simulated or the backend does not say.
    backend: which engine produced the samples ("classical", "aer", "ideal", "weighted", ...);
        merged records join distinct names with "+".
    ess: effective samples of the weighted samplers (likelihood weighting, the evidence-aware
        proposal), Σ over the merged records of each update's (Σw)²/Σw²; 0 for the rejection
        samplers, whose effective samples are their accepted ones.
    effective: effective samples, Σ over merged records of each record's own: its ESS for a
        weighted sampler, its accepted samples otherwise (``None`` at construction: the accepted
        samples; the weighted constructors pass the ESS). Merging sums it, so a classical record
        plus a weighted one counts both (see :attr:`effective_samples`).
    evaluations: elementary operations on CPT and belief values (classical kernels; see the
        module docstring); 0 where none were counted.
    cx: two-qubit gates executed (quantum: Σ over shots of the CX of the transpiled B·G^k).
    k_accepted: sorted ``(k, accepted)`` pairs beside ``k_histogram``: the accepted shots at each
        k (quantum rejection sampling fills it on every backend; see :attr:`k_accepted_counts`).
        With ``k_histogram`` it is the whole likelihood of P(e) the shots hold
        (:func:`qbrl.quantum.estimate_p`). Empty where not recorded; merging sums it per k.
    weighted_draws: the draws whose outcome is a weight, not an acceptance (the weighted
        samplers set it to their queries): what a record *is* lives in its fields, never in its
        ``backend`` label, so merging and P(e) estimates read these.
    """

    queries: int = 0
    accepted: int = 0
    shots: int = 0
    grover_iterations: int = 0
    sampler_jobs: int = 0
    circuits: int = 0
    wall_s: float = 0.0
    k_histogram: tuple[tuple[int, int], ...] = field(default=())
    backend: str = ""
    simulation_s: float = 0.0
    ess: float = 0.0
    effective: float | None = None
    evaluations: int = 0
    cx: int = 0
    k_accepted: tuple[tuple[int, int], ...] = field(default=())
    weighted_draws: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name not in _NOT_COUNTED:
                object.__setattr__(self, f.name, _count(f.name, getattr(self, f.name)))
        if self.wall_s < 0:
            raise ValueError(f"SamplingStats.wall_s must be >= 0, got {self.wall_s}")
        self._check_at_most_accepted("ess", self.ess)
        object.__setattr__(self, "ess", float(self.ess))
        eff = float(self.accepted) if self.effective is None else float(self.effective)
        self._check_at_most_accepted("effective", eff)
        object.__setattr__(self, "effective", eff)
        object.__setattr__(self, "k_histogram", _pairs(self.k_histogram))
        object.__setattr__(self, "k_accepted", _pairs(self.k_accepted))
        self._check_k_accepted()
        if self.accepted > self.shots:
            raise ValueError(f"SamplingStats: accepted ({self.accepted}) > shots ({self.shots})")
        if self.weighted_draws > self.queries:
            raise ValueError(f"SamplingStats: weighted_draws ({self.weighted_draws}) > queries ({self.queries})")
        self._check_k_histogram()

    def _check_at_most_accepted(self, name: str, value: float) -> None:
        """``value`` (of field ``name``: effective samples) lies in [0, accepted]."""
        if not (value >= 0 and value <= self.accepted * (1 + 1e-9)):
            raise ValueError(f"SamplingStats.{name} must lie in [0, accepted={self.accepted}], got {value!r}")

    def _check_k_accepted(self) -> None:
        """No k accepts more shots than it ran, and all k together no more than ``accepted``."""
        hist, acc = self.k_histogram, self.k_accepted
        if not acc:
            return
        shots_at = dict(hist)
        bad = [(k, c) for k, c in acc if c < 0 or c > shots_at.get(k, 0)]
        if bad or sum(c for _, c in acc) > self.accepted:
            raise ValueError(f"SamplingStats: k_accepted {acc} exceeds the shots per k {hist} or "
                             f"accepted={self.accepted}")

    def _check_k_histogram(self) -> None:
        """A k histogram fixes the shots (Σ c), queries (Σ (2k + 1) c) and iterations (Σ k c)."""
        hist = self.k_histogram
        if not hist:
            return
        shots = sum(c for _, c in hist)
        queries = sum((2 * k + 1) * c for k, c in hist)
        iters = sum(k * c for k, c in hist)
        if (shots, queries, iters) != (self.shots, self.queries, self.grover_iterations):
            raise ValueError(
                "SamplingStats: k_histogram implies shots/queries/iterations "
                f"{shots}/{queries}/{iters}, record says "
                f"{self.shots}/{self.queries}/{self.grover_iterations}"
            )

    @classmethod
    def classical(cls, *, queries: int, accepted: int, wall_s: float = 0.0, evaluations: int = 0) -> SamplingStats:
        """Stats of classical ancestral sampling: every sample is a k = 0 attempt."""
        return cls(
            queries=queries,
            accepted=accepted,
            shots=queries,
            wall_s=wall_s,
            k_histogram=((0, queries),) if queries else (),
            backend="classical",
            evaluations=evaluations,
        )

    @property
    def k_counts(self) -> dict[int, int]:
        """The k histogram as a dict ``{k: shots}``."""
        return dict(self.k_histogram)

    @property
    def k_accepted_counts(self) -> dict[int, int]:
        """Accepted shots per k as a dict ``{k: accepted}`` (k with none accepted omitted)."""
        return dict(self.k_accepted)

    @classmethod
    def weighted(cls, *, queries: int, nonzero: int, ess: float, wall_s: float = 0.0, evaluations: int = 0,
                 backend: str = "weighted") -> SamplingStats:
        """Stats of a weighted sampler (likelihood weighting, or ``backend="proposal"``): ``queries``
        weighted draws (k = 0 attempts), ``nonzero`` of them with a positive weight
        (``accepted``), effective sample size ``ess``."""
        return cls(
            queries=queries, accepted=nonzero, shots=queries, wall_s=wall_s,
            k_histogram=((0, queries),) if queries else (), backend=backend, ess=ess, effective=ess,
            weighted_draws=queries,
            evaluations=evaluations,
        )

    @classmethod
    def exact(cls, *, evaluations: int, wall_s: float = 0.0) -> SamplingStats:
        """Stats of exact filtering: no query, no sample, ``evaluations`` multiply-adds."""
        return cls(wall_s=wall_s, evaluations=evaluations)

    @property
    def effective_samples(self) -> float:
        """Effective samples: Σ of each merged record's ESS (weighted samplers) or accepted samples."""
        return float(self.effective)

    @property
    def evaluations_per_effective(self) -> float:
        """Evaluations per effective sample (inf if there is none)."""
        e = self.effective_samples
        return self.evaluations / e if e > 0 else float("inf")

    @property
    def cx_per_effective(self) -> float:
        """Executed two-qubit gates per effective sample (inf if there is none)."""
        e = self.effective_samples
        return self.cx / e if e > 0 else float("inf")

    @property
    def queries_per_effective(self) -> float:
        """Queries per effective sample (inf if there is none): the cost unit the samplers share."""
        e = self.effective_samples
        return self.queries / e if e > 0 else float("inf")

    @property
    def queries_per_accepted(self) -> float:
        """Queries spent per accepted sample (inf if nothing was accepted)."""
        return self.queries / self.accepted if self.accepted else float("inf")

    @classmethod
    def total(cls, parts) -> SamplingStats:
        """Σ of many records in one pass (what ``sum(parts)`` gives, without the chain of ``+``)."""
        parts = list(parts)
        if not parts:
            return cls()
        if len(parts) == 1:
            return parts[0]
        summed = {name: sum(getattr(p, name) for p in parts) for name in _SUMMED}
        names = sorted({n for p in parts for n in p.backend.split("+") if n})
        return cls(**summed, k_histogram=_merged(p.k_histogram for p in parts), backend="+".join(names),
                   k_accepted=_merged(p.k_accepted for p in parts))

    def __add__(self, other: SamplingStats) -> SamplingStats:
        if not isinstance(other, SamplingStats):
            return NotImplemented
        return SamplingStats.total([self, other])

    def __radd__(self, other):  # so sum(list_of_stats) works
        if other == 0:
            return self
        return NotImplemented

    def to_dict(self) -> dict:
        """A JSON-ready dict."""
        return {
            "queries": self.queries,
            "accepted": self.accepted,
            "shots": self.shots,
            "grover_iterations": self.grover_iterations,
            "sampler_jobs": self.sampler_jobs,
            "circuits": self.circuits,
            "wall_s": self.wall_s,
            "k_histogram": {str(k): c for k, c in self.k_histogram},
            "backend": self.backend,
            "simulation_s": self.simulation_s,
            "ess": self.ess,
            "effective": self.effective,
            "evaluations": self.evaluations,
            "cx": self.cx,
            "k_accepted": {str(k): c for k, c in self.k_accepted},
            "weighted_draws": self.weighted_draws,
        }


_PAIRS = ("k_histogram", "k_accepted")  # sorted (k, count) pairs, merged per k
_NOT_COUNTED = (*_PAIRS, "backend", "wall_s", "simulation_s", "ess", "effective")  # the rest are counts
_SUMMED = tuple(f.name for f in fields(SamplingStats) if f.name not in (*_PAIRS, "backend"))


def _count(name: str, value) -> int:
    """``value`` of the count field ``name`` as an int (an integral, non-negative number)."""
    if int(value) != value or value < 0:
        raise ValueError(f"SamplingStats.{name} must be a non-negative int, got {value!r}")
    return int(value)


def _pairs(counts) -> tuple[tuple[int, int], ...]:
    """Sorted ``(k, count)`` pairs of a ``{k: count}`` mapping (zero counts dropped); pairs as given."""
    if isinstance(counts, Mapping):
        return tuple(sorted((int(k), int(c)) for k, c in counts.items() if c))
    return counts


def _merged(histograms) -> tuple[tuple[int, int], ...]:
    """Σ per k of many sorted ``(k, count)`` pair tuples."""
    out: dict[int, int] = {}
    for hist in histograms:
        for k, c in hist:
            out[k] = out.get(k, 0) + c
    return tuple(sorted(out.items()))


def tree_factors(p) -> tuple[float, float]:
    """``(c_l, q_l)`` = (Σ 1/p, Σ 1/sqrt(p)) over the positive entries of ``p`` (paper §4): the
    classical and quantum rejection-sampling cost factors of a tree. The one place they are
    computed (:mod:`qbrl.theory` and the planner's records use it)."""
    p = np.asarray(p, dtype=float).reshape(-1)
    p = p[p > 0]
    return float(np.sum(1.0 / p)), float(np.sum(1.0 / np.sqrt(p)))
