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

Costs: a shot with k iterations is 2k+1 queries. Each query's stats count the jobs and PUBs it took
part in; the call's wall time is shared among queries in proportion to their queries.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import BudgetExhausted, ImpossibleEvidence
from ..exact import evidence_probability, transition_kernel
from ..guards import check_expected_queries
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..sampling import DEFAULT_MAX_QUERIES, structurally_impossible
from ..stats import SamplingStats
from .backends import Group, make_executor
from .costs import acceptance_probability, cost_limit
from .schedules import make_schedule

__all__ = ["BeliefQuery", "CallInfo", "sample_many", "rejection_sample", "DEFAULT_MAX_QUERIES"]



@dataclass(frozen=True, eq=False)
class BeliefQuery:
    """One belief update: samples of S_{t+1} given belief b, action a and observation o.

    Give exactly one of ``accepted`` (samples wanted) and ``budget`` (queries to spend).
    ``p_estimate`` is the caller's estimate of P(o | b, a), used by the cost-optimal schedule.
    """

    ddn: DynamicDecisionNetwork
    belief: Any
    action: Any
    observation: Any
    accepted: int | None = None
    budget: int | None = None
    p_estimate: float | None = None
    _p_exact: float | None = field(default=None, repr=False)

    def __post_init__(self):
        d = self.ddn
        object.__setattr__(self, "belief", d.validate_belief(self.belief))
        object.__setattr__(self, "action", d.action_index(self.action))
        object.__setattr__(self, "observation", d.observation_index(self.observation))
        if (self.accepted is None) == (self.budget is None):
            raise ValueError("give exactly one of accepted= (samples to accept) or budget= (queries to spend)")
        n = self.accepted if self.accepted is not None else self.budget
        if int(n) != n or n < 0:
            raise ValueError(f"{'accepted' if self.accepted is not None else 'budget'} must be a non-negative int, got {n!r}")
        if self.p_estimate is not None and not 0 <= self.p_estimate <= 1:
            raise ValueError(f"p_estimate must be in [0, 1], got {self.p_estimate}")
        if transition_kernel(d, self.action) is not None:
            object.__setattr__(self, "_p_exact", evidence_probability(d, self.belief, self.action, self.observation))

    @property
    def p_exact(self) -> float | None:
        """Exact P(e) when the network is small enough to know it, else None."""
        return self._p_exact

    @property
    def label(self) -> str:
        d = self.ddn
        return f"{d.name}: action {d.action_labels[self.action]!r}, observation {d.observation_labels[self.observation]!r}"


@dataclass(frozen=True)
class CallInfo:
    """Totals of one :func:`sample_many` call: rounds (= sampler jobs), PUBs, wall time."""

    rounds: int
    jobs: int
    pubs: int
    wall_s: float


class _Run:
    """Mutable per-query bookkeeping during one call."""

    def __init__(self, q: BeliefQuery, schedule, max_queries: int):
        self.q = q
        p_hint = q.p_estimate if q.p_estimate is not None else q.p_exact
        if q.accepted is not None:
            n = q.accepted
        else:
            p = p_hint if p_hint and p_hint > 0 else None
            n = max(1, math.ceil(q.budget / cost_limit(p) / 4)) if p else 1
            n = min(n, max(q.budget, 1))
        self.n_slots = n
        self.state = schedule.start(n, p_hint)
        self.active = np.ones(n, dtype=bool) if (q.accepted or q.budget) else np.zeros(n, dtype=bool)
        self.left = q.budget if q.budget is not None else None
        self.max_queries = max_queries
        self.queries = self.shots = self.iters = self.jobs = self.pubs = 0
        self.hist: dict[int, int] = {}
        self.samples: list[np.ndarray] = []
        self.n_acc = 0
        self.key = q.belief.tobytes()
        self.p_hint = p_hint
        self.tries = self.hits = self.stream_rounds = 0

    def acc_estimate(self, k: int) -> float | None:
        """Acceptance probability at k: observed once 50 stream attempts exist, else from P(e)."""
        if self.tries >= 50 and self.hits:
            return self.hits / self.tries
        if self.p_hint:
            a = float(acceptance_probability(k, min(self.p_hint, 1.0)))
            return a if a > 1e-12 else None
        return None

    def stats(self, backend: str, wall: float = 0.0) -> SamplingStats:
        return SamplingStats(
            queries=self.queries, accepted=self.n_acc, shots=self.shots, grover_iterations=self.iters,
            sampler_jobs=self.jobs, circuits=self.pubs, wall_s=wall, k_histogram=self.hist, backend=backend,
        )

    def result(self) -> np.ndarray:
        width = len(self.q.ddn.next_states)
        return np.concatenate(self.samples) if self.samples else np.empty((0, width), dtype=np.int64)


def _check_possible(q: BeliefQuery) -> None:
    if q.p_exact == 0.0 or structurally_impossible(q.ddn, q.action, q.ddn.observation_values(q.observation)):
        raise ImpossibleEvidence(f"{q.label}: the observation has probability 0; no circuit was run")


def _counts(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values of a small non-negative int array and their counts (np.unique, faster)."""
    c = np.bincount(k)
    ks = np.flatnonzero(c)
    return ks, c[ks]


class _Item:
    """A query's attempts in one round: Grover powers ``k`` (one per attempt)."""

    __slots__ = ("k", "idx", "stream", "cost")

    def __init__(self, k: np.ndarray, idx: np.ndarray | None, stream: bool):
        self.k, self.idx, self.stream = k, idx, stream
        self.cost = int((2 * k + 1).sum())


_MAX_STREAM = 1 << 16  # attempts of one stream query in one round


def _plan_stream(r: _Run, sched) -> _Item | None:
    """Attempts of a query whose schedule shares one k: many i.i.d. attempts per round."""
    sk = sched.stream_k(r.state)
    pending = int(r.active.sum())
    if sk is None or pending == 0:
        return None
    cost = 2 * sk + 1
    if r.left is not None:
        n = min(r.left // cost, _MAX_STREAM)
        if n == 0:
            return None  # the remainder is spent slot-wise with clipped k
    else:
        acc = r.acc_estimate(sk)
        n = math.ceil(1.2 * pending / acc) + 8 if acc else pending * 2 ** min(r.stream_rounds, 12)
        n = min(n, _MAX_STREAM, max(1, (r.max_queries - r.queries) // cost))
    r.stream_rounds += 1
    return _Item(np.full(n, sk, dtype=np.int64), None, True)


def _plan_slots(r: _Run, sched, gen) -> _Item | None:
    """One attempt per active slot, k drawn per slot (adaptive schedules)."""
    idx = np.flatnonzero(r.active)
    if idx.size == 0:
        return None
    idx = idx[: sched.concurrency(r.state, idx.size)]
    k = sched.draw(r.state, idx, gen)
    if r.left is not None:  # budget: charge in slot order, clip what does not fit
        cost = 2 * k + 1
        keep, left = 0, r.left
        for j in range(idx.size):
            if left < 1:
                break
            if cost[j] > left:
                k[j] = (left - 1) // 2
                cost[j] = 2 * k[j] + 1
            left -= int(cost[j])
            keep += 1
        r.active[idx[keep:]] = False
        idx, k = idx[:keep], k[:keep]
        if idx.size == 0:
            return None
    return _Item(k, idx, False)


def _charge(r: _Run, k: np.ndarray) -> None:
    r.shots += k.size
    r.iters += int(k.sum())
    spent = int((2 * k + 1).sum())
    r.queries += spent
    for kv, c in zip(*_counts(k)):
        r.hist[int(kv)] = r.hist.get(int(kv), 0) + int(c)
    if r.left is not None:
        r.left -= spent
        if r.left < 1:
            r.active[:] = False


def _finish_stream(r: _Run, sched, item: _Item, success: np.ndarray, vals: np.ndarray) -> None:
    hits = np.flatnonzero(success)
    used = item.k.size
    if r.q.accepted is not None:
        need = int(r.active.sum())
        if hits.size >= need:  # sequential semantics: the stream stops at the need-th acceptance;
            hits = hits[:need]  # later shots of this round are discarded unseen and not counted
            used = int(hits[-1]) + 1 if need else 0
        r.active[np.flatnonzero(r.active)[: hits.size]] = False
    sched.update_stream(r.state, used, int(hits.size))
    r.tries += used
    r.hits += int(hits.size)
    _charge(r, item.k[:used])
    if hits.size:
        r.samples.append(vals[hits])
        r.n_acc += int(hits.size)


def _finish_slots(r: _Run, sched, item: _Item, success: np.ndarray, vals: np.ndarray) -> None:
    _charge(r, item.k)
    if success.any():
        r.samples.append(vals[success])
        r.n_acc += int(success.sum())
    sched.update(r.state, item.idx, item.k, success)
    if r.q.accepted is not None:
        r.active[item.idx[success]] = False


def sample_many(
    queries: Sequence[BeliefQuery],
    *,
    schedule: Any = "exponential",
    backend: Any = "aer",
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
    target: Any = None,
    opt: int = 1,
    threads: int | None = None,
    return_info: bool = False,
    memory_limit: Any = None,
):
    """Quantum rejection sampling of all ``queries`` in one batched set of rounds.

    Returns a list of ``(samples, stats)`` per query, samples ``(n, len(ddn.next_states))`` in
    ``ddn.next_states`` order (with ``return_info=True``: ``(list, CallInfo)``).
    ``schedule``: "exponential", "warm", "optimal", an int k, or a Schedule. ``backend``: "aer",
    "ideal", "statevector" or any ``BaseSamplerV2``; ``target``/``opt`` choose the transpilation
    (default basis cx, rz, sx, x); ``threads`` caps Aer's threads. ``max_queries`` caps each query;
    reaching it raises :class:`qbrl.BudgetExhausted` with that query's stats and samples so far; a
    round that would pass it is never submitted, and a query whose exact P(e) makes even the best
    schedule's expected cost pass it is refused before any job (:func:`qbrl.guards.check_expected_queries`).
    ``memory_limit`` (bytes or ``"16GiB"``) caps the simulated statevector
    (:func:`qbrl.guards.check_statevector_memory`, default 4 GiB).
    Impossible evidence known exactly raises :class:`qbrl.ImpossibleEvidence` before any circuit.
    """
    t0 = time.perf_counter()
    queries = list(queries)
    for q in queries:
        if not isinstance(q, BeliefQuery):
            raise TypeError(f"sample_many takes BeliefQuery objects, got {type(q).__name__}")
        _check_possible(q)
        if q.budget is not None and q.budget > max_queries:
            raise ValueError(f"{q.label}: budget={q.budget} exceeds max_queries={max_queries}")
    if int(max_queries) != max_queries or max_queries < 1:
        raise ValueError(f"max_queries must be a positive int, got {max_queries!r}")
    sched = make_schedule(schedule)
    gen = as_generator(rng)
    sched_gen, exec_gen = gen.spawn(2)
    executor = make_executor(backend, exec_gen, target=target, opt=opt, threads=threads, memory_limit=memory_limit)
    runs = [_Run(q, sched, max_queries) for q in queries]
    for r in runs:  # guard: refuse at once what even the best schedule cannot do within max_queries
        check_expected_queries(r.q.p_exact, r.q.accepted, max_queries, label=r.q.label,
                               stats=r.stats(executor.label), samples=r.result())
    rounds = pubs_total = 0
    while True:
        groups: dict[tuple, Group] = {}
        plan = []
        for r in runs:
            item = _plan_stream(r, sched) or _plan_slots(r, sched, sched_gen)
            if item is None:
                continue
            if r.queries + item.cost > r.max_queries:
                raise BudgetExhausted(
                    f"{r.q.label}: quantum rejection sampling hit max_queries={max_queries} with "
                    f"{r.n_acc} samples accepted",
                    stats=r.stats(executor.label, time.perf_counter() - t0), samples=r.result(),
                )
            plan.append((r, item))
            for kv, c in zip(*_counts(item.k)):
                key = (id(r.q.ddn), r.q.action, r.q.observation, int(kv), r.key)
                if key not in groups:
                    groups[key] = Group(r.q, int(kv), r.key, 0)
                groups[key].shots += int(c)
        if not plan:
            break
        # one PUB per (template, k, belief) with shots = attempts in the group; one job per round
        keys = list(groups)
        outcomes = dict(zip(keys, executor.run([groups[key] for key in keys])))
        rounds += 1
        pubs_total += len(keys)
        offsets = dict.fromkeys(keys, 0)
        for r, item in plan:
            success = np.zeros(item.k.size, dtype=bool)
            vals = np.zeros((item.k.size, len(r.q.ddn.next_states)), dtype=np.int64)
            ks = _counts(item.k)[0]
            for kv in ks.tolist():  # hand the attempts the next unused shots of their PUB
                key = (id(r.q.ddn), r.q.action, r.q.observation, kv, r.key)
                pos = np.flatnonzero(item.k == kv)
                acc, v = outcomes[key]
                s = offsets[key]
                offsets[key] = s + pos.size
                success[pos] = acc[s : s + pos.size]
                vals[pos] = v[s : s + pos.size]
            r.jobs += 1
            r.pubs += ks.size
            if item.stream:
                _finish_stream(r, sched, item, success, vals)
            else:
                _finish_slots(r, sched, item, success, vals)
    wall = time.perf_counter() - t0
    total_q = sum(r.queries for r in runs) or 1
    out = [(r.result(), r.stats(executor.label, wall * r.queries / total_q)) for r in runs]
    if return_info:
        return out, CallInfo(rounds=rounds, jobs=rounds, pubs=pubs_total, wall_s=wall)
    return out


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

    Returns ``(samples, stats)``, samples ``(n, len(ddn.next_states))`` in ``ddn.next_states``
    order, the same convention as :func:`qbrl.sampling.rejection_sample`.
    """
    q = BeliefQuery(ddn, belief, action, observation, accepted=accepted, budget=budget, p_estimate=p_estimate)
    [(samples, stats)] = sample_many(
        [q], schedule=schedule, backend=backend, rng=rng, max_queries=max_queries, **options
    )
    return samples, stats
