"""Episodes: an agent acting on a hidden-state :class:`Environment`, one frozen record per step.

At step t the agent plans on its belief b_t, the environment applies the action and returns
(o, r) drawn from the hidden state, and the agent updates its belief with its own inference.
Alongside, the exact posterior b*_t of the true history (a_0, o_1, ..., a_{t-1}, o_t) is tracked
with :mod:`qbrl.exact`; each step records E[r | b*_t, a_t] and the total-variation distance
½ Σ |b_t - b*_t| of the belief the agent acted on.

Seeds (what a seed fixes): run r of :func:`run_agents` with seed s gives the environment the
stream ``SeedSequence(s, spawn_key=(r, 0))`` — the same for every agent (common random numbers:
the same s_0 and the same noise at each step) — and the agent the separate stream
``SeedSequence(s, spawn_key=(r, 1))``. The same (seed, run) reproduces a run exactly; the noise of
the Aer simulator is seeded from the agent's stream too.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exact import belief_update, expected_reward
from ..planning import PlanRecord, PlanTotals
from ..rng import RngLike, as_generator
from ..stats import SamplingStats
from .agents import Agent
from .environment import Environment

__all__ = ["StepRecord", "Episode", "run_episode", "run_seeds", "run_agents"]


@dataclass(frozen=True, eq=False)
class StepRecord:
    """One real step.

    ``state``: hidden joint state before the step (evaluation only); ``action``/``observation``:
    joint indices; ``reward``: realised, from the hidden state; ``expected_reward``:
    E[r | b*_t, a_t] under the exact posterior of the true history; ``tv_distance``: TV between
    the agent's belief ``belief`` (flat, the one it acted on) and ``exact_belief`` (b*_t, flat);
    ``plan``: the decision's :class:`PlanRecord`; ``update``: stats of the real belief update
    (``update_queries``, ``update_accepted``, executed ``update_gates``), ``update_observation``:
    the cost of estimating P̂(o | b, a) for it when the plan had none; ``belief_samples``: l used (the emulated agent's
    round(l · c_l/q_l)); ``emulation_ratio``: its c_l/q_l; ``belief_reset``: the observation was
    impossible under the agent's belief and it restarted from the uniform belief.
    """

    t: int
    state: int
    action: int
    observation: int
    reward: float
    expected_reward: float
    tv_distance: float
    belief: np.ndarray
    exact_belief: np.ndarray
    plan: PlanRecord
    update: SamplingStats
    update_observation: SamplingStats
    update_gates: Any
    update_queries: int
    update_accepted: int
    belief_samples: int | None
    emulation_ratio: float | None
    belief_reset: bool

    def __post_init__(self) -> None:
        for name in ("belief", "exact_belief"):
            arr = np.array(getattr(self, name), dtype=float).reshape(-1)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)


@dataclass(frozen=True, eq=False)
class Episode:
    """All steps of one run of one agent."""

    agent: str
    kind: str
    run: int
    steps: tuple[StepRecord, ...]

    @property
    def rewards(self) -> np.ndarray:
        """Realised rewards per step, ``(steps,)``."""
        return np.array([s.reward for s in self.steps], dtype=float)

    @property
    def total_reward(self) -> float:
        return float(self.rewards.sum())

    @property
    def plan_totals(self) -> PlanTotals:
        """Summed planning costs of every decision."""
        return sum((s.plan.totals() for s in self.steps), PlanTotals())

    @property
    def update_stats(self) -> SamplingStats:
        """Summed costs of the real belief updates."""
        return sum((s.update for s in self.steps), SamplingStats())

    @property
    def queries(self) -> int:
        """Every query of the run: all estimators of every tree plus the real updates."""
        extra = sum(s.update.queries + s.update_observation.queries for s in self.steps)
        return self.plan_totals.queries + extra

    @property
    def belief_stats(self) -> SamplingStats:
        """Every belief-update cost of the run: the trees' and the real updates'."""
        return self.plan_totals.stats["belief"] + self.update_stats


def run_episode(agent: Agent, env: Environment, steps: int, *, rng: RngLike = None, run: int = 0) -> Episode:
    """Run ``agent`` for ``steps`` steps on ``env``; ``rng`` is the agent's own stream."""
    if isinstance(steps, bool) or int(steps) != steps or steps < 0:
        raise ValueError(f"steps must be a non-negative int, got {steps!r}")
    if env.ddn is not agent.ddn:
        raise ValueError("the agent and the environment must share one network object")
    ddn, gen = agent.ddn, as_generator(rng)
    belief = agent.initial_belief()
    exact = ddn.initial_belief()
    records = []
    for t in range(int(steps)):
        planner, ratio = agent.planner_for(belief)
        plan = planner.plan(belief, rng=gen)
        state = env.state
        o, r = env.step(plan.action)
        upd, reset = agent.update(planner, belief, plan.action, o, plan, rng=gen)
        records.append(StepRecord(
            t=t, state=state, action=plan.action, observation=o, reward=r,
            expected_reward=expected_reward(ddn, exact, plan.action),
            tv_distance=0.5 * float(np.abs(belief.reshape(-1) - exact.reshape(-1)).sum()),
            belief=belief, exact_belief=exact, plan=plan, update=upd.stats, update_observation=upd.observation_stats, update_gates=upd.gates,
            update_queries=upd.queries, update_accepted=upd.accepted,
            belief_samples=planner.samples["belief"], emulation_ratio=ratio, belief_reset=reset,
        ))
        belief = upd.belief
        exact = belief_update(ddn, exact, plan.action, o)
    return Episode(agent=agent.name, kind=agent.kind, run=int(run), steps=tuple(records))


def run_seeds(seed: int, run: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """``(environment, agent)`` seed sequences of run ``run`` (see the module docstring)."""
    if isinstance(seed, bool) or int(seed) != seed or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    return (np.random.SeedSequence(int(seed), spawn_key=(int(run), 0)),
            np.random.SeedSequence(int(seed), spawn_key=(int(run), 1)))


def run_agents(
    agents: Sequence[Agent], *, runs: int, steps: int, seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
    done: Mapping[tuple[str, int], Episode] | None = None,
    on_episode: Callable[[Episode], None] | None = None,
) -> dict[str, list[Episode]]:
    """Every agent for ``runs`` runs of ``steps`` steps on common seeds: ``{name: [Episode]}``.

    Run r of every agent sees the same hidden-state stream; ``progress(done, total)`` is called
    after each episode. ``done`` holds episodes already finished (``{(agent name, run): Episode}``,
    e.g. from a journal): they are used as they are, not run again; ``on_episode(episode)`` is
    called after each new one. Episode r of an agent depends only on (agent, seed, r), so a run
    resumed this way equals an uninterrupted one.
    """
    if isinstance(runs, bool) or int(runs) != runs or runs < 1:
        raise ValueError(f"runs must be a positive int, got {runs!r}")
    if not agents:
        raise ValueError("give at least one agent")
    done = done or {}
    out: dict[str, list[Episode]] = {a.name: [] for a in agents}
    total, count = int(runs) * len(agents), 0
    for r in range(int(runs)):
        env_seed, agent_seed = run_seeds(seed, r)
        for agent in agents:
            ep = done.get((agent.name, r))
            if ep is None:
                env = Environment(agent.ddn, np.random.default_rng(env_seed))
                ep = run_episode(agent, env, steps, rng=np.random.default_rng(agent_seed), run=r)
                if on_episode is not None:
                    on_episode(ep)
            out[agent.name].append(ep)
            count += 1
            if progress is not None:
                progress(count, total)
    return out
