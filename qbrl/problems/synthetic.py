"""Synthetic networks with a tuned evidence probability, for benchmarks and statistical tests."""

from __future__ import annotations

import numpy as np

from ..model import DynamicDecisionNetwork

__all__ = ["evidence_chain", "sparse_pomdp_text", "sparse_from_spec", "SPARSE_KEYS"]

# sparse: spec key -> (type, default); states and observations are required
SPARSE_KEYS = {"states": (int, None), "observations": (int, None), "actions": (int, 2), "successors": (int, 3),
               "seed": (int, 0)}
_SPARSE_MAX = {"states": 2048, "observations": 2048, "actions": 64, "successors": 2048}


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


def sparse_from_spec(spec: str) -> DynamicDecisionNetwork:
    """``sparse:states=N,observations=O[,actions=A,successors=K,seed=S]`` -> the flat Cassandra
    POMDP of :func:`sparse_pomdp_text`, parsed (a many-state, many-observation benchmark family).

    >>> from qbrl import load
    >>> d = load("sparse:states=12,observations=9,actions=3,seed=1")
    >>> d.n_states, d.n_observations, d.n_actions, d.name
    (12, 9, 3, 'sparse:states=12,observations=9,actions=3,seed=1')
    """
    from .pomdp import parse_pomdp
    from .specs import parse_spec

    params = parse_spec(spec, "sparse", SPARSE_KEYS)
    missing = [k for k in ("states", "observations") if k not in params]
    if missing:
        raise ValueError(f"sparse spec {spec!r} is missing {', '.join(missing)} "
                         "(format: sparse:states=N,observations=O[,actions=A,successors=K,seed=S])")
    full = {k: params.get(k, d) for k, (_, d) in SPARSE_KEYS.items()}
    for k, top in _SPARSE_MAX.items():
        if not 1 <= full[k] <= top:
            raise ValueError(f"sparse spec {spec!r}: {k}={full[k]} must be in 1..{top}")
    if full["seed"] < 0:
        raise ValueError(f"sparse spec {spec!r}: seed must be >= 0, got {full['seed']}")
    name = "sparse:" + ",".join(f"{k}={full[k]}" for k in SPARSE_KEYS
                                if k in ("states", "observations") or full[k] != SPARSE_KEYS[k][1])
    text = sparse_pomdp_text(full["states"], full["actions"], full["observations"],
                             successors=full["successors"], seed=full["seed"])
    return parse_pomdp(text, name=name)
