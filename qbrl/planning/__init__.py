"""Lookahead planning (paper §3.3): :class:`LookaheadPlanner`, its estimators and its frozen records.

>>> from qbrl import load
>>> from qbrl.planning import LookaheadPlanner
>>> ddn = load("tiger")
>>> record = LookaheadPlanner(ddn, horizon=2).plan(ddn.initial_belief())
>>> ddn.action_labels[record.action], round(record.value, 4)
('listen', 1.475)

The estimators are values: pass objects (``belief=QuantumRejection(executor, schedule)``,
``reward=DirectReward(10)``) or names through :meth:`LookaheadPlanner.from_names`.
"""

from typing import Any

from .belief import (
    BeliefBatch,
    BeliefEstimator,
    ClassicalRejection,
    ExactBelief,
    ProposalParticles,
    QuantumRejection,
    WeightedParticles,
)
from .names import BELIEF_METHODS, make_belief_estimator
from .planner import BeliefUpdate, LookaheadPlanner
from .records import KINDS, PlanRecord, PlanTotals, UpdateLog
from .tree_estimators import (
    OBSERVATION_METHODS,
    REWARD_METHODS,
    DirectObservation,
    DirectReward,
    ExactObservation,
    ExactReward,
    ObservationEstimator,
    RewardEstimator,
    ShotObservation,
    make_observation_estimator,
    make_reward_estimator,
)

__all__ = [
    "LookaheadPlanner",
    "BeliefUpdate",
    "PlanRecord",
    "PlanTotals",
    "UpdateLog",
    "KINDS",
    "REWARD_METHODS",
    "OBSERVATION_METHODS",
    "BELIEF_METHODS",
    "BeliefBatch",
    "BeliefEstimator",
    "ExactBelief",
    "ClassicalRejection",
    "WeightedParticles",
    "ProposalParticles",
    "QuantumRejection",
    "make_belief_estimator",
    "RewardEstimator",
    "ExactReward",
    "DirectReward",
    "ObservationEstimator",
    "ExactObservation",
    "DirectObservation",
    "ShotObservation",
    "make_reward_estimator",
    "make_observation_estimator",
]


def __getattr__(name: str) -> Any:
    if name == "tree_factors":  # one home: qbrl.stats
        import warnings

        from ..stats import tree_factors

        warnings.warn("qbrl.planning.tree_factors is deprecated: import it from qbrl.stats", DeprecationWarning,
                      stacklevel=2)
        return tree_factors
    raise AttributeError(f"module 'qbrl.planning' has no attribute {name!r}")
