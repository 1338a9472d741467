"""The adaptive schedule: k re-planned from the likelihood of every shot the query has paid for.

See :class:`Adaptive` and ``docs/quantum.md`` ("Every shot counts"). The likelihood is the one of
:mod:`qbrl.quantum.estimate`; the stream / slot / look-ahead protocol is the engine's
(:class:`qbrl.quantum.schedules.Schedule`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .estimate import log_likelihood
from .schedules import DEFAULT_P_FLOOR, Schedule, _uniform_k

__all__ = ["Adaptive", "AdaptiveState"]


@dataclass
class AdaptiveState:
    """The adaptive schedule's pooled shots ``n[k]``, acceptances ``a[k]`` (every shot of the
    query, all slots and samples), the exploration growth ``m``, the stream power ``k`` (None
    while exploring) and its predicted acceptance ``acc``; ``ahead`` holds the powers of the last
    look-ahead draw (their outcomes come back as counts of failures)."""

    n: dict
    a: dict
    m: float = 1.0
    k: int | None = None
    acc: float | None = None
    ahead: np.ndarray | None = None

    @property
    def shots(self) -> int:
        return int(sum(self.n.values()))


@dataclass(frozen=True)
class Adaptive(Schedule):
    """k re-planned from the likelihood of every shot of the query (``docs/quantum.md``).

    Exploration: until the first acceptance one slot runs exponential search (BBHT, λ, with
    look-ahead) with its growth m carried over; every shot is pooled into the likelihood
    L(θ) = Π_k sin²((2k+1)θ)^{a_k} cos²((2k+1)θ)^{n_k − a_k} (:mod:`qbrl.quantum.estimate`).
    Exploitation: after it, the query runs as a stream at the k that maximises the posterior
    expected acceptances per query E[sin²((2k+1)θ)] / (2k+1) (prior uniform in θ, Jeffreys for
    every k), re-planned after every stream round from all shots so far. Averaging the rate over
    the posterior is the guard against overshoot: a k whose acceptance collapses on part of the
    plausible θ pays for it, and k never exceeds the cost-optimal k of the smallest plausible P(e).
    A stream round holds at most ``growth`` × the shots so far (at least ``min_round``), so k is
    re-planned as the data grow, also in budget mode (small rounds re-plan sooner: measured at
    l = 10, P(e) ∈ [1e-3, 0.1], 1.20–1.32 C*(p) with rounds of the shots so far, 1.14–1.18 with
    a quarter of them; more rounds, which cost only on circuit executors). Needs no P(e) (the caller's hint is not
    used: what P(e) is, the shots say). Any k gives exact samples; all shots are charged.
    """

    lam: float = 6 / 5
    p_floor: float = DEFAULT_P_FLOOR
    growth: float = 0.25
    min_round: int = 4
    name = "adaptive"

    def __post_init__(self):
        if not self.lam > 1:
            raise ValueError(f"growth factor lam must be > 1, got {self.lam}")
        if not 0 < self.p_floor < 1:
            raise ValueError(f"p_floor must be in (0, 1), got {self.p_floor}")
        if not self.growth > 0:
            raise ValueError(f"growth must be > 0, got {self.growth}")

    @property
    def m_max(self) -> float:
        return math.sqrt(1 / self.p_floor)

    def start(self, n_slots, p_hint):
        return AdaptiveState(n={}, a={})

    def _add(self, state, k: np.ndarray, success: np.ndarray) -> None:
        k = np.asarray(k, dtype=np.int64).reshape(-1)
        if k.size == 0:
            return
        c = np.bincount(k)
        h = np.bincount(k[np.asarray(success, dtype=bool).reshape(-1)], minlength=c.size)
        for kv in np.flatnonzero(c).tolist():
            state.n[kv] = state.n.get(kv, 0) + int(c[kv])
            state.a[kv] = state.a.get(kv, 0) + int(h[kv])

    def plan(self, state) -> tuple[int, float]:
        """The stream power for the shots so far and its posterior expected acceptance."""
        ks = np.array(sorted(state.n), dtype=np.int64)
        n = np.array([state.n[k] for k in ks.tolist()], dtype=float)
        a = np.array([state.a[k] for k in ks.tolist()], dtype=float)
        mm = 2.0 * ks + 1
        sigma = 1.0 / math.sqrt(float(np.sum(4 * n * mm * mm)))
        size = int(min(1 << 16, max(513, math.ceil((math.pi / 2) / (sigma / 4)) + 1)))
        theta = np.linspace(0.0, math.pi / 2, size)
        ll = log_likelihood(theta, ks, n, a)
        w = np.exp(ll - ll.max())
        w /= w.sum()
        cdf = np.cumsum(w)
        t_lo = max(float(theta[min(int(np.searchsorted(cdf, 0.01)), size - 1)]), math.asin(math.sqrt(self.p_floor)))
        top = min(int(math.ceil(math.pi / (4 * t_lo))) + 1, int(self.m_max))
        keep = w > 1e-12 * w.max()
        cand = np.arange(top + 1)
        acc = (np.sin((2 * cand[:, None] + 1) * theta[keep][None, :]) ** 2) @ w[keep] / w[keep].sum()
        rate = acc / (2 * cand + 1)
        j = int(np.argmax(rate))
        return int(cand[j]), float(acc[j])

    def concurrency(self, state, pending):
        return pending if state.k is not None else min(pending, 1)

    def stream_k(self, state):
        return state.k

    def stream_acceptance(self, state) -> float | None:
        """The posterior expected acceptance at the stream's k (sizes the engine's rounds)."""
        return state.acc

    def stream_limit(self, state) -> int:
        """Most attempts in one stream round: the k is re-planned as the data grow."""
        return max(self.min_round, int(self.growth * state.shots))

    def update_stream(self, state, attempts, successes):
        k = int(state.k)
        state.n[k] = state.n.get(k, 0) + int(attempts)
        state.a[k] = state.a.get(k, 0) + int(successes)
        state.k, state.acc = self.plan(state)

    def draw(self, state, idx, gen):
        return _uniform_k(np.full(len(idx), state.m), gen)

    def update(self, state, idx, k, success):
        self._add(state, k, success)
        if np.any(success):
            state.k, state.acc = self.plan(state)
        elif len(idx):
            state.m = min(self.lam * state.m, self.m_max)

    def draw_ahead(self, state, idx, depth, gen):
        m = state.m * self.lam ** np.arange(depth)[None, :]
        k = _uniform_k(np.minimum(np.repeat(m, len(idx), axis=0), self.m_max), gen)
        state.ahead = k
        return k

    def ahead_limit(self, state, idx, m_cap):
        if m_cap <= state.m:
            return 1
        return 1 + int(math.floor(math.log(m_cap / state.m) / math.log(self.lam)))

    def update_ahead(self, state, idx, failures, success):
        k, d = state.ahead, state.ahead.shape[1]
        seen = np.arange(d)[None, :] < (failures + success.astype(np.int64))[:, None]
        won = np.zeros_like(seen)
        rows = np.flatnonzero(success)
        won[rows, failures[rows]] = True
        self._add(state, k[seen], won[seen])
        state.ahead = None
        if np.any(success):
            state.k, state.acc = self.plan(state)
        else:
            state.m = min(state.m * self.lam ** float(failures.max()), self.m_max)
