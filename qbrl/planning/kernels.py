"""Vectorised sampling kernels of the planner's belief estimators (:mod:`qbrl.planning.belief`).

Each kernel answers a batch of belief-update queries ``(node[i], action[i], observation[i])``
and returns plain arrays, never records: classical rejection sampling (``rejection_dense`` over
the dense tables, ``rejection_generic`` per query through :mod:`qbrl.sampling`) and likelihood
weighting (``weighted_dense``, ``weighted_generic``) and the evidence-aware proposal
(``proposal_dense``, or ``weighted_generic`` with ``sampler=proposal_sample``). Stop rules: ``accepted`` acceptances (or an
effective sample size of ``accepted`` for weighting), or exactly ``budgets[i]`` queries.
"""

from __future__ import annotations

import numpy as np

from ..errors import BudgetExhausted
from ..exact import impossible_evidence
from ..sampling import rejection_sample, weighted_sample
from ..stats import SamplingStats
from .tables import RowSampler

__all__ = ["rejection_dense", "rejection_generic", "weighted_dense", "weighted_generic", "proposal_dense"]

_MAX_BATCH = 1 << 20


def rejection_dense(tables, beliefs, node, action, observation, *, accepted, budgets, gen,
                     max_queries, ddn, states=None):
    """Vectorised classical rejection sampling of many queries; returns (counts (q, S), spent (q,))."""
    q, S = node.size, tables.n_states
    p = np.einsum("qs,qs->q", beliefs[node], tables.O[action, :, observation])
    bad = np.flatnonzero(~(p > 0))
    if bad.size:
        raise impossible_evidence(ddn, int(action[bad[0]]), int(observation[bad[0]]))
    states = states or RowSampler(beliefs)
    by_count = accepted is not None
    target = np.full(q, accepted, dtype=np.int64) if by_count else np.asarray(budgets, dtype=np.int64)
    got = np.zeros(q, dtype=np.int64)
    spent = np.zeros(q, dtype=np.int64)
    counts = np.zeros(q * S, dtype=np.int64)
    pending = np.flatnonzero(target > 0)
    while pending.size:
        room = max_queries - spent[pending]
        if by_count:
            need = target[pending] - got[pending]
            size = np.ceil(1.1 * need / p[pending]).astype(np.int64) + 16
        else:
            size = target[pending] - spent[pending]
        size = np.minimum(np.minimum(size, _MAX_BATCH), room)
        if np.any(size <= 0):
            i = int(pending[np.argmax(size <= 0)])
            raise BudgetExhausted(
                f"rejection sampling hit max_queries={max_queries} with {int(got[i])} of {int(target[i])} "
                f"samples accepted (observation {ddn.observation_labels[int(observation[i])]!r}, "
                f"action {ddn.action_labels[int(action[i])]!r})",
                stats=SamplingStats.classical(queries=int(spent.sum()), accepted=int(got.sum())),
            )
        seg = np.repeat(np.arange(pending.size), size)  # position in `pending` of every draw
        qid = pending[seg]
        u = gen.random((3, seg.size))
        s = states.draw(node[qid], u[0])
        a = action[qid]
        s2 = tables.transition_sampler.draw(a * S + s, u[1])
        acc = u[2] < tables.Z[a, s, s2, observation[qid]]
        add = size.copy()
        if by_count:
            starts = np.concatenate(([0], np.cumsum(size)[:-1]))
            csum = np.cumsum(acc)
            before = np.where(starts > 0, csum[starts - 1], 0)
            rank = csum - before[seg]  # acceptances so far within the query's draws
            need_rep = need[seg]
            keep = acc & (rank <= need_rep)
            done = np.flatnonzero(acc & (rank == need_rep))
            add[seg[done]] = done - starts[seg[done]] + 1  # queries up to the l-th acceptance
        else:
            keep = acc
        counts += np.bincount(qid[keep] * S + s2[keep], minlength=q * S)
        got += np.bincount(qid[keep], minlength=q)
        spent[pending] += add
        left = (got[pending] < target[pending]) if by_count else (spent[pending] < target[pending])
        pending = pending[left]
    return counts.reshape(q, S), spent


def rejection_generic(ddn, beliefs, node, action, observation, *, accepted, budgets, gen, max_queries):
    q, S = node.size, ddn.n_states
    counts = np.zeros((q, S), dtype=np.int64)
    spent = np.zeros(q, dtype=np.int64)
    parts = []
    for i in range(q):
        b = beliefs[node[i]].reshape(ddn.state_shape)
        kw = {"accepted": accepted} if accepted is not None else {"budget": int(budgets[i])}
        x, st = rejection_sample(ddn, b, int(action[i]), int(observation[i]), rng=gen,
                                 max_queries=max_queries, **kw)
        if x.shape[0]:
            counts[i] = np.bincount(np.ravel_multi_index(tuple(x.T), ddn.state_shape), minlength=S)
        spent[i] = st.queries
        parts.append(st)
    return counts, spent, tuple(parts)




def weighted_dense(tables, beliefs, node, action, observation, *, accepted, budgets, gen, max_queries, ddn,
                   states=None):
    """Vectorised likelihood weighting of many queries: s ~ b, s' ~ T(s, a), weight P(o | s, s', a).

    Returns ``(mass (q, S), spent (q,), nonzero (q,), ess (q,), distinct (q,))``: the weight on
    each s', the draws, the draws with positive weight, the effective sample size (Σw)²/Σw² and
    the distinct slice-t states drawn, per query.
    """
    S = tables.n_states

    def draw(qid, a, s, u):
        s2 = tables.transition_sampler.draw(a * S + s, u)
        return s2, tables.Z[a, s, s2, observation[qid]]

    return _weighted_kernel(tables, beliefs, node, action, observation, draw, accepted=accepted, budgets=budgets,
                            gen=gen, max_queries=max_queries, ddn=ddn, states=states, what="likelihood weighting")


def proposal_dense(tables, beliefs, node, action, observation, *, accepted, budgets, gen, max_queries, ddn,
                   states=None):
    """Vectorised evidence-aware proposal of many queries: s ~ b, weight P(o | s, a) (the dense
    ``O``), s' ~ P(s' | s, a, o) (rows of ``K`` normalised). Returns as :func:`weighted_dense`."""
    S, n_obs = tables.n_states, tables.n_observations
    rows = tables.proposal_sampler

    def draw(qid, a, s, u):
        o = observation[qid]
        return rows.draw((a * S + s) * n_obs + o, u), tables.O[a, s, o]

    return _weighted_kernel(tables, beliefs, node, action, observation, draw, accepted=accepted, budgets=budgets,
                            gen=gen, max_queries=max_queries, ddn=ddn, states=states, what="the proposal update")


def _weighted_kernel(tables, beliefs, node, action, observation, draw, *, accepted, budgets, gen, max_queries,
                     ddn, states, what):
    """The batched draw loop of the weighted kernels; ``draw(qid, a, s, u)`` gives ``(s', w)``."""
    q, S = node.size, tables.n_states
    p = np.einsum("qs,qs->q", beliefs[node], tables.O[action, :, observation])
    bad = np.flatnonzero(~(p > 0))
    if bad.size:
        raise impossible_evidence(ddn, int(action[bad[0]]), int(observation[bad[0]]))
    states = states or RowSampler(beliefs)
    by_ess = accepted is not None
    target = np.full(q, accepted, dtype=np.int64) if by_ess else np.asarray(budgets, dtype=np.int64)
    s1 = np.zeros(q)
    s2 = np.zeros(q)
    spent = np.zeros(q, dtype=np.int64)
    nonzero = np.zeros(q, dtype=np.int64)
    mass = np.zeros(q * S)
    drawn = np.zeros(q * S, dtype=bool)  # which slice-t states each query drew
    pending = np.flatnonzero(target > 0)
    while pending.size:
        room = max_queries - spent[pending]
        if by_ess:
            ess = np.where(s2[pending] > 0, s1[pending] ** 2 / np.where(s2[pending] > 0, s2[pending], 1.0), 0.0)
            seen = spent[pending]
            rate = np.where(ess > 0, ess / np.maximum(seen, 1), p[pending])
            size = np.ceil(1.2 * (target[pending] - ess) / rate).astype(np.int64) + 16
        else:
            size = target[pending] - spent[pending]
        size = np.minimum(np.minimum(size, _MAX_BATCH), room)
        if np.any(size <= 0):
            i = int(pending[np.argmax(size <= 0)])
            raise BudgetExhausted(
                f"{what} hit max_queries={max_queries} with ESS "
                f"{(s1[i] ** 2 / s2[i] if s2[i] else 0.0):.3g} "
                f"of {int(target[i])} (observation {ddn.observation_labels[int(observation[i])]!r}, "
                f"action {ddn.action_labels[int(action[i])]!r})",
                stats=SamplingStats.weighted(queries=int(spent.sum()), nonzero=int(nonzero.sum()),
                                             ess=0.0),
            )
        seg = np.repeat(np.arange(pending.size), size)  # position in `pending` of every draw
        qid = pending[seg]
        u = gen.random((2, seg.size))
        s = states.draw(node[qid], u[0])
        a = action[qid]
        s2_, w = draw(qid, a, s, u[1])
        add = size.copy()
        keep = np.ones(seg.size, dtype=bool)
        starts = np.concatenate(([0], np.cumsum(size)[:-1]))
        if by_ess:
            c1, c2 = np.cumsum(w), np.cumsum(w * w)
            b1 = np.where(starts > 0, c1[starts - 1], 0.0)
            b2 = np.where(starts > 0, c2[starts - 1], 0.0)
            t1 = s1[qid] + c1 - b1[seg]  # running Σw and Σw² of each query
            t2 = s2[qid] + c2 - b2[seg]
            reach = (t2 > 0) & (t1 * t1 >= target[qid] * t2 * (1 - 1e-12))
            hit = np.flatnonzero(reach)
            first_seg, first = np.unique(seg[hit], return_index=True)
            stop = np.full(pending.size, np.iinfo(np.int64).max)
            stop[first_seg] = hit[first]
            keep = np.arange(seg.size) <= stop[seg]
            add[first_seg] = hit[first] - starts[first_seg] + 1  # queries up to the draw reaching ESS = l
        wk = np.where(keep, w, 0.0)
        mass += np.bincount(qid * S + s2_, weights=wk, minlength=q * S)
        s1 += np.bincount(qid, weights=wk, minlength=q)
        s2 += np.bincount(qid, weights=wk * wk, minlength=q)
        nonzero += np.bincount(qid[keep & (w > 0)], minlength=q)
        drawn[(qid * S + s)[keep]] = True
        spent[pending] += add
        if by_ess:
            ess = np.where(s2[pending] > 0, s1[pending] ** 2 / np.where(s2[pending] > 0, s2[pending], 1.0), 0.0)
            left = ess < target[pending] * (1 - 1e-12)
        else:
            left = spent[pending] < target[pending]
        pending = pending[left]
    ess = np.where(s2 > 0, s1 ** 2 / np.where(s2 > 0, s2, 1.0), 0.0)
    return mass.reshape(q, S), spent, nonzero, np.minimum(ess, nonzero), drawn.reshape(q, S).sum(axis=1)


def weighted_generic(ddn, beliefs, node, action, observation, *, accepted, budgets, gen, max_queries,
                     sampler=weighted_sample):
    """Per-query weighted sampling through :mod:`qbrl.sampling` (``sampler``: ``weighted_sample``
    or ``proposal_sample``); returns ``(mass, spent, nonzero, ess, parts)``."""
    q, S = node.size, ddn.n_states
    mass = np.zeros((q, S))
    spent = np.zeros(q, dtype=np.int64)
    nonzero = np.zeros(q, dtype=np.int64)
    ess = np.zeros(q)
    parts = []
    for i in range(q):
        b = beliefs[node[i]].reshape(ddn.state_shape)
        kw = {"accepted": accepted} if accepted is not None else {"budget": int(budgets[i])}
        x, w, st = sampler(ddn, b, int(action[i]), int(observation[i]), rng=gen, max_queries=max_queries, **kw)
        if x.shape[0]:
            mass[i] = np.bincount(np.ravel_multi_index(tuple(x.T), ddn.state_shape), weights=w, minlength=S)
        spent[i], nonzero[i], ess[i] = st.queries, st.accepted, st.ess
        parts.append(st)
    return mass, spent, nonzero, ess, tuple(parts)
