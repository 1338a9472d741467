"""Summaries of episodes at the reporting edge: mean ± s.e.m. over runs and tidy step rows.

Per agent and run: cumulative reward, belief-update queries (trees and real updates), all
queries, the measured cost ratio against a reference agent (its queries per accepted belief
sample divided by the agent's, paired by run under common seeds) and the ideal c_l / q_l of the
agent's trees (Σ c_l / Σ q_l with exact probabilities over all its decisions).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..model import DynamicDecisionNetwork
from .episodes import Episode

__all__ = ["Estimate", "AgentSummary", "summarize", "step_rows", "STEP_COLUMNS"]


@dataclass(frozen=True)
class Estimate:
    """Mean and standard error of the mean over ``n`` runs (s.e.m. is nan for n = 1)."""

    mean: float
    sem: float
    n: int

    @classmethod
    def of(cls, values: Sequence[float]) -> Estimate:
        x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
        if x.size == 0:
            return cls(float("nan"), float("nan"), 0)
        sem = float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else float("nan")
        return cls(float(x.mean()), sem, int(x.size))

    def format(self, digits: int = 2) -> str:
        if self.n == 0:
            return "-"
        if math.isnan(self.sem):
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} ± {self.sem:.{digits}f}"

    def to_dict(self) -> dict:
        return {"mean": _json_float(self.mean), "sem": _json_float(self.sem), "n": self.n}


def _json_float(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class AgentSummary:
    """Per-agent estimates over runs (see the module docstring)."""

    agent: str
    kind: str
    runs: int
    reward: Estimate
    belief_queries: Estimate
    queries: Estimate
    accepted: Estimate
    cost_ratio: Estimate
    ideal_ratio: Estimate

    def to_dict(self) -> dict:
        out = {"agent": self.agent, "kind": self.kind, "runs": self.runs}
        for f in ("reward", "belief_queries", "queries", "accepted", "cost_ratio", "ideal_ratio"):
            out[f] = getattr(self, f).to_dict()
        return out


def _per_accepted(ep: Episode) -> float:
    """Belief-update queries per effective sample (accepted samples; ESS for weighting)."""
    st = ep.belief_stats
    e = st.effective_samples
    return st.queries / e if e > 0 else float("nan")


def _ideal(ep: Episode) -> float:
    c = sum(s.plan.c_l_exact for s in ep.steps)
    q = sum(s.plan.q_l_exact for s in ep.steps)
    return c / q if q else float("nan")


def _paired_ratios(eps: Sequence[Episode], ref: Sequence[Episode] | None) -> list[float]:
    """Per run that ``ref`` also has: its queries per effective sample over this agent's."""
    if ref is None:
        return []
    by_run = {e.run: e for e in ref}
    ratios: list[float] = []
    for e in eps:
        if e.run in by_run:
            mine, theirs = _per_accepted(e), _per_accepted(by_run[e.run])
            ratios.append(theirs / mine if mine and math.isfinite(mine) else float("nan"))
    return ratios


def _summary(name: str, eps: Sequence[Episode], ref: Sequence[Episode] | None) -> AgentSummary:
    return AgentSummary(
        agent=name, kind=eps[0].kind, runs=len(eps),
        reward=Estimate.of([e.total_reward for e in eps]),
        belief_queries=Estimate.of([e.belief_stats.queries for e in eps]),
        queries=Estimate.of([e.queries for e in eps]),
        accepted=Estimate.of([e.belief_stats.accepted for e in eps]),
        cost_ratio=Estimate.of(_paired_ratios(eps, ref)),
        ideal_ratio=Estimate.of([_ideal(e) for e in eps]),
    )


def summarize(results: Mapping[str, Sequence[Episode]], *, reference: str | None = "classical") -> list[AgentSummary]:
    """One :class:`AgentSummary` per agent; the cost ratio is against ``reference`` if present."""
    ref = results.get(reference) if reference is not None else None
    return [_summary(name, eps, ref) for name, eps in results.items() if eps]


STEP_COLUMNS = (
    "problem", "agent", "kind", "run", "t", "state", "action", "action_label", "observation",
    "observation_label", "reward", "cumulative_reward", "expected_reward", "tv_distance",
    "q_value", "reward_queries", "observation_queries", "belief_queries", "belief_accepted",
    "shots", "grover_iterations", "sampler_jobs", "update_queries", "update_accepted",
    "belief_samples", "c_l", "q_l", "c_l_exact", "q_l_exact", "emulation_ratio", "gates_cx",
    "gates_ops", "belief_reset", "plan_wall_s", "belief_effective", "update_effective",
    "belief_evaluations", "update_evaluations", "belief_cx", "update_cx", "belief_updates",
    "executed_circuits", "executed_shots", "simulation_s",
)


def _gate(gates, name: str):
    return getattr(gates, name, None) if gates is not None else 0


def step_rows(ddn: DynamicDecisionNetwork, episode: Episode) -> list[dict]:
    """Tidy rows, one per step, with the columns :data:`STEP_COLUMNS`."""
    rows, cum = [], 0.0
    for s in episode.steps:
        cum += s.reward
        st = s.plan.stats
        b = st["belief"]
        rows.append({
            "problem": ddn.name, "agent": episode.agent, "kind": episode.kind, "run": episode.run,
            "t": s.t, "state": s.state, "action": s.action, "action_label": ddn.action_labels[s.action],
            "observation": s.observation, "observation_label": ddn.observation_labels[s.observation],
            "reward": s.reward, "cumulative_reward": cum, "expected_reward": s.expected_reward,
            "tv_distance": s.tv_distance, "q_value": s.plan.value,
            "reward_queries": st["reward"].queries, "observation_queries": st["observation"].queries,
            "belief_queries": b.queries, "belief_accepted": b.accepted, "shots": b.shots,
            "grover_iterations": b.grover_iterations, "sampler_jobs": b.sampler_jobs,
            "update_queries": s.update_queries, "update_accepted": s.update_accepted,
            "belief_samples": s.belief_samples, "c_l": s.plan.c_l, "q_l": s.plan.q_l,
            "c_l_exact": s.plan.c_l_exact, "q_l_exact": s.plan.q_l_exact,
            "emulation_ratio": s.emulation_ratio, "gates_cx": _gate(s.plan.gates, "cx"),
            "gates_ops": _gate(s.plan.gates, "size"), "belief_reset": s.belief_reset,
            "plan_wall_s": s.plan.wall_s, "belief_effective": b.effective_samples,
            "update_effective": s.update.effective_samples,
            "belief_evaluations": b.evaluations, "update_evaluations": s.update.evaluations,
            "belief_cx": b.cx, "update_cx": s.update.cx, "belief_updates": len(s.plan.updates),
            "executed_circuits": b.circuits + s.update.circuits, "executed_shots": b.shots + s.update.shots,
            "simulation_s": b.simulation_s + s.update.simulation_s,
        })
    return rows
