"""The typed data of ``qbrl reproduce``: its settings, the paper's values and the configuration key.

Shared by :mod:`qbrl.commands.reproduce` (the command line), :mod:`qbrl.commands.reproduce_table`
(the sweep and the table) and :mod:`qbrl.commands.reproduce_figures`; it imports nothing but the
standard library and the names registry (:mod:`qbrl.quantum.registry`, itself import-light), so
``qbrl --help`` stays fast.

- :class:`ReproductionSettings` — what one reproduction runs (frozen; :data:`FULL` and
  :data:`QUICK` are its two presets, the command line replaces fields of one of them);
- :data:`PAPER` — the paper's Table 1 (:class:`PaperRow` per problem);
- :class:`Config` — one configuration of the sweep (problem, protocol, agent, samples, backend,
  schedule): results, the table and the figures look data up by it; :attr:`Config.label` is the
  one place the sweep's label strings (the ``label`` column of ``sweep.csv``) are made;
- :func:`configurations` — every configuration of one reproduction, in sweep order.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from ..quantum.registry import backend_names

__all__ = ["PaperRow", "PAPER", "ReproductionSettings", "FULL", "QUICK", "Config", "configurations",
           "BACKENDS", "SCHEDULES", "AER"]

BACKENDS = backend_names()  # every registered backend (the one list)
SCHEDULES = ("exponential", "optimal")
AER = "aer"  # the backend of the real-circuit subset (fewer runs and steps)


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table 1: its sample count l, c_l/q_l and final rewards."""

    samples: int
    ratio: float
    classical: float
    quantum: float


PAPER: dict[str, PaperRow] = {
    "tiger": PaperRow(samples=5, ratio=1.5, classical=-31.0, quantum=-4.0),
    "robot": PaperRow(samples=50, ratio=2.7, classical=66.0, quantum=69.0),
}


def _int_at_least(field: str, value: object, low: int) -> None:
    """Refuse a ``field`` that is not an int (a bool is not) or is below ``low``, named by its flag."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"--{field.replace('_', '-')} must be >= {low}, got {value}")


@dataclass(frozen=True)
class ReproductionSettings:
    """What one reproduction runs (see :mod:`qbrl.commands.reproduce`); validated on construction.

    ``runs`` × ``steps`` for every configuration except the quantum agent on Aer
    (``aer_runs`` × ``aer_steps``, at most ``runs`` × ``steps``: :meth:`clipped`);
    ``fig2_samples`` the l values of figure type 2 (None: each problem's own l); ``bench_ps`` and
    ``bench_accepted`` figure type 1's P(e) values and accepted samples per run (4 runs per point);
    ``backend`` and ``schedule`` the second quantum agent's; ``seed`` the one seed of everything
    (:func:`qbrl.commands.reproduce_table.seeds`).
    """

    runs: int
    steps: int
    aer_runs: int
    aer_steps: int
    fig2_samples: tuple[int, ...] | None
    bench_ps: tuple[float, ...]
    bench_accepted: int
    problems: tuple[str, ...] = ("tiger", "robot")
    backend: str = "ideal"
    schedule: str = "exponential"
    seed: int = 0

    def __post_init__(self) -> None:
        for k in ("runs", "steps", "aer_runs", "aer_steps", "bench_accepted"):
            _int_at_least(k, getattr(self, k), 1)
        self._check_problems()
        self._check_points()
        self._check_strategy()
        _int_at_least("seed", self.seed, 0)

    def _check_problems(self) -> None:
        """The paper's problems, each once, at least one (stored as a tuple)."""
        object.__setattr__(self, "problems", tuple(self.problems))
        if not self.problems:
            raise ValueError("--problems: give at least one of tiger, robot")
        for pr in self.problems:
            if pr not in PAPER:
                raise ValueError(f"unknown problem {pr!r}; the paper's are {sorted(PAPER)}")
        if len(set(self.problems)) != len(self.problems):
            raise ValueError(f"--problems: each problem once, got {list(self.problems)}")

    def _check_points(self) -> None:
        """Figure 2's l values (positive) and figure 1's P(e) values (in (0, 1]), stored as tuples."""
        if self.fig2_samples is not None:
            object.__setattr__(self, "fig2_samples", tuple(self.fig2_samples))
            if not self.fig2_samples or min(self.fig2_samples) < 1:
                raise ValueError(f"--fig2-samples: positive ints, got {list(self.fig2_samples)}")
        object.__setattr__(self, "bench_ps", tuple(float(p) for p in self.bench_ps))
        if not self.bench_ps or not all(0 < p <= 1 for p in self.bench_ps):
            raise ValueError(f"figure 1's P(e) values must lie in (0, 1], got {list(self.bench_ps)}")

    def _check_strategy(self) -> None:
        """The second quantum agent's backend (not aer: that one always runs) and schedule."""
        if self.backend not in BACKENDS:
            raise ValueError(f"--backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == AER:
            raise ValueError("--backend aer: the quantum agent on aer always runs (--aer-runs x --aer-steps); "
                             f"the second quantum agent needs another backend ({', '.join(b for b in BACKENDS if b != AER)})")
        if self.schedule not in SCHEDULES:
            raise ValueError(f"--schedule must be one of {SCHEDULES}, got {self.schedule!r}")

    def clipped(self) -> ReproductionSettings:
        """The same settings with the Aer subset no larger than the other runs (``runs`` × ``steps``)."""
        return replace(self, aer_runs=min(self.aer_runs, self.runs), aer_steps=min(self.aer_steps, self.steps))

    @property
    def other_schedule(self) -> str:
        """The second schedule the table reports a cost ratio for."""
        return SCHEDULES[1 - SCHEDULES.index(self.schedule)]

    def l_values(self, problem: str) -> tuple[int, ...]:
        """The sample counts l of figure type 2 for ``problem`` (always including the paper's)."""
        l0 = PAPER[problem].samples
        return tuple(sorted(set(self.fig2_samples or (l0,)) | {l0}))

    def to_json(self) -> dict:
        """The settings as JSON values (``table.json``'s ``settings``)."""
        d = asdict(self)
        order = ("runs", "steps", "aer_runs", "aer_steps", "fig2_samples", "bench_ps", "bench_accepted",
                 "problems", "backend", "schedule", "seed")
        return {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in order}


FULL = ReproductionSettings(runs=100, steps=50, aer_runs=5, aer_steps=20, fig2_samples=(5, 15, 50, 100),
                            bench_ps=(0.5, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001), bench_accepted=25)
QUICK = ReproductionSettings(runs=3, steps=6, aer_runs=1, aer_steps=2, fig2_samples=None,
                             bench_ps=(0.5, 0.1, 0.01), bench_accepted=3)


@dataclass(frozen=True)
class Config:
    """One configuration of the reproduction's sweep, the key its results are looked up by.

    ``backend`` is the quantum agent's (None for every other agent); ``schedule`` None means the
    reproduction's own ``--schedule``, a name the other one (the table's second cost ratio).
    """

    problem: str
    protocol: str
    agent: str
    samples: int
    backend: str | None = None
    schedule: str | None = None

    def __post_init__(self) -> None:
        if (self.agent == "quantum") != (self.backend is not None):
            raise ValueError(f"Config: a backend for the quantum agent only, got agent {self.agent!r} "
                             f"with backend {self.backend!r}")
        if self.schedule is not None and self.schedule not in SCHEDULES:
            raise ValueError(f"Config: unknown schedule {self.schedule!r}; choose from {SCHEDULES}")

    @property
    def aer(self) -> bool:
        """Whether this is the real-circuit subset (``aer_runs`` × ``aer_steps``)."""
        return self.backend == AER

    @property
    def label(self) -> str:
        """The sweep label (the ``label`` column of ``sweep.csv``), e.g. ``tiger/samples/quantum-ideal/l=5``."""
        tail = (f"-{self.backend}" if self.backend is not None else "") + (f"+{self.schedule}" if self.schedule else "")
        return f"{self.problem}/{self.protocol}/{self.agent}{tail}/l={self.samples}"


def configurations(s: ReproductionSettings) -> tuple[Config, ...]:
    """Every configuration of the reproduction, the Aer subset first (see :mod:`qbrl.commands.reproduce`)."""
    out: list[Config] = []
    for pr in s.problems:
        l0 = PAPER[pr].samples
        out += [Config(pr, "samples", "quantum", l0, AER), Config(pr, "budget", "quantum", l0, AER)]
    for pr in s.problems:
        l0 = PAPER[pr].samples
        out += [Config(pr, "samples", agent, l0) for agent in ("exact", "classical", "emulated")]
        out += [Config(pr, "samples", "quantum", l0, s.backend),
                Config(pr, "samples", "quantum", l0, s.backend, s.other_schedule)]
        for n in s.l_values(pr):
            out += [Config(pr, "budget", "classical", n), Config(pr, "budget", "quantum", n, s.backend)]
            if n != l0:
                out += [Config(pr, "samples", "classical", n), Config(pr, "samples", "emulated", n)]
    return tuple(out)
