"""Theory quantities of the paper: the cost factors of §4 and the sample complexity of appendix B.

- c_l = Σ_{p ∈ Φ} 1/p and q_l = Σ_{p ∈ Φ} 1/sqrt(p) over the observation probabilities Φ of a
  lookahead tree (§4, "Time complexity"); c_l = q_l^β with β ∈ [1, 2] (eq. advantage), because
  1 ≤ c_l / q_l ≤ q_l (eq. speedup-inequality).
- break-even of the quantum planner: c_l ≥ (2^M / M) q_l, M the largest number of parents.
- tree sizes (appendix B.2): N_b = Σ_{i<H} (|A||Ω|)^i belief nodes, N_o = |A| N_b reward nodes,
  N_s = l N_b + (n + m) N_o samples.
- Hoeffding's H(m, δ) = sqrt(log(2/δ) / (2m)) and the conditions of the final theorem of
  appendix B.1 (theorem "sample-complexity"): a lower bound on n, an upper bound on σ and a
  lower bound on H for a regret ε with confidence 1 - δ up to stopping time T, plus the sample
  relations m = (γΓ)² n and l of lemma "sample-relation".
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from .stats import tree_factors

__all__ = [
    "c_l",
    "q_l",
    "beta",
    "cost_ratio",
    "break_even_ratio",
    "breaks_even",
    "n_belief_nodes",
    "n_observation_nodes",
    "n_samples",
    "hoeffding",
    "effective_horizon",
    "sigma_max",
    "n_min",
    "horizon_min",
    "sample_relation",
    "SampleComplexity",
    "sample_complexity",
]


def _probabilities(probs: Iterable[float]) -> np.ndarray:
    p = np.asarray(list(probs) if not isinstance(probs, np.ndarray) else probs, dtype=float).reshape(-1)
    if p.size == 0:
        raise ValueError("need at least one observation probability")
    if not np.all(np.isfinite(p)) or np.any(p <= 0) or np.any(p > 1):
        bad = p[~(np.isfinite(p) & (p > 0) & (p <= 1))][0]
        raise ValueError(f"observation probabilities must lie in (0, 1]; got {bad!r}")
    return p


def c_l(probs: Iterable[float]) -> float:
    """c_l = Σ 1/p: the classical rejection-sampling cost factor of a tree (paper §4)."""
    return tree_factors(_probabilities(probs))[0]


def q_l(probs: Iterable[float]) -> float:
    """q_l = Σ 1/sqrt(p): the quantum rejection-sampling cost factor of a tree (paper §4)."""
    return tree_factors(_probabilities(probs))[1]


def cost_ratio(probs: Iterable[float]) -> float:
    """c_l / q_l, the ideal speed-up of the belief updates; in [1, q_l] (eq. speedup-inequality)."""
    p = _probabilities(probs)
    return c_l(p) / q_l(p)


def beta(probs: Iterable[float]) -> float:
    """β with c_l = q_l^β (eq. advantage), in [1, 2]; undefined (ValueError) when q_l = 1."""
    p = _probabilities(probs)
    ql = q_l(p)
    if ql <= 1.0:
        raise ValueError("β is undefined when q_l = 1 (a single probability 1): c_l = q_l = 1 for every β")
    return math.log(c_l(p)) / math.log(ql)


def break_even_ratio(max_parents: int) -> float:
    """2^M / M: the c_l / q_l the quantum planner needs to break even with M parents at most."""
    m = _positive_int(max_parents, "max_parents (M)")
    return 2.0**m / m


def breaks_even(c: float, q: float, max_parents: int) -> bool:
    """The paper's break-even condition c_l ≥ (2^M / M) q_l."""
    return float(c) >= break_even_ratio(max_parents) * float(q)


def _positive_int(x: int, what: str) -> int:
    if isinstance(x, bool) or int(x) != x or x < 1:
        raise ValueError(f"{what} must be a positive int, got {x!r}")
    return int(x)


def _geometric(x: float, n: int) -> float:
    """Σ_{i<n} x^i, exact for x = 1."""
    return float(n) if x == 1 else (x**n - 1.0) / (x - 1.0)


def n_belief_nodes(n_actions: int, n_observations: int, horizon: int) -> int:
    """N_b = Σ_{i=0}^{H-1} (|A||Ω|)^i (appendix B.2)."""
    a, o, h = (_positive_int(v, w) for v, w in ((n_actions, "|A|"), (n_observations, "|Ω|"), (horizon, "H")))
    return sum((a * o) ** i for i in range(h))


def n_observation_nodes(n_actions: int, n_observations: int, horizon: int) -> int:
    """N_o = |A| N_b (appendix B.2)."""
    return int(n_actions) * n_belief_nodes(n_actions, n_observations, horizon)


def n_samples(n_actions: int, n_observations: int, horizon: int, *, n: int, m: int, l: int) -> int:  # noqa: E741
    """N_s = l N_b + (n + m) N_o, the samples of one lookahead (appendix B.2)."""
    nb = n_belief_nodes(n_actions, n_observations, horizon)
    return int(l) * nb + (int(n) + int(m)) * int(n_actions) * nb


def hoeffding(m: float, delta: float) -> float:
    """H(m, δ) = sqrt(log(2/δ) / (2m)) (Hoeffding's inequality, appendix B.1)."""
    if not m > 0:
        raise ValueError(f"m must be > 0, got {m!r}")
    _check_open_unit(delta, "δ")
    return math.sqrt(math.log(2.0 / delta) / (2.0 * m))


def _check_open_unit(x: float, what: str) -> None:
    if not 0.0 < float(x) < 1.0:
        raise ValueError(f"{what} must lie in (0, 1), got {x!r}")


def effective_horizon(gamma: float) -> float:
    """Γ = 1 / (1 - γ)."""
    _check_open_unit(gamma, "γ")
    return 1.0 / (1.0 - gamma)


def sigma_max(delta: float, *, n_actions: int, n_observations: int, horizon: int, stop: int) -> float:
    """σ ≤ δ (|A||Ω|)^{-H} (2 + |A| (T + 4 + |A||Ω| (H - 1) / (|A||Ω| - 1)²))^{-1}."""
    _check_open_unit(delta, "δ")
    a, o, h = (_positive_int(v, w) for v, w in ((n_actions, "|A|"), (n_observations, "|Ω|"), (horizon, "H")))
    if int(stop) != stop or stop < 0:
        raise ValueError(f"stopping time T must be a non-negative int, got {stop!r}")
    ao = a * o
    if ao < 2:
        raise ValueError("the bound needs |A||Ω| >= 2")
    return delta * ao**-h / (2 + a * (stop + 4 + ao * (h - 1) / (ao - 1) ** 2))


def horizon_min(epsilon: float, *, gamma: float, r_max: float) -> int:
    """The smallest integer H with H > log_γ(ε / (2Γ r_max)) (so 2γ^H Γ r_max < ε)."""
    g = effective_horizon(gamma)
    if not epsilon > 0 or not r_max > 0:
        raise ValueError(f"ε and r_max must be > 0, got ε={epsilon!r}, r_max={r_max!r}")
    bound = math.log(epsilon / (2.0 * g * r_max)) / math.log(gamma)
    return max(1, math.floor(bound) + 1)


def n_min(epsilon: float, sigma: float, *, gamma: float, r_max: float, n_states: int, horizon: int,
          stop: int) -> float:
    """n ≥ ½ log(2/σ) (r_max / (ε - 2γ^H Γ r_max) (8Γ + 4|S|^T))²; ``inf`` if ε ≤ 2γ^H Γ r_max."""
    g = effective_horizon(gamma)
    _check_open_unit(sigma, "σ")
    slack = epsilon - 2.0 * gamma**horizon * g * r_max
    if slack <= 0:
        return math.inf
    return 0.5 * math.log(2.0 / sigma) * (r_max / slack * (8.0 * g + 4.0 * float(n_states) ** stop)) ** 2


def sample_relation(n: float, *, gamma: float, n_states: int, n_observations: int, n_rewards: int,
                    horizon: int) -> tuple[float, float]:
    """``(m, l)`` of lemma sample-relation: m = (γΓ)² n and
    l = (¼ (|R| + γΓ|Ω|)/(|S| - 1) (|S| / (Γ(1 - γ^H)) ((γ|S|)^H - 1)/(γ|S| - 1) - 1))² n."""
    g = effective_horizon(gamma)
    s = _positive_int(n_states, "|S|")
    if s < 2:
        raise ValueError("the sample relation needs |S| >= 2")
    h = _positive_int(horizon, "H")
    m = (gamma * g) ** 2 * n
    inner = s / (g * (1.0 - gamma**h)) * _geometric(gamma * s, h) - 1.0
    l = (0.25 * (n_rewards + gamma * g * n_observations) / (s - 1) * inner) ** 2 * n  # noqa: E741
    return m, l


@dataclass(frozen=True)
class SampleComplexity:
    """The conditions of the final theorem of appendix B.1 for given ε, δ, T, γ, r_max and sizes.

    ``horizon_min``: the least H that makes ε attainable; ``sigma_max``: the largest per-sample
    failure probability σ at the chosen ``horizon``; ``n_min``: the least n at that σ (``inf`` if
    the horizon is too short); ``m_min``, ``l_min``: the matching m and l of lemma sample-relation.
    """

    horizon: int
    horizon_min: int
    sigma_max: float
    n_min: float
    m_min: float
    l_min: float

    @property
    def feasible(self) -> bool:
        """Whether the horizon satisfies the theorem's H condition."""
        return self.horizon >= self.horizon_min


def sample_complexity(
    epsilon: float, delta: float, *, stop: int, gamma: float, r_max: float, n_states: int,
    n_actions: int, n_observations: int, n_rewards: int, horizon: int | None = None,
) -> SampleComplexity:
    """All three conditions at once; ``horizon=None`` uses the least admissible H."""
    h_min = horizon_min(epsilon, gamma=gamma, r_max=r_max)
    h = h_min if horizon is None else _positive_int(horizon, "H")
    sig = sigma_max(delta, n_actions=n_actions, n_observations=n_observations, horizon=h, stop=stop)
    n = n_min(epsilon, sig, gamma=gamma, r_max=r_max, n_states=n_states, horizon=h, stop=stop)
    if math.isinf(n):
        m = l = math.inf  # noqa: E741
    else:
        m, l = sample_relation(n, gamma=gamma, n_states=n_states, n_observations=n_observations,  # noqa: E741
                               n_rewards=n_rewards, horizon=h)
    return SampleComplexity(horizon=h, horizon_min=h_min, sigma_max=sig, n_min=n, m_min=m, l_min=l)
