"""What a sweep runs: :class:`SweepConfig` (one agent setting) and :class:`Sweep` (configurations ×
runs from one seed), with the columns of the sweep CSV (:data:`SWEEP_COLUMNS`, :data:`RUN_COLUMNS`).

A configuration holds names and numbers only (it is JSON, hashed by :meth:`SweepConfig.hash`):
the worker that runs it (:func:`qbrl.experiments.sweeps.run_task`) builds its agent, and so
resolves its backend and schedule names, once per run. See :mod:`qbrl.experiments.sweeps`.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field

import numpy as np

from .agents import AGENT_KINDS, PROTOCOLS
from .summary import STEP_COLUMNS

__all__ = ["SweepConfig", "Sweep", "CONFIG_COLUMNS", "SWEEP_COLUMNS", "RUN_COLUMNS"]

CONFIG_COLUMNS = ("config_hash", "label", "problem", "agent", "backend", "protocol", "schedule",
                  "horizon", "samples", "budget", "reward_samples", "observation_samples", "steps", "seed")
_STEP_ONLY = tuple(c for c in STEP_COLUMNS if c not in ("problem", "agent", "plan_wall_s"))
SWEEP_COLUMNS = CONFIG_COLUMNS + ("agent_name",) + _STEP_ONLY
RUN_COLUMNS = ("config_hash", "label", "seed", "run", "steps", "wall_s")


@dataclass(frozen=True)
class SweepConfig:
    """One agent setting of a sweep (see the module docstring).

    ``agent`` is a kind of :data:`qbrl.experiments.AGENT_KINDS`, configured for ``protocol`` by
    :func:`qbrl.experiments.protocol_agents` (under ``emulated`` a quantum agent becomes the
    emulated one; under ``budget`` the budget is ``budget`` or ceil(l / P̂)). ``runs`` overrides
    the sweep's run count for this configuration (e.g. fewer runs for the slow ``aer`` agent) and
    is not part of the hash, so more runs can be added later and resumed.
    """

    problem: str
    agent: str
    backend: str = "ideal"
    protocol: str = "samples"
    schedule: str = "exponential"
    horizon: int = 2
    samples: int = 5
    budget: int | None = None
    reward_samples: int | None = None
    observation_samples: int | None = None
    steps: int = 50
    label: str | None = None
    runs: int | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.agent not in AGENT_KINDS:
            raise ValueError(f"unknown agent {self.agent!r}; choose from {AGENT_KINDS}")
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r}; choose from {PROTOCOLS}")
        _check_strategy_names(self.backend, self.schedule)
        for name in ("horizon", "samples", "steps", "budget", "runs", "reward_samples", "observation_samples"):
            v = getattr(self, name)
            if v is None and name in ("budget", "runs", "reward_samples", "observation_samples"):
                continue
            low = 0 if name in ("steps", "reward_samples", "observation_samples") else 1
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
                raise ValueError(f"SweepConfig.{name} must be an int >= {low}, got {v!r}")
            object.__setattr__(self, name, int(v))
        if self.label is None:
            object.__setattr__(self, "label", f"{self.problem}/{self.protocol}/{self.agent}"
                               + (f"-{self.backend}" if self.agent == "quantum" else "") + f"/l={self.samples}")

    def key(self) -> dict:
        """The fields that define the records (everything but ``label`` and ``runs``)."""
        d = asdict(self)
        d.pop("label")
        d.pop("runs")
        return d

    def hash(self) -> str:
        """12 hex digits of SHA-256 over the canonical JSON of :meth:`key`."""
        text = json.dumps(self.key(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def _check_strategy_names(backend, schedule) -> None:
    """A config's backend and schedule are registered names (or a schedule's int k): a bad name
    is refused when the config is made, not later in a worker."""
    from ..quantum.registry import BACKEND_NAMES, SCHEDULE_NAMES

    if backend not in BACKEND_NAMES:
        raise ValueError(f"SweepConfig: unknown backend {backend!r}; choose from {BACKEND_NAMES}")
    whole = isinstance(schedule, int | np.integer) and not isinstance(schedule, bool) and schedule >= 0
    if not whole and schedule not in SCHEDULE_NAMES:
        raise ValueError(f"SweepConfig: unknown schedule {schedule!r}; choose from {SCHEDULE_NAMES} or an int k")


def _is_whole(value, low: int) -> bool:
    """``value`` is a whole number (not a bool) of at least ``low``."""
    return not isinstance(value, bool) and int(value) == value and value >= low


@dataclass(frozen=True)
class Sweep:
    """Configurations × runs from one seed; run r of each uses ``run_seeds(seed, r)``."""

    configs: tuple[SweepConfig, ...]
    runs: int
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "configs", tuple(self.configs))
        if not self.configs:
            raise ValueError("a sweep needs at least one configuration")
        if not _is_whole(self.runs, 1):
            raise ValueError(f"runs must be a positive int, got {self.runs!r}")
        if not _is_whole(self.seed, 0):
            raise ValueError(f"seed must be a non-negative int, got {self.seed!r}")
        self._check_unique()

    def _check_unique(self) -> None:
        """No configuration twice (by hash), no label twice."""
        hashes = [c.hash() for c in self.configs]
        if len(set(hashes)) != len(hashes):
            dup = sorted({c.label for c, h in zip(self.configs, hashes) if hashes.count(h) > 1})
            raise ValueError(f"configurations listed twice: {dup}")
        labels = [c.label for c in self.configs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"configuration labels must be unique: {labels}")

    def runs_of(self, config: SweepConfig) -> int:
        return int(config.runs if config.runs is not None else self.runs)

    def tasks(self) -> list[tuple[SweepConfig, int]]:
        """Every (configuration, run) in canonical order."""
        return [(c, r) for c in self.configs for r in range(self.runs_of(c))]
