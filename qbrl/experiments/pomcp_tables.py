"""The dense joint tables of a network that the POMCP adapter (:mod:`qbrl.experiments.pomcp`)
samples from: :class:`FlatTables` by :func:`flat_tables`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exact import transition_kernel
from ..model import DynamicDecisionNetwork

__all__ = ["FlatTables", "flat_tables"]


@dataclass(frozen=True, eq=False)
class FlatTables:
    """Read-only joint tables: ``K (A, S, S, O)`` = P(s', o | s, a), ``T (A, S, S)`` = P(s' | s, a),
    ``Z (A, S, O)`` = P(o | s', a) (None if some o has a slice-t state parent), ``R (A, S, S, O)`` =
    E[r | s, a, s', o], ``reward_mean (A, S)`` = E[r | s, a]."""

    K: np.ndarray
    T: np.ndarray
    Z: np.ndarray | None
    R: np.ndarray
    reward_mean: np.ndarray


def _einsum_over(ddn: DynamicDecisionNetwork, operands: list, out: list[str]) -> np.ndarray:
    """einsum of ``[(table, [variable names]), ...]`` onto the variables ``out`` (missing: ones)."""
    label: dict[str, int] = {}
    ops: list = []
    for table, names in operands:
        ops += [table, [label.setdefault(n, len(label)) for n in names]]
    for n in out:
        if n not in label:
            ops += [np.ones(ddn.card(n)), [label.setdefault(n, len(label))]]
    return np.einsum(*ops, [label[n] for n in out], optimize="greedy")


def _observation_table(ddn: DynamicDecisionNetwork, a: int) -> np.ndarray:
    """``Z[a]`` (S, O) = P(o | s', a): the product of the observation CPTs under action ``a``."""
    ops = [(t, [*ps, o]) for o in ddn.observations for ps, t in [ddn.cpt_given_action(o, a)]]
    return _einsum_over(ddn, ops, [*ddn.next_states, *ddn.observations]).reshape(ddn.n_states, ddn.n_observations)


def _reward_table(ddn: DynamicDecisionNetwork, a: int, R: np.ndarray) -> None:
    """Add to ``R`` (S, S, O) E[r | s, a, s', o] of every reward variable under action ``a``."""
    grid = [*ddn.states, *ddn.next_states, *ddn.observations]
    S, nO = ddn.n_states, ddn.n_observations
    for r in ddn.rewards:
        parents, table = ddn.cpt_given_action(r, a)
        mean = table @ np.asarray(ddn.variables[r].values, dtype=float)  # (*parent cards,)
        R += _einsum_over(ddn, [(mean, list(parents))], grid).reshape(S, S, nO)


def flat_tables(ddn: DynamicDecisionNetwork) -> FlatTables:
    """The :class:`FlatTables` of ``ddn``; a ValueError if its dense kernel is too large."""
    A, S, nO = ddn.n_actions, ddn.n_states, ddn.n_observations
    kernels = [transition_kernel(ddn, a) for a in range(A)]
    if any(k is None for k in kernels):
        raise ValueError(f"network {ddn.name!r} is too large for the POMCP adapter's dense tables "
                         f"({S} joint states, {nO} observations: K[a, s, s', o] has {S * S * nO} entries per action)")
    K = np.stack(kernels)
    obs_on_s = any(p in ddn.states for o in ddn.observations for p in ddn.parents(o))
    Z = None if obs_on_s else np.empty((A, S, nO))
    R = np.zeros((A, S, S, nO))
    for a in range(A):
        if Z is not None:
            Z[a] = _observation_table(ddn, a)
        _reward_table(ddn, a, R[a])
    R = np.where(K > 0, R, 0.0)
    out = FlatTables(K=K, T=K.sum(axis=3), Z=Z, R=R, reward_mean=(K * R).sum(axis=(2, 3)))
    for arr in filter(lambda x: x is not None, (out.K, out.T, out.Z, out.R, out.reward_mean)):
        arr.flags.writeable = False
    return out
