"""Cost laws of quantum rejection sampling (Low, Yoder & Chuang 2014; paper §2.5, appendix A).

With sin²θ = P(e), a shot of B·G^k accepts with probability sin²((2k+1)θ) and costs 2k+1
queries (applications of B or B†). Repeating a fixed k costs (2k+1)/sin²((2k+1)θ) queries per
accepted sample in expectation; its minimum over k is the limit C*(p) ≈ 1.38/sqrt(p) for small p.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["theta", "acceptance_probability", "expected_cost", "optimal_k", "cost_limit"]


def theta(p: float) -> float:
    """θ = arcsin(sqrt(p)) for an evidence probability p in [0, 1] (rounding within 1e-9 of the
    ends is clamped: exact inference can sum to 1 + 1 ulp)."""
    if not -1e-9 <= p <= 1.0 + 1e-9:
        raise ValueError(f"evidence probability must be in [0, 1], got {p}")
    return math.asin(math.sqrt(min(max(p, 0.0), 1.0)))


def acceptance_probability(k, p: float):
    """sin²((2k+1)θ): the probability that a shot with k Grover iterations accepts."""
    return np.sin((2 * np.asarray(k) + 1) * theta(p)) ** 2


def expected_cost(k, p: float):
    """(2k+1)/sin²((2k+1)θ): expected queries per accepted sample when k is repeated (inf if 0)."""
    acc = acceptance_probability(k, p)
    with np.errstate(divide="ignore"):
        return np.where(acc > 1e-300, (2 * np.asarray(k) + 1) / np.maximum(acc, 1e-300), np.inf)


def optimal_k(p: float) -> int:
    """k* = argmin_k (2k+1)/sin²((2k+1)θ); 0 (classical rejection) for p above about 1/3."""
    if p <= 0:
        raise ValueError("the cost-optimal k needs an evidence probability > 0")
    kmax = int(math.ceil(math.pi / (4 * theta(p)))) + 2
    ks = np.arange(kmax + 1)
    return int(ks[np.argmin(expected_cost(ks, p))])


def cost_limit(p: float) -> float:
    """C*(p) = min_k (2k+1)/sin²((2k+1)θ), the least expected queries per accepted sample."""
    return float(expected_cost(optimal_k(p), p))

