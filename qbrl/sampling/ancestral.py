"""Ancestral, direct and rejection sampling of the two-slice network, and the checks and tables
every belief-update sampler shares (stop rules, impossible evidence, cumulative CPT rows)."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..derived import DerivedCache
from ..evaluations import draw_evaluations
from ..exact import (
    evidence_probability,
    impossible_evidence,
    slice_variables,
)
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..stats import SamplingStats
from .loop import QueryDrawer

__all__ = ["sample_columns", "direct_sample", "rejection_sample", "empirical_belief", "DEFAULT_MAX_QUERIES",
           "structurally_impossible", "check_stop_rule"]

DEFAULT_MAX_QUERIES = 10**7
_CACHE = DerivedCache("sampling")


def sample_columns(ddn: DynamicDecisionNetwork) -> tuple[str, ...]:
    """Column names of :func:`direct_sample`'s output."""
    return ddn.states + ddn.next_states + ddn.observations + ddn.rewards


class _Plan:
    """Per-(network, action, variables) sampling tables: cumulative CPT rows and row strides."""

    def __init__(self, ddn: DynamicDecisionNetwork, a: int, names: tuple[str, ...]):
        self.names = names  # sampled non-state variables, topological order
        col = {n: i for i, n in enumerate(ddn.states + names)}
        self.col = col
        self.steps = []
        self.probs: list[np.ndarray] = []  # (rows, card) CPT rows, for likelihood weights
        for n in names:
            parents, table = ddn.cpt_given_action(n, a)
            card = table.shape[-1]
            cum = np.cumsum(table.reshape(-1, card), axis=1)[:, : card - 1]  # (rows, card-1)
            cards = table.shape[:-1]
            strides = [int(math.prod(cards[i + 1 :])) for i in range(len(cards))]
            self.steps.append((col[n], [col[p] for p in parents], strides, np.ascontiguousarray(cum)))
            self.probs.append(np.ascontiguousarray(table.reshape(-1, card)))

    def draw(self, belief_cdf: np.ndarray, shape: tuple[int, ...], n: int, gen: np.random.Generator,
             evidence: dict[int, int] | None = None):
        """``n`` ancestral samples ``(n, states + names)``; with ``evidence`` ({column: value}) those
        columns are clamped and ``(samples, weights)`` returned, the weight of a sample being the
        product of its evidence CPT entries (likelihood weighting)."""
        out = np.empty((n, len(self.col)), dtype=np.int64)  # (n, states + names)
        weights = np.ones(n) if evidence is not None else None
        joint = np.searchsorted(belief_cdf, gen.random(n), side="right")
        np.minimum(joint, belief_cdf.size - 1, out=joint)  # guard rounding at the top end
        if len(shape) == 1:
            out[:, 0] = joint
        else:
            out[:, : len(shape)] = np.stack(np.unravel_index(joint, shape), axis=1)
        u = gen.random((n, len(self.steps)))
        for j, (c, pcols, strides, cum) in enumerate(self.steps):
            if pcols:
                rows = out[:, pcols[0]] * strides[0]
                for pc, st in zip(pcols[1:], strides[1:]):
                    rows = rows + out[:, pc] * st
            else:
                rows = np.zeros(n, dtype=np.int64)
            if evidence is not None and c in evidence:
                v = evidence[c]
                out[:, c] = v
                weights *= self.probs[j][rows, v]
                continue
            if cum.shape[1] == 1:
                out[:, c] = u[:, j] >= cum[rows, 0]
            else:
                out[:, c] = (u[:, j, None] >= cum[rows]).sum(axis=1)
        return out if evidence is None else (out, weights)


def _plan(ddn: DynamicDecisionNetwork, a: int, names: tuple[str, ...]) -> _Plan:
    return _CACHE.get(ddn, ("sampling.plan", a, names), lambda: _Plan(ddn, a, names))


def _cdf(b: np.ndarray) -> np.ndarray:
    """Cumulative of a validated belief, exactly 1 from its last non-zero entry on."""
    flat = b.reshape(-1)
    cdf = np.cumsum(flat)
    cdf[int(np.flatnonzero(flat)[-1]) :] = 1.0
    return cdf


def direct_sample(
    ddn: DynamicDecisionNetwork, belief: Any, action: Any, n: int, *, rng: RngLike = None
) -> tuple[np.ndarray, SamplingStats]:
    """``n`` ancestral samples of the two-slice network given ``belief`` and ``action``.

    Returns ``(samples, stats)``; samples ``(n, len(sample_columns(ddn)))`` of value indices.
    """
    if int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative int, got {n!r}")
    t0 = time.perf_counter()
    a = ddn.action_index(action)
    names = tuple(x for x in ddn.topological_order if x not in ddn.states and x not in ddn.actions)
    plan = _plan(ddn, a, names)
    out = plan.draw(_cdf(ddn.validate_belief(belief)), ddn.state_shape, int(n), as_generator(rng))
    order = [plan.col[c] for c in sample_columns(ddn)]
    samples = out[:, order]
    return samples, SamplingStats.classical(queries=int(n), accepted=int(n), wall_s=time.perf_counter() - t0)


def check_stop_rule(accepted: Any, budget: Any) -> int:
    """The one check of the two stop rules: exactly one of ``accepted`` (samples to accept) and
    ``budget`` (queries to spend), a non-negative int. Returns it."""
    if (accepted is None) == (budget is None):
        raise ValueError("give exactly one of accepted= (samples to accept) or budget= (queries to spend)")
    target = accepted if accepted is not None else budget
    what = "accepted" if accepted is not None else "budget"
    if isinstance(target, bool) or not isinstance(target, (int, np.integer, float)) or int(target) != target or target < 0:
        raise ValueError(f"{what} must be a non-negative int, got {target!r}")
    return int(target)


def structurally_impossible(ddn: DynamicDecisionNetwork, a: int, wanted: dict[str, int]) -> bool:
    """True if some observation's wanted value has probability 0 in every CPT row."""
    for name, v in wanted.items():
        _, table = ddn.cpt_given_action(name, a)
        if not np.any(table[..., v] > 0):
            return True
    return False


def _evidence_query(ddn, belief, action, observation, accepted, budget, max_queries):
    """The checks and tables of one belief-update query (rejection and weighted sampling):
    ``(a, o, belief cdf, wanted observation values, exact P(o | b, a) or None, sampling plan)``.
    Raises for bad stop rules and for evidence known to be impossible."""
    check_stop_rule(accepted, budget)
    if int(max_queries) != max_queries or max_queries < 1:
        raise ValueError(f"max_queries must be a positive int, got {max_queries!r}")
    if budget is not None and budget > max_queries:
        raise ValueError(f"budget={budget} exceeds max_queries={max_queries}")
    a = ddn.action_index(action)
    o = ddn.observation_index(observation)
    b = ddn.validate_belief(belief)
    wanted = ddn.observation_values(o)
    # exact P(o | b, a) (one contraction without a dense kernel): it sizes the numpy batches and
    # refuses impossible evidence before sampling; the counted queries do not depend on it
    p_exact = evidence_probability(ddn, b, a, o)
    if p_exact == 0.0 or structurally_impossible(ddn, a, wanted):
        raise impossible_evidence(ddn, a, o)
    return a, o, _cdf(b), wanted, p_exact, _plan(ddn, a, slice_variables(ddn))


def rejection_sample(
    ddn: DynamicDecisionNetwork,
    belief: Any,
    action: Any,
    observation: Any,
    *,
    accepted: int | None = None,
    budget: int | None = None,
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
) -> tuple[np.ndarray, SamplingStats]:
    """Samples of S_{t+1} given (belief, action, observation) by classical rejection sampling.

    Stop rules (give exactly one): ``accepted=l`` draws until l samples match the observation,
    counting queries up to the l-th acceptance; ``budget=Q`` draws exactly Q samples and returns
    those that matched (possibly none). ``max_queries`` always caps the work: reaching it raises
    :class:`qbrl.BudgetExhausted` carrying the stats and samples so far. If P(o | b, a) = 0 is
    known exactly (dense networks, or a zero CPT column) :class:`qbrl.ImpossibleEvidence` is
    raised before sampling.

    Returns ``(samples, stats)`` with samples ``(n, len(ddn.next_states))`` in ``ddn.next_states``
    order.
    """
    t0 = time.perf_counter()
    gen = as_generator(rng)
    query = _evidence_query(ddn, belief, action, observation, accepted, budget, max_queries)
    drawer = _RejectionChunks(ddn, query, accepted, gen, t0)
    queries = drawer.run(budget, max_queries)
    return drawer.samples(), drawer.stats(queries)


class _RejectionChunks(QueryDrawer):
    """Rejection sampling's chunks of one query: ancestral draws of the slice, kept where every
    observation variable has its wanted value."""

    what = "rejection sampling"

    def __init__(self, ddn, query, accepted, gen, t0):
        a, o, self.cdf, wanted, self.p_exact, self.plan = query
        super().__init__(ddn, a, o, accepted)
        self.gen, self.t0 = gen, t0
        self.ocols = [self.plan.col[n] for n in ddn.observations]
        self.ovals = np.array([wanted[n] for n in ddn.observations])
        self.qcols = [self.plan.col[n] for n in ddn.next_states]
        self.got = 0
        self.chunks: list[np.ndarray] = []

    def progress_one(self, queries):
        got = self.got
        p_hat = self.p_exact if self.p_exact else (got / queries if got else 0.0)
        return self.accepted - got, p_hat

    def draw_one(self, size):
        out = self.plan.draw(self.cdf, self.ddn.state_shape, size, self.gen)
        hit = np.flatnonzero(np.all(out[:, self.ocols] == self.ovals, axis=1))
        if self.accepted is not None and hit.size >= self.accepted - self.got:
            hit = hit[: self.accepted - self.got]
            size = int(hit[-1]) + 1  # sequential semantics: stop at the l-th acceptance
        self.got += hit.size
        self.chunks.append(out[hit][:, self.qcols])
        return size

    def unmet_one(self):
        return self.accepted - self.got != 0

    def shortfall(self, i):
        return f"{self.got} of {self.accepted} samples accepted"

    def samples(self):
        return np.concatenate(self.chunks) if self.chunks else np.empty((0, len(self.qcols)), dtype=np.int64)

    def stats(self, queries):
        return SamplingStats.classical(queries=queries, accepted=self.got, wall_s=time.perf_counter() - self.t0,
                                       evaluations=queries * draw_evaluations(self.ddn, self.a))


def empirical_belief(ddn: DynamicDecisionNetwork, samples: np.ndarray) -> np.ndarray:
    """The empirical belief b_l of state samples ``(l, len(ddn.states))``; shape ``state_shape``.

    Raises ``ValueError`` for zero samples (an empirical belief needs at least one).
    """
    s = np.asarray(samples, dtype=np.int64)
    if s.ndim != 2 or s.shape[1] != len(ddn.states):
        raise ValueError(f"samples must have shape (l, {len(ddn.states)}), got {s.shape}")
    if s.shape[0] == 0:
        raise ValueError("an empirical belief needs at least one sample")
    joint = np.ravel_multi_index(tuple(s.T), ddn.state_shape)
    counts = np.bincount(joint, minlength=ddn.n_states).astype(float)
    return (counts / counts.sum()).reshape(ddn.state_shape)
