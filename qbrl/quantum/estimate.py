"""P(e) from the shots a query already paid for: the maximum-likelihood amplitude estimate.

A shot of B·G^k accepts with probability sin²((2k+1)θ), sin²θ = P(e), whatever schedule chose k,
so the shots of a rejection-sampling query are a sample of P(e) for free. With n_k shots and a_k
acceptances at power k the likelihood is (Suzuki et al. 2020, "Amplitude estimation without
phase estimation", eq. 4)

    L(θ) = Π_k sin²((2k+1)θ)^{a_k} · cos²((2k+1)θ)^{n_k − a_k},      θ ∈ [0, π/2],

the same whether k was fixed in advance or chosen from earlier shots, and whether the query
stopped at its l-th acceptance (the likelihood principle: stopping and adaptive design change
neither). It is multimodal once k > 0 (sin² oscillates), so it is maximised on a grid fine
enough to resolve every mode (spacing a quarter of the Fisher width 1/sqrt(Σ 4 n_k (2k+1)²),
which is also below 1/8 of the fastest oscillation), then refined by nested grids around the
best few grid maxima. The interval is the likelihood-ratio set
{θ : 2(ℓ(θ̂) − ℓ(θ)) ≤ c}, its ends refined by nested grids; where that set has several
islands (aliases of the oscillation) the interval is their hull, which only widens it. The result
is mapped to p = sin²θ (monotone on [0, π/2]). Coverage is tested on simulated experiments at
known P(e) (``tests/test_estimate_p.py``).

The cut c: the asymptotic χ²₁(1 − α) (``conservative=False``) undercovers when few shots are
accepted (measured, 95 %, 300 queries of 10 accepted samples each: 0.89–0.98, 0.89 at P(e) = 0.5
under exponential search: discreteness, e.g. 10 of 11 shots accepted at k = 0). The default
(``conservative=True``) cuts at χ²₁(1 − α/2): measured 0.937–0.99 over P(e) ∈ [1e-3, 0.5] and
the exponential, adaptive and classical (k = 0) mixes of 10 accepted samples; its lowest, P(e) =
0.5 under exponential search, is 0.947 ± 0.004 over 3,000 queries (0.964 with 20 accepted).
Below ~10 acceptances no likelihood-ratio cut is exact (0.935 at P(e) = 0.5 with 5 accepted).

Valid for B·G^k shots (acceptance sin²((2k+1)θ)); the fixed-point schedule's shots, recorded at
k = l, accept with another law and are not read by this estimate.

Edge cases: no shots gives ``(nan, 0.0, 1.0)`` (no information: the whole range); all accepted at
k = 0 gives p̂ = 1 and an interval [low, 1]; none accepted gives p̂ = 0 and [0, high].
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import NamedTuple

import numpy as np

__all__ = ["PEstimate", "estimate_p", "estimate_p_counts", "shot_counts", "log_likelihood"]

_MAX_GRID = 1 << 18
_HALF_PI = math.pi / 2


class PEstimate(NamedTuple):
    """``(p_hat, low, high)``: the MLE of P(e) and its likelihood-ratio interval."""

    p: float
    low: float
    high: float


def shot_counts(stats) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(k, shots, accepted)`` arrays of a :class:`qbrl.stats.SamplingStats` (one query's).

    Needs the per-k acceptances (``k_accepted``, filled by quantum rejection sampling); a record
    of k = 0 shots only (classical rejection) needs none. Weighted samplers have no acceptances.
    """
    if stats.weighted_draws or stats.ess > 0:  # what the record is, from its fields (not its label)
        raise ValueError("a weighted sampler's record holds no acceptances: P(e) cannot be read from it")
    hist = dict(stats.k_histogram)
    acc = dict(stats.k_accepted)
    if stats.accepted and not acc:
        if set(hist) == {0}:
            acc = {0: stats.accepted}
        else:
            raise ValueError("this record has accepted shots but no per-k acceptances (k_accepted)")
    ks = np.array(sorted(hist), dtype=np.int64)
    n = np.array([hist[k] for k in ks.tolist()], dtype=float)
    a = np.array([acc.get(k, 0) for k in ks.tolist()], dtype=float)
    return ks, n, a


def log_likelihood(theta, k, shots, accepted) -> np.ndarray:
    """ℓ(θ) = Σ_k a_k log sin²((2k+1)θ) + (n_k − a_k) log cos²((2k+1)θ) at each θ (−inf where 0)."""
    theta = np.atleast_1d(np.asarray(theta, dtype=float))
    m = (2 * np.asarray(k, dtype=float) + 1)[:, None]
    a = np.asarray(accepted, dtype=float)[:, None]
    b = np.asarray(shots, dtype=float)[:, None] - a
    x = m * theta[None, :]
    s2, c2 = np.sin(x) ** 2, np.cos(x) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = np.where(a > 0, a * np.log(s2), 0.0)
        tb = np.where(b > 0, b * np.log(c2), 0.0)
    return (ta + tb).sum(axis=0)


def _zoom_max(f, lo: float, hi: float, levels: int = 3, points: int = 33) -> tuple[float, float]:
    """Maximise ``f`` (vectorised) on [lo, hi] by nested grids: each level re-grids ± one step
    around the best point (the bracket holds one mode; ``points``^-levels relative precision)."""
    best_t, best_v = lo, -np.inf
    for _ in range(levels):
        ts = np.linspace(lo, hi, points)
        vs = f(ts)
        i = int(np.argmax(vs))
        if vs[i] > best_v:
            best_t, best_v = float(ts[i]), float(vs[i])
        step = ts[1] - ts[0]
        lo, hi = max(lo, ts[i] - step), min(hi, ts[i] + step)
    return best_t, best_v


def _zoom_cross(g, inside: float, outside: float, levels: int = 3, points: int = 33) -> float:
    """Where ``g`` (vectorised) falls below 0 between ``inside`` (g ≥ 0) and ``outside`` (g < 0)."""
    for _ in range(levels):
        ts = np.linspace(inside, outside, points)
        ok = g(ts) >= 0
        j = int(np.argmin(ok)) if not ok.all() else points - 1  # first point outside
        inside, outside = float(ts[max(j - 1, 0)]), float(ts[j])
    return 0.5 * (inside + outside)


def estimate_p_counts(k, shots, accepted, *, confidence: float = 0.95, conservative: bool = True) -> PEstimate:
    """:func:`estimate_p` from per-k counts: shots ``n_k`` and acceptances ``a_k`` at powers ``k``."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    k, n, a = _checked_counts(k, shots, accepted)
    if k.size == 0:
        return PEstimate(float("nan"), 0.0, 1.0)
    m = 2.0 * k + 1
    sigma = 1.0 / math.sqrt(float(np.sum(4 * n * m * m)))  # Fisher width in θ (constant in θ)
    size = int(min(_MAX_GRID, max(1025, math.ceil(_HALF_PI / (sigma / 4)) + 1)))
    grid = np.linspace(0.0, _HALF_PI, size)
    ll = log_likelihood(grid, k, n, a)

    def f(t):
        return log_likelihood(t, k, n, a)

    best_t, best_l = _maximise(f, grid, ll)
    level = 1 - (1 - confidence) / 2 if conservative else confidence
    z = NormalDist().inv_cdf(0.5 + level / 2)
    cut = best_l - z * z / 2  # χ²₁(level) = z²

    def g(t):
        return f(t) - cut

    t_lo, t_hi = _interval(g, grid, ll >= cut, best_t)
    p = math.sin(best_t) ** 2
    return PEstimate(p, math.sin(t_lo) ** 2, math.sin(t_hi) ** 2)


def _checked_counts(k, shots, accepted) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(k, shots, accepted)`` as flat arrays, checked, without the powers that have no shots."""
    k = np.asarray(k, dtype=np.int64).reshape(-1)
    n = np.asarray(shots, dtype=float).reshape(-1)
    a = np.asarray(accepted, dtype=float).reshape(-1)
    if not (k.shape == n.shape == a.shape):
        raise ValueError("k, shots and accepted must have the same length")
    if np.any(k < 0) or np.any(a < 0) or np.any(a > n):
        raise ValueError("need k >= 0 and 0 <= accepted <= shots at every k")
    keep = n > 0
    return k[keep], n[keep], a[keep]


def _maximise(f, grid: np.ndarray, ll: np.ndarray) -> tuple[float, float]:
    """``(θ̂, ℓ(θ̂))``: the best of the grid's few highest local maxima, each refined within one
    grid step (a mode between grid points is within it)."""
    h = grid[1] - grid[0]
    pad = np.concatenate(([-np.inf], ll, [-np.inf]))
    peaks = np.flatnonzero((pad[1:-1] >= pad[:-2]) & (pad[1:-1] >= pad[2:]))
    peaks = peaks[np.argsort(ll[peaks])[::-1][:3]]
    best_t, best_l = float(grid[peaks[0]]), float(ll[peaks[0]])
    for i in peaks.tolist():
        t, v = _zoom_max(f, max(0.0, grid[i] - h), min(_HALF_PI, grid[i] + h))
        if v > best_l:
            best_t, best_l = t, v
    return best_t, best_l


def _interval(g, grid: np.ndarray, inside_grid: np.ndarray, best_t: float) -> tuple[float, float]:
    """The ends in θ of the likelihood-ratio set {g ≥ 0} (``inside_grid``: where the grid is in
    it), refined between grid points; the hull of its islands, always around θ̂."""
    h = grid[1] - grid[0]
    size = grid.size
    inside = np.flatnonzero(inside_grid)
    if inside.size:
        lo_i, hi_i = int(inside[0]), int(inside[-1])
        t_lo = 0.0 if lo_i == 0 else _zoom_cross(g, float(grid[lo_i]), float(grid[lo_i - 1]))
        t_hi = _HALF_PI if hi_i == size - 1 else _zoom_cross(g, float(grid[hi_i]), float(grid[hi_i + 1]))
    else:  # the set is narrower than the grid (the grid cap): it sits around θ̂
        t_lo = _zoom_cross(g, best_t, max(0.0, best_t - h)) if best_t > 0 else 0.0
        t_hi = _zoom_cross(g, best_t, min(_HALF_PI, best_t + h)) if best_t < _HALF_PI else _HALF_PI
    return min(t_lo, best_t), max(t_hi, best_t)


def estimate_p(stats, confidence: float = 0.95, *, conservative: bool = True) -> PEstimate:
    """The maximum-likelihood P(e) of one query's shots and its likelihood-ratio interval.

    ``stats``: the :class:`qbrl.stats.SamplingStats` of ONE rejection-sampling query (its
    ``k_histogram`` and ``k_accepted``; merging the records of queries with different P(e)
    mixes their likelihoods). Returns ``PEstimate(p, low, high)``, a tuple; ``(nan, 0.0, 1.0)``
    when there are no shots. ``conservative`` (default) cuts the likelihood ratio at the χ²₁
    quantile of 1 − α/2 instead of 1 − α (α = 1 − confidence): the plain cut undercovers with
    few acceptances (see the module docstring). See the module docstring for the method.
    """
    return estimate_p_counts(*shot_counts(stats), confidence=confidence, conservative=conservative)
