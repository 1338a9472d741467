"""Quantum rejection sampling of belief updates on Qiskit Aer (or any SamplerV2).

Entry points: :func:`rejection_sample` (one query) and :func:`sample_many` (a batch of
:class:`BeliefQuery` run as one set of rounds, one Sampler job per round). Schedules choose the
Grover power k of every attempt (:mod:`qbrl.quantum.schedules`); costs are recorded in
:class:`qbrl.stats.SamplingStats` (a shot with k iterations is 2k + 1 queries).
"""

from __future__ import annotations

from .adaptive import Adaptive
from .aer import AerExecutor
from .backends import (
    Executor,
    IdealExecutor,
    SamplerExecutor,
    StatevectorExecutor,
    make_executor,
)
from .costs import acceptance_probability, cost_limit, expected_cost, optimal_k
from .engine import (
    DEFAULT_MAX_QUERIES,
    BeliefQuery,
    CallInfo,
    QueryResult,
    SampleBatch,
    rejection_sample,
    sample_many,
)
from .estimate import PEstimate, estimate_p
from .fixed_point import FixedPoint
from .mitigation import mitigated_posterior
from .noise import NoiseCalibration, NoiseSpec, calibrate, noisy_backend, total_variation
from .queries import executed_resources
from .schedules import Exponential, Fixed, NoiseAware, Optimal, Schedule, Warm, make_schedule

__all__ = [
    "Adaptive",
    "AerExecutor",
    "Executor",
    "IdealExecutor",
    "QueryResult",
    "SampleBatch",
    "SamplerExecutor",
    "StatevectorExecutor",
    "make_executor",
    "BeliefQuery",
    "CallInfo",
    "DEFAULT_MAX_QUERIES",
    "Exponential",
    "Fixed",
    "FixedPoint",
    "NoiseAware",
    "NoiseCalibration",
    "NoiseSpec",
    "Optimal",
    "PEstimate",
    "Schedule",
    "Warm",
    "acceptance_probability",
    "calibrate",
    "cost_limit",
    "estimate_p",
    "executed_resources",
    "expected_cost",
    "make_schedule",
    "mitigated_posterior",
    "noisy_backend",
    "optimal_k",
    "rejection_sample",
    "sample_many",
    "total_variation",
]
