"""The planner's reward and observation estimators as values (the belief estimators live in
:mod:`qbrl.planning.belief`).

- rewards E[r | b, a]: :class:`ExactReward`, or :class:`DirectReward` ``(n)``: the mean of n
  direct samples;
- observations P(o | b, a): :class:`ExactObservation`, :class:`DirectObservation` ``(m)``: the
  frequencies of m direct samples, or :class:`ShotObservation`: P̂(o | b, a) from the belief
  updates' own shots (:func:`qbrl.planning.estimators.shot_probabilities`).

Each estimator says what it needs (``samples``: its sample count, ``None`` when exact;
``from_shots``) and describes itself; :func:`make_reward_estimator` and
:func:`make_observation_estimator` turn the names the CLI and configs use into these values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..model import DynamicDecisionNetwork
from .estimators import observations, rewards
from .tables import DenseTables, RowSampler

__all__ = [
    "RewardEstimator", "ObservationEstimator", "ExactReward", "DirectReward", "ExactObservation",
    "DirectObservation", "ShotObservation", "make_reward_estimator", "make_observation_estimator",
    "REWARD_METHODS", "OBSERVATION_METHODS",
]

REWARD_METHODS = ("exact", "direct")
OBSERVATION_METHODS = ("exact", "direct", "shots")


def count(value, what: str) -> int:
    """``value`` as a positive int (an integral float is accepted), else ValueError naming ``what``."""
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not ok and isinstance(value, (float, np.floating)):
        ok = float(value).is_integer()
    if not ok or value < 1:
        raise ValueError(f"{what} must be a positive int, got {value!r}")
    return int(value)


@runtime_checkable
class RewardEstimator(Protocol):
    """E[r | b, a] for every belief row and action: ``estimate(ddn, tables, beliefs, *, gen,
    states) -> (estimates (k, A), queries, wall_s)``; ``samples``: n, or None when exact."""

    name: str
    samples: int | None

    def estimate(self, ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *,
                 gen: np.random.Generator, states: RowSampler | None = None) -> tuple[np.ndarray, int, float]: ...


@dataclass(frozen=True)
class ExactReward:
    """The exact expected reward (no queries)."""

    name = "exact"
    samples = None

    def estimate(self, ddn, tables, beliefs, *, gen, states=None):
        return rewards(ddn, tables, beliefs, n=None, gen=gen, states=states)


@dataclass(frozen=True)
class DirectReward:
    """The mean reward of ``n`` direct samples per (belief, action); each draw is one query."""

    n: int
    name = "direct"

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", count(self.n, "samples['reward']"))

    @property
    def samples(self) -> int:
        return self.n

    def estimate(self, ddn, tables, beliefs, *, gen, states=None):
        return rewards(ddn, tables, beliefs, n=self.n, gen=gen, states=states)


@runtime_checkable
class ObservationEstimator(Protocol):
    """P(o | b, a) for every belief row and action: ``estimate(...) -> (estimates (k, A, O),
    queries, wall_s)``. ``samples``: m, or None; ``from_shots``: the estimate comes from the
    belief updates' shots instead (``estimate`` then gives the exact support to update)."""

    name: str
    samples: int | None
    from_shots: bool

    def estimate(self, ddn: DynamicDecisionNetwork, tables: DenseTables | None, beliefs: np.ndarray, *,
                 gen: np.random.Generator, states: RowSampler | None = None) -> tuple[np.ndarray, int, float]: ...


@dataclass(frozen=True)
class ExactObservation:
    """The exact P(o | b, a) (no queries)."""

    name = "exact"
    samples = None
    from_shots = False

    def estimate(self, ddn, tables, beliefs, *, gen, states=None):
        return observations(ddn, tables, beliefs, m=None, gen=gen, states=states)


@dataclass(frozen=True)
class DirectObservation:
    """Frequencies of ``m`` direct samples per (belief, action); the tree branches on at most m
    observations."""

    m: int
    name = "direct"
    from_shots = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "m", count(self.m, "samples['observation']"))

    @property
    def samples(self) -> int:
        return self.m

    def estimate(self, ddn, tables, beliefs, *, gen, states=None):
        return observations(ddn, tables, beliefs, m=self.m, gen=gen, states=states)


@dataclass(frozen=True)
class ShotObservation:
    """P̂(o | b, a) from the belief updates' own shots (no sample of its own): the tree updates
    every possible observation (the exact support) and each update's acceptance likelihood gives
    the MLE of its P(o | b, a), normalised over o. Needs a rejection-sampling belief estimator."""

    name = "shots"
    samples = None
    from_shots = True

    def estimate(self, ddn, tables, beliefs, *, gen, states=None):
        return observations(ddn, tables, beliefs, m=None, gen=gen)


def make_reward_estimator(reward="exact", samples: int | None = None) -> RewardEstimator:
    """A reward estimator from a name ("exact", "direct" with ``samples`` n) or an estimator."""
    if not isinstance(reward, str):
        if isinstance(reward, RewardEstimator):
            return reward
        raise TypeError(f"reward must be a name or a RewardEstimator, got {type(reward).__name__}")
    if reward not in REWARD_METHODS:
        raise ValueError(f"reward estimator must be one of {REWARD_METHODS}, got {reward!r}")
    if reward == "exact":
        return ExactReward()
    if samples is None:
        raise ValueError("the reward estimator samples: give samples= (an int or {'reward': count})")
    return DirectReward(samples)


def make_observation_estimator(observation="exact", samples: int | None = None) -> ObservationEstimator:
    """An observation estimator from a name ("exact", "direct" with ``samples`` m, "shots") or
    an estimator."""
    if not isinstance(observation, str):
        if isinstance(observation, ObservationEstimator):
            return observation
        raise TypeError(f"observation must be a name or an ObservationEstimator, got {type(observation).__name__}")
    if observation not in OBSERVATION_METHODS:
        raise ValueError(f"observation estimator must be one of {OBSERVATION_METHODS}, got {observation!r}")
    if observation == "exact":
        return ExactObservation()
    if observation == "shots":
        return ShotObservation()
    if samples is None:
        raise ValueError("the observation estimator samples: give samples= (an int or {'observation': count})")
    return DirectObservation(samples)
