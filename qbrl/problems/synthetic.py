"""Synthetic networks with a tuned evidence probability, for benchmarks and statistical tests."""

from __future__ import annotations

import numpy as np

from ..model import DynamicDecisionNetwork

__all__ = ["evidence_chain", "sparse_pomdp_text"]


def evidence_chain(p: float) -> DynamicDecisionNetwork:
    """S → S' (copy of S) → O with P(O=1 | S') = (p/2, 3p/2), uniform belief: P(O=1) = p exactly.

    The 3-node chain X → Y → E of the benchmarks in DDN form; P(S'=1 | O=1) = 0.75 for every p.
    """
    if not 0 < p <= 2 / 3:
        raise ValueError(f"evidence_chain needs 0 < p <= 2/3 (so that 3p/2 <= 1), got {p}")
    return DynamicDecisionNetwork.from_dict({
        "name": f"chain-p{p}", "states": {"s": [0, 1]}, "actions": {"a": ["noop", "other"]},
        "observations": {"o": [0, 1]}, "parents": {"s'": ["s"], "o": ["s'"]},
        "cpts": {"s'": np.eye(2), "o": [[1 - p / 2, p / 2], [1 - 1.5 * p, 1.5 * p]]},
        "initial_belief": [0.5, 0.5],
    })


def sparse_pomdp_text(states: int, actions: int, observations: int, *, successors: int = 3, seed: int = 0) -> str:
    """A random sparse POMDP as Cassandra ``.pomdp`` text: every (state, action) has ``successors``
    next states and ``successors`` observations (Dirichlet(1) weights), integer rewards in [-3, 3].
    For benchmarks and tests of many-state, many-observation problems; parse it with
    :func:`qbrl.problems.pomdp.parse_pomdp` or write it to a file for :func:`qbrl.load`."""
    g = np.random.default_rng(seed)
    lines = ["discount: 0.95", "values: reward", f"states: {states}", f"actions: {actions}",
             f"observations: {observations}", ""]
    for a in range(actions):
        for tag, width in (("T", states), ("O", observations)):
            lines.append(f"{tag}: {a}")
            for _ in range(states):
                row = np.zeros(width)
                row[g.choice(width, min(successors, width), replace=False)] = g.dirichlet(np.ones(min(successors, width)))
                lines.append(" ".join(f"{x:.17g}" for x in row))
    for a in range(actions):
        for s_ in range(states):
            lines.append(f"R: {a} : {s_} : * : * {int(g.integers(-3, 4))}")
    return "\n".join(lines) + "\n"
