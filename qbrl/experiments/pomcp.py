"""POMCP (Silver & Veness 2010) on any qbrl network, through the published pomdp-py planner.

:class:`PomdpPyModel` (build once per network, hold) gives pomdp-py models over joint indices:
a transition that draws (s', o) jointly from K[a, s, s', o] = P(s', o | s, a)
(:func:`qbrl.exact.transition_kernel`) — pomdp-py samples o from (s', a) alone, but a DDN's o may
depend on s too, so the next state carries its o and the observation model returns it; rewards
E[r | s, a, s', o] of the drawn transition (mean E[r | s, a], so POMCP's values are unchanged);
every joint action with uniform random rollouts; particles from the network's initial belief.

The planner is ``pomdp_py.POMCP`` itself: the network's discount, ``max_depth`` = the stated
horizon H (depth counts from 0: a rollout path has H rewards, the tree may go one level deeper),
``planning_time`` seconds or ``num_sims`` simulations per decision, UCB1's constant c = max − min
of E[r | s, a] unless given (pomdp-py's default √2 ignores the reward scale). The belief update is
pomdp-py's; where it raises on particle deprivation (the real o never met in simulation) the
adapter refills by rejection from the previous particles, else from the uniform belief (as qbrl's
agents restart), else takes uniform particles, and records which (``UPDATE_KINDS``).

Seeds: pomdp-py's modules draw from the :mod:`random` they import; for one episode
:func:`run_pomcp_episode` points those modules at a ``random.Random`` seeded from run r's agent
stream of :func:`qbrl.experiments.run_seeds` (the same draws as seeding the global generator, which
stays untouched), and the adapter's own draws use another ``random.Random`` from the same stream. The environment
is qbrl's :class:`Environment` on run r's environment stream, as for the qbrl agents. A
``planning_time`` budget is not reproducible (the simulation count depends on the machine);
``num_sims`` is. :func:`run_agent_episode` runs a qbrl agent as :func:`~qbrl.experiments.run_episode`
does (same draws, same actions) and times its decisions. See docs/pomcp.md.
"""

from __future__ import annotations

import bisect
import contextlib
import functools
import importlib
import io
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from ..model import DynamicDecisionNetwork
from .agents import Agent
from .environment import Environment
from .episodes import run_seeds
from .pomcp_tables import FlatTables, flat_tables

__all__ = ["INSTALL_HINT", "REFILL_DRAWS", "UPDATE_KINDS", "FlatTables", "flat_tables", "POMCPConfig", "PomdpPyModel",
           "TimedEpisode", "run_pomcp_episode", "run_agent_episode", "import_pomdp_py"]

INSTALL_HINT = "pip install 'qbrl[pomcp]'"
REFILL_DRAWS = 20  # rejection draws per particle when a deprived belief is refilled
UPDATE_KINDS = ("tree", "reinvigorated", "refill", "restart", "uniform")


def import_pomdp_py() -> Any:
    """The ``pomdp_py`` module, or an ImportError that says how to install it."""
    try:
        import pomdp_py
    except ImportError as exc:
        raise ImportError(f"POMCP needs the pomdp-py package (import pomdp_py): {INSTALL_HINT}") from exc
    return pomdp_py


@dataclass(frozen=True)
class POMCPConfig:
    """One POMCP agent: ``horizon`` (max_depth H), a budget of exactly one of ``planning_time``
    (seconds per decision) and ``num_sims`` (simulations per decision; pomdp-py ignores the time
    when both are set), ``num_particles``, and ``exploration_const`` (None: the reward-range rule)."""

    horizon: int = 2
    planning_time: float | None = None
    num_sims: int | None = None
    num_particles: int = 100
    exploration_const: float | None = None

    def __post_init__(self) -> None:
        if (self.planning_time is None) == (self.num_sims is None):
            raise ValueError("give exactly one of planning_time (seconds) and num_sims per decision")
        t, c = self.planning_time, self.exploration_const
        if (t is not None and not (t > 0 and math.isfinite(t))) or (c is not None and not c >= 0):
            raise ValueError(f"planning_time must be > 0 seconds and exploration_const >= 0, got {t!r}, {c!r}")
        for name in ("horizon", "num_sims", "num_particles"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
                raise ValueError(f"{name} must be a positive int, got {v!r}")


def _indexed(base: type, name: str) -> type:
    """A pomdp-py value class keyed by a joint index (hash, equality; copies are itself)."""

    def __init__(self, index: int, label: str = "") -> None:
        self.index, self.label = index, label

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.index == self.index

    return type(name, (base,), {
        "__init__": __init__, "__eq__": __eq__, "__hash__": lambda self: self.index,
        "__repr__": lambda self: f"{name}({self.index}{', ' + repr(self.label) if self.label else ''})",
        "__copy__": lambda self: self, "__deepcopy__": lambda self, memo: self,
    })


@functools.cache
def _classes() -> SimpleNamespace:
    """pomdp-py subclasses, built on first use so qbrl imports without pomdp-py."""
    pp = import_pomdp_py()
    State = _indexed(pp.State, "JointState")
    Action = _indexed(pp.Action, "JointAction")
    Observation = _indexed(pp.Observation, "JointObservation")

    class Transition(pp.TransitionModel):
        def __init__(self, model: PomdpPyModel, rng: random.Random) -> None:
            self.model, self.rng = model, rng

        def sample(self, state, action):
            return self.model.draw(state.index, action.index, self.rng)

        def probability(self, next_state, state, action):
            return float(self.model.tables.T[action.index, state.index, next_state.index])

        def get_all_states(self):
            return [State(i) for i in range(self.model.ddn.n_states)]

    class Observe(pp.ObservationModel):
        def __init__(self, model: PomdpPyModel) -> None:
            self.model = model

        def sample(self, next_state, action):  # the o drawn with next_state (see the module docstring)
            return self.model.observations[next_state.obs]

        def probability(self, observation, next_state, action):
            return self.model.observation_probability(observation.index, next_state, action.index)

        def get_all_observations(self):
            return list(self.model.observations)

    class Reward(pp.RewardModel):
        def sample(self, state, action, next_state):
            if getattr(next_state, "prev", None) != state.index:
                raise ValueError("the adapter's rewards come with the transition; draw states with its TransitionModel")
            return next_state.reward

    class Policy(pp.RolloutPolicy):
        def __init__(self, actions: list, rng: random.Random) -> None:
            self.actions, self.rng = actions, rng

        def sample(self, state, history=None):
            return self.rng.choice(self.actions)

        rollout = sample  # pomdp-py's default rollout: a uniformly random action

        def get_all_actions(self, state=None, history=None):
            return self.actions

    return SimpleNamespace(pp=pp, State=State, Action=Action, Observation=Observation, Transition=Transition,
                           Observe=Observe, Reward=Reward, Policy=Policy)


class PomdpPyModel:
    """A network prepared for pomdp-py (see the module docstring): build once per network, hold."""

    def __init__(self, ddn: DynamicDecisionNetwork) -> None:
        if not isinstance(ddn, DynamicDecisionNetwork):
            raise TypeError(f"ddn must be a DynamicDecisionNetwork, got {type(ddn).__name__}")
        self.ddn = ddn
        self.tables = flat_tables(ddn)
        self.ns = _classes()
        self.actions = tuple(self.ns.Action(i, lab) for i, lab in enumerate(ddn.action_labels))
        self.observations = tuple(self.ns.Observation(i, lab) for i, lab in enumerate(ddn.observation_labels))
        S, self._n_obs = ddn.n_states, ddn.n_observations
        self._rows: list[list[tuple[list[float], list[int], list[float]]]] = []
        for a in range(ddn.n_actions):  # per (a, s): cumulative P over the non-zero (s', o) cells, their index, reward
            row = []
            for s in range(S):
                p = self.tables.K[a, s].reshape(-1)
                nz = np.flatnonzero(p)
                row.append((np.cumsum(p[nz]).tolist(), nz.tolist(), self.tables.R[a, s].reshape(-1)[nz].tolist()))
            self._rows.append(row)
        spread = float(self.tables.reward_mean.max() - self.tables.reward_mean.min())
        self.default_exploration = spread if spread > 0 else 1.0

    def draw(self, s: int, a: int, rng: random.Random) -> Any:
        """(s', o, r) ~ the network given (s, a), as a next state carrying ``prev``, ``obs``, ``reward``."""
        cum, cells, rewards = self._rows[a][s]
        j = min(bisect.bisect_right(cum, rng.random() * cum[-1]), len(cum) - 1)
        sp, o = divmod(cells[j], self._n_obs)
        nxt = self.ns.State(sp)
        nxt.prev, nxt.obs, nxt.reward = s, o, rewards[j]
        return nxt

    def observation_probability(self, o: int, next_state: Any, a: int) -> float:
        """P(o | s, s', a) of ``next_state``'s own transition, else P(o | s', a) where defined."""
        sp, prev = next_state.index, getattr(next_state, "prev", None)
        if prev is not None:
            t = self.tables.T[a, prev, sp]
            return float(self.tables.K[a, prev, sp, o] / t) if t > 0 else 0.0
        if self.tables.Z is None:
            raise ValueError(f"network {self.ddn.name!r}: observations depend on the slice-t state, so "
                             "P(o | s', a) needs the state's transition")
        return float(self.tables.Z[a, sp, o])

    def particles(self, n: int, rng: random.Random, belief: np.ndarray | None = None) -> list:
        """``n`` states drawn from ``belief`` (flat or shaped; default the initial belief)."""
        b = (self.ddn.initial_belief() if belief is None else np.asarray(belief, dtype=float)).reshape(-1)
        cum = np.cumsum(b).tolist()
        return [self.ns.State(min(bisect.bisect_right(cum, rng.random() * cum[-1]), len(cum) - 1)) for _ in range(n)]

    def agent(self, config: POMCPConfig, rng: random.Random) -> Any:
        """A fresh ``pomdp_py.Agent`` on the initial belief; model draws use ``rng``."""
        ns = self.ns
        init = ns.pp.Particles(self.particles(config.num_particles, rng))
        return ns.pp.Agent(init, ns.Policy(list(self.actions), rng), ns.Transition(self, rng),
                           ns.Observe(self), ns.Reward())

    def planner(self, config: POMCPConfig, agent: Any) -> Any:
        """The published ``pomdp_py.POMCP`` with ``config``'s budget and the network's discount."""
        c = self.default_exploration if config.exploration_const is None else config.exploration_const
        budget = ({"planning_time": float(config.planning_time)} if config.num_sims is None
                  else {"num_sims": int(config.num_sims)})
        return self.ns.pp.POMCP(max_depth=int(config.horizon), discount_factor=self.ddn.discount,
                                exploration_const=float(c), rollout_policy=agent.policy_model, **budget)

    def refill(self, previous: list, a: int, o: int, n: int, rng: random.Random) -> tuple[list, str]:
        """Particles for a deprived update by rejection (see the module docstring); (particles, kind)."""
        uniform = [self.ns.State(i) for i in range(self.ddn.n_states)]
        for source, kind in ((previous, "refill"), (uniform, "restart")):
            kept = []
            for _ in range(REFILL_DRAWS * n):
                nxt = self.draw(rng.choice(source).index, a, rng)
                if nxt.obs == o:
                    kept.append(nxt)
                    if len(kept) >= n:
                        break
            if kept:
                return kept + [rng.choice(kept) for _ in range(n - len(kept))], kind
        return [rng.choice(uniform) for _ in range(n)], "uniform"


@dataclass(frozen=True, eq=False)
class TimedEpisode:
    """One run of one agent, per step: joint action and observation, realised reward, wall time of
    planning and of the real belief update, ``work`` (POMCP: simulations; qbrl: queries of tree and
    update) and the update's kind (POMCP: ``UPDATE_KINDS``; qbrl: "update" or "reset")."""

    agent: str
    run: int
    actions: tuple[int, ...]
    observations: tuple[int, ...]
    rewards: tuple[float, ...]
    plan_s: tuple[float, ...]
    update_s: tuple[float, ...]
    work: tuple[int, ...]
    updates: tuple[str, ...]

    @property
    def total_reward(self) -> float:
        return float(sum(self.rewards))

    def discounted_reward(self, discount: float) -> float:
        """Σ_t γ^t r_t over the episode (t from 0)."""
        return float(sum(r * discount ** t for t, r in enumerate(self.rewards)))

    @property
    def decision_s(self) -> tuple[float, ...]:
        """Wall time per decision: planning plus the real belief update."""
        return tuple(p + u for p, u in zip(self.plan_s, self.update_s))


def _update(model: PomdpPyModel, planner: Any, agent: Any, action: Any, o: int, n: int, rng: random.Random) -> str:
    """The belief after the real (action, o): pomdp-py's update, or the refill on deprivation."""
    obs = model.observations[o]
    previous = list(agent.belief.particles)
    agent.update_history(action, obs)
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        try:
            planner.update(agent, action, obs)
            return "reinvigorated" if "reinvigoration" in printed.getvalue() else "tree"
        except ValueError as exc:
            if "deprivation" not in str(exc).lower():
                raise
    particles, kind = model.refill(previous, action.index, o, n, rng)
    agent.set_belief(model.ns.pp.Particles(particles))
    agent.tree = None  # the next plan grows a fresh tree from the refilled belief
    return kind


def _timed(name: str, run: int, env: Environment, steps: int, plan: Callable[[], int],
           update: Callable[[int, int], tuple[int, str]]) -> TimedEpisode:
    """The loop of both runners: plan, step the environment, update; planning and update timed."""
    if isinstance(steps, bool) or int(steps) != steps or steps < 0:
        raise ValueError(f"steps must be a non-negative int, got {steps!r}")
    rows = []
    for _ in range(int(steps)):
        t0 = time.perf_counter()
        a = plan()
        t1 = time.perf_counter()
        o, r = env.step(a)
        t2 = time.perf_counter()
        work, kind = update(a, o)
        rows.append((a, o, r, t1 - t0, time.perf_counter() - t2, work, kind))
    return TimedEpisode(name, int(run), *(tuple(c) for c in (zip(*rows) if rows else [()] * 7)))


def run_pomcp_episode(model: PomdpPyModel, config: POMCPConfig, *, steps: int, seed: int = 0, run: int = 0,
                      name: str = "pomcp") -> TimedEpisode:
    """``steps`` POMCP decisions on qbrl's environment of run ``run`` (module docstring: seeds)."""
    env_seed, agent_seed = run_seeds(seed, run)
    env = Environment(model.ddn, np.random.default_rng(env_seed))
    py_seed, own_seed = (int(x) for x in agent_seed.generate_state(2))
    rng = random.Random(own_seed)
    with _pomdp_py_random(random.Random(py_seed)):
        agent = model.agent(config, rng)
        planner = model.planner(config, agent)

        def update(a: int, o: int) -> tuple[int, str]:
            sims = int(planner.last_num_sims)
            return sims, _update(model, planner, agent, model.actions[a], o, config.num_particles, rng)

        return _timed(name, run, env, steps, lambda: planner.plan(agent).index, update)


# the pomdp-py modules whose draws POMCP makes (each holds the ``random`` module it imported)
_POMDP_PY_RANDOM_USERS = ("pomdp_py.algorithms.po_rollout", "pomdp_py.algorithms.po_uct",
                          "pomdp_py.algorithms.pomcp", "pomdp_py.representations.distribution.particles")


@contextlib.contextmanager
def _pomdp_py_random(gen: random.Random):
    """pomdp-py draws from ``gen`` inside the block (its modules' ``random`` rebound, then restored),
    so no global generator is seeded or consumed."""
    mods = [importlib.import_module(m) for m in _POMDP_PY_RANDOM_USERS]
    saved = [m.random for m in mods]
    for m in mods:
        m.random = gen
    try:
        yield gen
    finally:
        for m, r in zip(mods, saved):
            m.random = r


def run_agent_episode(agent: Agent, *, steps: int, seed: int = 0, run: int = 0) -> TimedEpisode:
    """A qbrl agent on run ``run``, drawing exactly as :func:`qbrl.experiments.run_episode` (same
    streams, same order), with plan and update timed (``run_episode``'s exact-posterior bookkeeping
    is left out: it is evaluation, not the agent's work)."""
    env_seed, agent_seed = run_seeds(seed, run)
    env = Environment(agent.ddn, np.random.default_rng(env_seed))
    gen = np.random.default_rng(agent_seed)
    now: dict[str, Any] = {"belief": agent.initial_belief()}

    def plan() -> int:
        now["planner"], _ = agent.planner_for(now["belief"])
        now["plan"] = now["planner"].plan(now["belief"], rng=gen)
        return now["plan"].action

    def update(a: int, o: int) -> tuple[int, str]:
        upd, reset = agent.update(now["planner"], now["belief"], a, o, now["plan"], rng=gen)
        now["belief"] = upd.belief
        return now["plan"].totals().queries + upd.queries, "reset" if reset else "update"

    return _timed(agent.name, run, env, steps, plan, update)
