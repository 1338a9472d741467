"""Round-synchronous quantum rejection sampling of many belief-update queries at once.

A query (:class:`BeliefQuery`) asks for samples of S_{t+1} given (belief, action, observation),
either ``accepted=l`` samples or as many as a ``budget=Q`` of queries buys. Each pending sample is
a *slot*. In every round each active slot makes one attempt: its schedule draws k; attempts are
grouped by (template, k, belief) into one PUB each (shots = group size) and all PUBs of the round
go to the sampler as ONE job. A slot that accepts yields a sample; in budget mode it then starts
the next sample. The distribution and the cost law are those of running every sample's schedule
alone (shots are independent), at a fraction of the calls.

Budget mode: a query's attempts in a round are charged in slot order while its budget lasts; an
attempt whose 2k+1 does not fit is clipped to the largest k that fits (any k gives exact samples).
It runs ``ceil(E[samples] / 4)`` parallel slots (at least 1), E[samples] = Q / C*(p) with p the
query's estimate or the exact P(e) when known, so at most one partial sample per slot is wasted.

Look-ahead (fewer rounds, same law): on executors whose rounds are costly (circuits: one
simulator or device call per round), a query in ``accepted`` mode whose schedule can look ahead
(exponential search) gives each pending sample its next ``d`` attempts in one round, each drawn as
if the earlier ones failed; a sample keeps its attempts up to its first success, and the later
ones are discarded unseen and not counted (as in stream mode). ``d`` is chosen from the query's
P(e) estimate so that nearly every sample finishes in one round, or doubles per round without one.

Costs: a shot with k iterations is 2k+1 queries. Each query's stats count the jobs and PUBs it took
part in; the call's wall time is shared among queries in proportion to their queries.

No exact inference runs in the query path: impossible evidence is refused by structure (a zero
CPT column) plus, where the network is small enough to hold the dense P(o | s, a), one dot
product; the ``ideal`` executor computes the exact laws it needs once per call, vectorised.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import BudgetExhausted
from ..exact import impossible_evidence
from ..guards import check_expected_queries
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..sampling import DEFAULT_MAX_QUERIES, structurally_impossible
from ..stats import SamplingStats
from .backends import Group
from .queries import BeliefQuery, CallInfo, QueryResult, SampleBatch, executed_resources
from .registry import QuantumSampler
from .rounds import Item, QueryRun, finish, plan

__all__ = ["BeliefQuery", "CallInfo", "QueryResult", "SampleBatch", "sample_many", "rejection_sample",
           "DEFAULT_MAX_QUERIES"]  # the query and result types live in .queries

_LEGACY = ("schedule", "backend", "target", "opt", "threads", "cache", "memory_limit", "return_info")


def _check_possible(q: BeliefQuery) -> None:
    """Structure (a zero CPT column) plus, where dense, one dot product; on a network without a
    dense kernel one contraction (the classical samplers refuse impossible evidence the same way,
    so neither pays max_queries for an observation its belief rules out)."""
    p = q.p_dense
    if p is None:
        p = q.exact_p_evidence()
    if structurally_impossible(q.ddn, q.action, q.ddn.observation_values(q.observation)) or p == 0.0:
        raise impossible_evidence(q.ddn, q.action, q.observation, "; no circuit was run")


def _check_call(queries: list, max_queries: Any) -> None:
    if int(max_queries) != max_queries or max_queries < 1:
        raise ValueError(f"max_queries must be a positive int, got {max_queries!r}")
    for q in queries:
        if not isinstance(q, BeliefQuery):
            raise TypeError(f"sample_many takes BeliefQuery objects, got {type(q).__name__}")
        _check_possible(q)
        if q.budget is not None and q.budget > max_queries:
            raise ValueError(f"{q.label}: budget={q.budget} exceeds max_queries={max_queries}")


def _legacy_sampler(sampler: Any, legacy: dict) -> tuple[QuantumSampler, bool]:
    """The older keyword form ``sample_many(queries, schedule=, backend=, ...)``: deprecated."""
    unknown = set(legacy) - set(_LEGACY)
    if unknown:
        raise TypeError(f"sample_many() got unexpected keyword arguments {sorted(unknown)}")
    if sampler is not None:
        if legacy:
            raise TypeError(f"sample_many: give a QuantumSampler or the deprecated keywords {sorted(legacy)}, "
                            "not both")
        if not isinstance(sampler, QuantumSampler):
            raise TypeError(f"sample_many takes a QuantumSampler (QuantumSampler.from_names(backend, schedule)), "
                            f"got {type(sampler).__name__}")
        return sampler, False
    warnings.warn("sample_many(queries, schedule=..., backend=...) is deprecated: pass a QuantumSampler, "
                  "sample_many(queries, QuantumSampler.from_names(backend, schedule), rng=rng)",
                  DeprecationWarning, stacklevel=3)
    return_info = bool(legacy.pop("return_info", False))
    names = {"backend": legacy.pop("backend", "aer"), "schedule": legacy.pop("schedule", "exponential")}
    return QuantumSampler.from_names(names["backend"], names["schedule"], **legacy), return_info


class _Call:
    """One call's rounds: plan every query's attempts, group them, run one job, hand out shots."""

    def __init__(self, queries: list, sampler: QuantumSampler, max_queries: int, gen) -> None:
        self.t0 = time.perf_counter()
        self.sched, self.executor = sampler.schedule, sampler.executor
        self.sched_gen, self.exec_gen = gen.spawn(2)
        self.max_queries = max_queries
        self.executor.prepare(queries)
        self.runs = [QueryRun(q, self.sched, max_queries) for q in queries]
        for r in self.runs:  # guard: refuse at once what even the best schedule cannot do within max_queries
            check_expected_queries(r.q.p_dense, r.q.accepted, max_queries, label=r.q.label,
                                   stats=r.stats(self.executor.label), samples=r.result())
        self.rounds = self.pubs = 0
        self.sim_s = 0.0

    def _plan(self) -> tuple[list[tuple[QueryRun, Item]], dict[tuple, Group]]:
        groups: dict[tuple, Group] = {}
        planned = []
        for r in self.runs:
            item = plan(r, self.sched, self.sched_gen, self.executor.lookahead)
            if item is None:
                continue
            if r.queries + item.cost > r.max_queries:
                raise BudgetExhausted(
                    f"{r.q.label}: quantum rejection sampling hit max_queries={self.max_queries} with "
                    f"{r.n_acc} samples accepted",
                    stats=r.stats(self.executor.label, time.perf_counter() - self.t0), samples=r.result(),
                )
            planned.append((r, item))
            base = (id(r.q.ddn), r.q.action, r.q.observation)
            for kv, c in zip(item.ks.tolist(), item.cs.tolist()):
                key = base + (kv, r.key)
                g = groups.get(key)
                if g is None:
                    g = groups[key] = Group(r.q, kv, r.key, 0, self.sched.circuit_for(kv))
                g.shots += c
        return planned, groups

    def round(self) -> bool:
        """Run one round; False when no query has attempts left."""
        planned, groups = self._plan()
        if not planned:
            return False
        # one group per (template, k, belief); circuit executors run one circuit per (template, k)
        # with the beliefs as parameter sets; one job per round
        keys = list(groups)
        results, job = self.executor.run([groups[key] for key in keys], self.exec_gen)
        self.rounds += 1
        self.pubs += job.pubs
        self.sim_s += job.simulation_s
        shots = _Shots(dict(zip(keys, results)))
        for r, item in planned:
            success, vals = shots.take(r, item)
            finish(r, self.sched, item, success, vals)
        return True

    def batch(self) -> SampleBatch:
        wall = time.perf_counter() - self.t0
        total_q = sum(r.queries for r in self.runs) or 1
        label = self.executor.label
        out = tuple(QueryResult(r.result(), r.stats(label, wall * r.queries / total_q, self.sim_s * r.queries / total_q))
                    for r in self.runs)
        return SampleBatch(out, CallInfo(rounds=self.rounds, jobs=self.rounds, pubs=self.pubs, wall_s=wall,
                                         simulation_s=self.sim_s))


class _Shots:
    """A round's outcomes per group, handed to the attempts in plan order (each attempt takes the
    next unused shots of its group)."""

    def __init__(self, outcomes: dict) -> None:
        self.outcomes = outcomes
        self.offsets = dict.fromkeys(outcomes, 0)

    def _next(self, key, n: int):
        acc, v = self.outcomes[key]
        s = self.offsets[key]
        self.offsets[key] = s + n
        return acc[s : s + n], v[s : s + n]

    def take(self, r: QueryRun, item: Item) -> tuple[np.ndarray, np.ndarray]:
        base = (id(r.q.ddn), r.q.action, r.q.observation)
        if item.ks.size == 1:  # one k: the attempts take the next shots of one group in order
            return self._next(base + (int(item.ks[0]), r.key), item.k.size)
        success = np.zeros(item.k.size, dtype=bool)
        vals = np.zeros((item.k.size, len(r.q.ddn.next_states)), dtype=np.int64)
        for kv in item.ks.tolist():
            pos = np.flatnonzero(item.k == kv)
            success[pos], vals[pos] = self._next(base + (kv, r.key), pos.size)
        return success, vals


def sample_many(
    queries: Sequence[BeliefQuery],
    sampler: QuantumSampler | None = None,
    *,
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
    **deprecated: Any,
) -> SampleBatch:
    """Quantum rejection sampling of all ``queries`` in one batched set of rounds.

    ``sampler``: a :class:`~qbrl.quantum.registry.QuantumSampler` (an executor and a schedule,
    built from names once by ``QuantumSampler.from_names(backend, schedule)``). Returns a
    :class:`SampleBatch`: one ``(samples, stats)`` :class:`QueryResult` per query, samples
    ``(n, len(ddn.next_states))`` in ``ddn.next_states`` order, and ``.info`` (a
    :class:`CallInfo`). ``max_queries`` caps each query; reaching it raises
    :class:`qbrl.BudgetExhausted` with that query's stats and samples so far. Impossible evidence
    known by structure (or by the dense P(o | s, a)) raises :class:`qbrl.ImpossibleEvidence`
    before any circuit. A round that would pass ``max_queries`` is never submitted, and a query
    whose P(e) (known cheaply) makes even the best schedule's expected cost pass it is refused
    before any job (:func:`qbrl.guards.check_expected_queries`). The simulated statevector is
    capped by the executor's ``memory_limit`` (:func:`qbrl.guards.check_statevector_memory`).

    The older keywords (``schedule=``, ``backend=``, ``target=``, ``opt=``, ``threads=``,
    ``cache=``, ``memory_limit=``, ``return_info=``) still work for one release, with a
    ``DeprecationWarning``.
    """
    queries = list(queries)
    _check_call(queries, max_queries)
    sampler, return_info = _legacy_sampler(sampler, deprecated)
    call = _Call(queries, sampler, max_queries, as_generator(rng))
    while call.round():
        pass
    batch = call.batch()
    if return_info:
        return batch, batch.info
    return batch


def rejection_sample(
    ddn: DynamicDecisionNetwork,
    belief: Any,
    action: Any,
    observation: Any,
    *,
    accepted: int | None = None,
    budget: int | None = None,
    schedule: Any = "exponential",
    backend: Any = "aer",
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
    p_estimate: float | None = None,
    **options: Any,
) -> tuple[np.ndarray, SamplingStats]:
    """Quantum rejection sampling of one belief update; see :func:`sample_many`.

    ``schedule`` and ``backend`` are names (or objects), resolved here; ``options`` configure
    the executor (``target``, ``opt``, ``threads``, ``cache``, ``memory_limit``; see
    :func:`qbrl.quantum.make_executor`). A backend name resolves to one shared executor per
    name and settings (``make_executor(..., shared=True)``), so calls by name keep the
    simulator's caches warm. Returns ``(samples, stats)``, samples
    ``(n, len(ddn.next_states))`` in ``ddn.next_states`` order, the same convention as
    :func:`qbrl.sampling.rejection_sample`.
    """
    q = BeliefQuery(ddn, belief, action, observation, accepted=accepted, budget=budget, p_estimate=p_estimate)
    sampler = QuantumSampler.from_names(backend, schedule, shared=True, **options)  # a name: one executor per process
    [(samples, stats)] = sample_many([q], sampler, rng=rng, max_queries=max_queries)
    # resources in the reporting basis (cx, rz, sx, x) unless a target was given
    gates = executed_resources(q, stats, target=options.get("target", getattr(backend, "target", None)),
                               opt=options.get("opt", getattr(backend, "opt", 1)),
                               cache=options.get("cache", getattr(backend, "cache", None)), schedule=sampler.schedule)
    return samples, replace(stats, cx=gates.cx)
