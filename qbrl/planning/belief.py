"""Belief-update estimators of the planner: b' = τ(b, a, o) for a batch of queries.

One protocol (:class:`BeliefEstimator`) and its implementations: :class:`ExactBelief`,
:class:`ClassicalRejection` (vectorised over the batch on dense networks),
:class:`WeightedParticles` (likelihood weighting, stronger than rejection where observations
are noisy; vectorised likewise), :class:`ProposalParticles` (the evidence-aware particle update)
and :class:`QuantumRejection` (an executor and a schedule of
:mod:`qbrl.quantum`); a batch's result is a :class:`BeliefBatch`. The classical sampling kernels
live in :mod:`qbrl.planning.kernels`. :func:`qbrl.planning.make_belief_estimator` turns a name into one.
Re-exported by :mod:`qbrl.planning.estimators`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..evaluations import draw_evaluations, exact_update_evaluations, proposal_evaluations
from ..exact import belief_update, impossible_evidence
from ..model import DynamicDecisionNetwork
from ..sampling import proposal_sample, weighted_sample
from ..stats import SamplingStats
from .kernels import proposal_dense, rejection_dense, rejection_generic, weighted_dense, weighted_generic
from .tables import DenseTables, RowSampler

__all__ = ["BeliefBatch", "BeliefEstimator", "ExactBelief", "ClassicalRejection", "WeightedParticles",
           "ProposalParticles",
           "QuantumRejection"]

@dataclass(frozen=True, eq=False)
class BeliefBatch:
    """Result of one batched set of belief updates (``q`` queries).

    ``posteriors (q, S)`` (empirical beliefs for sampled updates, self-normalised weighted ones
    for likelihood weighting; a row with nothing accepted carries the parent belief over, see
    ``accepted``), ``queries (q,)`` and ``accepted (q,)`` per update (weighting: draws with a
    positive weight), ``ess (q,)`` the effective sample sizes (weighting only, else ``None``:
    effective samples are the accepted ones), the sampler's own ``parts`` (quantum / generic
    classical; empty for the vectorised classical paths, whose cost is the counts above),
    ``wall_s`` and the executed ``gates`` (quantum only, else ``None``). :attr:`stats` sums it
    all up.
    """

    posteriors: np.ndarray
    queries: np.ndarray
    accepted: np.ndarray
    parts: tuple[SamplingStats, ...]
    gates: Any
    wall_s: float = 0.0
    method: str = "exact"
    ess: np.ndarray | None = None
    evaluations: np.ndarray | None = None
    sampled: bool = True  # False: exact updates (no queries; their stats are exact ones)

    @property
    def effective(self) -> np.ndarray:
        """Effective samples per update: ``ess`` for the weighted samplers, ``accepted`` otherwise."""
        return self.accepted.astype(float) if self.ess is None else self.ess

    @property
    def stats(self) -> SamplingStats:
        ev = 0 if self.evaluations is None else int(np.sum(self.evaluations))
        if not self.sampled:
            return SamplingStats.exact(evaluations=ev, wall_s=self.wall_s)
        if self.parts:
            return SamplingStats.total(self.parts)
        if self.ess is not None:
            return SamplingStats.weighted(queries=int(self.queries.sum()), nonzero=int(self.accepted.sum()),
                                          ess=min(float(self.ess.sum()), float(self.accepted.sum())),
                                          wall_s=self.wall_s, evaluations=ev, backend=self.method)
        return SamplingStats.classical(queries=int(self.queries.sum()), accepted=int(self.accepted.sum()),
                                       wall_s=self.wall_s, evaluations=ev)


# ---------------------------------------------------------------------------------- belief updates
@runtime_checkable
class BeliefEstimator(Protocol):
    """How the planner estimates b' = τ(b, a, o) for a batch of queries.

    ``updates(ddn, tables, beliefs, node, action, observation, *, accepted, budgets, p_estimates,
    gen, max_queries, states)`` returns a :class:`BeliefBatch` for the queries
    ``(node[i], action[i], observation[i])``: stop at ``accepted`` acceptances, or spend exactly
    ``budgets[i]`` queries. ``name`` is what records and reports call it; ``sampled`` whether it
    spends queries; ``draws_states`` whether it draws joint states from the batch's beliefs (the
    planner then shares one :class:`~qbrl.planning.tables.RowSampler` per depth with it);
    ``rejection`` whether it is rejection sampling, whose shots estimate P(o | b, a)
    (``observation="shots"``); ``describe()`` its settings as plain data.
    """

    name: str
    sampled: bool
    draws_states: bool
    rejection: bool

    def updates(self, ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray,
                node: np.ndarray, action: np.ndarray, observation: np.ndarray, *, accepted: int | None,
                budgets: np.ndarray | None, p_estimates: np.ndarray | None, gen: np.random.Generator,
                max_queries: int, states: RowSampler | None = None) -> BeliefBatch: ...

    def describe(self) -> dict: ...


def _empty(ddn: DynamicDecisionNetwork, method: str, sampled: bool = True) -> BeliefBatch:
    zeros = np.zeros(0, dtype=np.int64)
    return BeliefBatch(np.empty((0, ddn.n_states)), zeros, zeros, (), None, 0.0, method, sampled=sampled)


def _batch(beliefs, node, counts, spent, parts, gates, t0, method, evaluations=None) -> BeliefBatch:
    """Empirical beliefs from accepted counts; a row with nothing accepted keeps its parent."""
    got = counts.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        post = counts / got[:, None]
    empty = got == 0
    if np.any(empty):
        post[empty] = beliefs[node[empty]]
    return BeliefBatch(post, spent.astype(np.int64), got.astype(np.int64), parts, gates,
                       time.perf_counter() - t0, method, evaluations=evaluations)


def _weighted_batch(beliefs, node, mass, spent, nonzero, ess, t0, method, evaluations, parts=()) -> BeliefBatch:
    """Self-normalised weighted beliefs; a row whose weights sum to 0 keeps its parent."""
    total = mass.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        post = mass / total[:, None]
    empty = ~(total > 0)
    if np.any(empty):
        post[empty] = beliefs[node[empty]]
    return BeliefBatch(post, spent.astype(np.int64), nonzero.astype(np.int64), parts, None,
                       time.perf_counter() - t0, method, ess=ess, evaluations=evaluations)


def _per_action(ddn, action, count) -> np.ndarray:
    """``count(ddn, a)`` for each query's action."""
    table = np.array([count(ddn, a) for a in range(ddn.n_actions)], dtype=np.int64)
    return table[np.asarray(action, dtype=np.int64)]


@dataclass(frozen=True)
class ExactBelief:
    """Exact belief updates (no queries)."""

    name = "exact"
    sampled = False
    draws_states = False
    rejection = False

    def updates(self, ddn, tables, beliefs, node, action, observation, *, accepted=None, budgets=None,
                p_estimates=None, gen=None, max_queries=None, states=None) -> BeliefBatch:
        if node.size == 0:
            return _empty(ddn, self.name, sampled=False)
        return _exact_updates(ddn, tables, beliefs, node, action, observation)

    def describe(self) -> dict:
        return {"belief": self.name}


@dataclass(frozen=True)
class ClassicalRejection:
    """Classical rejection sampling: vectorised over the batch on dense networks."""

    name = "classical"
    sampled = True
    draws_states = True
    rejection = True

    def updates(self, ddn, tables, beliefs, node, action, observation, *, accepted=None, budgets=None,
                p_estimates=None, gen=None, max_queries=10**7, states=None) -> BeliefBatch:
        if node.size == 0:
            return _empty(ddn, self.name)
        t0 = time.perf_counter()
        parts: tuple[SamplingStats, ...] = ()
        if tables is not None:
            counts, spent = rejection_dense(
                tables, beliefs, node, action, observation, accepted=accepted, budgets=budgets,
                gen=gen, max_queries=max_queries, ddn=ddn, states=states)
        else:
            counts, spent, parts = rejection_generic(
                ddn, beliefs, node, action, observation, accepted=accepted, budgets=budgets,
                gen=gen, max_queries=max_queries)
        evals = spent * _per_action(ddn, action, draw_evaluations)
        return _batch(beliefs, node, counts, spent, parts, None, t0, self.name, evals)

    def describe(self) -> dict:
        return {"belief": self.name}


class _Particles:
    """The batch update shared by the weighted particle estimators: the dense kernel over the
    planner's tables, else the per-query sampler of :mod:`qbrl.sampling`; the self-normalised
    weighted histogram of s' is the posterior."""

    name = ""
    sampled = True
    draws_states = True
    rejection = False

    def updates(self, ddn, tables, beliefs, node, action, observation, *, accepted=None, budgets=None,
                p_estimates=None, gen=None, max_queries=10**7, states=None) -> BeliefBatch:
        if node.size == 0:
            return _empty(ddn, self.name)
        t0 = time.perf_counter()
        kw = dict(accepted=accepted, budgets=budgets, gen=gen, max_queries=max_queries)
        if tables is not None:
            mass, spent, nonzero, ess, distinct = self._dense(tables, beliefs, node, action, observation, ddn=ddn,
                                                              states=states, **kw)
            evals = self._evaluations(ddn, action, spent, distinct)
            parts: tuple[SamplingStats, ...] = ()
        else:
            mass, spent, nonzero, ess, parts = weighted_generic(ddn, beliefs, node, action, observation,
                                                                sampler=self._sampler, **kw)
            evals = np.array([p.evaluations for p in parts], dtype=np.int64)
        return _weighted_batch(beliefs, node, mass, spent, nonzero, ess, t0, self.name, evals, parts)

    def describe(self) -> dict:
        return {"belief": self.name}


@dataclass(frozen=True)
class WeightedParticles(_Particles):
    """Likelihood weighting (the bootstrap particle update): s ~ b, s' ~ T(s, a), weight P(o | s, s', a).

    Every draw is one query; the posterior is the self-normalised weighted histogram of s', and
    downstream nodes of the tree (and the agent's next belief) use it as their belief. The stop
    rule ``accepted=l`` means an effective sample size ESS = (Σw)²/Σw² of at least l, so that its
    queries per effective sample compare with rejection sampling's queries per accepted sample; a
    budget spends exactly its draws. Vectorised over the batch on dense networks, else
    :func:`qbrl.sampling.weighted_sample` per query.
    """

    name = "weighted"
    _dense = staticmethod(weighted_dense)
    _sampler = staticmethod(weighted_sample)

    @staticmethod
    def _evaluations(ddn, action, spent, distinct):
        return spent * _per_action(ddn, action, lambda d, a: draw_evaluations(d, a, "weighted"))


@dataclass(frozen=True)
class ProposalParticles(_Particles):
    """The evidence-aware ("optimal proposal") particle update: s ~ b, weight P(o | s, a),
    s' ~ P(s' | s, a, o) (:func:`qbrl.sampling.proposal_sample`).

    Every draw is one query; ``accepted=l`` means ESS >= l, as for :class:`WeightedParticles`,
    and the posterior is the self-normalised weighted histogram of s'. Its evaluations are the
    draws' lookups plus one elimination per distinct s drawn
    (:func:`qbrl.evaluations.proposal_evaluations`). It needs CPT values, not only samples.
    Vectorised over the batch on dense networks (the dense ``O`` and ``K``), else
    :func:`qbrl.sampling.proposal_sample` per query.
    """

    name = "proposal"
    _dense = staticmethod(proposal_dense)
    _sampler = staticmethod(proposal_sample)

    @staticmethod
    def _evaluations(ddn, action, spent, distinct):
        return (spent * _per_action(ddn, action, lambda d, a: draw_evaluations(d, a, "proposal"))
                + distinct * _per_action(ddn, action, proposal_evaluations))


@dataclass(frozen=True, eq=False)
class QuantumRejection:
    """Quantum rejection sampling with an executor (:mod:`qbrl.quantum.backends`) and a schedule
    (:mod:`qbrl.quantum.schedules`), both objects: ``QuantumRejection(executor, schedule)``, or
    :meth:`from_names` for names.

    All queries of a batch go to one :func:`qbrl.quantum.sample_many` call (one batched set of
    rounds), each with its P̂(o | b, a) for the cost-optimal schedule. ``gates`` of the batch are
    the executed B·G^k resources (basis cx, rz, sx, x), composed per template and k.
    """

    executor: Any
    schedule: Any
    name = "quantum"
    sampled = True
    draws_states = False
    rejection = True

    def __post_init__(self) -> None:
        from ..quantum.registry import QuantumSampler

        try:
            sampler = QuantumSampler(self.executor, self.schedule)
        except TypeError as exc:
            raise TypeError(f"QuantumRejection takes an executor and a schedule object; for names use "
                            f"QuantumRejection.from_names(backend, schedule) ({exc})") from None
        object.__setattr__(self, "sampler", sampler)

    @classmethod
    def from_names(cls, backend: Any = "aer", schedule: Any = "exponential", *, threads: int | None = None,
                   target: Any = None, opt: int = 1, memory_limit: Any = None) -> QuantumRejection:
        """Resolve a backend name (or sampler) and a schedule name (or int k) once."""
        from ..quantum.registry import QuantumSampler

        s = QuantumSampler.from_names(backend, schedule, target=target, opt=opt, threads=threads,
                                      memory_limit=memory_limit)
        return cls(s.executor, s.schedule)

    def updates(self, ddn, tables, beliefs, node, action, observation, *, accepted=None, budgets=None,
                p_estimates=None, gen=None, max_queries=10**7, states=None) -> BeliefBatch:
        if node.size == 0:
            return _empty(ddn, self.name)
        from ..compile import Resources
        from ..quantum import BeliefQuery, executed_resources, sample_many

        t0 = time.perf_counter()
        q, S = node.size, ddn.n_states
        queries = [
            BeliefQuery(ddn, beliefs[node[i]].reshape(ddn.state_shape), int(action[i]), int(observation[i]),
                        accepted=accepted, budget=None if budgets is None else int(budgets[i]),
                        p_estimate=None if p_estimates is None else float(p_estimates[i]))
            for i in range(q)
        ]
        results = sample_many(queries, self.sampler, rng=gen, max_queries=max_queries)
        counts = np.zeros((q, S), dtype=np.int64)
        spent = np.zeros(q, dtype=np.int64)
        for i, (x, st) in enumerate(results):
            if x.shape[0]:
                counts[i] = np.bincount(np.ravel_multi_index(tuple(np.asarray(x, dtype=np.int64).T), ddn.state_shape),
                                        minlength=S)
            spent[i] = st.queries
        # Σ over shots of resources(B·G^k) per query, composed (no circuit built); the batch's gates sum them
        cache = getattr(self.executor, "cache", None)  # circuit executors own a compile cache; ideal: the shared one
        gates = [executed_resources(qr, r.stats, cache=cache, schedule=self.schedule) for qr, r in zip(queries, results)]
        parts = tuple(replace(r.stats, cx=g.cx) for r, g in zip(results, gates))
        return _batch(beliefs, node, counts, spent, parts, Resources.weighted_sum((1, g) for g in gates), t0,
                      self.name)

    def describe(self) -> dict:
        return {"belief": self.name, **self.sampler.describe(), "threads": getattr(self.executor, "threads", None)}


def _exact_updates(ddn, tables, beliefs, node, action, observation) -> BeliefBatch:
    q = node.size
    if tables is not None:
        joint = np.einsum("qs,qst->qt", beliefs[node], tables.K[action, :, :, observation])
        z = joint.sum(axis=1)
        bad = np.flatnonzero(~(z > 0))
        if bad.size:
            raise impossible_evidence(ddn, int(action[bad[0]]), int(observation[bad[0]]))
        post = joint / z[:, None]
    else:
        post = np.stack([
            belief_update(ddn, beliefs[i], int(a), int(o)).reshape(-1)
            for i, a, o in zip(node, action, observation)
        ])
    zeros = np.zeros(q, dtype=np.int64)
    return BeliefBatch(post, zeros, zeros, (), None, 0.0, "exact", sampled=False,
                       evaluations=_per_action(ddn, action, exact_update_evaluations))
