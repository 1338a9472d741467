"""qbrl: quantum Bayesian reinforcement learning on real circuits.

A POMDP is a :class:`DynamicDecisionNetwork` (networkx DAG + numpy CPTs). :mod:`qbrl.exact` is
ground-truth inference, :mod:`qbrl.sampling` classical sampling; later layers compile queries to
Qiskit circuits and plan with them. Imports flow one way:
model → problems → exact/sampling → compile → quantum → planning → experiments → cli/plots.

The names below are imported on first use, so ``import qbrl`` (and ``qbrl --help``) stays fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_LAZY = {
    "BudgetExhausted": "errors", "ImpossibleEvidence": "errors", "LimitExceeded": "errors",
    "ModelError": "errors", "OutputError": "errors", "ParseError": "errors",
    "DynamicDecisionNetwork": "model", "Variable": "model", "load": "problems", "SamplingStats": "stats",
}

_SUBMODULES = frozenset({"errors", "guards", "io", "rng", "stats", "variables", "model", "problems", "exact",
                         "sampling", "compile", "quantum", "planning", "bn", "theory", "experiments", "plots",
                         "cli", "commands"})

__all__ = [
    "BudgetExhausted", "DynamicDecisionNetwork", "ImpossibleEvidence", "LimitExceeded", "ModelError",
    "OutputError", "ParseError", "SamplingStats", "Variable", "load",
]

if TYPE_CHECKING:  # pragma: no cover
    from .errors import (
        BudgetExhausted,
        ImpossibleEvidence,
        LimitExceeded,
        ModelError,
        OutputError,
        ParseError,
    )
    from .model import DynamicDecisionNetwork, Variable
    from .problems import load
    from .stats import SamplingStats


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        if name in _SUBMODULES:  # ``import qbrl; qbrl.exact`` as before the names became lazy
            return importlib.import_module(f".{name}", __name__)
        raise AttributeError(f"module 'qbrl' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
