"""Evaluations: the classical kernels' cost in elementary operations on CPT and belief values.

Queries count generative draws; they hide what a draw or an exact update costs. This module
counts it, per (network, action), from the network's structure alone (no sampling), so every
estimator's ``SamplingStats.evaluations`` uses the same rules (``docs/nomenclature.md``):

- a generative draw (rejection sampling, likelihood weighting) reads one table entry per
  variable it draws or weights, plus one for the state drawn from the belief (a draw from a
  categorical row is one lookup with a precomputed alias or cumulative table):
  :func:`draw_evaluations`;
- the evidence-aware proposal, per *distinct* slice-t state s it draws, eliminates the
  unobserved next-slice variables given s and o, which gives P(o | s, a), and samples from the
  conditional P(s' | s, a, o) (:func:`proposal_evaluations`: twice the elimination's cost, a
  backward pass for the weight and messages, a forward pass to sample, as backward-filtering
  forward-sampling does); each draw then reads one entry for s, one for its weight and one per
  next-state variable;
- the exact filter's update b'(s') ∝ Σ_s b(s) P(s', o | s, a) (:func:`exact_update_evaluations`).

An elimination costs the multiply-adds of the cheaper of two algorithms: the factored
contraction of the CPTs in numpy's greedy order (``np.einsum_path``'s optimised FLOP count) and
the dense product with the cached per-action kernel K_a[s, s', o] where that exists (S·S' for
the exact filter, S' per s for the proposal). The counts are the cost of the cheaper algorithm;
the implementation may reach the same distribution by another route (the proposal sampler
materialises the conditional row over S'), and a cleverer algorithm would only lower the
classical side's cost.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .derived import DerivedCache
from .exact import slice_variables, transition_kernel
from .model import DynamicDecisionNetwork

__all__ = ["draw_evaluations", "proposal_evaluations", "exact_update_evaluations",
           "einsum_flops"]

_CACHE = DerivedCache("evaluations")
_FLOPS = re.compile(r"Optimized FLOP count:\s*([0-9.eE+-]+)")


def einsum_flops(operands: list, out: list[int]) -> int:
    """Multiply-adds of ``np.einsum(*operands, out)`` (interleaved form) in numpy's greedy order,
    at least the number of entries read. Only the operands' shapes matter."""
    read = sum(int(np.prod(op.shape)) for op in operands[0::2])
    if len(operands) < 2:
        return read
    _, text = np.einsum_path(*operands, out, optimize="greedy")
    m = _FLOPS.search(text)
    flops = int(float(m.group(1))) if m else read
    return max(flops, read)


def _shape_only(shape: tuple[int, ...]) -> np.ndarray:
    return np.broadcast_to(np.zeros(1), shape) if shape else np.zeros(())


def _factor_operands(ddn: DynamicDecisionNetwork, a: int, *, fix_states: bool) -> tuple[list, dict[str, int]]:
    """Shape-only einsum operands of the slice's CPTs with the observations fixed (and the
    slice-t states too, with ``fix_states``)."""
    names = slice_variables(ddn)
    pos = {n: i for i, n in enumerate(ddn.topological_order)}
    fixed = set(ddn.observations) | (set(ddn.states) if fix_states else set())
    ops: list = []
    for n in names:
        parents, table = ddn.cpt_given_action(n, a)
        scope = [v for v in (*parents, n) if v not in fixed]
        ops += [_shape_only(tuple(ddn.card(v) for v in scope)), [pos[v] for v in scope]]
    return ops, pos


def draw_evaluations(ddn: DynamicDecisionNetwork, action: int, kind: str = "rejection") -> int:
    """Evaluations of one draw: ``kind`` "rejection" or "weighted" (1 + one per slice variable),
    "proposal" (1 for s, 1 for its weight, one per next-state variable)."""
    if kind in ("rejection", "weighted"):
        return 1 + len(slice_variables(ddn))
    if kind == "proposal":
        return 2 + len(ddn.next_states)
    raise ValueError(f"unknown draw kind {kind!r}: use 'rejection', 'weighted' or 'proposal'")


def proposal_evaluations(ddn: DynamicDecisionNetwork, action: int) -> int:
    """Evaluations of the proposal's work for one distinct s (P(o | s, a) and a sampler of
    s' | s, a, o): the cheaper of twice the factored elimination given s and o and the dense
    kernel row (S' + 1) where the kernel exists."""
    a = ddn.action_index(action)

    def build():
        ops, _ = _factor_operands(ddn, a, fix_states=True)
        factored = 2 * einsum_flops(ops, [])  # backward pass (the weight), forward sampling pass
        dense = ddn.n_states + 1 if transition_kernel(ddn, a) is not None else math.inf
        return int(min(factored, dense))

    return _CACHE.get(ddn, ("proposal", a), build)


def exact_update_evaluations(ddn: DynamicDecisionNetwork, action: int) -> int:
    """Evaluations of one exact belief update (and its normalisation): the cheaper of the factored
    contraction of the belief with the slice's CPTs, the observation fixed, and the dense product
    b · K_a[:, :, o] (S · S') where the dense kernel exists."""
    a = ddn.action_index(action)

    def build():
        ops, pos = _factor_operands(ddn, a, fix_states=False)
        belief = [_shape_only(ddn.state_shape), [pos[s] for s in ddn.states]]
        factored = einsum_flops(belief + ops, [pos[n] for n in ddn.next_states])
        dense = ddn.n_states ** 2 if transition_kernel(ddn, a) is not None else math.inf
        return int(min(factored, dense)) + 2 * ddn.n_states  # + the normalisation (a sum, a division)

    return _CACHE.get(ddn, ("exact", a), build)
