"""The names edge of the planner: estimator names, sample counts and quantum strategy names turned
into estimator objects once (:meth:`qbrl.planning.LookaheadPlanner.from_names`; the CLI and
:func:`qbrl.experiments.make_agent` build planners through it)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model import DynamicDecisionNetwork
from .belief import (
    BeliefBatch,
    BeliefEstimator,
    ClassicalRejection,
    ExactBelief,
    ProposalParticles,
    QuantumRejection,
    WeightedParticles,
)
from .records import KINDS
from .tables import DenseTables, RowSampler
from .tree_estimators import (
    OBSERVATION_METHODS,
    REWARD_METHODS,
    count,
    make_observation_estimator,
    make_reward_estimator,
)

__all__ = ["BELIEF_METHODS", "count", "sample_counts", "parse_budget", "resolve_estimators", "make_belief_estimator",
           "belief_updates"]

BELIEF_METHODS = ("exact", "classical", "weighted", "proposal", "quantum")


def sample_counts(samples: Any) -> dict[str, int]:
    """``samples=`` as ``{kind: count}``: one int for every kind, or a mapping of some kinds."""
    if samples is None:
        return {}
    if isinstance(samples, Mapping):
        unknown = set(samples) - set(KINDS)
        if unknown:
            raise ValueError(f"samples has unknown keys {sorted(unknown)}; expected some of {KINDS}")
        return {k: count(v, f"samples[{k!r}]") for k, v in samples.items() if v is not None}
    n = count(samples, "samples")
    return dict.fromkeys(KINDS, n)


def parse_budget(budget: Any) -> int | str | None:
    """``None``, ``"auto"`` or a positive int of queries per belief update."""
    if budget is None or budget == "auto":
        return budget
    try:
        return count(budget, "budget")
    except ValueError:
        raise ValueError(f"budget must be a positive int (queries per belief update) or 'auto', "
                         f"got {budget!r}") from None


def _check_names(reward: Any, observation: Any, belief: Any) -> None:
    for what, value, allowed in (("reward", reward, REWARD_METHODS), ("observation", observation, OBSERVATION_METHODS),
                                 ("belief", belief, BELIEF_METHODS)):
        if isinstance(value, str) and value not in allowed:
            raise ValueError(f"{what} estimator must be one of {allowed}, got {value!r}")


def _belief(belief: Any, backend: Any, schedule: Any, threads: Any, memory_limit: Any) -> BeliefEstimator:
    from ..quantum.registry import BACKEND_NAMES

    threads = None if threads is None else count(threads, "threads")
    if belief == "quantum" and isinstance(backend, str) and backend not in BACKEND_NAMES:
        raise ValueError(f"unknown quantum backend {backend!r}: use one of {BACKEND_NAMES} or a BaseSamplerV2")
    return make_belief_estimator(belief, backend=backend, schedule=schedule, threads=threads,
                                 memory_limit=memory_limit)


def resolve_estimators(*, reward: Any = "exact", observation: Any = "exact", belief: Any = "exact",
                       samples: Any = None, budget: Any = None, backend: Any = "aer", schedule: Any = "exponential",
                       threads: Any = None, memory_limit: Any = None) -> dict:
    """The planner's keyword arguments of objects: ``reward``, ``observation``, ``belief``
    estimators, ``samples`` (the belief updates' l) and ``budget``. Names are checked against
    the estimator lists; ``samples`` is one int for all sampled estimators or a mapping
    ``{"reward": n, "observation": m, "belief": l}``; ``backend``/``schedule``/``threads``/
    ``memory_limit`` configure ``belief="quantum"`` (:class:`~qbrl.planning.QuantumRejection`)."""
    _check_names(reward, observation, belief)
    est = _belief(belief, backend, schedule, threads, memory_limit)
    budget = parse_budget(budget)  # before the samples check, which names samples=
    counts = sample_counts(samples)
    rew = make_reward_estimator(reward, counts.get("reward"))  # in KINDS order: the first missing count is named
    obs = make_observation_estimator(observation, counts.get("observation"))
    return {"reward": rew, "observation": obs, "belief": est,
            "samples": counts.get("belief") if est.sampled else None, "budget": budget}


def make_belief_estimator(belief: Any = "exact", *, backend: Any = "aer", schedule: Any = "exponential",
                          threads: int | None = None, memory_limit: Any = None) -> BeliefEstimator:
    """A :class:`BeliefEstimator` from a name ("exact", "classical", "weighted", "quantum") or an estimator
    object (returned as is); ``backend``/``schedule``/``threads`` configure "quantum"."""
    if not isinstance(belief, str):
        if isinstance(belief, BeliefEstimator):
            return belief
        raise TypeError(f"belief must be a name or a BeliefEstimator, got {type(belief).__name__}")
    if belief == "exact":
        return ExactBelief()
    if belief == "classical":
        return ClassicalRejection()
    if belief == "weighted":
        return WeightedParticles()
    if belief == "proposal":
        return ProposalParticles()
    if belief == "quantum":
        return QuantumRejection.from_names(backend, schedule, threads=threads, memory_limit=memory_limit)
    raise ValueError(f"unknown belief estimator {belief!r}: use 'exact', 'classical', 'weighted', 'proposal', 'quantum' "
                     "or a BeliefEstimator")


def belief_updates(
    ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray,
    node: np.ndarray, action: np.ndarray, observation: np.ndarray, *,
    method: Any, accepted: int | None = None, budgets: np.ndarray | None = None,
    p_estimates: np.ndarray | None = None, gen: np.random.Generator,
    backend: Any = "aer", schedule: Any = "exponential", max_queries: int = 10**7,
    states: RowSampler | None = None, threads: int | None = None, memory_limit: Any = None,
) -> BeliefBatch:
    """τ(b_node, a, o) for each query ``(node[i], action[i], observation[i])`` in one batch.

    Deprecated (one release): build the estimator once with :func:`make_belief_estimator` and
    call its :meth:`BeliefEstimator.updates`.
    """
    import warnings

    warnings.warn("belief_updates is deprecated: est = make_belief_estimator(method, ...); est.updates(...)",
                  DeprecationWarning, stacklevel=2)
    est = make_belief_estimator(method, backend=backend, schedule=schedule, threads=threads,
                                memory_limit=memory_limit)
    return est.updates(ddn, tables, beliefs, node, action, observation, accepted=accepted, budgets=budgets,
                       p_estimates=p_estimates, gen=gen, max_queries=max_queries, states=states)
