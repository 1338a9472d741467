"""Vectorised sampling kernels of the planner's belief estimators (:mod:`qbrl.planning.belief`).

Each kernel answers a batch of belief-update queries ``(node[i], action[i], observation[i])``
and returns plain arrays, never records: classical rejection sampling (``rejection_dense`` over
the dense tables, ``rejection_generic`` per query through :mod:`qbrl.sampling`) and likelihood
weighting (``weighted_dense``, ``weighted_generic``) and the evidence-aware proposal
(``proposal_dense``, or ``weighted_generic`` with ``sampler=proposal_sample``). Stop rules: ``accepted`` acceptances (or an
effective sample size of ``accepted`` for weighting), or exactly ``budgets[i]`` queries. The dense
kernels run the samplers' one draw loop (:func:`qbrl.sampling.loop.draw_loop`), a chunk of every
pending query's draws at a time.
"""

from __future__ import annotations

import numpy as np

from ..exact import impossible_evidence
from ..sampling import rejection_sample, weighted_sample
from ..sampling.loop import ChunkDrawer, draw_loop
from ..stats import SamplingStats
from .tables import RowSampler

__all__ = ["rejection_dense", "rejection_generic", "weighted_dense", "weighted_generic", "proposal_dense"]

_MAX_BATCH = 1 << 20


def rejection_dense(tables, beliefs, node, action, observation, *, accepted, budgets, gen,
                     max_queries, ddn, states=None):
    """Vectorised classical rejection sampling of many queries; returns (counts (q, S), spent (q,))."""
    drawer = _DenseRejection(tables, beliefs, node, action, observation, accepted=accepted, budgets=budgets,
                             gen=gen, ddn=ddn, states=states)
    spent = drawer.run(max_queries)
    return drawer.counts.reshape(node.size, tables.n_states), spent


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
    """The weighted kernels' run of the draw loop; ``draw(qid, a, s, u)`` gives ``(s', w)``."""
    drawer = _DenseWeighted(tables, beliefs, node, action, observation, draw, accepted=accepted, budgets=budgets,
                            gen=gen, ddn=ddn, states=states, what=what)
    return drawer.result(drawer.run(max_queries))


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


def _ess(s1: np.ndarray, s2: np.ndarray) -> np.ndarray:
    """Effective sample sizes (Σw)²/Σw² from the sums Σw, Σw² (0 where Σw² = 0)."""
    return np.where(s2 > 0, s1 ** 2 / np.where(s2 > 0, s2, 1.0), 0.0)


class _DenseQueries(ChunkDrawer):
    """The dense kernels' part of the draw loop (:func:`qbrl.sampling.loop.draw_loop`): queries
    ``(node[i], action[i], observation[i])`` over the dense tables, each chunk one vectorised draw
    of every pending query's draws. Refuses impossible evidence (P(o | b, a) = 0) at once."""

    def __init__(self, tables, beliefs, node, action, observation, *, accepted, budgets, gen, ddn, states):
        q = node.size
        self.p = np.einsum("qs,qs->q", beliefs[node], tables.O[action, :, observation])  # P(o | b, a)
        bad = np.flatnonzero(~(self.p > 0))
        if bad.size:
            raise impossible_evidence(ddn, int(action[bad[0]]), int(observation[bad[0]]))
        self.states = states or RowSampler(beliefs)
        self.tables, self.node, self.action, self.observation = tables, node, action, observation
        self.gen, self.ddn = gen, ddn
        self.by_accepted = accepted is not None
        self.target = np.full(q, accepted, dtype=np.int64) if self.by_accepted else np.asarray(budgets, dtype=np.int64)

    def run(self, max_queries) -> np.ndarray:
        """Draw every query to its stop rule; returns the draws spent per query."""
        return draw_loop(self, self.target, by_accepted=self.by_accepted, max_queries=max_queries,
                         max_batch=_MAX_BATCH)

    def where(self, i):
        return int(self.observation[i]), int(self.action[i])

    def chunk(self, pending, size, rows):
        """One chunk's draws: ``(seg, qid, u, s, a)``, the position in ``pending`` and the query of
        every draw, ``rows`` rows of uniforms, the slice-t states (from ``u[0]``) and actions."""
        seg = np.repeat(np.arange(pending.size), size)  # position in `pending` of every draw
        qid = pending[seg]
        u = self.gen.random((rows, seg.size))
        s = self.states.draw(self.node[qid], u[0])
        return seg, qid, u, s, self.action[qid]


def _starts(size: np.ndarray) -> np.ndarray:
    """Where each pending query's draws start in a chunk of ``size[j]`` draws each."""
    return np.concatenate(([0], np.cumsum(size)[:-1]))


class _DenseRejection(_DenseQueries):
    """Rejection sampling over the dense tables: s ~ b, s' ~ T(s, a), accepted with probability
    P(o | s, s', a); counts the accepted s' per query."""

    what = "rejection sampling"

    def __init__(self, tables, beliefs, node, action, observation, **kw):
        super().__init__(tables, beliefs, node, action, observation, **kw)
        self.got = np.zeros(node.size, dtype=np.int64)
        self.counts = np.zeros(node.size * tables.n_states, dtype=np.int64)

    def progress(self, pending, spent):
        return self.target[pending] - self.got[pending], self.p[pending]

    def draw(self, pending, size):
        S = self.tables.n_states
        seg, qid, u, s, a = self.chunk(pending, size, 3)
        s2 = self.tables.transition_sampler.draw(a * S + s, u[1])
        acc = u[2] < self.tables.Z[a, s, s2, self.observation[qid]]
        add = size.copy()
        keep = acc
        if self.by_accepted:
            keep = self._first_acceptances(pending, size, seg, acc, add)
        self.counts += np.bincount(qid[keep] * S + s2[keep], minlength=self.counts.size)
        self.got += np.bincount(qid[keep], minlength=self.got.size)
        return add

    def _first_acceptances(self, pending, size, seg, acc, add):
        """The draws kept: each query's acceptances up to the one it needs; ``add`` (the draws
        spent) is cut to the draw of that acceptance."""
        need = self.target[pending] - self.got[pending]
        starts = _starts(size)
        csum = np.cumsum(acc)
        before = np.where(starts > 0, csum[starts - 1], 0)
        rank = csum - before[seg]  # acceptances so far within the query's draws
        need_rep = need[seg]
        done = np.flatnonzero(acc & (rank == need_rep))
        add[seg[done]] = done - starts[seg[done]] + 1  # queries up to the l-th acceptance
        return acc & (rank <= need_rep)

    def unmet(self, pending):
        return self.got[pending] < self.target[pending]

    def shortfall(self, i):
        return f"{int(self.got[i])} of {int(self.target[i])} samples accepted"

    def so_far(self, spent):
        return {"stats": SamplingStats.classical(queries=int(spent.sum()), accepted=int(self.got.sum()))}


class _DenseWeighted(_DenseQueries):
    """A weighted kernel over the dense tables: ``pair(qid, a, s, u)`` gives each draw's
    ``(s', w)``; sums the weight on each s', Σw and Σw² per query."""

    factor = 1.2

    def __init__(self, tables, beliefs, node, action, observation, pair, *, what, **kw):
        super().__init__(tables, beliefs, node, action, observation, **kw)
        q, S = node.size, tables.n_states
        self.pair, self.what = pair, what
        self.s1 = np.zeros(q)
        self.s2 = np.zeros(q)
        self.nonzero = np.zeros(q, dtype=np.int64)
        self.mass = np.zeros(q * S)
        self.drawn = np.zeros(q * S, dtype=bool)  # which slice-t states each query drew

    def progress(self, pending, spent):
        ess = _ess(self.s1[pending], self.s2[pending])
        rate = np.where(ess > 0, ess / np.maximum(spent[pending], 1), self.p[pending])
        return self.target[pending] - ess, rate

    def draw(self, pending, size):
        q, S = self.node.size, self.tables.n_states
        seg, qid, u, s, a = self.chunk(pending, size, 2)
        s2_, w = self.pair(qid, a, s, u[1])
        add = size.copy()
        keep = np.ones(seg.size, dtype=bool)
        if self.by_accepted:
            keep = self._until_ess(pending, size, seg, qid, w, add)
        wk = np.where(keep, w, 0.0)
        self.mass += np.bincount(qid * S + s2_, weights=wk, minlength=q * S)
        self.s1 += np.bincount(qid, weights=wk, minlength=q)
        self.s2 += np.bincount(qid, weights=wk * wk, minlength=q)
        self.nonzero += np.bincount(qid[keep & (w > 0)], minlength=q)
        self.drawn[(qid * S + s)[keep]] = True
        return add

    def _until_ess(self, pending, size, seg, qid, w, add):
        """The draws kept: each query's draws up to the first that brings its ESS to the target;
        ``add`` (the draws spent) is cut there."""
        starts = _starts(size)
        c1, c2 = np.cumsum(w), np.cumsum(w * w)
        b1 = np.where(starts > 0, c1[starts - 1], 0.0)
        b2 = np.where(starts > 0, c2[starts - 1], 0.0)
        t1 = self.s1[qid] + c1 - b1[seg]  # running Σw and Σw² of each query
        t2 = self.s2[qid] + c2 - b2[seg]
        hit = np.flatnonzero((t2 > 0) & (t1 * t1 >= self.target[qid] * t2 * (1 - 1e-12)))
        first_seg, first = np.unique(seg[hit], return_index=True)
        stop = np.full(pending.size, np.iinfo(np.int64).max)
        stop[first_seg] = hit[first]
        add[first_seg] = hit[first] - starts[first_seg] + 1  # queries up to the draw reaching ESS = l
        return np.arange(seg.size) <= stop[seg]

    def unmet(self, pending):
        return _ess(self.s1[pending], self.s2[pending]) < self.target[pending] * (1 - 1e-12)

    def shortfall(self, i):
        s1, s2 = self.s1[i], self.s2[i]
        return f"ESS {(s1 ** 2 / s2 if s2 else 0.0):.3g} of {int(self.target[i])}"

    def so_far(self, spent):
        return {"stats": SamplingStats.weighted(queries=int(spent.sum()), nonzero=int(self.nonzero.sum()), ess=0.0)}

    def result(self, spent):
        """``(mass (q, S), spent, nonzero, ess, distinct)`` (:func:`weighted_dense`)."""
        q, S = self.node.size, self.tables.n_states
        ess = _ess(self.s1, self.s2)
        return (self.mass.reshape(q, S), spent, self.nonzero, np.minimum(ess, self.nonzero),
                self.drawn.reshape(q, S).sum(axis=1))
