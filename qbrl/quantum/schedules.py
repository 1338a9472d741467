"""Schedules choose the Grover power k of every attempt; any k yields exact samples.

All schedules act on *slots*: one slot per pending sample of a query. A schedule keeps its state
in numpy arrays over the query's slots, so a round of attempts is drawn and updated vectorised.

- :class:`Exponential` — BBHT exponential search (Boyer, Brassard, Høyer & Tapp 1998), restarted
  for every sample: m = 1; each attempt draws k uniformly from {0, …, ceil(m) − 1}; a failure
  sets m = min(λ m, sqrt(1/p_floor)). Needs no P(e).
- :class:`Warm` — the same rule with the growth state m shared by the query's samples and carried
  over between them (never reset to 1). Until the first acceptance a single slot searches; then
  all pending samples attempt every round with the shared m. Because many attempt at once, m is
  updated once per round from the round's success fraction: below ``target`` (1/2) it grows by λ,
  otherwise it shrinks by λ (never below 1). One slot per round reduces to "fail → grow, success →
  shrink". Its fixed point, k uniform on [0, π/(4θ)), costs about 1.14 C*(p). (Without shrinking,
  m would drift to its cap, since every failure grows it.)
- :class:`Optimal` — k* = argmin_k (2k+1)/sin²((2k+1)θ̂) from an estimate p̂ (the caller's, or
  exact when known). A wrong p̂ costs efficiency only: when the acceptances seen become
  implausible under p̂ (probability < 1e-3), the query falls back to exponential search.
- :class:`Oracle` — :class:`Optimal` given the *exact* P(e) of every query, whatever the caller
  estimated: the ceiling of what a schedule can get from knowing P(e) (studies, not agents; a
  real agent does not know P(e)).
- :class:`Fixed` — always the same k (tests and figures).
- :class:`NoiseAware` — for a noisy backend: the k minimising the *predicted noisy* queries per
  accepted sample subject to a bound on the posterior error, from a noise calibration
  (:class:`qbrl.quantum.noise.NoiseCalibration`), corrected online from the acceptances seen;
  never past the point where noise dominates; k = 0 where nothing pays.
- :class:`~qbrl.quantum.adaptive.Adaptive` (``"adaptive"``) — k re-planned from the likelihood of every shot of the query: exponential
  search (one slot, carried over) until the first acceptance, then a stream at the k of the
  highest posterior expected acceptances per query, re-planned every round. Needs no P(e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .costs import acceptance_probability, optimal_k

__all__ = [
    "Schedule", "Exponential", "Warm", "Optimal", "Oracle", "Fixed",
    "DEFAULT_P_FLOOR",
    "ExponentialState", "WarmState", "OptimalState", "FixedState",
]

DEFAULT_P_FLOOR = 1e-6  # m is capped at sqrt(1/p_floor) = 1000


@dataclass
class ExponentialState:
    """Per-slot growth factors ``m`` of one query (``(n_slots,)``)."""

    m: np.ndarray


@dataclass
class WarmState:
    """The growth factor ``m`` shared by a query's samples; ``warm`` once one was accepted."""

    m: float = 1.0
    warm: bool = False


@dataclass
class OptimalState:
    """k* and its predicted acceptance ``acc``; stream attempts/hits seen; ``lost`` once the
    estimate was refuted (then ``m`` holds the exponential fallback's per-slot state)."""

    k: int
    acc: float | None
    lost: bool
    m: np.ndarray
    tries: int = 0
    hits: int = 0


@dataclass
class FixedState:
    """Fixed k keeps no state."""


@runtime_checkable
class Schedule(Protocol):
    """What the engine asks of a schedule, with the defaults its implementations inherit.

    ``start(n, p_hint)`` returns a state (a small dataclass); ``draw`` and ``update`` act on slot
    indices. Declared needs: ``exact_p`` (plan with the exact P(e) rather than the query's
    estimate: the oracle ceiling), look-ahead (``draw_ahead`` returns attempts, used on executors
    whose rounds are costly), streams (``stream_k``, with ``stream_limit`` and
    ``stream_acceptance``) and ``circuit_for(k)`` (a circuit run instead of B·G^k). Build one by
    name with :func:`qbrl.quantum.make_schedule`.
    """

    name = "schedule"
    exact_p = False

    def circuit_for(self, k: int):
        """The circuit run for an attempt recorded at power ``k`` instead of B·G^k (a
        :class:`~qbrl.quantum.fixed_point.FixedPointCircuit`), or None: B·G^k."""
        return None

    def stream_limit(self, state) -> int | None:
        """A cap on one stream round's attempts (a schedule that re-plans k per round), or None."""
        return None

    def stream_acceptance(self, state) -> float | None:
        """The schedule's own prediction of a stream attempt's acceptance, or None (the engine's)."""
        return None

    def start(self, n_slots: int, p_hint: float | None):
        raise NotImplementedError

    def draw(self, state, idx: np.ndarray, gen: np.random.Generator) -> np.ndarray:
        raise NotImplementedError

    def draw_ahead(self, state, idx: np.ndarray, depth: int, gen: np.random.Generator) -> np.ndarray | None:
        """``(idx.size, depth)`` Grover powers of each slot's next ``depth`` attempts, drawn as if
        every earlier one failed, or ``None`` if the schedule cannot look ahead. Running them in
        one round and keeping each slot's attempts up to its first success is the same law as
        running them one round each (shots are independent)."""
        return None

    def update_ahead(self, state, idx: np.ndarray, failures: np.ndarray, success: np.ndarray) -> None:
        """Record that slot ``idx[i]`` failed ``failures[i]`` attempts and then succeeded (or not)."""
        raise NotImplementedError

    def ahead_limit(self, state, idx: np.ndarray, m_cap: float) -> int:
        """The most attempts to look ahead before some slot's growth factor would pass ``m_cap``
        (at least 1): deep attempts are almost never reached, but each new k is a new circuit."""
        return 1

    def concurrency(self, state, pending: int) -> int:
        """How many of a query's pending slots attempt this round (default: all)."""
        return pending

    def stream_k(self, state) -> int | None:
        """A k shared by every attempt of the query now, or None if k adapts per slot.

        A query whose schedule returns a k runs as a *stream*: its attempts are i.i.d., so one
        round may hold many attempts per pending sample (classical-like rejection needs that).
        """
        return None

    def update_stream(self, state, attempts: int, successes: int) -> None:
        """Record a stream round's outcome."""

    def update(self, state, idx: np.ndarray, k: np.ndarray, success: np.ndarray) -> None:
        """Record the outcomes of the slots ``idx``; a succeeded slot starts a new sample."""
        raise NotImplementedError


def _uniform_k(m: np.ndarray, gen: np.random.Generator) -> np.ndarray:
    return np.floor(gen.random(m.shape) * np.ceil(m)).astype(np.int64)


@dataclass(frozen=True)
class Exponential(Schedule):
    """BBHT exponential search, restarted for every sample (m = 1 at the start of each)."""

    lam: float = 6 / 5
    p_floor: float = DEFAULT_P_FLOOR
    name = "exponential"

    def __post_init__(self):
        if not self.lam > 1:
            raise ValueError(f"growth factor lam must be > 1, got {self.lam}")
        if not 0 < self.p_floor < 1:
            raise ValueError(f"p_floor must be in (0, 1), got {self.p_floor}")

    @property
    def m_max(self) -> float:
        return math.sqrt(1 / self.p_floor)

    def start(self, n_slots, p_hint):
        return ExponentialState(np.ones(n_slots))

    def draw(self, state, idx, gen):
        return _uniform_k(state.m[idx], gen)

    def update(self, state, idx, k, success):
        m = state.m
        m[idx] = np.where(success, 1.0, np.minimum(self.lam * m[idx], self.m_max))

    def draw_ahead(self, state, idx, depth, gen):
        m = state.m[idx][:, None] * self.lam ** np.arange(depth)[None, :]
        return _uniform_k(np.minimum(m, self.m_max), gen)

    def ahead_limit(self, state, idx, m_cap):
        m = float(state.m[idx].max()) if len(idx) else 1.0
        if m_cap <= m:
            return 1
        return 1 + int(math.floor(math.log(m_cap / m) / math.log(self.lam)))

    def update_ahead(self, state, idx, failures, success):
        m = state.m
        grown = np.minimum(m[idx] * self.lam ** failures.astype(float), self.m_max)
        m[idx] = np.where(success, 1.0, grown)


@dataclass(frozen=True)
class Warm(Exponential):
    """Exponential search whose growth state m is shared by a query's samples and carried over."""

    target: float = 0.5
    name = "warm"

    def start(self, n_slots, p_hint):
        return WarmState()

    def concurrency(self, state, pending):
        # until the first acceptance, one slot searches alone (warming up in parallel would pay
        # the growth phase once per slot); then every pending slot shares the warmed-up m
        return pending if state.warm else min(pending, 1)

    def draw(self, state, idx, gen):
        return _uniform_k(np.full(len(idx), state.m), gen)

    def draw_ahead(self, state, idx, depth, gen):
        return None  # m adapts to each round's success fraction: no look-ahead

    def ahead_limit(self, state, idx, m_cap):
        return 1

    def update(self, state, idx, k, success):
        if len(idx) == 0:
            return
        state.warm = state.warm or bool(np.any(success))
        frac = float(np.mean(success))
        m = state.m
        state.m = min(self.lam * m, self.m_max) if frac < self.target else max(1.0, m / self.lam)


@dataclass(frozen=True)
class Optimal(Schedule):
    """The cost-optimal fixed k* for an estimate of P(e); falls back to exponential search.

    The estimate is ``p_estimate`` if set, else the query's (the caller's estimate, or exact P(e)
    when known). While its predictions hold, the query runs as a stream at k*. When the
    acceptances seen are implausible under the estimate (Chernoff bound of the binomial lower
    tail below ``fallback_alpha``), the query's remaining samples use exponential search.
    """

    p_estimate: float | None = None
    fallback_alpha: float = 1e-3
    fallback: Exponential = Exponential()
    name = "optimal"

    def start(self, n_slots, p_hint):
        p = self.p_estimate if self.p_estimate is not None else p_hint
        if p is None or not p > 0:  # nothing to go on: exponential search
            return OptimalState(k=0, acc=None, lost=True, m=np.ones(n_slots))
        p = min(float(p), 1.0)
        k = optimal_k(p)
        return OptimalState(k=k, acc=float(acceptance_probability(k, p)), lost=False, m=np.ones(n_slots))

    def stream_k(self, state):
        return None if state.lost else state.k

    def update_stream(self, state, attempts, successes):
        state.tries += attempts
        state.hits += successes
        n, acc = state.tries, state.acc
        rate = state.hits / n if n else 1.0
        if n and rate < acc and n * _kl(rate, acc) > -math.log(self.fallback_alpha):
            state.lost = True

    def draw(self, state, idx, gen):
        return self.fallback.draw(state, idx, gen)

    def draw_ahead(self, state, idx, depth, gen):
        return self.fallback.draw_ahead(state, idx, depth, gen)

    def update(self, state, idx, k, success):
        self.fallback.update(state, idx, k, success)

    def update_ahead(self, state, idx, failures, success):
        self.fallback.update_ahead(state, idx, failures, success)

    def ahead_limit(self, state, idx, m_cap):
        return self.fallback.ahead_limit(state, idx, m_cap)


@dataclass(frozen=True)
class Oracle(Optimal):
    """:class:`Optimal` at the exact P(e) of each query (the engine passes it as the hint instead
    of the caller's estimate): the cost ceiling of the cost-optimal k, for studies."""

    name = "oracle"
    exact_p = True


def _kl(a: float, b: float) -> float:
    """Bernoulli KL divergence KL(a || b); P(Bin(n, b) <= n a) <= exp(-n KL) for a < b."""
    def term(x, y):
        return 0.0 if x == 0 else x * math.log(x / y)

    if b >= 1:
        return math.inf if a < 1 else 0.0
    return term(a, b) + term(1 - a, 1 - b)


@dataclass(frozen=True)
class Fixed(Schedule):
    """Always ``k`` Grover iterations."""

    k: int = 0
    name = "fixed"

    def __post_init__(self):
        if int(self.k) != self.k or self.k < 0:
            raise ValueError(f"fixed k must be a non-negative int, got {self.k!r}")

    def start(self, n_slots, p_hint):
        return FixedState()

    def stream_k(self, state):
        return int(self.k)

    def draw(self, state, idx, gen):
        return np.full(len(idx), int(self.k), dtype=np.int64)

    def update(self, state, idx, k, success):
        pass
