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
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..guards import MAX_TREE_SIZE, check_tree_size
from ..model import DynamicDecisionNetwork
from ..rng import RngLike, as_generator
from ..sampling import DEFAULT_MAX_QUERIES
from ..stats import SamplingStats, tree_factors
from .belief import BeliefBatch, BeliefEstimator, ExactBelief
from .estimators import add_resources, auto_budgets, observation_estimates, shot_probabilities
from .names import BELIEF_METHODS, count, parse_budget, resolve_estimators
from .records import PlanRecord, UpdateLog
from .tables import RowSampler, dense_tables
from .tree_estimators import (
    OBSERVATION_METHODS,
    REWARD_METHODS,
    ExactObservation,
    ExactReward,
    ObservationEstimator,
    RewardEstimator,
)

__all__ = ["LookaheadPlanner", "BeliefUpdate", "REWARD_METHODS", "OBSERVATION_METHODS", "BELIEF_METHODS"]

TIE_TOL = 1e-9
_NAMES = ("backend", "schedule", "threads", "memory_limit")  # configure belief="quantum" by name (from_names)
_EXACT_REWARD, _EXACT_OBSERVATION, _EXACT_BELIEF = ExactReward(), ExactObservation(), ExactBelief()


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


class LookaheadPlanner:
    """Depth-H lookahead with three estimators, each exact or sampled (paper §3.3).

    Build it from estimator objects, or from names with :meth:`from_names` (what the CLI and
    :func:`qbrl.experiments.make_agent` do).

    Parameters
    ----------
    ddn: the network. horizon: H >= 1. discount: γ, ``None`` for the network's own.
    reward: a :class:`~qbrl.planning.RewardEstimator`: :class:`~qbrl.planning.ExactReward` or
        :class:`~qbrl.planning.DirectReward` ``(n)`` (the mean of n direct samples).
    observation: an :class:`~qbrl.planning.ObservationEstimator`:
        :class:`~qbrl.planning.ExactObservation`, :class:`~qbrl.planning.DirectObservation` ``(m)``
        (frequencies of m direct samples) or :class:`~qbrl.planning.ShotObservation`: P̂(o | b, a)
        from the belief updates' own shots, no sample of its own (:func:`shot_probabilities`;
        needs a rejection-sampling belief estimator). The tree then has a belief update for every
        observation possible under (b, a) (the support, from the same cheap check that refuses
        impossible evidence), and each update's acceptance likelihood gives the MLE of its
        P(o | b, a) (:func:`qbrl.quantum.estimate_p`); the MLEs of one (b, a) are normalised over o.
    belief: a :class:`~qbrl.planning.BeliefEstimator`: :class:`~qbrl.planning.ExactBelief`,
        :class:`~qbrl.planning.ClassicalRejection`, :class:`~qbrl.planning.WeightedParticles`
        (likelihood weighting: l is the effective sample size to reach, and the update is the
        self-normalised weighted histogram of its particles, which the tree's deeper nodes and the
        agent use as their belief), :class:`~qbrl.planning.ProposalParticles` (the evidence-aware
        particle update: s ~ b weighted by P(o | s, a), s' ~ P(s' | s, a, o); l is again the ESS)
        or :class:`~qbrl.planning.QuantumRejection` ``(executor, schedule)``. A rejection-sampled
        update is the empirical belief of its samples.
    samples: l, the accepted samples (or ESS) of each sampled belief update.
    budget: ``None`` (stop at l accepted samples), an int (every belief update spends exactly
        that many queries), or ``"auto"`` (each spends ceil(l / P̂(o | b, a)), the classical
        agent's expected spend). A budgeted update that accepts nothing keeps the parent belief.
    max_queries: cap per belief update (:class:`qbrl.BudgetExhausted` beyond it).
    max_tree_size: :meth:`plan` refuses a tree of more than this many nodes, (|A|·|Ω|)^H, where
        |Ω| is min(|Ω|, m) for the direct observation estimator (m samples branch on at most m
        observations) (:func:`qbrl.guards.check_tree_size`, default 10^6).

    Names (``reward="direct"``, ``belief="quantum"``, ``backend=``, ``schedule=``, ``threads=``,
    ``memory_limit=``, a ``samples`` mapping) are still accepted here for one release, with a
    ``DeprecationWarning``; :meth:`from_names` takes them.
    """

    def __init__(
        self,
        ddn: DynamicDecisionNetwork,
        horizon: int = 2,
        *,
        discount: float | None = None,
        reward: RewardEstimator = _EXACT_REWARD,
        observation: ObservationEstimator = _EXACT_OBSERVATION,
        belief: BeliefEstimator = _EXACT_BELIEF,
        samples: int | None = None,
        budget: int | str | None = None,
        max_queries: int = DEFAULT_MAX_QUERIES,
        max_tree_size: int = MAX_TREE_SIZE,
        **names: Any,
    ) -> None:
        if names or isinstance(samples, Mapping) or any(isinstance(v, str) for v in (reward, observation, belief)):
            kw = self._deprecated_names(names, reward=reward, observation=observation, belief=belief,
                                        samples=samples, budget=budget)
            reward, observation, belief, samples, budget = (kw[k] for k in
                                                            ("reward", "observation", "belief", "samples", "budget"))
        if not isinstance(ddn, DynamicDecisionNetwork):
            raise TypeError(f"ddn must be a DynamicDecisionNetwork, got {type(ddn).__name__}")
        self.ddn = ddn
        self.horizon = count(horizon, "horizon")
        self.discount = float(ddn.discount if discount is None else discount)
        if not 0.0 < self.discount <= 1.0:
            raise ValueError(f"discount must be in (0, 1], got {discount}")
        self._set_estimators(reward, observation, belief)
        self.max_queries = count(max_queries, "max_queries")
        self._set_counts(samples, parse_budget(budget))
        self.max_tree_size = count(max_tree_size, "max_tree_size")

    @staticmethod
    def _deprecated_names(names: dict, **kw: Any) -> dict:
        unknown = set(names) - set(_NAMES)
        if unknown:
            raise TypeError(f"LookaheadPlanner() got unexpected keyword arguments {sorted(unknown)}")
        warnings.warn("LookaheadPlanner(...) with estimator names is deprecated: use LookaheadPlanner.from_names(...)"
                      " or pass estimator objects", DeprecationWarning, stacklevel=3)
        return resolve_estimators(**kw, **names)

    def _set_estimators(self, reward: Any, observation: Any, belief: Any) -> None:
        checks = (("reward", reward, RewardEstimator), ("observation", observation, ObservationEstimator),
                  ("belief", belief, BeliefEstimator))
        for what, value, kind in checks:
            if not isinstance(value, kind):
                raise TypeError(f"{what} must be a {kind.__name__} (or use LookaheadPlanner.from_names for names), "
                                f"got {type(value).__name__}")
        if observation.from_shots and not belief.rejection:
            raise ValueError(f"observation='shots' reads P(o | b, a) from rejection sampling's shots: it needs "
                             f"belief in ('quantum', 'classical'), got {belief.name!r}")
        self.reward_estimator, self.observation_estimator, self.estimator = reward, observation, belief

    def _set_counts(self, samples: Any, budget: int | str | None) -> None:
        est = self.estimator
        if budget == "auto" and self.observation_estimator.from_shots:
            raise ValueError("budget='auto' needs P̂(o | b, a) before the update; observation='shots' has it after")
        if est.sampled and samples is None and not isinstance(budget, int):
            raise ValueError("the belief estimator samples: give samples= (an int or {'belief': count})")
        self.belief_samples = count(samples, "samples") if est.sampled and samples is not None else None
        if budget is not None:
            if not est.sampled:
                raise ValueError("budget= applies to sampled belief updates; belief='exact' spends no queries")
            if budget != "auto" and budget > self.max_queries:
                raise ValueError(f"budget={budget} exceeds max_queries={self.max_queries}")
        self.budget = budget

    @classmethod
    def from_names(
        cls, ddn: DynamicDecisionNetwork, horizon: int = 2, *, discount: float | None = None,
        reward: Any = "exact", observation: Any = "exact", belief: Any = "exact",
        samples: int | Mapping[str, int] | None = None, budget: int | str | None = None,
        backend: Any = "aer", schedule: Any = "exponential", max_queries: int = DEFAULT_MAX_QUERIES,
        threads: int | None = None, max_tree_size: int = MAX_TREE_SIZE, memory_limit: Any = None,
    ) -> LookaheadPlanner:
        """A planner from names, resolved once (objects are accepted too and kept as they are).

        ``reward``: "exact" or "direct"; ``observation``: "exact", "direct" or "shots";
        ``belief``: "exact", "classical", "weighted", "proposal" or "quantum" (with ``backend``: a
        name of :data:`qbrl.quantum.BACKENDS`, a ``BaseSamplerV2`` or an executor; ``schedule``:
        a name of :data:`qbrl.quantum.SCHEDULES`, an int k or a Schedule; ``threads``: a cap on
        Aer's threads, ``None``: 1 thread below 16 qubits, Aer's own choice above;
        ``memory_limit``: the simulated statevector's cap, bytes or ``"16GiB"``, default 4 GiB).
        ``samples``: one int for every sampled estimator (n = m = l) or a mapping
        ``{"reward": n, "observation": m, "belief": l}``. The rest as in the constructor.

        >>> import qbrl
        >>> p = LookaheadPlanner.from_names(qbrl.load("tiger"), belief="quantum", backend="ideal", samples=5)
        >>> p.describe()["backend"], p.describe()["schedule"], type(p.estimator).__name__
        ('ideal', 'exponential', 'QuantumRejection')
        """
        kw = resolve_estimators(reward=reward, observation=observation, belief=belief, samples=samples,
                                budget=budget, backend=backend, schedule=schedule, threads=threads,
                                memory_limit=memory_limit)
        return cls(ddn, horizon, discount=discount, max_queries=max_queries, max_tree_size=max_tree_size, **kw)

    # names of the estimators (what records and reports call them)
    reward = property(lambda self: self.reward_estimator.name, doc="The reward estimator's name.")
    observation = property(lambda self: self.observation_estimator.name, doc="The observation estimator's name.")
    belief = property(lambda self: self.estimator.name, doc="The belief estimator's name.")

    @property
    def samples(self) -> dict[str, int | None]:
        """The sample counts n, m, l of the sampled estimators (``None``: exact, or budgeted)."""
        return {"reward": self.reward_estimator.samples, "observation": self.observation_estimator.samples,
                "belief": self.belief_samples}

    def describe(self) -> dict:
        """The configuration as plain data (for JSON reports), built from the estimators' own."""
        out = {"horizon": self.horizon, "discount": self.discount, "reward": self.reward,
               "observation": self.observation, "belief": self.belief, "samples": self.samples,
               "budget": self.budget, "backend": None, "schedule": None, "threads": None}
        out.update({k: v for k, v in self.estimator.describe().items() if k != "belief"})
        return out

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.describe().items())
        return f"LookaheadPlanner({self.ddn.name!r}, {args})"

    # ------------------------------------------------------------------ planning
    def plan(self, belief: Any, rng: RngLike = None) -> PlanRecord:
        """Build the tree from ``belief`` and return the decision (see the module docstring)."""
        t0 = time.perf_counter()
        ddn, gen = self.ddn, as_generator(rng)
        m_obs = self.observation_estimator.samples  # m direct samples branch on at most m observations
        branches = ddn.n_observations if m_obs is None else min(ddn.n_observations, m_obs)
        check_tree_size(ddn.n_actions, branches, self.horizon, limit=self.max_tree_size)  # guard
        tree = _Tree(dense_tables(ddn))
        beliefs = ddn.validate_belief(belief).reshape(1, -1)
        for d in range(self.horizon):
            states = RowSampler(beliefs) if tree.tables is not None and self._draws_states else None
            r_hat, q, w = self.reward_estimator.estimate(ddn, tree.tables, beliefs, gen=gen, states=states)
            tree.spend("reward", q, w)
            if d == self.horizon - 1:
                tree.levels.append((r_hat, None, None))
                break
            beliefs = self._expand(tree, d, r_hat, beliefs, gen, states)
        return self._record(tree, t0)

    @property
    def _draws_states(self) -> bool:
        """Whether a depth's estimators draw joint states from its beliefs (one shared sampler)."""
        return bool(self.reward_estimator.samples or self.observation_estimator.samples
                    or self.estimator.draws_states)

    def _update_batch(self, tree: _Tree, beliefs, node, act, obs, *, budget_p, p_estimates, gen, states) -> BeliefBatch:
        return self.estimator.updates(
            self.ddn, tree.tables, beliefs, node, act, obs,
            accepted=None if self.budget is not None else self.belief_samples,
            budgets=self._budgets(budget_p), p_estimates=p_estimates, gen=gen,
            max_queries=self.max_queries, states=states,
        )

    def _expand(self, tree: _Tree, d: int, r_hat, beliefs, gen, states) -> np.ndarray:
        """Depth ``d``'s observation estimates and belief updates; returns the children's beliefs."""
        ddn, est = self.ddn, self.observation_estimator
        if est.from_shots:  # update every possible observation, then read P̂(o | b, a) from the shots
            p_exact = est.estimate(ddn, tree.tables, beliefs, gen=gen)[0]
            node, act, obs = np.nonzero(p_exact > 0)
            p_true = p_exact[node, act, obs]
            batch = self._update_batch(tree, beliefs, node, act, obs, budget_p=p_true, p_estimates=None,
                                       gen=gen, states=states)
            p_hat = shot_probabilities(batch, node, act, obs, p_exact.shape)
            p_branch = p_hat[node, act, obs]
        else:
            p_hat, q, w = est.estimate(ddn, tree.tables, beliefs, gen=gen, states=states)
            tree.spend("observation", q, w)
            node, act, obs = np.nonzero(p_hat > 0)
            p_branch = p_hat[node, act, obs]
            p_true = p_branch if est.samples is None else \
                _EXACT_OBSERVATION.estimate(ddn, tree.tables, beliefs, gen=gen)[0][node, act, obs]
            batch = self._update_batch(tree, beliefs, node, act, obs, budget_p=p_branch, p_estimates=p_branch,
                                       gen=gen, states=states)
        if d == 0:
            tree.root_obs = p_hat[0]
        tree.batches.append(batch)
        child = np.full(p_hat.shape, -1, dtype=np.int64)
        child[node, act, obs] = np.arange(node.size)
        tree.levels.append((r_hat, p_hat, child))
        tree.logs.append(UpdateLog(np.full(node.size, d), node, act, obs, p_branch, p_true,
                                   batch.queries, batch.accepted))
        return batch.posteriors

    def _record(self, tree: _Tree, t0: float) -> PlanRecord:
        q = self._backup(tree.levels)
        updates = UpdateLog.concat(tree.logs)
        c_l, q_l = tree_factors(updates.p_estimate)
        c_x, q_x = tree_factors(updates.p_exact)
        best = float(q.max())
        action = int(np.flatnonzero(q >= best - TIE_TOL * max(1.0, abs(best)))[0])
        stats = {kind: (SamplingStats.classical(queries=tree.spent[kind][0], accepted=tree.spent[kind][0],
                                                wall_s=tree.spent[kind][1]) if tree.spent[kind][0] else SamplingStats())
                 for kind in ("reward", "observation")}
        stats["belief"] = SamplingStats.total([b.stats for b in tree.batches])
        gates = _zero_resources()
        for b in tree.batches:
            gates = add_resources(gates, b.gates)
        return PlanRecord(
            action=action, q_values=q, value=best, horizon=self.horizon, discount=self.discount,
            stats=stats, gates=gates, c_l=c_l, q_l=q_l, c_l_exact=c_x, q_l_exact=q_x,
            root_observation=tree.root_obs, updates=updates, wall_s=time.perf_counter() - t0,
        )

    def _budgets(self, p_branch: np.ndarray) -> np.ndarray | None:
        if self.budget is None:
            return None
        if self.budget == "auto":
            return np.minimum(auto_budgets(p_branch, self.belief_samples), self.max_queries)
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
        m = self.observation_estimator.samples
        if self.estimator.sampled and p_estimate is None and not self.observation_estimator.from_shots:
            p_all, obs_stats = observation_estimates(ddn, tables, b, m=m, gen=gen)
            p_estimate = float(p_all[0, a, o])
        if p_estimate is not None and p_estimate <= 0:
            p_estimate = 1.0 / (m + 1) if m else 1.0
        p_arr = None if p_estimate is None else np.array([p_estimate])
        batch = self.estimator.updates(
            ddn, tables, b, np.zeros(1, dtype=np.int64), np.array([a]), np.array([o]),
            accepted=None if self.budget is not None else self.belief_samples,
            budgets=None if p_arr is None else self._budgets(p_arr), p_estimates=p_arr, gen=gen,
            max_queries=self.max_queries,
        )
        return BeliefUpdate(
            belief=batch.posteriors[0].reshape(ddn.state_shape), stats=batch.stats,
            observation_stats=obs_stats, gates=batch.gates, queries=int(batch.queries[0]),
            accepted=int(batch.accepted[0]), p_estimate=float("nan") if p_estimate is None else p_estimate,
        )


class _Tree:
    """What one :meth:`LookaheadPlanner.plan` accumulates, depth by depth."""

    def __init__(self, tables) -> None:
        self.tables = tables
        self.spent = {"reward": [0, 0.0], "observation": [0, 0.0]}  # queries, wall of the direct samplers
        self.batches: list[BeliefBatch] = []
        self.levels: list[tuple[np.ndarray, np.ndarray | None, np.ndarray | None]] = []
        self.logs: list[UpdateLog] = []
        self.root_obs = None

    def spend(self, kind: str, queries: int, wall: float) -> None:
        self.spent[kind][0] += queries
        self.spent[kind][1] += wall


def _zero_resources() -> Any:
    from ..compile import Resources

    return Resources()
