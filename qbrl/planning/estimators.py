"""The planner's three estimators, batched over every node of one tree depth.

- expected reward E[r | b, a] (paper eq. leaf-value): exact, or the mean of n direct samples;
- observation distribution P(o | b, a): exact, or the frequencies of m direct samples;
- belief update b' = τ(b, a, o) (paper eq. belief-update): exact, classical rejection sampling
  or quantum rejection sampling, each sampled update an empirical belief of its accepted samples.

Beliefs are flat arrays ``(k, S)`` over joint states. Every sampled draw counts as one query;
the quantum sampler counts 2k + 1 per shot with k Grover iterations. Dense networks use
:mod:`qbrl.planning.tables`; larger ones call :mod:`qbrl.exact` / :mod:`qbrl.sampling` per node.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..exact import expected_reward, observation_probabilities
from ..model import DynamicDecisionNetwork
from ..sampling import direct_sample, sample_columns
from ..stats import SamplingStats
from .belief import BeliefBatch
from .tables import DenseTables, RowSampler

__all__ = [
    "reward_estimates",
    "observation_estimates",
    "rewards",
    "observations",
    "auto_budgets",
    "shot_probabilities",
    "add_resources",
]

# older import paths, kept one release with a DeprecationWarning: the estimators live in
# qbrl.planning (and qbrl.planning.belief); merge_stats is SamplingStats.total
_MOVED = {**{name: "qbrl.planning.belief" for name in (
    "BeliefBatch", "BeliefEstimator", "ExactBelief", "ClassicalRejection", "QuantumRejection", "WeightedParticles",
    "ProposalParticles")}, "make_belief_estimator": "qbrl.planning.names", "belief_updates": "qbrl.planning.names"}


def __getattr__(name: str) -> Any:
    import importlib
    import warnings

    if name in _MOVED:
        warnings.warn(f"qbrl.planning.estimators.{name} is deprecated: import it from qbrl.planning",
                      DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(_MOVED[name]), name)
    if name == "merge_stats":
        warnings.warn("merge_stats is deprecated: use qbrl.SamplingStats.total", DeprecationWarning, stacklevel=2)
        return SamplingStats.total
    if name == "empty_resources":
        warnings.warn("empty_resources is deprecated: use qbrl.compile.Resources()", DeprecationWarning, stacklevel=2)
        from ..compile import Resources

        return Resources
    raise AttributeError(f"module 'qbrl.planning.estimators' has no attribute {name!r}")


def add_resources(a: Any, b: Any) -> Any:
    """``a + b`` for Resources where ``None`` means zero."""
    if a is None:
        return b
    if b is None:
        return a
    return a + b


# ---------------------------------------------------------------------------------- rewards
def reward_estimates(
    ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *,
    n: int | None, gen: np.random.Generator,
) -> tuple[np.ndarray, SamplingStats]:
    """E[r | b, a] for every belief row and action, shape ``(k, A)``; ``n=None`` means exact."""
    est, queries, wall = rewards(ddn, tables, beliefs, n=n, gen=gen)
    return est, (SamplingStats() if n is None else SamplingStats.classical(queries=queries, accepted=queries, wall_s=wall))


def rewards(
    ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *, n: int | None,
    gen: np.random.Generator, states: RowSampler | None = None,
) -> tuple[np.ndarray, int, float]:
    """Kernel of :func:`reward_estimates`: ``(estimates (k, A), queries, wall_s)``."""
    k, A = beliefs.shape[0], ddn.n_actions
    if n is None:
        if tables is not None:
            return beliefs @ tables.reward_mean.T, 0, 0.0
        out = np.array([[expected_reward(ddn, b, a) for a in range(A)] for b in beliefs])
        return out.reshape(k, A), 0, 0.0
    t0 = time.perf_counter()
    if tables is not None:
        s = _draw_states(beliefs, (k, A, n), gen, states)
        rows = s + (np.arange(A) * tables.n_states)[None, :, None]
        j = tables.reward_sampler.draw(rows, gen.random(s.shape))
        est = tables.reward_values[j].mean(axis=2)
    else:
        est = _sampled_rewards(ddn, beliefs, n, gen)
    return est, k * A * n, time.perf_counter() - t0


def _sampled_rewards(ddn: DynamicDecisionNetwork, beliefs: np.ndarray, n: int, gen: np.random.Generator) -> np.ndarray:
    """Mean reward of n direct samples per (belief, action), one ancestral call each (no dense tables)."""
    cols = [i for i, c in enumerate(sample_columns(ddn)) if c in ddn.rewards]
    values = [np.asarray(ddn.variables[r].values, dtype=float) for r in ddn.rewards]
    est = np.zeros((beliefs.shape[0], ddn.n_actions))
    for i, b in enumerate(beliefs):
        for a in range(ddn.n_actions):
            x, _ = direct_sample(ddn, b, a, n, rng=gen)
            est[i, a] = sum(v[x[:, c]] for v, c in zip(values, cols)).mean() if cols else 0.0
    return est


# ---------------------------------------------------------------------------------- observations
def observation_estimates(
    ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *,
    m: int | None, gen: np.random.Generator,
) -> tuple[np.ndarray, SamplingStats]:
    """P(o | b, a) for every belief row and action, shape ``(k, A, O)``; ``m=None`` means exact."""
    est, queries, wall = observations(ddn, tables, beliefs, m=m, gen=gen)
    return est, (SamplingStats() if m is None else SamplingStats.classical(queries=queries, accepted=queries, wall_s=wall))


def observations(
    ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *, m: int | None,
    gen: np.random.Generator, states: RowSampler | None = None,
) -> tuple[np.ndarray, int, float]:
    """Kernel of :func:`observation_estimates`: ``(estimates (k, A, O), queries, wall_s)``."""
    k, A, n_obs = beliefs.shape[0], ddn.n_actions, ddn.n_observations
    if m is None:
        if tables is not None:
            return np.einsum("ks,aso->kao", beliefs, tables.O), 0, 0.0
        out = np.array([[observation_probabilities(ddn, b, a).reshape(-1) for a in range(A)] for b in beliefs])
        return out.reshape(k, A, n_obs), 0, 0.0
    t0 = time.perf_counter()
    if tables is not None:
        s = _draw_states(beliefs, (k, A, m), gen, states)
        rows = s + (np.arange(A) * tables.n_states)[None, :, None]
        o = tables.observation_sampler.draw(rows, gen.random(s.shape))
        flat = (np.arange(k * A).reshape(k, A, 1) * n_obs + o).reshape(-1)
        est = np.bincount(flat, minlength=k * A * n_obs).reshape(k, A, n_obs) / m
    else:
        cols = [i for i, c in enumerate(sample_columns(ddn)) if c in ddn.observations]
        est = np.zeros((k, A, n_obs))
        for i, b in enumerate(beliefs):
            for a in range(A):
                x, _ = direct_sample(ddn, b, a, m, rng=gen)
                joint = np.ravel_multi_index(tuple(x[:, cols].T), ddn.observation_shape)
                est[i, a] = np.bincount(joint, minlength=n_obs) / m
    return est, k * A * m, time.perf_counter() - t0


def shot_probabilities(batch: BeliefBatch, node: np.ndarray, action: np.ndarray, observation: np.ndarray,
                       shape: tuple[int, ...]) -> np.ndarray:
    """P̂(o | b, a) ``shape (k, A, O)`` from the shots of the belief updates ``batch`` for the
    queries ``(node[i], action[i], observation[i])`` (observation="shots").

    A rejection-sampling update for (b, a, o) accepts a shot with probability sin²((2k+1)θ),
    sin²θ = P(o | b, a), so its shots give the maximum-likelihood P̂(o | b, a)
    (:func:`qbrl.quantum.estimate_p`; classical rejection: accepted / draws). The updates of one
    (b, a) estimate each of its observations separately, so their MLEs need not sum to 1; they
    are normalised over o (an (b, a) whose MLEs are all 0, e.g. budgets that accepted nothing,
    keeps zeros). Observations without an update (impossible ones) get 0.
    """
    from ..quantum.estimate import estimate_p_counts, shot_counts  # planning sits above quantum

    raw = np.zeros(node.size)
    for i in range(node.size):
        if batch.parts:
            raw[i] = estimate_p_counts(*shot_counts(batch.parts[i])).p
        else:  # the vectorised classical path: k = 0 draws only
            n, a = int(batch.queries[i]), int(batch.accepted[i])
            raw[i] = a / n if n else 0.0
    p = np.zeros(shape)
    p[node, action, observation] = np.nan_to_num(raw)
    total = p.sum(axis=2, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, p / total, 0.0)


def _draw_states(beliefs: np.ndarray, shape: tuple[int, ...], gen: np.random.Generator,
                 states: RowSampler | None = None) -> np.ndarray:
    """Joint states ``shape`` drawn from ``beliefs[i]`` along the first axis."""
    rows = np.arange(shape[0]).reshape((-1,) + (1,) * (len(shape) - 1))
    return (states or RowSampler(beliefs)).draw(rows, gen.random(shape))


def auto_budgets(p_estimates: np.ndarray, samples: int) -> np.ndarray:
    """The classical agent's expected spend per update, ceil(l / P̂(o)) (the fixed-budget default)."""
    p = np.asarray(p_estimates, dtype=float)
    if np.any(p <= 0):
        raise ValueError("an automatic query budget needs P̂(o) > 0")
    return np.maximum(1, np.ceil(samples / p - 1e-9)).astype(np.int64)
