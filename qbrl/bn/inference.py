"""Exact posteriors P(X | e) of a static network by variable elimination (numpy einsum).

Only the ancestral set of the targets and the evidence is kept (a barren variable sums to 1 and
can be dropped exactly). Evidence is fixed by slicing the CPTs; the other non-target variables
are eliminated one at a time in greedy min-size order (the variable whose product of factors is
smallest goes first), each elimination one ``einsum`` over the factors that mention it. The
result is normalised by P(e) (which :func:`posterior_table` also returns); P(e) = 0 raises
:class:`qbrl.ImpossibleEvidence`.

Query arguments (the same in :func:`qbrl.bn.query`): ``targets`` is one name or a sequence of
names, ``evidence`` a mapping ``{name: value label or index}`` (see
:meth:`StaticNetwork.index`). A posterior as a dict is keyed by the targets' value labels,
joined by ``","`` for several targets, in row-major order of the targets as given.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ImpossibleEvidence
from .network import StaticNetwork

__all__ = ["exact_posterior", "posterior_table", "check_query", "posterior_keys", "joint_table"]

Factor = tuple[np.ndarray, tuple[str, ...]]


def check_query(net: StaticNetwork, targets: Any, evidence: Mapping[str, Any] | None
                ) -> tuple[tuple[str, ...], dict[str, int]]:
    """``(targets, {evidence variable: value index})``, checked; errors name the culprit."""
    if isinstance(targets, str):
        targets = (targets,)
    try:
        targets = tuple(targets)
    except TypeError:
        raise TypeError(f"targets must be a variable name or a list of names, got {targets!r}") from None
    if not targets:
        raise ValueError("no target variable given: name at least one variable to query")
    for t in targets:
        net.known(t, "target variable")
    if len(set(targets)) != len(targets):
        raise ValueError(f"target {next(t for t in targets if targets.count(t) > 1)!r} is listed twice")
    evidence = {} if evidence is None else evidence
    if not isinstance(evidence, Mapping):
        raise TypeError(f"evidence must be a mapping {{variable: value}}, got {type(evidence).__name__}")
    fixed = {}
    for name, value in evidence.items():
        net.known(name, "evidence variable")
        if name in targets:
            raise ValueError(f"variable {name!r} is both a target and evidence; query it or observe it, not both")
        fixed[name] = net.index(name, value)
    return targets, fixed


def posterior_keys(net: StaticNetwork, targets: Sequence[str]) -> list[str]:
    """Dict keys of a posterior over ``targets``: their labels joined by ",", row-major."""
    return [",".join(combo) for combo in itertools.product(*(net.values[t] for t in targets))]


def _factors(net: StaticNetwork, keep: Sequence[str], evidence: Mapping[str, int]) -> list[Factor]:
    out = []
    for n in keep:
        axes = (*net.parents[n], n)
        table = net.cpts[n]
        index = tuple(evidence[v] if v in evidence else slice(None) for v in axes)
        sliced = table[index]
        out.append((sliced, tuple(v for v in axes if v not in evidence)))
    return out


def _multiply(factors: Sequence[Factor], out: Sequence[str]) -> np.ndarray:
    """Σ over every axis not in ``out`` of the product of ``factors`` (one einsum)."""
    letters: dict[str, int] = {}
    ops: list[Any] = []
    for table, axes in factors:
        ops += [table, [letters.setdefault(v, len(letters)) for v in axes]]
    for v in out:
        letters.setdefault(v, len(letters))
    return np.einsum(*ops, [letters[v] for v in out], optimize=len(factors) > 2)


def _eliminate(factors: list[Factor], var: str) -> list[Factor]:
    touching = [f for f in factors if var in f[1]]
    rest = [f for f in factors if var not in f[1]]
    scope = tuple(dict.fromkeys(v for _, axes in touching for v in axes if v != var))
    return rest + [(_multiply(touching, scope), scope)]


def _cost(factors: list[Factor], var: str, cards: Mapping[str, int]) -> int:
    scope = {v for _, axes in factors if var in axes for v in axes}
    return math.prod(cards[v] for v in scope)


def joint_table(net: StaticNetwork, targets: Sequence[str], evidence: Mapping[str, int]) -> np.ndarray:
    """Unnormalised P(targets, e), shape ``(card(t) for t in targets)``: variable elimination over
    the ancestral set of targets and evidence, evidence values given as indices."""
    keep = net.ancestral([*targets, *evidence])
    factors = _factors(net, keep, evidence)
    cards = {n: net.card(n) for n in keep}
    todo = [n for n in keep if n not in evidence and n not in targets]
    while todo:
        var = min(todo, key=lambda v: (_cost(factors, v, cards), todo.index(v)))
        factors = _eliminate(factors, var)
        todo.remove(var)
    return _multiply(factors, tuple(targets)) if factors else np.ones(())


def posterior_table(net: StaticNetwork, targets: Any, evidence: Mapping[str, Any] | None = None
                    ) -> tuple[np.ndarray, float]:
    """``(P(targets | e) as an array over the targets' values, P(e))``; see the module docstring."""
    targets, fixed = check_query(net, targets, evidence)
    joint = joint_table(net, targets, fixed)
    p_e = float(joint.sum())
    if not p_e > 0:
        shown = ", ".join(f"{n}={net.values[n][i]}" for n, i in fixed.items())
        raise ImpossibleEvidence(f"evidence {shown} has probability 0 in network {net.name!r}; "
                                 "no posterior exists (and rejection sampling would never accept)")
    return joint / p_e, p_e


def exact_posterior(net: StaticNetwork, targets: Any, evidence: Mapping[str, Any] | None = None
                    ) -> dict[str, float]:
    """Exact P(targets | evidence) as ``{value label (labels joined by ","): probability}``.

    >>> from qbrl.bn import StaticNetwork
    >>> net = StaticNetwork("rain", ["rain", "wet"], {"rain": ["yes", "no"], "wet": ["yes", "no"]},
    ...                     {"wet": ["rain"]}, {"rain": [0.2, 0.8], "wet": [[0.9, 0.1], [0.1, 0.9]]})
    >>> {k: round(v, 4) for k, v in exact_posterior(net, "rain", {"wet": "yes"}).items()}
    {'yes': 0.6923, 'no': 0.3077}
    """
    targets, _ = check_query(net, targets, evidence)
    table, _ = posterior_table(net, targets, evidence)
    return dict(zip(posterior_keys(net, targets), table.reshape(-1).tolist()))
