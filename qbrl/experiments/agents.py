"""Agents (a planner plus its belief-update method) and the paper's comparison protocols.

Agents, by kind:

- ``exact``: every estimator exact — the quality ceiling; spends no queries.
- ``filter``: n and m direct samples for E[r | b, a] and P(o | b, a) as the sampling agents,
  exact belief updates (the exact filter), whose cost is recorded in evaluations (no queries).
- ``classical``: n direct samples for E[r | b, a], m for P(o | b, a), classical rejection
  sampling for belief updates (l accepted samples, or a query budget).
- ``weighted``: as classical, but belief updates by likelihood weighting (weighted particles
  until their effective sample size reaches l, or a query budget): stronger than rejection
  where observations are noisy.
- ``proposal``: as classical, but belief updates by the evidence-aware particle update (s ~ b
  weighted by P(o | s, a), s' ~ P(s' | s, a, o); ESS >= l, or a query budget): the strongest
  classical sampler here, given CPT values.
- ``quantum``: as classical, but belief updates by quantum rejection sampling on a backend
  (``aer`` by default, ``ideal`` on request) with a schedule.
- ``emulated``: the paper's own protocol — the *classical* agent given round(l · c_l / q_l)
  accepted samples per belief update, c_l / q_l from the exact tree at its current belief.
  It runs no circuit and is always labelled as an emulation.

After each real step an agent updates its belief with the inference it plans with (an empirical
belief of its accepted samples for the sampling agents). If the real observation is impossible
under the agent's belief, or so unlikely that its update hits ``max_queries``, the agent restarts
from the uniform belief and records the reset (the exhausted attempt's queries are counted).

Protocols (paper §5): ``samples`` — every agent gets l accepted samples per belief update
(compare queries); ``budget`` — every belief update of every agent gets the same query budget,
by default the classical agent's expected spend ceil(l / P̂(o | b, a)) (compare rewards);
``emulated`` — the samples protocol with every quantum agent replaced by the emulated one.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..errors import BudgetExhausted, ImpossibleEvidence
from ..model import DynamicDecisionNetwork
from ..planning import BeliefUpdate, LookaheadPlanner, PlanRecord
from ..rng import RngLike
from ..sampling import DEFAULT_MAX_QUERIES
from ..stats import SamplingStats

__all__ = ["AGENT_KINDS", "PROTOCOLS", "Agent", "make_agent", "protocol_agents"]

AGENT_KINDS = ("exact", "filter", "classical", "weighted", "proposal", "quantum", "emulated")
PROTOCOLS = ("samples", "budget", "emulated")


@dataclass(frozen=True, eq=False)
class Agent:
    """An immutable agent: a name, its kind and its planner (the belief lives in the episode).

    ``base_samples`` is l for the emulated agent (its planner is rebuilt per decision with
    round(l · c_l / q_l) belief samples); ``pilot`` the exact planner that supplies c_l / q_l.
    """

    name: str
    kind: str
    planner: LookaheadPlanner
    base_samples: int | None = None
    pilot: LookaheadPlanner | None = field(default=None, repr=False)

    @property
    def ddn(self) -> DynamicDecisionNetwork:
        return self.planner.ddn

    def initial_belief(self) -> np.ndarray:
        """The belief an episode starts from: the network's prior (known exactly to every agent)."""
        return self.ddn.initial_belief()

    def planner_for(self, belief: np.ndarray) -> tuple[LookaheadPlanner, float | None]:
        """The planner to use at ``belief`` and, for the emulated agent, the c_l / q_l it used."""
        if self.kind != "emulated":
            return self.planner, None
        pilot = self.pilot.plan(belief)
        ratio = pilot.c_l_exact / pilot.q_l_exact if pilot.q_l_exact else 1.0
        p = self.planner
        planner = LookaheadPlanner(
            p.ddn, p.horizon, discount=p.discount, reward=p.reward_estimator, observation=p.observation_estimator,
            belief=p.estimator, samples=max(1, round(self.base_samples * ratio)), max_queries=p.max_queries,
            max_tree_size=p.max_tree_size,
        )
        return planner, ratio

    def act(self, belief: np.ndarray, rng: RngLike = None) -> PlanRecord:
        """One decision at ``belief`` (without the emulation bookkeeping; see :meth:`planner_for`)."""
        return self.planner_for(belief)[0].plan(belief, rng=rng)

    def update(
        self, planner: LookaheadPlanner, belief: np.ndarray, action: int, observation: int,
        plan: PlanRecord | None, rng: RngLike = None,
    ) -> tuple[BeliefUpdate, bool]:
        """The agent's belief after a real ``(action, observation)``; ``(update, reset)``."""
        p_hat = None
        if plan is not None and plan.root_observation is not None:
            p_hat = float(plan.root_observation[action].reshape(-1)[observation])
        uniform = np.full(self.ddn.state_shape, 1.0 / self.ddn.n_states)
        try:
            return planner.update(belief, action, observation, p_estimate=p_hat, rng=rng), False
        except ImpossibleEvidence:
            return planner.update(uniform, action, observation, rng=rng), True
        except BudgetExhausted as exc:  # so unlikely under the belief that the cap was hit: reset, and pay
            up = planner.update(uniform, action, observation, rng=rng)
            spent = exc.stats if isinstance(exc.stats, SamplingStats) else SamplingStats()
            return replace(up, stats=spent + up.stats, queries=up.queries + spent.queries), True


def make_agent(
    kind: str,
    ddn: DynamicDecisionNetwork,
    *,
    horizon: int = 2,
    samples: int = 5,
    budget: int | str | None = None,
    backend: Any = "aer",
    schedule: Any = "exponential",
    reward_samples: int | None = None,
    observation_samples: int | None = None,
    discount: float | None = None,
    max_queries: int = DEFAULT_MAX_QUERIES,
    name: str | None = None,
    threads: int | None = None,
    memory_limit: Any = None,
    max_tree_size: int | None = None,
    observation: str | None = None,
) -> Agent:
    """An agent of ``kind`` (see the module docstring).

    ``samples`` is l (accepted samples per belief update); ``reward_samples`` (n) and
    ``observation_samples`` (m) default to ``samples``; 0 makes that estimator exact. ``threads``
    caps Aer's threads for the quantum agent, ``memory_limit`` its simulated statevector (bytes or
    ``"16GiB"``); ``max_tree_size`` overrides the planner's tree-size limit. ``observation``:
    ``None`` (direct with m samples, exact when m = 0), ``"direct"``, ``"exact"`` or ``"shots"``
    (P̂(o | b, a) from the belief updates' own shots; classical and quantum agents only).
    """
    if kind not in AGENT_KINDS:
        raise ValueError(f"unknown agent {kind!r}; choose from {AGENT_KINDS}")
    tree = {} if max_tree_size is None else {"max_tree_size": max_tree_size}
    if kind == "exact":
        return Agent(name or "exact", kind, LookaheadPlanner(ddn, horizon, discount=discount, **tree))
    common = dict(discount=discount, max_queries=max_queries, **tree,
                  **_estimators(kind, samples, reward_samples, observation_samples, observation))
    if budget is not None and kind in NO_BUDGET:
        raise ValueError(NO_BUDGET[kind])
    if kind == "emulated":
        planner = LookaheadPlanner.from_names(ddn, horizon, belief="classical", **common)
        pilot = LookaheadPlanner(ddn, horizon, discount=discount, **tree)
        return Agent(name or "emulated", kind, planner, base_samples=int(samples), pilot=pilot)
    extra = ({"backend": backend, "schedule": schedule, "threads": threads, "memory_limit": memory_limit}
             if kind == "quantum" else {})
    planner = LookaheadPlanner.from_names(ddn, horizon, belief="exact" if kind == "filter" else kind, budget=budget,
                                          **common, **extra)
    return Agent(name or kind, kind, planner)


NO_BUDGET = {  # agents that take no query budget, and why
    "emulated": "the emulated agent gets round(l · c_l/q_l) samples; it takes no query budget",
    "filter": "the filter agent updates beliefs exactly; it takes no query budget",
}


def _estimators(kind: str, samples: Any, reward_samples: Any, observation_samples: Any,
                observation: str | None) -> dict:
    """The estimator names and sample counts of a sampling agent: n and m default to l, and 0
    makes that estimator exact."""
    n = samples if reward_samples is None else reward_samples
    m = samples if observation_samples is None else observation_samples
    for what, v in (("samples", samples), ("reward_samples", n), ("observation_samples", m)):
        _check_count(what, v, least=1 if what == "samples" else 0)
    observation = _observation(kind, observation, m)
    counts = {"reward": n or None, "observation": m if observation == "direct" else None, "belief": samples}
    return {"reward": "direct" if n else "exact", "observation": observation, "samples": counts}


def _check_count(what: str, v: Any, *, least: int) -> None:
    if isinstance(v, bool) or int(v) != v or v < least:
        raise ValueError(f"{what} must be a {'positive' if least else 'non-negative'} int, got {v!r}")


def _observation(kind: str, observation: str | None, m: int) -> str:
    """The observation estimator's name: direct with m samples, exact when m = 0, unless given."""
    if observation is None:
        return "direct" if m else "exact"
    if observation not in ("direct", "exact", "shots"):
        raise ValueError(f"observation must be 'direct', 'exact' or 'shots', got {observation!r}")
    if observation == "shots" and kind not in ("classical", "quantum"):
        raise ValueError(f"observation='shots' reads P(o | b, a) from rejection sampling's shots: the {kind} "
                         "agent has none (use a classical or quantum agent)")
    if observation == "direct" and not m:
        raise ValueError("observation='direct' needs observation_samples >= 1")
    return observation


def _check_protocol(protocol: str, kinds: Sequence[str], budget: Any) -> list[str]:
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; choose from {PROTOCOLS}")
    kinds = list(kinds)
    if not kinds:
        raise ValueError("give at least one agent")
    for k in kinds:
        if k not in AGENT_KINDS:
            raise ValueError(f"unknown agent {k!r}; choose from {AGENT_KINDS}")
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"agents listed twice: {kinds}")
    if budget is not None and protocol != "budget":
        raise ValueError(f"--budget applies to the budget protocol, not {protocol!r}")
    return kinds


def protocol_agents(
    protocol: str, kinds: Sequence[str], ddn: DynamicDecisionNetwork, *, budget: int | None = None,
    **kwargs: Any,
) -> list[Agent]:
    """The agents of ``kinds`` configured for ``protocol`` (see the module docstring).

    Under ``budget`` the per-update budget is ``budget`` if given, else ``"auto"``; exact agents
    spend no queries and take none.
    """
    kinds = _check_protocol(protocol, kinds, budget)
    agents = []
    for k in kinds:
        if protocol == "emulated" and k == "quantum":
            k = "emulated"
        if protocol == "budget" and k == "emulated":
            raise ValueError("the emulated agent belongs to the samples/emulated protocols, not budget")
        spends = protocol == "budget" and k not in ("exact", "filter")
        agents.append(make_agent(k, ddn, budget=(budget if budget is not None else "auto") if spends else None,
                                 **kwargs))
    names = [a.name for a in agents]
    if len(set(names)) != len(names):
        raise ValueError(f"agents collide under protocol {protocol!r}: {names}")
    return agents
