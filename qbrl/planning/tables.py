"""Dense per-network tables for the planner's batched estimators, built once and cached.

For networks whose per-action kernel K_a[s, s', o] = P(s', o | s, a) fits in memory
(:func:`qbrl.exact.transition_kernel` returns it), every estimator of a lookahead tree reduces to
a few array operations over all nodes of one depth at once:

- ``T[a, s, s']`` = P(s' | s, a) and ``Z[a, s, s', o]`` = P(o | s, s', a) drive classical
  rejection sampling (draw s ~ b, s' ~ T, accept with probability Z of the wanted o — the same
  distribution as drawing o and comparing it with the evidence);
- ``O[a, s, o]`` = P(o | s, a) gives exact observation probabilities and direct samples of O;
- ``R[a, s, j]`` = P(total reward = values[j] | s, a) gives exact expected rewards and direct
  samples of the reward (the sum of the reward variables).

Drawing s ~ b and then the target given s is ancestral sampling with the variables nobody looks
at marginalised out: each draw is still one query (one generated joint sample), and the estimate
has exactly the distribution it has under full ancestral sampling. Networks too large for dense
tables fall back to :mod:`qbrl.exact` and :mod:`qbrl.sampling`, one call per node.
"""

from __future__ import annotations

import networkx as nx
import numpy as np

from ..derived import DerivedCache
from ..exact import transition_kernel
from ..model import DynamicDecisionNetwork

__all__ = ["DenseTables", "dense_tables", "RowSampler"]

_CACHE = DerivedCache("planning")
_MAX_EINSUM_AXES = 52
_MAX_REWARD_JOINT = 1 << 16


class RowSampler:
    """Inverse-CDF sampling from many categorical rows at once.

    ``probs`` has shape ``(rows, C)``; :meth:`draw` maps row indices and uniforms to category
    indices with one ``searchsorted`` over the rows laid end to end (row i spans [i, i + 1]).
    A category after a row's last non-zero entry is never returned.
    """

    def __init__(self, probs: np.ndarray) -> None:
        p = np.asarray(probs, dtype=float)
        rows, c = p.shape
        cdf = np.cumsum(p, axis=1)
        nz = p > 0
        last = c - 1 - np.argmax(nz[:, ::-1], axis=1)  # last non-zero per row
        cdf[np.arange(c)[None, :] >= last[:, None]] = 1.0
        self.width = c
        self.last = last
        self.flat = (cdf + np.arange(rows)[:, None]).reshape(-1)

    def draw(self, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Category index per (row, uniform) pair; shapes of ``rows`` and ``u`` agree."""
        idx = np.searchsorted(self.flat, rows + u, side="right") - rows * self.width
        # rows + u can round up to rows + 1 for u within an ulp of 1: clip to the last possible value
        return np.minimum(np.maximum(idx, 0), self.last[rows])


class DenseTables:
    """Per-action tables of a small network (see the module docstring); arrays are read-only.

    Shapes: ``T (A, S, S)``, ``Z (A, S, S, O)``, ``O (A, S, O)``, ``R (A, S, J)``,
    ``reward_values (J,)``, ``reward_mean (A, S)``; S, O, A are joint counts.
    """

    def __init__(self, ddn: DynamicDecisionNetwork) -> None:
        A, S, n_obs = ddn.n_actions, ddn.n_states, ddn.n_observations
        kernel = np.stack([transition_kernel(ddn, a) for a in range(A)])  # (A, S, S', O)
        self.K = kernel
        self.T = kernel.sum(axis=3)
        with np.errstate(invalid="ignore", divide="ignore"):
            z = kernel / self.T[..., None]
        self.Z = np.where(self.T[..., None] > 0, z, 0.0)
        self.O = kernel.sum(axis=2)
        dists, values = zip(*(_reward_distribution(ddn, a) for a in range(A)))
        self.reward_values = np.unique(np.concatenate(values))
        J = self.reward_values.size
        self.R = np.zeros((A, S, J))
        for a, (d, v) in enumerate(zip(dists, values)):
            self.R[a][:, np.searchsorted(self.reward_values, v)] = d
        self.reward_mean = self.R @ self.reward_values
        for arr in (self.K, self.T, self.Z, self.O, self.R, self.reward_values, self.reward_mean):
            arr.flags.writeable = False
        self.n_actions, self.n_states, self.n_observations = A, S, n_obs
        self.transition_sampler = RowSampler(self.T.reshape(A * S, S))
        self.observation_sampler = RowSampler(self.O.reshape(A * S, n_obs))
        self.reward_sampler = RowSampler(self.R.reshape(A * S, J))
        self._proposal: RowSampler | None = None

    @property
    def proposal_sampler(self) -> RowSampler:
        """Sampler of P(s' | s, a, o) = K[a, s, s', o] / O[a, s, o] over rows (a, s, o) (the
        evidence-aware proposal's draw; a row with O = 0 is uniform and never weighted), built on
        first use."""
        if self._proposal is None:
            A, S, n_obs = self.n_actions, self.n_states, self.n_observations
            k = np.moveaxis(self.K, 3, 2).reshape(A * S * n_obs, S)  # rows (a, s, o), columns s'
            z = k.sum(axis=1, keepdims=True)
            self._proposal = RowSampler(np.where(z > 0, k / np.where(z > 0, z, 1.0), 1.0 / S))
        return self._proposal


def dense_tables(ddn: DynamicDecisionNetwork) -> DenseTables | None:
    """The cached :class:`DenseTables` of ``ddn``, or ``None`` if the network is too large."""

    def build():
        if any(transition_kernel(ddn, a) is None for a in range(ddn.n_actions)):
            return None
        names = _reward_inputs(ddn)
        if len(names) + len(ddn.states) > _MAX_EINSUM_AXES:
            return None
        if int(np.prod([ddn.card(r) for r in ddn.rewards], dtype=float)) > _MAX_REWARD_JOINT:
            return None
        return DenseTables(ddn)

    return _CACHE.get(ddn, ("planning.dense",), build)


def _reward_inputs(ddn: DynamicDecisionNetwork) -> list[str]:
    """Non-root variables the reward variables depend on (themselves included), topological order."""
    keep: set[str] = set(ddn.rewards)
    for r in ddn.rewards:
        keep |= nx.ancestors(ddn.graph, r)
    return [n for n in ddn.topological_order if n in keep and n not in ddn.states and n not in ddn.actions]


def _reward_distribution(ddn: DynamicDecisionNetwork, a: int) -> tuple[np.ndarray, np.ndarray]:
    """``(P (S, J'), totals (J',))``: the joint of the reward variables given s, as total rewards."""
    S = ddn.n_states
    if not ddn.rewards:
        return np.ones((S, 1)), np.zeros(1)
    names = _reward_inputs(ddn)
    axis = {n: i for i, n in enumerate(list(ddn.states) + names)}
    ops: list = []
    for s in ddn.states:
        ops += [np.ones(ddn.card(s)), [axis[s]]]
    for n in names:
        parents, table = ddn.cpt_given_action(n, a)
        ops += [table, [axis[p] for p in parents] + [axis[n]]]
    out = [axis[s] for s in ddn.states] + [axis[r] for r in ddn.rewards]
    joint = np.einsum(*ops, out, optimize="greedy").reshape(S, -1)  # (S, Π reward cards)
    grids = np.meshgrid(*[np.asarray(ddn.variables[r].values, dtype=float) for r in ddn.rewards],
                        indexing="ij")
    totals = np.sum(grids, axis=0).reshape(-1)
    uniq, inv = np.unique(totals, return_inverse=True)
    dist = np.zeros((S, uniq.size))
    np.add.at(dist, (slice(None), inv), joint)
    return dist, uniq
