"""Per-query bookkeeping of one :func:`qbrl.quantum.sample_many` call: a query's slots and
schedule state (:class:`QueryRun`), the attempts it makes in a round (:class:`Item`, planned as a
stream, look-ahead or slot-wise round) and how their outcomes are charged. See
:mod:`qbrl.quantum.engine` for the round-synchronous algorithm these pieces make up.
"""

from __future__ import annotations

import math

import numpy as np

from ..stats import SamplingStats
from .costs import acceptance_probability, cost_limit
from .queries import BeliefQuery

__all__ = ["QueryRun", "Item", "plan", "finish", "distinct_counts", "MAX_STREAM", "MAX_AHEAD"]

class QueryRun:
    """Mutable per-query bookkeeping during one call."""

    def __init__(self, q: BeliefQuery, schedule, max_queries: int):
        self.q = q
        if schedule.exact_p:  # the Oracle schedule: exact P(e), whatever was estimated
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


def distinct_counts(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct values of a small non-negative int array and their counts (np.unique, faster)."""
    c = np.bincount(k)
    ks = np.flatnonzero(c)
    return ks, c[ks]


class Item:
    """A query's attempts in one round: Grover powers ``k`` (one per attempt); ``ahead`` > 0: each
    slot of ``idx`` has ``ahead`` consecutive attempts (``k`` is slot-major)."""

    __slots__ = ("k", "idx", "stream", "cost", "ahead", "ks", "cs")

    def __init__(self, k: np.ndarray, idx: np.ndarray | None, stream: bool, ahead: int = 0):
        self.k, self.idx, self.stream, self.ahead = k, idx, stream, ahead
        self.ks, self.cs = distinct_counts(k)  # distinct k and their attempts, computed once
        self.cost = int(((2 * self.ks + 1) * self.cs).sum())


MAX_STREAM = 1 << 16  # attempts of one stream query in one round


def plan_stream(r: QueryRun, sched) -> Item | None:
    """Attempts of a query whose schedule shares one k: many i.i.d. attempts per round."""
    sk = sched.stream_k(r.state)
    if sk is None:
        return None
    pending = int(r.active.sum())
    if pending == 0:
        return None
    cost = 2 * sk + 1
    cap = MAX_STREAM
    limit = sched.stream_limit(r.state)  # a schedule that re-plans k per round caps its rounds
    if limit is not None:
        cap = max(1, min(cap, int(limit)))
    if r.left is not None:
        n = min(r.left // cost, cap)
        if n == 0:
            return None  # the remainder is spent slot-wise with clipped k
    else:
        acc = sched.stream_acceptance(r.state) or r.acc_estimate(sk)  # the schedule's own prediction first
        n = math.ceil(1.2 * pending / acc) + 8 if acc else pending * 2 ** min(r.stream_rounds, 12)
        n = min(n, cap, max(1, (r.max_queries - r.queries) // cost))
    r.stream_rounds += 1
    return Item(np.full(n, sk, dtype=np.int64), None, True)


def plan_slots(r: QueryRun, sched, gen) -> Item | None:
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
    return Item(k, idx, False)


MAX_AHEAD = 64  # attempts per sample in one look-ahead round


def ahead_depth(r: QueryRun, pending: int) -> int:
    """Attempts per pending sample this round: enough that all finish with probability ~7/8 if
    each attempt accepted with probability min(P̂(e), 1/2) (an estimate of 1 may be a small-sample
    one), and at least doubling with every look-ahead round the query has already had."""
    p = r.p_hint
    grow = 2 ** min(r.ahead_rounds, 6)
    if p and p > 0:
        d = math.ceil(math.log(1 / (8 * pending)) / math.log1p(-min(p, 0.5)))
    else:
        d = grow
    return int(min(max(d, grow, 1), MAX_AHEAD))


def plan_ahead(r: QueryRun, sched, gen) -> Item | None:
    """Look-ahead attempts (accepted mode, schedules with ``draw_ahead``); None to plan slot-wise."""
    if r.q.accepted is None:
        return None
    idx = np.flatnonzero(r.active)
    if idx.size == 0:
        return None
    idx = idx[: sched.concurrency(r.state, idx.size)]
    d = ahead_depth(r, idx.size)
    # never look past the growth an exponential search needs: m ~ 3/sqrt(P(e)) with an estimate,
    # else twice the rounds' doubling; deeper attempts would add circuits that are never reached
    m_cap = 3.0 / math.sqrt(min(r.p_hint, 0.5)) if r.p_hint else 2.0 ** (min(r.ahead_rounds, 9) + 1)
    d = min(d, sched.ahead_limit(r.state, idx, m_cap))
    if d < 2:
        return None
    k = sched.draw_ahead(r.state, idx, d, gen)
    if k is None:
        return None
    item = Item(k.reshape(-1), idx, False, ahead=d)
    if r.queries + item.cost > r.max_queries:
        return None  # near the cap, attempts go one at a time so the cap is exact
    r.ahead_rounds += 1
    return item


def finish_ahead(r: QueryRun, sched, item: Item, success: np.ndarray, vals: np.ndarray) -> None:
    d = item.ahead
    succ = success.reshape(-1, d)
    hit = succ.any(axis=1)
    first = np.where(hit, succ.argmax(axis=1), d - 1)  # index of the last attempt that counts
    used = np.arange(d)[None, :] <= first[:, None]
    rows = np.flatnonzero(hit)
    charge(r, item.k.reshape(-1, d)[used], accepted_k=item.k.reshape(-1, d)[rows, first[rows]])
    if hit.any():
        r.samples.append(vals.reshape(-1, d, vals.shape[1])[rows, first[rows]])
        r.n_acc += int(rows.size)
    sched.update_ahead(r.state, item.idx, np.where(hit, first, d), hit)
    r.active[item.idx[hit]] = False


def charge(r: QueryRun, k: np.ndarray, counts: tuple[np.ndarray, np.ndarray] | None = None,
            accepted_k: np.ndarray | None = None) -> None:
    """Charge the shots at powers ``k``; ``accepted_k``: the powers of those that accepted."""
    ks, cs = distinct_counts(k) if counts is None else counts
    if accepted_k is not None and accepted_k.size:
        for kv, c in zip(*(v.tolist() for v in distinct_counts(accepted_k))):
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


def finish_stream(r: QueryRun, sched, item: Item, success: np.ndarray, vals: np.ndarray) -> None:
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
    charge(r, item.k[:used], accepted_k=item.k[hits])
    if hits.size:
        r.samples.append(vals[hits])
        r.n_acc += int(hits.size)


def finish_slots(r: QueryRun, sched, item: Item, success: np.ndarray, vals: np.ndarray) -> None:
    charge(r, item.k, (item.ks, item.cs), accepted_k=item.k[success])
    if success.any():
        r.samples.append(vals[success])
        r.n_acc += int(success.sum())
    sched.update(r.state, item.idx, item.k, success)
    if r.q.accepted is not None:
        r.active[item.idx[success]] = False


def plan(r: QueryRun, sched, gen, ahead: bool) -> Item | None:
    """The query's attempts of the next round: a stream if its schedule shares one k, else
    look-ahead attempts where the executor's rounds are costly, else one attempt per slot."""
    return plan_stream(r, sched) or (plan_ahead(r, sched, gen) if ahead else None) or plan_slots(r, sched, gen)


def finish(r: QueryRun, sched, item: Item, success: np.ndarray, vals: np.ndarray) -> None:
    """Charge a round's attempts and keep its accepted samples (by the kind of round planned)."""
    r.jobs += 1
    r.pubs += item.ks.size
    if item.stream:
        finish_stream(r, sched, item, success, vals)
    elif item.ahead:
        finish_ahead(r, sched, item, success, vals)
    else:
        finish_slots(r, sched, item, success, vals)
