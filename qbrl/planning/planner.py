"""The finite-horizon lookahead planner of the paper's §3.3, with separately configured estimators.

Tree (H = horizon, γ = discount), built breadth first from the root belief b:

- leaf reward nodes (depth H - 1): Q(b, a) = E[r | b, a]                          (eq. leaf-value)
- belief nodes: V(b) = max_a Q(b, a)                                               (eq. b-value)
- other reward nodes: Q(b, a) = E[r | b, a] + γ Σ_o P(o | b, a) V(τ(b, a, o))      (eq. r-value)

A branch whose estimated P(o | b, a) is 0 gets no belief update (its term is 0). All belief
updates of one depth are one batch: for the quantum estimator one call of
:func:`qbrl.quantum.sample_many` (one batched set of rounds), each query carrying the planner's
own P̂(o | b, a) for the cost-optimal schedule. The chosen action is the root's best Q; Q values
within 1e-9 · max(1, |max Q|) of the best count as tied and the lowest action index wins.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..guards import MAX_TREE_SIZE, check_tree_size
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..sampling import DEFAULT_MAX_QUERIES
from ..stats import SamplingStats
from .estimators import (
    BeliefBatch,
    BeliefEstimator,
    add_resources,
    auto_budgets,
    empty_resources,
    make_belief_estimator,
    observation_estimates,
    observations,
    rewards,
    shot_probabilities,
)
from .records import KINDS, PlanRecord, UpdateLog, tree_factors
from .tables import RowSampler, dense_tables

__all__ = ["LookaheadPlanner", "BeliefUpdate", "REWARD_METHODS", "OBSERVATION_METHODS", "BELIEF_METHODS"]

REWARD_METHODS = ("exact", "direct")
OBSERVATION_METHODS = ("exact", "direct", "shots")
SHOT_ESTIMATORS = ("quantum", "classical")  # belief updates whose shots estimate P(o | b, a)
BELIEF_METHODS = ("exact", "classical", "weighted", "proposal", "quantum")
TIE_TOL = 1e-9
QUANTUM_BACKENDS = ("aer", "aer-mps", "ideal", "statevector")


@dataclass(frozen=True, eq=False)
class BeliefUpdate:
    """One real belief update: the new belief (``state_shape``), what it cost, what it used.

    ``stats`` are the belief estimator's; ``observation_stats`` the cost of estimating P̂(o | b, a)
    when the caller did not supply it; ``p_estimate`` the P̂ used (budget and schedule).
    """

    belief: np.ndarray
    stats: SamplingStats
    observation_stats: SamplingStats
    gates: Any
    queries: int
    accepted: int
    p_estimate: float


def _count(value: Any, what: str) -> int:
    ok = isinstance(value, (int, np.integer)) and not isinstance(value, bool)
    if not ok and isinstance(value, (float, np.floating)):
        ok = float(value).is_integer()
    if not ok or value < 1:
        raise ValueError(f"{what} must be a positive int, got {value!r}")
    return int(value)


class LookaheadPlanner:
    """Depth-H lookahead with three estimators, each exact or sampled (paper §3.3).

    Parameters
    ----------
    ddn: the network. horizon: H >= 1. discount: γ, ``None`` for the network's own.
    reward: "exact" or "direct" (mean of n direct samples).
    observation: "exact", "direct" (frequencies of m direct samples) or "shots": P̂(o | b, a) from
        the belief updates' own shots, no sample of its own (:func:`shot_probabilities`; needs a
        rejection-sampling belief estimator, "quantum" or "classical"). The tree then has a belief
        update for every observation possible under (b, a) (the support, from the same cheap
        check that refuses impossible evidence), and each update's acceptance likelihood gives
        the MLE of its P(o | b, a) (:func:`qbrl.quantum.estimate_p`); the MLEs of one (b, a)
        are normalised over o.
    belief: "exact", "classical" (rejection sampling), "weighted" (likelihood weighting: l is
        the effective sample size to reach, and the update is the self-normalised weighted
        histogram of its particles, which the tree's deeper nodes and the agent use as their
        belief), "proposal" (the evidence-aware particle update: s ~ b weighted by P(o | s, a),
        s' ~ P(s' | s, a, o); l is again the ESS) or "quantum" (quantum rejection sampling on ``backend`` with ``schedule``), or a
        :class:`~qbrl.planning.estimators.BeliefEstimator` object (e.g.
        ``QuantumRejection(executor, schedule)``); names are resolved once, here. A rejection-
        sampled update is the empirical belief of its samples.
    samples: the counts of the sampled estimators: one int for all (n = m = l), or a mapping
        ``{"reward": n, "observation": m, "belief": l}``.
    budget: ``None`` (stop at l accepted samples), an int (every belief update spends exactly
        that many queries), or ``"auto"`` (each spends ceil(l / P̂(o | b, a)), the classical
        agent's expected spend). A budgeted update that accepts nothing keeps the parent belief.
    backend, schedule: for ``belief="quantum"``: a backend name ("aer", "ideal", "statevector"),
        a ``BaseSamplerV2`` or an :class:`~qbrl.quantum.backends.Executor`; a schedule name, an
        int k or a :class:`~qbrl.quantum.schedules.Schedule`.
    max_queries: cap per belief update (:class:`qbrl.BudgetExhausted` beyond it).
    threads: cap on Aer's threads (``None``: 1 thread below 16 qubits, Aer's own choice above).
    max_tree_size: :meth:`plan` refuses a tree of more than this many nodes, (|A|·|Ω|)^H, where
        |Ω| is min(|Ω|, m) for the direct observation estimator (m samples branch on at most m
        observations) (:func:`qbrl.guards.check_tree_size`, default 10^6).
    memory_limit: statevector memory cap of the simulated circuits (bytes or ``"16GiB"``; default
        4 GiB, :func:`qbrl.guards.check_statevector_memory`).
    """

    def __init__(
        self,
        ddn: DynamicDecisionNetwork,
        horizon: int = 2,
        *,
        discount: float | None = None,
        reward: str = "exact",
        observation: str = "exact",
        belief: str | BeliefEstimator = "exact",
        samples: int | Mapping[str, int] | None = None,
        budget: int | str | None = None,
        backend: Any = "aer",
        schedule: Any = "exponential",
        max_queries: int = DEFAULT_MAX_QUERIES,
        threads: int | None = None,
        max_tree_size: int = MAX_TREE_SIZE,
        memory_limit: Any = None,
    ) -> None:
        if not isinstance(ddn, DynamicDecisionNetwork):
            raise TypeError(f"ddn must be a DynamicDecisionNetwork, got {type(ddn).__name__}")
        self.ddn = ddn
        self.horizon = _count(horizon, "horizon")
        self.discount = float(ddn.discount if discount is None else discount)
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1], got {discount}")
        checks = [("reward", reward, REWARD_METHODS), ("observation", observation, OBSERVATION_METHODS)]
        if isinstance(belief, str):
            checks.append(("belief", belief, BELIEF_METHODS))
        for what, value, allowed in checks:
            if value not in allowed:
                raise ValueError(f"{what} estimator must be one of {allowed}, got {value!r}")
        self.threads = None if threads is None else _count(threads, "threads")
        if belief == "quantum" and isinstance(backend, str) and backend not in QUANTUM_BACKENDS:
            raise ValueError(f"unknown quantum backend {backend!r}: use one of {QUANTUM_BACKENDS} or a BaseSamplerV2")
        self.estimator: BeliefEstimator = make_belief_estimator(
            belief, backend=backend, schedule=schedule, memory_limit=memory_limit,
                                                                threads=self.threads)
        belief = self.estimator.name
        if observation == "shots" and belief not in SHOT_ESTIMATORS:
            raise ValueError(f"observation='shots' reads P(o | b, a) from rejection sampling's shots: it needs "
                             f"belief in {SHOT_ESTIMATORS}, got {belief!r}")
        if observation == "shots" and budget == "auto":
            raise ValueError("budget='auto' needs P̂(o | b, a) before the update; observation='shots' has it after")
        self.reward, self.observation, self.belief = reward, observation, belief
        if budget is not None and budget != "auto":  # before the samples check, which names samples=
            try:
                budget = _count(budget, "budget")
            except ValueError:
                raise ValueError(f"budget must be a positive int (queries per belief update) or 'auto', "
                                 f"got {budget!r}") from None
        counts = self._counts(samples)
        sampled = {"reward": reward == "direct", "observation": observation == "direct",
                   "belief": bool(self.estimator.sampled)}
        self.samples: dict[str, int | None] = {}
        for kind in KINDS:
            if sampled[kind] and counts.get(kind) is None and not (kind == "belief" and isinstance(budget, int)):
                raise ValueError(f"the {kind} estimator samples: give samples= (an int or {{{kind!r}: count}})")
            self.samples[kind] = counts.get(kind) if sampled[kind] else None
        self.max_queries = _count(max_queries, "max_queries")
        if budget is not None:
            if not self.estimator.sampled:
                raise ValueError("budget= applies to sampled belief updates; belief='exact' spends no queries")
            if budget != "auto":
                budget = _count(budget, "budget")
                if budget > self.max_queries:
                    raise ValueError(f"budget={budget} exceeds max_queries={self.max_queries}")
        self.budget = budget
        self.backend, self.schedule = backend, schedule
        self.max_tree_size = _count(max_tree_size, "max_tree_size")
        self.memory_limit = memory_limit

    @staticmethod
    def _counts(samples: Any) -> dict[str, int]:
        if samples is None:
            return {}
        if isinstance(samples, Mapping):
            unknown = set(samples) - set(KINDS)
            if unknown:
                raise ValueError(f"samples has unknown keys {sorted(unknown)}; expected some of {KINDS}")
            return {k: _count(v, f"samples[{k!r}]") for k, v in samples.items() if v is not None}
        n = _count(samples, "samples")
        return dict.fromkeys(KINDS, n)

    def describe(self) -> dict:
        """The configuration as plain data (for JSON reports)."""
        backend = self.backend if isinstance(self.backend, str) else type(self.backend).__name__
        return {
            "horizon": self.horizon, "discount": self.discount, "reward": self.reward,
            "observation": self.observation, "belief": self.belief, "samples": dict(self.samples),
            "budget": self.budget, "backend": backend if self.belief == "quantum" else None,
            "schedule": self.schedule if self.belief == "quantum" else None,
            "threads": self.threads if self.belief == "quantum" else None,
        }

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.describe().items())
        return f"LookaheadPlanner({self.ddn.name!r}, {args})"

    # ------------------------------------------------------------------ planning
    def plan(self, belief: Any, rng: RngLike = None) -> PlanRecord:
        """Build the tree from ``belief`` and return the decision (see the module docstring)."""
        t0 = time.perf_counter()
        ddn, gen = self.ddn, as_generator(rng)
        m_obs = self.samples["observation"]  # m direct samples branch on at most m observations
        branches = ddn.n_observations if m_obs is None else min(ddn.n_observations, m_obs)
        check_tree_size(ddn.n_actions, branches, self.horizon, limit=self.max_tree_size)  # guard
        tables = dense_tables(ddn)
        beliefs = ddn.validate_belief(belief).reshape(1, -1)
        n, m = self.samples["reward"], self.samples["observation"]
        spent = {"reward": [0, 0.0], "observation": [0, 0.0]}  # queries, wall of the direct samplers
        batches: list[BeliefBatch] = []
        levels: list[tuple[np.ndarray, np.ndarray | None, np.ndarray | None]] = []
        logs: list[UpdateLog] = []
        root_obs = None
        for d in range(self.horizon):
            states = RowSampler(beliefs) if tables is not None and (n or m or self.belief in ("classical", "weighted", "proposal")) else None
            r_hat, q, w = rewards(ddn, tables, beliefs, n=n, gen=gen, states=states)
            spent["reward"][0] += q
            spent["reward"][1] += w
            if d == self.horizon - 1:
                levels.append((r_hat, None, None))
                break
            if self.observation == "shots":
                p_exact = observations(ddn, tables, beliefs, m=None, gen=gen)[0]
                node, act, obs = np.nonzero(p_exact > 0)  # the support: every possible observation
                p_true = p_exact[node, act, obs]
                batch = self.estimator.updates(
                    ddn, tables, beliefs, node, act, obs,
                    accepted=None if self.budget is not None else self.samples["belief"],
                    budgets=self._budgets(p_true), p_estimates=None, gen=gen,
                    max_queries=self.max_queries, states=states,
                )
                p_hat = shot_probabilities(batch, node, act, obs, p_exact.shape)
                p_branch = p_hat[node, act, obs]
            else:
                p_hat, q, w = observations(ddn, tables, beliefs, m=m, gen=gen, states=states)
                spent["observation"][0] += q
                spent["observation"][1] += w
                node, act, obs = np.nonzero(p_hat > 0)
                p_branch = p_hat[node, act, obs]
                if self.observation == "exact":
                    p_true = p_branch
                else:
                    p_true = observations(ddn, tables, beliefs, m=None, gen=gen)[0][node, act, obs]
                batch = self.estimator.updates(
                    ddn, tables, beliefs, node, act, obs,
                    accepted=None if self.budget is not None else self.samples["belief"],
                    budgets=self._budgets(p_branch), p_estimates=p_branch, gen=gen,
                    max_queries=self.max_queries, states=states,
                )
            if d == 0:
                root_obs = p_hat[0]
            batches.append(batch)
            child = np.full(p_hat.shape, -1, dtype=np.int64)
            child[node, act, obs] = np.arange(node.size)
            levels.append((r_hat, p_hat, child))
            logs.append(UpdateLog(np.full(node.size, d), node, act, obs, p_branch, p_true,
                                  batch.queries, batch.accepted))
            beliefs = batch.posteriors
        q = self._backup(levels)
        updates = UpdateLog.concat(logs)
        c_l, q_l = tree_factors(updates.p_estimate)
        c_x, q_x = tree_factors(updates.p_exact)
        best = float(q.max())
        action = int(np.flatnonzero(q >= best - TIE_TOL * max(1.0, abs(best)))[0])
        stats = {kind: (SamplingStats.classical(queries=spent[kind][0], accepted=spent[kind][0],
                                                wall_s=spent[kind][1]) if spent[kind][0] else SamplingStats())
                 for kind in ("reward", "observation")}
        stats["belief"] = SamplingStats.total([b.stats for b in batches])
        gates = empty_resources()
        for b in batches:
            gates = add_resources(gates, b.gates)
        return PlanRecord(
            action=action, q_values=q, value=best, horizon=self.horizon, discount=self.discount,
            stats=stats, gates=gates, c_l=c_l, q_l=q_l, c_l_exact=c_x, q_l_exact=q_x,
            root_observation=root_obs, updates=updates, wall_s=time.perf_counter() - t0,
        )

    def _budgets(self, p_branch: np.ndarray) -> np.ndarray | None:
        if self.budget is None:
            return None
        if self.budget == "auto":
            return np.minimum(auto_budgets(p_branch, self.samples["belief"]), self.max_queries)
        return np.full(p_branch.size, self.budget, dtype=np.int64)

    def _backup(self, levels) -> np.ndarray:
        """Q of the root actions from the per-depth estimates (leaves first)."""
        r_leaf = levels[-1][0]
        q = r_leaf
        v = r_leaf.max(axis=1)
        for r_hat, p_hat, child in reversed(levels[:-1]):
            v_pad = np.append(v, 0.0)  # index -1: a branch without a belief update contributes 0
            q = r_hat + self.discount * np.sum(p_hat * v_pad[child], axis=2)
            v = q.max(axis=1)
        return q[0]

    # ------------------------------------------------------------------ real belief updates
    def update(
        self, belief: Any, action: Any, observation: Any, *, p_estimate: float | None = None,
        rng: RngLike = None,
    ) -> BeliefUpdate:
        """τ(b, a, o) with this planner's belief estimator (what an agent does after a real step).

        ``p_estimate`` is P̂(o | b, a) for a budget of ``"auto"`` and the optimal schedule; if
        omitted and needed, it is estimated with the observation estimator (its cost is returned
        as ``observation_stats``). An estimate of 0 is floored at 1 / (m + 1).
        """
        ddn, gen = self.ddn, as_generator(rng)
        tables = dense_tables(ddn)
        b = ddn.validate_belief(belief).reshape(1, -1)
        a, o = ddn.action_index(action), ddn.observation_index(observation)
        obs_stats = SamplingStats()
        if self.belief != "exact" and p_estimate is None and self.observation != "shots":
            p_all, obs_stats = observation_estimates(ddn, tables, b, m=self.samples["observation"], gen=gen)
            p_estimate = float(p_all[0, a, o])
        if p_estimate is not None and p_estimate <= 0:
            m = self.samples["observation"]
            p_estimate = 1.0 / (m + 1) if m else 1.0
        p_arr = None if p_estimate is None else np.array([p_estimate])
        batch = self.estimator.updates(
            ddn, tables, b, np.zeros(1, dtype=np.int64), np.array([a]), np.array([o]),
            accepted=None if self.budget is not None else self.samples["belief"],
            budgets=None if p_arr is None else self._budgets(p_arr), p_estimates=p_arr, gen=gen,
            max_queries=self.max_queries,
        )
        return BeliefUpdate(
            belief=batch.posteriors[0].reshape(ddn.state_shape), stats=batch.stats,
            observation_stats=obs_stats, gates=batch.gates, queries=int(batch.queries[0]),
            accepted=int(batch.accepted[0]), p_estimate=float("nan") if p_estimate is None else p_estimate,
        )
