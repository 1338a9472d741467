"""What the quantum sampler is asked and what it answers: :class:`BeliefQuery` (frozen, runs no
inference when built), :class:`QueryResult` and :class:`SampleBatch` (the one return type of
:func:`qbrl.quantum.sample_many`) and :class:`CallInfo` (a call's rounds, PUBs and times)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from ..compile import CompileCache, Resources, as_target, belief_update_template
from ..compile.targets import check_opt
from ..exact import dense_evidence_probability, evidence_probability
from ..model import DynamicDecisionNetwork
from ..sampling import check_stop_rule
from ..stats import SamplingStats

__all__ = ["BeliefQuery", "CallInfo", "QueryResult", "SampleBatch", "executed_resources"]

_UNSET = object()



@dataclass(frozen=True, eq=False)
class BeliefQuery:
    """One belief update: samples of S_{t+1} given belief b, action a and observation o.

    Give exactly one of ``accepted`` (samples wanted) and ``budget`` (queries to spend).
    ``p_estimate`` is the caller's estimate of P(o | b, a), used by the cost-optimal schedule.
    Building a query runs no inference: :attr:`p_dense` is computed on first use only.
    """

    ddn: DynamicDecisionNetwork
    belief: Any
    action: Any
    observation: Any
    accepted: int | None = None
    budget: int | None = None
    p_estimate: float | None = None
    _p_exact: Any = field(default=_UNSET, repr=False)
    _key: bytes = field(default=b"", repr=False)

    def __post_init__(self):
        d = self.ddn
        object.__setattr__(self, "belief", d.validate_belief(self.belief))
        object.__setattr__(self, "action", d.action_index(self.action))
        object.__setattr__(self, "observation", d.observation_index(self.observation))
        check_stop_rule(self.accepted, self.budget)
        if self.p_estimate is not None and not 0 <= self.p_estimate <= 1:
            raise ValueError(f"p_estimate must be in [0, 1], got {self.p_estimate}")
        object.__setattr__(self, "_key", self.belief.tobytes())

    @property
    def belief_key(self) -> bytes:
        """The belief's bytes: queries with equal keys share circuits' parameter sets."""
        return self._key

    @property
    def p_dense(self) -> float | None:
        """P(e) by one dot product where the network holds a dense P(o | s, a), else None (cached)."""
        if self._p_exact is _UNSET:
            object.__setattr__(self, "_p_exact", dense_evidence_probability(self.ddn, self.belief, self.action,
                                                                            self.observation))
        return self._p_exact

    @property
    def p_exact(self) -> float | None:
        """Deprecated alias of :attr:`p_dense` (one release)."""
        import warnings

        warnings.warn("BeliefQuery.p_exact is deprecated: use p_dense (cheap, or None) or exact_p_evidence()",
                      DeprecationWarning, stacklevel=2)
        return self.p_dense

    def exact_p_evidence(self) -> float:
        """Exact P(e) by inference, whatever the network's size (may be slow on large ones)."""
        p = self.p_dense
        return evidence_probability(self.ddn, self.belief, self.action, self.observation) if p is None else p

    @property
    def label(self) -> str:
        d = self.ddn
        return f"{d.name}: action {d.action_labels[self.action]!r}, observation {d.observation_labels[self.observation]!r}"


@dataclass(frozen=True)
class CallInfo:
    """Totals of one :func:`sample_many` call: rounds (= sampler jobs), PUBs, wall time, and the
    backend's own simulation seconds (Aer's result metadata; 0 for the ideal backend)."""

    rounds: int
    jobs: int
    pubs: int
    wall_s: float
    simulation_s: float = 0.0


class QueryResult(NamedTuple):
    """Samples ``(n, len(ddn.next_states))`` of one query and what they cost."""

    samples: np.ndarray
    stats: SamplingStats


@dataclass(frozen=True, eq=False)
class SampleBatch(Sequence):
    """What :func:`sample_many` returns: one :class:`QueryResult` per query (it is a sequence of
    them, so ``for samples, stats in batch`` works) and the call's :class:`CallInfo`."""

    results: tuple[QueryResult, ...]
    info: CallInfo

    def __getitem__(self, i):
        return self.results[i]

    def __len__(self) -> int:
        return len(self.results)

    @property
    def stats(self) -> SamplingStats:
        """All queries' stats together."""
        return SamplingStats.total([r.stats for r in self.results])


def executed_resources(query: BeliefQuery, stats: SamplingStats, *, target: Any = None, opt: int = 1,
                       cache: CompileCache | None = None, schedule: Any = None) -> Resources:
    """Gates executed by ``stats``' shots: Σ_k shots(k) · resources(B·G^k) in the given basis.

    Composed from the template's per-piece profiles (no circuit is built to be counted). For the
    ideal backend this is what the same shots cost on circuits (nothing was executed).
    ``schedule``: the schedule that ran them, when its shots at some k ran another circuit (the
    fixed-point schedule's ``circuit_for(k)``: shots at k = l are its fixed-point circuit).
    """
    if not stats.k_histogram:
        return Resources()
    tpl = belief_update_template(query.ddn, query.action, query.observation, cache=cache)
    target, opt = as_target(target), check_opt(opt)  # once, not per k
    circuit_for = getattr(schedule, "circuit_for", None)

    def one(k: int) -> Resources:
        c = circuit_for(k) if circuit_for is not None else None
        if c is None:
            return tpl.amplified_resources(k, target=target, opt=opt)
        return tpl.fixed_point_resources(c.iterations, target=target, opt=opt, phases=c.phases)

    return Resources.weighted_sum((shots, one(k)) for k, shots in stats.k_histogram)
