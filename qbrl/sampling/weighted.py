"""The weighted belief-update samplers: likelihood weighting (:func:`weighted_sample`) and the
evidence-aware proposal (:func:`proposal_sample`), their chunks of the one draw loop
(:mod:`qbrl.sampling.loop`), and their estimates (:func:`effective_sample_size`,
:func:`weighted_belief`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..evaluations import draw_evaluations, proposal_evaluations
from ..exact import (
    next_given_states,
)
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..stats import SamplingStats
from .ancestral import DEFAULT_MAX_QUERIES, _evidence_query
from .loop import QueryDrawer

__all__ = ["weighted_sample", "proposal_sample", "weighted_belief", "effective_sample_size"]


def effective_sample_size(weights: Any) -> float:
    """ESS = (Σw)² / Σw² of non-negative ``weights`` (0 when every weight is 0)."""
    w = np.asarray(weights, dtype=float).reshape(-1)
    s2 = float(np.dot(w, w))
    return float(w.sum()) ** 2 / s2 if s2 > 0 else 0.0


def _first_reaching(s1: np.ndarray, s2: np.ndarray, target: int) -> int | None:
    """First index i with s1[i]² >= target · s2[i] (ESS reached), or None."""
    hit = np.flatnonzero((s2 > 0) & (s1 * s1 >= target * s2 * (1 - 1e-12)))
    return int(hit[0]) if hit.size else None


def weighted_sample(
    ddn: DynamicDecisionNetwork,
    belief: Any,
    action: Any,
    observation: Any,
    *,
    accepted: int | None = None,
    budget: int | None = None,
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
) -> tuple[np.ndarray, np.ndarray, SamplingStats]:
    """Weighted samples of S_{t+1} given (belief, action, observation): likelihood weighting.

    Each query draws s ~ belief and every non-evidence variable of the slice ancestrally (s' from
    the transition), clamps the observation variables to ``observation`` and weights the sample by
    the product of their CPT entries, P(o | parents). The self-normalised weighted particles
    estimate the posterior (:func:`weighted_belief`); their effective sample size
    ESS = (Σw)²/Σw² (:func:`effective_sample_size`) is what a fair cost comparison divides by:
    near-deterministic observations give ESS ≈ n · P(o), noisy ones ESS close to n.

    Stop rules (give exactly one): ``accepted=l`` draws until ESS >= l, counting queries up to the
    first draw that reaches it; ``budget=Q`` draws exactly Q samples (ESS possibly 0).
    ``max_queries`` caps the work (:class:`qbrl.BudgetExhausted`, with the stats so far); an
    observation known to be impossible raises :class:`qbrl.ImpossibleEvidence` before sampling.

    Returns ``(particles, weights, stats)``: the draws with positive weight, particles
    ``(n, len(ddn.next_states))`` in ``ddn.next_states`` order, weights ``(n,)`` (unnormalised),
    and ``stats`` (``SamplingStats.weighted``: queries = draws, accepted = positive weights,
    ``ess``).

    >>> import qbrl
    >>> tiger = qbrl.load("tiger")
    >>> x, w, st = weighted_sample(tiger, tiger.initial_belief(), "listen", "hear-door-1", budget=100, rng=0)
    >>> st.queries, st.accepted == x.shape[0] == w.shape[0], 0 < st.ess <= st.accepted
    (100, True, True)
    """
    t0 = time.perf_counter()
    gen = as_generator(rng)
    a, o, cdf, wanted, p_exact, plan = _evidence_query(ddn, belief, action, observation, accepted, budget,
                                                       max_queries)
    evidence = {plan.col[n]: int(wanted[n]) for n in ddn.observations}
    qcols = [plan.col[n] for n in ddn.next_states]

    def draw(size: int) -> tuple[np.ndarray, np.ndarray]:
        out, w = plan.draw(cdf, ddn.state_shape, size, gen, evidence)
        return out[:, qcols], w

    per_draw = draw_evaluations(ddn, a, "weighted")
    drawer = _WeightedChunks(ddn, a, o, draw, accepted=accepted, p_exact=p_exact, what="likelihood weighting",
                             backend="weighted", t0=t0, evaluations=lambda queries: queries * per_draw)
    return drawer.result(drawer.run(budget, max_queries))


def proposal_sample(
    ddn: DynamicDecisionNetwork,
    belief: Any,
    action: Any,
    observation: Any,
    *,
    accepted: int | None = None,
    budget: int | None = None,
    rng: RngLike = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
) -> tuple[np.ndarray, np.ndarray, SamplingStats]:
    """Weighted samples of S_{t+1} by the evidence-aware ("optimal proposal") particle update.

    Each draw takes s ~ belief, weights it by P(o | s, a) = Σ_s' P(s' | s, a) P(o | s', a) and
    draws s' ~ P(s' | s, a, o). The weight and the conditional come from eliminating the
    unobserved next-slice variables given s and o (:func:`qbrl.exact.next_given_states`: the
    dense kernel's rows where the network has one, else a batched contraction of the factored
    CPTs), once per distinct s of the call. Unlike likelihood weighting, the weights do not
    depend on s', so a next state that mixes fast (mix = 1: P(o | s, a) constant) gives exact
    posterior samples at one draw each; a static state gives rejection's rate P(o | b, a).

    Stop rules, returns and errors as :func:`weighted_sample` (``accepted=l``: draw until
    ESS >= l; ``budget=Q``: exactly Q draws). ``stats.backend`` is ``"proposal"``; ``queries``
    counts draws; ``evaluations`` the draws' lookups plus one elimination per distinct s
    (:func:`qbrl.evaluations.proposal_evaluations`). It needs CPT values, not only samples.

    >>> import qbrl
    >>> tiger = qbrl.load("tiger")
    >>> x, w, st = proposal_sample(tiger, tiger.initial_belief(), "listen", "hear-door-1", accepted=10, rng=0)
    >>> st.backend, st.ess >= 10, st.queries >= 10, st.evaluations > 0
    ('proposal', True, True, True)
    """
    t0 = time.perf_counter()
    gen = as_generator(rng)
    a, o, cdf, wanted, p_exact, _ = _evidence_query(ddn, belief, action, observation, accepted, budget, max_queries)
    draws = _ProposalDraws(ddn, a, o, cdf, gen)
    per_draw = draw_evaluations(ddn, a, "proposal")
    per_state = proposal_evaluations(ddn, a)
    drawer = _WeightedChunks(ddn, a, o, draws, accepted=accepted, p_exact=p_exact, what="the proposal update",
                             backend="proposal", t0=t0,
                             evaluations=lambda queries: queries * per_draw + draws.distinct() * per_state,
                             first=2 * (accepted or 0) + 16)  # its weights rarely vanish: start small
    return drawer.result(drawer.run(budget, max_queries))


class _ProposalDraws:
    """The proposal's draws of one query: calling it with ``size`` gives ``(particles, weights)``. The
    conditional tables P(s' | s, a, o) and weights P(o | s, a) grow by the distinct s drawn."""

    def __init__(self, ddn: DynamicDecisionNetwork, a: int, o: int, cdf: np.ndarray, gen: np.random.Generator):
        self.ddn, self.a, self.o, self.cdf, self.gen = ddn, a, o, cdf, gen
        self.slot = np.full(ddn.n_states, -1, dtype=np.int64)  # joint s -> row of the conditional tables
        self.weights: list[np.ndarray] = []
        self.cums: list[np.ndarray] = []
        self.flat = np.empty(0)
        self.wvec = np.empty(0)

    def distinct(self) -> int:
        """The distinct slice-t states drawn so far (one elimination each)."""
        return int((self.slot >= 0).sum())

    def _add(self, new: np.ndarray) -> None:
        """Rows of the conditional tables for the new states ``new``."""
        rows = next_given_states(self.ddn, self.a, self.o, new)  # (m, S') = P(s', o | s, a)
        w = rows.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            c = np.cumsum(rows, axis=1) / w[:, None]
        c[~(w > 0)] = 1.0
        c[:, -1] = 1.0
        self.slot[new] = self.wvec.size + np.arange(new.size)
        self.weights.append(w)
        self.cums.append(c)
        allc = np.concatenate(self.cums)
        self.flat = (allc + np.arange(allc.shape[0])[:, None]).reshape(-1)
        self.wvec = np.concatenate(self.weights)

    def __call__(self, size: int) -> tuple[np.ndarray, np.ndarray]:
        cdf, S, shape = self.cdf, self.ddn.n_states, self.ddn.state_shape
        s = np.minimum(np.searchsorted(cdf, self.gen.random(size), side="right"), cdf.size - 1)
        new = np.unique(s[self.slot[s] < 0])
        if new.size:
            self._add(new)
        r = self.slot[s]
        s2 = np.searchsorted(self.flat, r + self.gen.random(size), side="right") - r * S
        s2 = np.clip(s2, 0, S - 1)
        x = np.stack(np.unravel_index(s2, shape), axis=1) if shape else s2[:, None]
        return x.astype(np.int64), self.wvec[r]


class _WeightedChunks(QueryDrawer):
    """The chunks of the weighted samplers: ``draw(size)`` gives ``(particles, weights)``; the
    ``accepted`` rule stops at ESS >= ``accepted`` (queries up to the first draw that reaches it).
    Without a rate to go by, the chunks grow from ``first`` draws by 4x while the ESS is 0."""

    factor = 1.2

    def __init__(self, ddn, a, o, draw, *, accepted, p_exact, what, backend, t0, evaluations, first=1024):
        super().__init__(ddn, a, o, accepted)
        self.draws, self.p_exact, self.what, self.backend = draw, p_exact, what, backend
        self.t0, self.evaluations, self.first = t0, evaluations, first
        self.xs: list[np.ndarray] = []
        self.ws: list[np.ndarray] = []
        self.s1 = self.s2 = 0.0

    def ess(self) -> float:
        return self.s1 * self.s1 / self.s2 if self.s2 > 0 else 0.0

    def progress_one(self, queries):
        ess = self.ess()
        rate = ess / queries if ess > 0 else (self.p_exact or 0.0)
        return self.accepted - ess, rate

    def draw_one(self, size):
        x, w = self.draws(size)
        if self.accepted is not None:
            stop = _first_reaching(self.s1 + np.cumsum(w), self.s2 + np.cumsum(w * w), self.accepted)
            if stop is not None:
                x, w, size = x[: stop + 1], w[: stop + 1], stop + 1
        self.s1 += float(w.sum())
        self.s2 += float(np.dot(w, w))
        keep = w > 0
        self.xs.append(x[keep])
        self.ws.append(w[keep])
        return size

    def unmet_one(self):
        return self.ess() < self.accepted * (1 - 1e-12)

    def shortfall(self, i):
        return f"ESS {self.ess():.3g} of {self.accepted}"

    def samples(self):
        return np.concatenate(self.xs) if self.xs else np.empty((0, len(self.ddn.next_states)), dtype=np.int64)

    def _weights(self):
        return np.concatenate(self.ws) if self.ws else np.empty(0)

    def stats(self, queries):
        w = self._weights()
        ess = min(effective_sample_size(w), float(w.size))
        return SamplingStats.weighted(queries=queries, nonzero=int(w.size), ess=ess,
                                      wall_s=time.perf_counter() - self.t0, evaluations=self.evaluations(queries),
                                      backend=self.backend)

    def result(self, queries):
        """``(particles, weights, stats)`` after ``queries`` draws."""
        return self.samples(), self._weights(), self.stats(queries)


def weighted_belief(ddn: DynamicDecisionNetwork, samples: np.ndarray, weights: Any) -> np.ndarray:
    """The self-normalised weighted belief Σ w_i δ(s_i) / Σ w_i of state samples ``(n, len(ddn.states))``.

    Raises ``ValueError`` when the weights sum to 0 (no particle carries weight) or do not match.
    """
    s = np.asarray(samples, dtype=np.int64)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if s.ndim != 2 or s.shape[1] != len(ddn.states):
        raise ValueError(f"samples must have shape (n, {len(ddn.states)}), got {s.shape}")
    if w.shape[0] != s.shape[0] or np.any(~np.isfinite(w)) or np.any(w < 0):
        raise ValueError(f"weights must be {s.shape[0]} finite non-negative numbers")
    total = float(w.sum())
    if not total > 0:
        raise ValueError("a weighted belief needs a positive total weight")
    joint = np.ravel_multi_index(tuple(s.T), ddn.state_shape)
    mass = np.bincount(joint, weights=w, minlength=ddn.n_states)
    return (mass / total).reshape(ddn.state_shape)
