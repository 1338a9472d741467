"""Classical sampling of the two-slice network: vectorised ancestral, direct and rejection sampling.

Samples are integer arrays of value indices, never DataFrames. Column orders:

- :func:`direct_sample` returns every non-action variable, columns :func:`sample_columns`:
  ``states + next_states + observations + rewards`` (the action is given, not sampled);
- :func:`rejection_sample` returns the accepted values of the next-state variables,
  shape ``(n, len(ddn.next_states))`` in ``ddn.next_states`` order (the belief-update query);
- :func:`weighted_sample` (likelihood weighting, the bootstrap particle update) returns
  next-state particles in the same order with their weights P(o | parents);
  :func:`proposal_sample` (the evidence-aware particle update) with their weights P(o | s, a).

Three modules: :mod:`qbrl.sampling.ancestral` (ancestral, direct and rejection sampling and the
checks every sampler shares), :mod:`qbrl.sampling.weighted` (the weighted samplers) and
:mod:`qbrl.sampling.loop` (the one draw loop of every classical belief-update sampler, the
planner's batched kernels included: stop rules, chunk sizes, the ``max_queries`` cap).

Costs: every generated joint sample is one query (a k = 0 attempt of quantum rejection sampling),
weighted or not. Rejection sampling's effective samples are its accepted ones; the weighted
samplers' are their effective sample size ESS = (Σw)²/Σw² (``SamplingStats.ess``). Every sampler
also records its evaluations (:mod:`qbrl.evaluations`).
"""

from __future__ import annotations

from .ancestral import (
    DEFAULT_MAX_QUERIES,
    check_stop_rule,
    direct_sample,
    empirical_belief,
    rejection_sample,
    sample_columns,
    structurally_impossible,
)
from .weighted import effective_sample_size, proposal_sample, weighted_belief, weighted_sample

__all__ = [
    "sample_columns",
    "direct_sample",
    "rejection_sample",
    "empirical_belief",
    "DEFAULT_MAX_QUERIES",
    "structurally_impossible",
    "check_stop_rule",
    "weighted_sample",
    "proposal_sample",
    "weighted_belief",
    "effective_sample_size",
]
