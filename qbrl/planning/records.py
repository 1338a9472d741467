"""Frozen records of planning decisions; costs add up with ``+``.

- :class:`UpdateLog`: one row per belief update of a tree (depth, parent node, action,
  observation, P̂(o | b, a), exact P(o | b, a), queries, accepted).
- :class:`PlanRecord`: one decision: the chosen action, Q of every root action, the stats per
  estimator kind, executed gates, c_l / q_l of the tree (paper §4) and wall time.
- :class:`PlanTotals`: the mergeable cost part of any number of decisions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..stats import SamplingStats
from .estimators import add_resources

__all__ = ["KINDS", "UpdateLog", "PlanRecord", "PlanTotals"]

KINDS = ("reward", "observation", "belief")  # the estimator kinds, in this order everywhere


def _frozen(a: Any, dtype: Any) -> np.ndarray:
    arr = np.array(a, dtype=dtype)
    arr.flags.writeable = False
    return arr


def _kind_stats(stats: Mapping[str, SamplingStats] | None) -> Mapping[str, SamplingStats]:
    stats = dict(stats or {})
    unknown = set(stats) - set(KINDS)
    if unknown:
        raise ValueError(f"unknown estimator kinds {sorted(unknown)}; expected {KINDS}")
    out = {k: stats.get(k, SamplingStats()) for k in KINDS}
    for k, v in out.items():
        if not isinstance(v, SamplingStats):
            raise TypeError(f"stats[{k!r}] must be a SamplingStats, got {type(v).__name__}")
    return MappingProxyType(out)


@dataclass(frozen=True, eq=False)
class UpdateLog:
    """Per-update arrays of one tree, all of length ``n`` (the tree's belief updates).

    ``node`` indexes the parent belief node within its depth; ``p_estimate`` is the planner's
    P̂(o | b, a) that triggered the update, ``p_exact`` the exact P(o | b, a) at the same node.
    """

    depth: np.ndarray
    node: np.ndarray
    action: np.ndarray
    observation: np.ndarray
    p_estimate: np.ndarray
    p_exact: np.ndarray
    queries: np.ndarray
    accepted: np.ndarray

    def __post_init__(self) -> None:
        ints = ("depth", "node", "action", "observation", "queries", "accepted")
        n = None
        for name in ints + ("p_estimate", "p_exact"):
            arr = _frozen(getattr(self, name), np.int64 if name in ints else float).reshape(-1)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
            if n is None:
                n = arr.size
            elif arr.size != n:
                raise ValueError(f"UpdateLog.{name} has {arr.size} entries; expected {n}")

    @classmethod
    def empty(cls) -> UpdateLog:
        z = np.zeros(0)
        return cls(z, z, z, z, z, z, z, z)

    def __len__(self) -> int:
        return int(self.depth.size)

    def at_depth(self, d: int) -> UpdateLog:
        """The rows of tree depth ``d``."""
        m = self.depth == d
        return UpdateLog(*(getattr(self, f)[m] for f in self.__dataclass_fields__))

    @staticmethod
    def concat(logs: list[UpdateLog]) -> UpdateLog:
        if not logs:
            return UpdateLog.empty()
        return UpdateLog(*(np.concatenate([getattr(g, f) for g in logs]) for f in UpdateLog.__dataclass_fields__))


@dataclass(frozen=True, eq=False)
class PlanTotals:
    """Summed costs of ``decisions`` planning decisions; ``+`` merges, ``sum()`` works."""

    decisions: int = 0
    stats: Mapping[str, SamplingStats] = field(default_factory=dict)
    gates: Any = None
    c_l: float = 0.0
    q_l: float = 0.0
    c_l_exact: float = 0.0
    q_l_exact: float = 0.0
    wall_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "stats", _kind_stats(self.stats))
        if int(self.decisions) != self.decisions or self.decisions < 0:
            raise ValueError(f"PlanTotals.decisions must be a non-negative int, got {self.decisions!r}")

    @property
    def queries(self) -> int:
        """Queries of all estimator kinds together."""
        return sum(s.queries for s in self.stats.values())

    def __add__(self, other: PlanTotals) -> PlanTotals:
        if not isinstance(other, PlanTotals):
            return NotImplemented
        return PlanTotals(
            decisions=self.decisions + other.decisions,
            stats={k: self.stats[k] + other.stats[k] for k in KINDS},
            gates=add_resources(self.gates, other.gates),
            c_l=self.c_l + other.c_l,
            q_l=self.q_l + other.q_l,
            c_l_exact=self.c_l_exact + other.c_l_exact,
            q_l_exact=self.q_l_exact + other.q_l_exact,
            wall_s=self.wall_s + other.wall_s,
        )

    def __radd__(self, other):
        if other == 0:
            return self
        return NotImplemented


@dataclass(frozen=True, eq=False)
class PlanRecord:
    """One lookahead decision.

    Attributes
    ----------
    action: joint index of the chosen action (the root's best Q; ties to the lowest index).
    q_values: ``(n_actions,)`` Q(b, a) of every root action.
    value: V(b) = max_a Q(b, a).
    horizon, discount: the tree's H and γ.
    stats: ``{"reward", "observation", "belief"}`` -> :class:`SamplingStats` of this tree.
    gates: executed circuit resources (Σ over shots of B·G^k; zero unless quantum).
    c_l, q_l: Σ 1/P̂ and Σ 1/sqrt(P̂) over the tree's belief-update branches (estimates).
    c_l_exact, q_l_exact: the same sums with the exact P(o | b, a) at the same nodes.
    root_observation: ``(n_actions, n_observations)`` P̂(o | b, a) at the root (``None`` if H = 1).
    updates: the tree's :class:`UpdateLog`.
    wall_s: wall-clock seconds of the decision.
    """

    action: int
    q_values: np.ndarray
    value: float
    horizon: int
    discount: float
    stats: Mapping[str, SamplingStats]
    gates: Any
    c_l: float
    q_l: float
    c_l_exact: float
    q_l_exact: float
    root_observation: np.ndarray | None
    updates: UpdateLog
    wall_s: float

    def __post_init__(self) -> None:
        q = _frozen(self.q_values, float).reshape(-1)
        if not 0 <= int(self.action) < q.size:
            raise ValueError(f"PlanRecord.action {self.action} out of range for {q.size} actions")
        object.__setattr__(self, "action", int(self.action))
        object.__setattr__(self, "q_values", q)
        object.__setattr__(self, "stats", _kind_stats(self.stats))
        if self.root_observation is not None:
            object.__setattr__(self, "root_observation", _frozen(self.root_observation, float))

    @property
    def queries(self) -> int:
        """Queries of all estimator kinds together."""
        return sum(s.queries for s in self.stats.values())

    @property
    def cost_ratio_bound(self) -> float:
        """The tree's ideal speed-up c_l / q_l from exact probabilities (1 if no updates)."""
        return self.c_l_exact / self.q_l_exact if self.q_l_exact else 1.0

    def totals(self) -> PlanTotals:
        """The mergeable cost part of this decision."""
        return PlanTotals(
            decisions=1, stats=self.stats, gates=self.gates, c_l=self.c_l, q_l=self.q_l,
            c_l_exact=self.c_l_exact, q_l_exact=self.q_l_exact, wall_s=self.wall_s,
        )
