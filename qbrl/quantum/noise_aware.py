"""The noise-aware schedule: for a noisy backend, the k minimising the *predicted noisy* queries
per accepted sample subject to a bound on the posterior error, from a noise calibration
(:class:`qbrl.quantum.calibration.NoiseCalibration`), corrected online from the acceptances seen
(docs/noise.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .calibration import NoiseCalibration
from .schedules import Schedule, _kl

__all__ = ["NoiseAware", "NoiseAwareState"]


@dataclass
class NoiseAwareState:
    """The noise-aware schedule's P(e) hint ``p``, current ``k``, refitted per-iteration fidelity
    ``fg`` (None: the calibration's), predicted acceptance ``acc``, stream attempts and hits."""

    p: float | None
    k: int
    fg: float | None = None
    acc: float | None = None
    tries: int = 0
    hits: int = 0


@dataclass(frozen=True)
class NoiseAware(Schedule):
    """The k with the least predicted queries per accepted sample on a noisy backend, subject to
    a posterior-error bound (docs/noise.md).

    ``calibration`` predicts, for every k and P(e) = p, the noisy acceptance a_k and a bound on
    the TVD of accepted samples from the posterior (any object with ``acceptance``,
    ``tvd_bound``, ``fidelity`` and ``fit_fidelity_g`` like
    :class:`qbrl.quantum.noise.NoiseCalibration`; None: an ideal device, corrected online).
    Among k ≤ ``k_max`` whose fidelity F_k is at least 1/2 (past that, noise dominates the state)
    it takes the cheapest (2k+1)/a_k whose bound is ≤ ``tvd_bound``; if none meets the bound,
    the one with the smallest bound; k = 0 (plain rejection) when nothing else pays or P(e) is
    unknown. The query runs as a stream at that k. Online: when the acceptances seen are
    implausibly below the prediction (Chernoff bound < ``fallback_alpha``), the per-iteration
    fidelity is refitted from the observed rate and k is chosen again (it can only go down).
    """

    calibration: object = None
    tvd_bound: float = 0.05
    k_max: int = 32
    fallback_alpha: float = 1e-3
    name = "noise-aware"

    def __post_init__(self):
        if not 0 < self.tvd_bound <= 1:
            raise ValueError(f"tvd_bound must be in (0, 1], got {self.tvd_bound}")
        if int(self.k_max) != self.k_max or self.k_max < 0:
            raise ValueError(f"k_max must be a non-negative int, got {self.k_max!r}")

    def _calibration(self):
        if self.calibration is None:
            return NoiseCalibration()
        return self.calibration

    def choose(self, p: float | None, fidelity_g: float | None = None, k_cap: int | None = None) -> int:
        """The k this schedule runs at evidence probability ``p`` (see the class docstring)."""
        if p is None or not p > 0:
            return 0
        cal, p = self._calibration(), min(float(p), 1.0)
        top = min(int(self.k_max), int(math.ceil(math.pi / (4 * math.asin(math.sqrt(p))))) + 1)
        if k_cap is not None:
            top = min(top, k_cap)
        ks = np.arange(top + 1)
        ks = ks[(ks == 0) | (np.asarray(cal.fidelity(ks, fidelity_g)) >= 0.5)]
        acc = np.asarray(cal.acceptance(ks, p, fidelity_g), dtype=float)
        cost = (2 * ks + 1) / np.maximum(acc, 1e-300)
        bound = np.asarray(cal.tvd_bound(ks, p, fidelity_g), dtype=float)
        ok = bound <= self.tvd_bound
        if ok.any():
            return int(ks[ok][np.argmin(cost[ok])])
        return int(ks[np.argmin(bound)])

    def start(self, n_slots, p_hint):
        state = NoiseAwareState(p=p_hint, k=self.choose(p_hint))
        state.acc = self._predicted(state)
        return state

    def _predicted(self, state) -> float | None:
        p = state.p
        if p is None or not p > 0:
            return None
        return float(self._calibration().acceptance(state.k, min(float(p), 1.0), state.fg))

    def stream_k(self, state):
        return state.k

    def update_stream(self, state, attempts, successes):
        state.tries += attempts
        state.hits += successes
        n, acc = state.tries, state.acc
        if not n or acc is None or state.k == 0:
            return
        rate = state.hits / n
        if rate < acc and n * _kl(rate, acc) > -math.log(self.fallback_alpha):
            fg = self._calibration().fit_fidelity_g(state.k, min(float(state.p), 1.0), rate)
            state.fg = fg
            state.k = self.choose(state.p, fg, k_cap=state.k - 1)
            state.acc = self._predicted(state)
            state.tries = state.hits = 0

    def draw(self, state, idx, gen):
        return np.full(len(idx), int(state.k), dtype=np.int64)

    def update(self, state, idx, k, success):
        pass
