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

import math
import time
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
from .backends import Group, make_executor
from .costs import acceptance_probability, cost_limit
from .queries import BeliefQuery, CallInfo, QueryResult, SampleBatch, executed_resources
from .schedules import make_schedule

__all__ = ["BeliefQuery", "CallInfo", "QueryResult", "SampleBatch", "sample_many", "rejection_sample",
           "DEFAULT_MAX_QUERIES"]  # the query and result types live in .queries

class _Run:
    """Mutable per-query bookkeeping during one call."""

    def __init__(self, q: BeliefQuery, schedule, max_queries: int):
        self.q = q
        if getattr(schedule, "exact_p", False):  # the Oracle schedule: exact P(e), whatever was estimated
            p_hint = q.exact_p_evidence()
        else:
            p_hint = q.p_estimate if q.p_estimate is not None else q.p_dense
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
        self.acc_k: dict[int, int] = {}  # accepted shots per k (the likelihood of P(e), with hist)
        self.samples: list[np.ndarray] = []
        self.n_acc = 0
        self.key = q.belief_key
        self.p_hint = p_hint
        self.tries = self.hits = self.stream_rounds = self.ahead_rounds = 0

    def acc_estimate(self, k: int) -> float | None:
        """Acceptance probability at k: observed once 50 stream attempts exist, else from P(e)."""
        if self.tries >= 50 and self.hits:
            return self.hits / self.tries
        if self.p_hint:
            a = float(acceptance_probability(k, min(self.p_hint, 1.0)))
            return a if a > 1e-12 else None
        return None

    def stats(self, backend: str, wall: float = 0.0, sim: float = 0.0) -> SamplingStats:
        return SamplingStats(
            queries=self.queries, accepted=self.n_acc, shots=self.shots, grover_iterations=self.iters,
            sampler_jobs=self.jobs, circuits=self.pubs, wall_s=wall, k_histogram=self.hist, backend=backend,
            simulation_s=min(sim, wall), k_accepted=self.acc_k,
        )

    def result(self) -> np.ndarray:
        width = len(self.q.ddn.next_states)
        return np.concatenate(self.samples) if self.samples else np.empty((0, width), dtype=np.int64)


def _check_possible(q: BeliefQuery) -> None:
    """Structure (a zero CPT column) plus, where dense, one dot product; on a network without a
    dense kernel one contraction (the classical samplers refuse impossible evidence the same way,
    so neither pays max_queries for an observation its belief rules out)."""
    p = q.p_dense
    if p is None:
        p = q.exact_p_evidence()
    if structurally_impossible(q.ddn, q.action, q.ddn.observation_values(q.observation)) or p == 0.0:
        raise impossible_evidence(q.ddn, q.action, q.observation, "; no circuit was run")


def _counts(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values of a small non-negative int array and their counts (np.unique, faster)."""
    c = np.bincount(k)
    ks = np.flatnonzero(c)
    return ks, c[ks]


class _Item:
    """A query's attempts in one round: Grover powers ``k`` (one per attempt); ``ahead`` > 0: each
    slot of ``idx`` has ``ahead`` consecutive attempts (``k`` is slot-major)."""

    __slots__ = ("k", "idx", "stream", "cost", "ahead", "ks", "cs")

    def __init__(self, k: np.ndarray, idx: np.ndarray | None, stream: bool, ahead: int = 0):
        self.k, self.idx, self.stream, self.ahead = k, idx, stream, ahead
        self.ks, self.cs = _counts(k)  # distinct k and their attempts, computed once
        self.cost = int(((2 * self.ks + 1) * self.cs).sum())


_MAX_STREAM = 1 << 16  # attempts of one stream query in one round


def _plan_stream(r: _Run, sched) -> _Item | None:
    """Attempts of a query whose schedule shares one k: many i.i.d. attempts per round."""
    sk = sched.stream_k(r.state)
    if sk is None:
        return None
    pending = int(r.active.sum())
    if pending == 0:
        return None
    cost = 2 * sk + 1
    cap = _MAX_STREAM
    limit = getattr(sched, "stream_limit", None)  # a schedule that re-plans k per round caps its rounds
    if limit is not None:
        cap = max(1, min(cap, int(limit(r.state))))
    if r.left is not None:
        n = min(r.left // cost, cap)
        if n == 0:
            return None  # the remainder is spent slot-wise with clipped k
    else:
        predicted = getattr(sched, "stream_acceptance", None)  # the schedule's own prediction first
        acc = (predicted(r.state) if predicted is not None else None) or r.acc_estimate(sk)
        n = math.ceil(1.2 * pending / acc) + 8 if acc else pending * 2 ** min(r.stream_rounds, 12)
        n = min(n, cap, max(1, (r.max_queries - r.queries) // cost))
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


_MAX_AHEAD = 64  # attempts per sample in one look-ahead round


def _ahead_depth(r: _Run, pending: int) -> int:
    """Attempts per pending sample this round: enough that all finish with probability ~7/8 if
    each attempt accepted with probability min(P̂(e), 1/2) (an estimate of 1 may be a small-sample
    one), and at least doubling with every look-ahead round the query has already had."""
    p = r.p_hint
    grow = 2 ** min(r.ahead_rounds, 6)
    if p and p > 0:
        d = math.ceil(math.log(1 / (8 * pending)) / math.log1p(-min(p, 0.5)))
    else:
        d = grow
    return int(min(max(d, grow, 1), _MAX_AHEAD))


def _plan_ahead(r: _Run, sched, gen) -> _Item | None:
    """Look-ahead attempts (accepted mode, schedules with ``draw_ahead``); None to plan slot-wise."""
    if r.q.accepted is None:
        return None
    idx = np.flatnonzero(r.active)
    if idx.size == 0:
        return None
    idx = idx[: sched.concurrency(r.state, idx.size)]
    d = _ahead_depth(r, idx.size)
    # never look past the growth an exponential search needs: m ~ 3/sqrt(P(e)) with an estimate,
    # else twice the rounds' doubling; deeper attempts would add circuits that are never reached
    m_cap = 3.0 / math.sqrt(min(r.p_hint, 0.5)) if r.p_hint else 2.0 ** (min(r.ahead_rounds, 9) + 1)
    d = min(d, sched.ahead_limit(r.state, idx, m_cap))
    if d < 2:
        return None
    k = sched.draw_ahead(r.state, idx, d, gen)
    if k is None:
        return None
    item = _Item(k.reshape(-1), idx, False, ahead=d)
    if r.queries + item.cost > r.max_queries:
        return None  # near the cap, attempts go one at a time so the cap is exact
    r.ahead_rounds += 1
    return item


def _finish_ahead(r: _Run, sched, item: _Item, success: np.ndarray, vals: np.ndarray) -> None:
    d = item.ahead
    succ = success.reshape(-1, d)
    hit = succ.any(axis=1)
    first = np.where(hit, succ.argmax(axis=1), d - 1)  # index of the last attempt that counts
    used = np.arange(d)[None, :] <= first[:, None]
    rows = np.flatnonzero(hit)
    _charge(r, item.k.reshape(-1, d)[used], accepted_k=item.k.reshape(-1, d)[rows, first[rows]])
    if hit.any():
        r.samples.append(vals.reshape(-1, d, vals.shape[1])[rows, first[rows]])
        r.n_acc += int(rows.size)
    sched.update_ahead(r.state, item.idx, np.where(hit, first, d), hit)
    r.active[item.idx[hit]] = False


def _charge(r: _Run, k: np.ndarray, counts: tuple[np.ndarray, np.ndarray] | None = None,
            accepted_k: np.ndarray | None = None) -> None:
    """Charge the shots at powers ``k``; ``accepted_k``: the powers of those that accepted."""
    ks, cs = _counts(k) if counts is None else counts
    if accepted_k is not None and accepted_k.size:
        for kv, c in zip(*(v.tolist() for v in _counts(accepted_k))):
            r.acc_k[kv] = r.acc_k.get(kv, 0) + c
    r.shots += int(k.size)
    iters = int((ks * cs).sum())
    r.iters += iters
    spent = 2 * iters + int(k.size)
    r.queries += spent
    for kv, c in zip(ks.tolist(), cs.tolist()):
        r.hist[kv] = r.hist.get(kv, 0) + c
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
    _charge(r, item.k[:used], accepted_k=item.k[hits])
    if hits.size:
        r.samples.append(vals[hits])
        r.n_acc += int(hits.size)


def _finish_slots(r: _Run, sched, item: _Item, success: np.ndarray, vals: np.ndarray) -> None:
    _charge(r, item.k, (item.ks, item.cs), accepted_k=item.k[success])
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
    cache: Any = None,
    memory_limit: Any = None,
) -> SampleBatch:
    """Quantum rejection sampling of all ``queries`` in one batched set of rounds.

    Returns a :class:`SampleBatch`: one ``(samples, stats)`` :class:`QueryResult` per query,
    samples ``(n, len(ddn.next_states))`` in ``ddn.next_states`` order, and ``.info`` (a
    :class:`CallInfo`); ``return_info=True`` (the older form) returns ``(batch, batch.info)``.
    ``schedule``: "exponential", "warm", "optimal", an int k, or a Schedule. ``backend``: "aer",
    "ideal", "statevector", any ``BaseSamplerV2`` or an :class:`~qbrl.quantum.backends.Executor`
    (built once by :func:`~qbrl.quantum.backends.make_executor`; ``target``/``opt``/``threads``/
    ``cache`` only apply when a name or sampler is given). ``max_queries`` caps each query;
    reaching it raises :class:`qbrl.BudgetExhausted` with that query's stats and samples so far.
    Impossible evidence known by structure (or by the dense P(o | s, a)) raises
    :class:`qbrl.ImpossibleEvidence` before any circuit.
    A round that would pass ``max_queries`` is never submitted, and a query whose P(e) (known
    cheaply) makes even the best schedule's expected cost pass it is refused before any job
    (:func:`qbrl.guards.check_expected_queries`). ``memory_limit`` (bytes or ``"16GiB"``) caps the
    simulated statevector (:func:`qbrl.guards.check_statevector_memory`, default 4 GiB).
    """
    t0 = time.perf_counter()
    queries = list(queries)
    if int(max_queries) != max_queries or max_queries < 1:
        raise ValueError(f"max_queries must be a positive int, got {max_queries!r}")
    for q in queries:
        if not isinstance(q, BeliefQuery):
            raise TypeError(f"sample_many takes BeliefQuery objects, got {type(q).__name__}")
        _check_possible(q)
        if q.budget is not None and q.budget > max_queries:
            raise ValueError(f"{q.label}: budget={q.budget} exceeds max_queries={max_queries}")
    sched = make_schedule(schedule)
    gen = as_generator(rng)
    sched_gen, exec_gen = gen.spawn(2)
    executor = make_executor(backend, target=target, opt=opt, threads=threads, cache=cache, memory_limit=memory_limit)
    executor.prepare(queries)
    ahead = bool(getattr(executor, "lookahead", False))
    circuit_for = getattr(sched, "circuit_for", None)  # fixed-point: the circuit run at k, else B·G^k
    runs = [_Run(q, sched, max_queries) for q in queries]
    for r in runs:  # guard: refuse at once what even the best schedule cannot do within max_queries
        check_expected_queries(r.q.p_exact, r.q.accepted, max_queries, label=r.q.label,
                               stats=r.stats(executor.label), samples=r.result())
    rounds = pubs_total = 0
    sim_s = 0.0
    while True:
        groups: dict[tuple, Group] = {}
        plan = []
        for r in runs:
            item = _plan_stream(r, sched) or (_plan_ahead(r, sched, sched_gen) if ahead else None) \
                or _plan_slots(r, sched, sched_gen)
            if item is None:
                continue
            if r.queries + item.cost > r.max_queries:
                raise BudgetExhausted(
                    f"{r.q.label}: quantum rejection sampling hit max_queries={max_queries} with "
                    f"{r.n_acc} samples accepted",
                    stats=r.stats(executor.label, time.perf_counter() - t0), samples=r.result(),
                )
            plan.append((r, item))
            base = (id(r.q.ddn), r.q.action, r.q.observation)
            for kv, c in zip(item.ks.tolist(), item.cs.tolist()):
                key = base + (kv, r.key)
                g = groups.get(key)
                if g is None:
                    g = groups[key] = Group(r.q, kv, r.key, 0, circuit_for(kv) if circuit_for else None)
                g.shots += c
        if not plan:
            break
        # one group per (template, k, belief); circuit executors run one circuit per (template, k)
        # with the beliefs as parameter sets; one job per round
        keys = list(groups)
        results, job = executor.run([groups[key] for key in keys], exec_gen)
        outcomes = dict(zip(keys, results))
        rounds += 1
        pubs_total += job.pubs
        sim_s += job.simulation_s
        offsets = dict.fromkeys(keys, 0)
        for r, item in plan:
            base = (id(r.q.ddn), r.q.action, r.q.observation)
            if item.ks.size == 1:  # one k: the attempts take the next shots of one group in order
                key = base + (int(item.ks[0]), r.key)
                acc, v = outcomes[key]
                s, n = offsets[key], item.k.size
                offsets[key] = s + n
                success, vals = acc[s : s + n], v[s : s + n]
            else:
                success = np.zeros(item.k.size, dtype=bool)
                vals = np.zeros((item.k.size, len(r.q.ddn.next_states)), dtype=np.int64)
                for kv in item.ks.tolist():  # hand the attempts the next unused shots of their group
                    key = base + (kv, r.key)
                    pos = np.flatnonzero(item.k == kv)
                    acc, v = outcomes[key]
                    s = offsets[key]
                    offsets[key] = s + pos.size
                    success[pos] = acc[s : s + pos.size]
                    vals[pos] = v[s : s + pos.size]
            r.jobs += 1
            r.pubs += item.ks.size
            if item.stream:
                _finish_stream(r, sched, item, success, vals)
            elif item.ahead:
                _finish_ahead(r, sched, item, success, vals)
            else:
                _finish_slots(r, sched, item, success, vals)
    wall = time.perf_counter() - t0
    total_q = sum(r.queries for r in runs) or 1
    out = tuple(QueryResult(r.result(), r.stats(executor.label, wall * r.queries / total_q, sim_s * r.queries / total_q))
                for r in runs)
    batch = SampleBatch(out, CallInfo(rounds=rounds, jobs=rounds, pubs=pubs_total, wall_s=wall, simulation_s=sim_s))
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

    Returns ``(samples, stats)``, samples ``(n, len(ddn.next_states))`` in ``ddn.next_states``
    order, the same convention as :func:`qbrl.sampling.rejection_sample`.
    """
    q = BeliefQuery(ddn, belief, action, observation, accepted=accepted, budget=budget, p_estimate=p_estimate)
    schedule = make_schedule(schedule)
    [(samples, stats)] = sample_many(
        [q], schedule=schedule, backend=backend, rng=rng, max_queries=max_queries, **options
    )
    gates = executed_resources(q, stats, target=options.get("target", getattr(backend, "target", None)),
                               opt=options.get("opt", getattr(backend, "opt", 1)),
                               cache=options.get("cache", getattr(backend, "cache", None)), schedule=schedule)
    return samples, replace(stats, cx=gates.cx)
