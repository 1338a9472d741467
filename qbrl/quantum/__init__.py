"""Quantum rejection sampling of belief updates on Qiskit Aer (or any SamplerV2).

Entry points: :func:`rejection_sample` (one query, names accepted) and :func:`sample_many` (a batch
of :class:`BeliefQuery` run as one set of rounds by a :class:`QuantumSampler`, one Sampler job per
round). Backends (executors) and schedules are registered by name in :mod:`qbrl.quantum.registry`
(:func:`make_executor`, :func:`make_schedule`); schedules choose the Grover power k of every attempt
(:mod:`qbrl.quantum.schedules`); costs are recorded in :class:`qbrl.stats.SamplingStats` (a shot
with k iterations is 2k + 1 queries).

The names below are imported on first use: ``import qbrl.quantum.registry`` (the CLI's parser)
imports no Qiskit.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_LAZY = {
    "Adaptive": "adaptive",
    "AerExecutor": "aer",
    "Executor": "backends", "IdealExecutor": "backends", "SamplerExecutor": "backends",
    "StatevectorExecutor": "backends",
    "acceptance_probability": "costs", "cost_limit": "costs", "expected_cost": "costs", "optimal_k": "costs",
    "NoiseCalibration": "calibration",
    "DEFAULT_MAX_QUERIES": "engine", "rejection_sample": "engine", "sample_many": "engine",
    "PEstimate": "estimate", "estimate_p": "estimate",
    "FixedPoint": "fixed_point",
    "mitigated_posterior": "mitigation",
    "NoiseSpec": "noise", "calibrate": "noise", "noisy_backend": "noise", "total_variation": "noise",
    "BeliefQuery": "queries", "CallInfo": "queries", "QueryResult": "queries", "SampleBatch": "queries",
    "executed_resources": "queries",
    "BACKENDS": "registry", "SCHEDULES": "registry", "QuantumSampler": "registry", "make_executor": "registry",
    "make_schedule": "registry",
    "Exponential": "schedules", "Fixed": "schedules", "NoiseAware": "noise_aware", "Optimal": "schedules",
    "Oracle": "schedules", "Schedule": "schedules", "Warm": "schedules",
}

__all__ = [
    "Adaptive",
    "AerExecutor",
    "BACKENDS",
    "BeliefQuery",
    "CallInfo",
    "DEFAULT_MAX_QUERIES",
    "Executor",
    "Exponential",
    "Fixed",
    "FixedPoint",
    "IdealExecutor",
    "NoiseAware",
    "NoiseCalibration",
    "NoiseSpec",
    "Optimal",
    "Oracle",
    "PEstimate",
    "QuantumSampler",
    "QueryResult",
    "SCHEDULES",
    "SampleBatch",
    "SamplerExecutor",
    "Schedule",
    "StatevectorExecutor",
    "Warm",
    "acceptance_probability",
    "calibrate",
    "cost_limit",
    "estimate_p",
    "executed_resources",
    "expected_cost",
    "make_executor",
    "make_schedule",
    "mitigated_posterior",
    "noisy_backend",
    "optimal_k",
    "rejection_sample",
    "sample_many",
    "total_variation",
]

if TYPE_CHECKING:  # pragma: no cover
    from .adaptive import Adaptive
    from .aer import AerExecutor
    from .backends import Executor, IdealExecutor, SamplerExecutor, StatevectorExecutor
    from .calibration import NoiseCalibration
    from .costs import acceptance_probability, cost_limit, expected_cost, optimal_k
    from .engine import DEFAULT_MAX_QUERIES, rejection_sample, sample_many
    from .estimate import PEstimate, estimate_p
    from .fixed_point import FixedPoint
    from .mitigation import mitigated_posterior
    from .noise import NoiseSpec, calibrate, noisy_backend, total_variation
    from .noise_aware import NoiseAware
    from .queries import BeliefQuery, CallInfo, QueryResult, SampleBatch, executed_resources
    from .registry import BACKENDS, SCHEDULES, QuantumSampler, make_executor, make_schedule
    from .schedules import Exponential, Fixed, Optimal, Oracle, Schedule, Warm


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'qbrl.quantum' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
