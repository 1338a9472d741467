"""Posterior error and per-k measurement: :func:`total_variation`, :func:`empirical_distribution`
and :func:`measure_k` (acceptance, TVD of accepted samples and queries per accepted sample of a
fixed Grover power on a backend; the per-k measurement of ``scripts/bench_noise.py``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exact import belief_update
from ..model import DynamicDecisionNetwork
from ..rng import RngLike
from .costs import acceptance_probability
from .engine import sample_many
from .queries import BeliefQuery
from .registry import QuantumSampler

__all__ = ["KPoint", "empirical_distribution", "total_variation", "measure_k"]


def empirical_distribution(samples: np.ndarray, shape: Sequence[int]) -> np.ndarray:
    """Relative frequencies of ``samples`` ``(n, len(shape))`` over the joint of ``shape``."""
    samples = np.asarray(samples, dtype=np.int64)
    size = int(np.prod(shape))
    if samples.size == 0:
        return np.full(size, np.nan).reshape(shape)
    idx = np.ravel_multi_index(tuple(samples.T), tuple(shape))
    return (np.bincount(idx, minlength=size) / len(samples)).reshape(shape)


def total_variation(p: Any, q: Any) -> float:
    """TVD(p, q) = ½ Σ |p − q| over two distributions of the same shape.

    >>> total_variation([0.75, 0.25], [0.5, 0.5])
    0.25
    """
    p, q = np.asarray(p, dtype=float).reshape(-1), np.asarray(q, dtype=float).reshape(-1)
    if p.shape != q.shape:
        raise ValueError(f"distributions of different sizes: {p.size} and {q.size}")
    return float(0.5 * np.abs(p - q).sum())


@dataclass(frozen=True)
class KPoint:
    """One fixed-k measurement on a backend: ``shots`` attempts of B·G^k."""

    k: int
    p: float
    shots: int
    accepted: int
    queries: int
    acceptance_ideal: float
    tvd: float  # TVD of the accepted samples' empirical law from the exact posterior (nan if none)

    @property
    def acceptance(self) -> float:
        return self.accepted / self.shots if self.shots else math.nan

    @property
    def queries_per_sample(self) -> float:
        return self.queries / self.accepted if self.accepted else math.inf


def measure_k(ddn: DynamicDecisionNetwork, belief: Any, action: Any, observation: Any, *, k: int, shots: int,
              backend: Any, rng: RngLike = None, target: Any = None, memory_limit: Any = None) -> KPoint:
    """Run ``shots`` attempts of B·G^k on ``backend`` and compare with the exact law
    (``memory_limit``: passed to ``sample_many``, see :mod:`qbrl.guards`)."""
    q = BeliefQuery(ddn, belief, action, observation, budget=shots * (2 * k + 1))
    sampler = QuantumSampler.from_names(backend, int(k), target=target, memory_limit=memory_limit)
    [(samples, st)] = sample_many([q], sampler, rng=rng)
    post = belief_update(ddn, q.belief, q.action, q.observation)
    emp = empirical_distribution(samples, ddn.state_shape)
    p = q.p_dense
    return KPoint(k=int(k), p=float(p), shots=st.shots, accepted=st.accepted, queries=st.queries,
                  acceptance_ideal=float(acceptance_probability(k, p)),
                  tvd=total_variation(emp, post) if st.accepted else math.nan)
