"""Where the quantum advantage lives: the regime map behind ``qbrl advantage``.

For every problem of a suite, one sweep (:mod:`qbrl.experiments.sweeps`, common random numbers)
runs, on the same runs × steps:

- under the *samples* protocol (every belief update gets l effective samples): the classical
  rejection agent, the likelihood-weighting agent (ESS >= l), and the quantum agent with each
  schedule: ``exponential`` (BBHT, no P(e)), ``warm``, ``optimal`` (k* from the planner's P̂) and
  ``oracle`` (k* from the exact P(e): the *ceiling* of what knowing P(e) buys);
- under the *budget* protocol (every update gets ceil(l / P̂) queries): classical, weighted and
  quantum (exponential) agents; their final cumulative rewards compare the samplers at equal
  query budget. (No exact agent: its tree branches on every observation, which the largest
  problems do not allow.)

A row (:func:`row_of`) reports, mean ± s.e.m. over runs, paired by run:

- ``cost_ratio[schedule]``: the classical agent's belief-update queries per accepted sample over
  the quantum agent's (every Grover iteration paid, 2k + 1 queries per shot);
- ``weighted_ratio``: the weighting agent's queries per *effective* sample (ESS) over the
  quantum (exponential) agent's queries per accepted sample; ``proposal_ratio`` the same for
  the evidence-aware proposal (draws per effective sample);
- ``cost[estimator]``: {queries, evaluations, cx} per accepted or effective sample of rejection,
  weighting, proposal, the exact filter (``filter`` agent: no queries; evaluations per update / l
  + one draw per sample) and the quantum sampler (queries and executed CX);
  ``cost_fixed_budget``: queries per effective sample under the budget protocol (no stop rule);
- ``best_classical``: the estimator with the fewest queries per effective sample among
  rejection, weighting and proposal (and, under ``by_operations``, the one with the fewest
  evaluations among all four); ``verdict`` {queries, operations}: "quantum wins" / "quantum
  loses" / "tie" by the Student-t 95 % interval of the paired per-run ratio best classical /
  quantum (queries against queries; evaluations against CX);
- ``c_l_over_q_l``: Σ c_l / Σ q_l with exact P(o | b, a) over the classical agent's trees (the
  paper's ideal ratio), and ``omega_eff`` = (c_l / q_l)², the number of equiprobable
  observations with the same ratio (the effective |Ω|);
- ``reward[agent]``: final cumulative reward under the budget protocol, and
  ``reward_difference``: paired differences with the exact sign-flip test's p, corrected by Holm
  over the whole map (:func:`correct_rewards`).

The law (:func:`fit_law`): log(ratio) = intercept + slope · log(omega_eff), weighted least squares
over the ideal rows (exponential schedule), with the slope's standard error; the √ law is slope
1/2 with ratio = sqrt(omega_eff) / overhead.

Aer rows re-run the quantum agents (exponential schedule) on real circuits, with fewer runs and
steps; their classical and weighted partners are the ideal sweep's series cut to the same runs
and steps (the same seeds give the same steps), so the pairing holds. ``ideal_same_runs`` holds
the ideal quantum agent's ratios on those runs and steps and whether Aer agrees with them: the
Student-t 95 % interval of the paired per-run difference, with its degrees of freedom (runs − 1),
contains 0. ``executed`` says what the Aer agents ran: circuits, shots, simulation seconds.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..quantum.registry import backend_names, schedule_names
from .advantage_series import Series, series
from .advantage_stats import law_row, law_sigma, mean_interval
from .advantage_suites import QUICK_SUITE, SUITES, _cube, suite_problems
from .summary import Estimate
from .sweeps import Sweep, SweepConfig
from .verdict import (
    CLASSICAL,
    _difference,
    _est,
    _num,
    _sem,
    correct_rewards,
    held_out,
    statistics,
    verdict_of,
    verdict_summary,
)

__all__ = ["AdvantageSettings", "QUICK", "FULL", "SUITES", "SCHEDULES", "REWARD_AGENTS", "suite_problems",
           "advantage_sweep", "series", "row_of", "fit_law", "Series", "AER_BACKENDS", "CLASSICAL", "statistics",
           "verdict_summary", "correct_rewards", "held_out"]

# the quantum schedules the map compares (its cost_ratio columns): a choice among the registered ones
SCHEDULES = ("exponential", "warm", "optimal", "oracle")
assert set(SCHEDULES) <= set(schedule_names()), f"unregistered schedules in {SCHEDULES}: see qbrl.quantum.registry"
RATIO_KEYS = {"exponential": "exponential", "warm": "warm", "optimal": "optimal", "oracle": "ceiling"}
REWARD_AGENTS = ("classical", "weighted", "proposal", "quantum")
AER_BACKENDS = backend_names("aer")  # the simulators of the Aer rows, as registered: ("aer", "aer-mps")
MAP_BACKENDS = ("ideal", *AER_BACKENDS)  # what the map's quantum agents may run on


@dataclass(frozen=True)
class AdvantageSettings:
    """What one advantage map runs: l = ``samples`` effective samples per belief update (n = m = l
    for the reward and observation estimators unless given), H = ``horizon``; ``runs`` × ``steps``
    on the ideal backend (problems with more than ``big_states`` states: ``big_runs`` runs, their
    trees cost the most); ``aer_runs`` × ``aer_steps`` for the Aer rows of ``aer_problems`` on
    ``aer_backend`` ("aer" or "aer-mps")."""

    problems: tuple[str, ...]
    runs: int = 8
    steps: int = 10
    samples: int = 10
    horizon: int = 2
    seed: int = 0
    backend: str = "ideal"
    aer_problems: tuple[str, ...] = ()
    aer_runs: int = 2
    aer_steps: int = 3
    aer_backend: str = "aer-mps"
    observation_samples: int | None = None
    reward_samples: int | None = None
    big_states: int = 300
    big_runs: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "problems", tuple(self.problems))
        object.__setattr__(self, "aer_problems", tuple(self.aer_problems))
        for name in ("runs", "steps", "samples", "horizon", "aer_runs", "aer_steps", "big_states", "big_runs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"AdvantageSettings.{name} must be a positive int, got {v!r}")
        if not self.problems:
            raise ValueError("AdvantageSettings: give at least one problem")
        if self.backend not in MAP_BACKENDS:
            raise ValueError(f"AdvantageSettings.backend must be 'ideal' or one of {AER_BACKENDS}, got {self.backend!r}")
        if self.aer_backend not in AER_BACKENDS:
            raise ValueError(f"AdvantageSettings.aer_backend must be one of {AER_BACKENDS}, got {self.aer_backend!r}")
        if self.aer_problems and (self.aer_runs > self.runs or self.aer_steps > self.steps):
            raise ValueError("aer runs x steps must fit inside runs x steps (the Aer rows pair with the ideal series)")

    def with_(self, **kw: Any) -> AdvantageSettings:
        return replace(self, **kw)


QUICK = AdvantageSettings(problems=QUICK_SUITE, runs=2, steps=3, samples=5,
                          aer_problems=(_cube(3, 0.05, 1.0),), aer_runs=1, aer_steps=2, aer_backend="aer")
FULL = AdvantageSettings(problems=suite_problems(["all"]), runs=8, steps=10, samples=10,
                         aer_problems=("static:bits=6,read=5,noise=0.0,actions=6", _cube(6, 0.0, 0.5)), aer_runs=2,
                         aer_steps=3)


def _config(s: AdvantageSettings, problem: str, protocol: str, agent: str, *, schedule: str = "exponential",
            backend: str = "ideal", aer: bool = False, runs: int | None = None) -> SweepConfig:
    tag = f"{agent}-{schedule}-{backend}" if agent == "quantum" else agent
    return SweepConfig(
        problem=problem, agent=agent, backend=backend, protocol=protocol, schedule=schedule,
        horizon=s.horizon, samples=s.samples, reward_samples=s.reward_samples,
        observation_samples=s.observation_samples, steps=s.aer_steps if aer else s.steps,
        runs=s.aer_runs if aer else runs, label=f"advantage/{problem}/{protocol}/{tag}")


def configs_of(s: AdvantageSettings, problem: str, *, aer: bool = False,
               states: int | None = None) -> dict[tuple[str, str, str], SweepConfig]:
    """``{(protocol, agent, schedule): SweepConfig}`` of one problem (the ideal sweep, or its Aer
    part); ``states`` (the problem's state count) decides the ``big_runs`` override."""
    if aer:
        b = s.aer_backend
        return {("samples", "quantum", "exponential"): _config(s, problem, "samples", "quantum", backend=b, aer=True),
                ("budget", "quantum", "exponential"): _config(s, problem, "budget", "quantum", backend=b, aer=True)}
    runs = min(s.big_runs, s.runs) if states is not None and states > s.big_states else None
    out = {}
    for agent in ("classical", "weighted", "proposal", "filter"):
        out[("samples", agent, "")] = _config(s, problem, "samples", agent, runs=runs)
    for sch in SCHEDULES:
        out[("samples", "quantum", sch)] = _config(s, problem, "samples", "quantum", schedule=sch, backend=s.backend,
                                                   runs=runs)
    for agent in ("classical", "weighted", "proposal"):
        out[("budget", agent, "")] = _config(s, problem, "budget", agent, runs=runs)
    out[("budget", "quantum", "exponential")] = _config(s, problem, "budget", "quantum", backend=s.backend, runs=runs)
    return out


def advantage_sweep(s: AdvantageSettings, states: dict[str, int] | None = None) -> Sweep:
    """One sweep of every configuration (the Aer ones first: they take longest); ``states``
    (problem -> state count) marks the big problems."""
    states = states or {}
    cfgs = [c for p in s.aer_problems for c in configs_of(s, p, aer=True).values()]
    cfgs += [c for p in s.problems for c in configs_of(s, p, states=states.get(p)).values()]
    return Sweep(tuple(cfgs), runs=s.runs, seed=s.seed)


def _ratio(ref: Series, mine: Series) -> Estimate:
    return _est(ref.queries_per_effective() / mine.queries_per_effective())


def _row_series(s: AdvantageSettings, problem: str, data: dict[str, Series], *, info: dict,
                aer: bool) -> tuple[dict, dict[str, tuple[Series, Series]]]:
    """The row's series by ``(protocol, agent, schedule)`` and, for an Aer row, the ideal
    (reference, quantum) pairs cut to its runs and steps; the Aer quantum series replace the
    ideal ones, the classical partners are the ideal series cut alike."""
    ideal = {k: data[c.hash()] for k, c in configs_of(s, problem, states=info["states"]).items()}
    if not aer:
        return ideal, {}
    mine = {k: data[c.hash()] for k, c in configs_of(s, problem, aer=True).items()}
    get = {k: v.cut(s.aer_runs, s.aer_steps) for k, v in ideal.items()}
    q_cut = get[("samples", "quantum", "exponential")]
    same = {"exponential": (get[("samples", "classical", "")], q_cut),
            "weighted": (get[("samples", "weighted", "")], q_cut)}
    get.update(mine)
    return get, same


def _cost_ratios(get: dict, cl: Series, *, aer: bool) -> dict[str, Estimate | None]:
    """The classical agent's queries per sample over each schedule's quantum agent's (an Aer row:
    the exponential schedule only)."""
    ratios = {}
    for sch in SCHEDULES:
        key = ("samples", "quantum", sch)
        ratios[sch] = _ratio(cl, get[key]) if key in get and (not aer or sch == "exponential") else None
    return ratios


def _optional(f: Callable[[Estimate], float | None], e: Estimate | None) -> float | None:
    return f(e) if e is not None else None


def _final_rewards(get: dict) -> dict[str, np.ndarray]:
    """Per run, the final cumulative reward of each of :data:`REWARD_AGENTS` under the budget protocol."""
    return {a: get[("budget", a, "exponential" if a == "quantum" else "")].final_reward() for a in REWARD_AGENTS}


def _reward_differences(rewards: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Paired per-run differences of final rewards: each sampler less the classical one, and the
    quantum agent less the weighting and proposal agents."""
    raw = {f"{a}-classical": rewards[a] - rewards["classical"] for a in ("weighted", "proposal", "quantum")}
    raw["quantum-weighted"] = rewards["quantum"] - rewards["weighted"]
    raw["quantum-proposal"] = rewards["quantum"] - rewards["proposal"]
    return raw


def _mean(x: np.ndarray) -> float | None:
    return _num(_est(x))


def row_of(s: AdvantageSettings, problem: str, data: dict[str, Series], *, info: dict,
           aer: bool = False) -> dict:
    """One row of the map (see the module docstring); ``info`` holds the problem's sizes."""
    get, same = _row_series(s, problem, data, info=info, aer=aer)
    cl, we, pr = (get[("samples", agent, "")] for agent in ("classical", "weighted", "proposal"))
    qexp = get[("samples", "quantum", "exponential")]
    runs, steps = cl.shape
    ratios = _cost_ratios(get, cl, aer=aer)
    weighted, proposal = _ratio(we, qexp), _ratio(pr, qexp)
    c, q = cl.per_run("c_l_exact"), cl.per_run("q_l_exact")
    ratio_c = float(np.sum(c) / np.sum(q))
    rewards = _final_rewards(get)
    raw = _reward_differences(rewards)
    return {
        "problem": problem, "states": info["states"], "observations": info["observations"],
        "actions": info["actions"], "qubits": info["qubits"],
        "backend": "aer" if aer or s.backend in AER_BACKENDS else s.backend,
        "simulator": s.aer_backend if aer else s.backend, "runs": int(runs), "steps": int(steps),
        "samples": s.samples, "horizon": s.horizon,
        "cost_ratio": {RATIO_KEYS[k]: _optional(_num, v) for k, v in ratios.items()},
        "cost_ratio_sem": {RATIO_KEYS[k]: _optional(_sem, v) for k, v in ratios.items()},
        "weighted_ratio": _num(weighted), "weighted_ratio_sem": _sem(weighted),
        "proposal_ratio": _num(proposal), "proposal_ratio_sem": _sem(proposal),
        **verdict_of(s.samples, get, qexp),
        "c_l_over_q_l": ratio_c, "c_l_over_q_l_sem": _sem(_est(c / q)), "omega_eff": ratio_c ** 2,
        "queries_per_sample": {name: _mean(x.queries_per_effective()) for name, x in
                               (("classical", cl), ("weighted", we), ("proposal", pr), ("quantum", qexp))},
        "reward": {a: {"mean": _mean(v), "sem": _sem(_est(v))} for a, v in rewards.items()},
        **(_aer_columns(get, same, {"exponential": (cl, qexp), "weighted": (we, qexp)}) if aer else {}),
        "reward_difference": {k: _difference(v, _est(v)) for k, v in raw.items()},
    }


def _aer_columns(get: dict, ideal: dict[str, tuple[Series, Series]], aer: dict[str, tuple[Series, Series]]) -> dict:
    """An Aer row's ``ideal_same_runs`` (:func:`_same_runs`) and ``executed`` (what its quantum agents ran)."""
    return {"ideal_same_runs": _same_runs(ideal, aer),
            "executed": {"quantum_samples": get[("samples", "quantum", "exponential")].executed(),
                         "quantum_budget": get[("budget", "quantum", "exponential")].executed()}}


def _same_runs(ideal: dict[str, tuple[Series, Series]], aer: dict[str, tuple[Series, Series]]) -> dict:
    """The ideal backend's ratios on the Aer row's runs and steps, and whether Aer agrees with them:
    the paired per-run difference (Aer − ideal, the same seeds and steps) has a Student-t 95 %
    interval that contains 0 (its degrees of freedom stated: runs − 1; ``None`` with one run)."""
    out = {}
    for key in ("exponential", "weighted"):
        theirs = ideal[key][0].queries_per_effective() / ideal[key][1].queries_per_effective()
        mine = aer[key][0].queries_per_effective() / aer[key][1].queries_per_effective()
        iv = mean_interval([float(v) for v in mine - theirs])
        agree = None if iv["low"] is None else bool(iv["low"] <= 0 <= iv["high"])
        e = _est(theirs)
        out[key] = {"mean": _num(e), "sem": _sem(e), "agrees": agree,
                    "difference": {k: iv[k] for k in ("mean", "sem", "dof", "low", "high", "level")}}
    return out


def fit_law(rows: Sequence[dict], *, schedule: str = "exponential") -> dict:
    """Weighted least squares of log(cost ratio) on log(omega_eff) over the ideal rows.

    Returns ``{"slope", "slope_sem", "intercept", "intercept_sem", "points", "chi2_dof",
    "overhead", "overhead_sem", "schedule", "x"}``: ``overhead`` is the constant of the √ law
    (slope fixed at 1/2: ratio = sqrt(omega_eff) / overhead). Standard errors are scaled by
    sqrt(χ²/dof) when that exceeds 1 (scatter beyond the error bars), the √ law's by its own
    χ²/dof (``half_chi2_dof``). Rows whose ratio has no
    s.e.m. get the median relative error of the others.
    """
    pts = [(r["omega_eff"], r["cost_ratio"][schedule], r["cost_ratio_sem"][schedule]) for r in rows
           if law_row(r, schedule)]
    out = {"schedule": schedule, "x": "omega_eff = (c_l/q_l)^2", "points": len(pts), "slope": None,
           "slope_sem": None, "intercept": None, "intercept_sem": None, "chi2_dof": None,
           "overhead": None, "overhead_sem": None, "half_chi2_dof": None}
    if len(pts) < 3:
        return out
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    sig = law_sigma([p[1] for p in pts], [p[2] for p in pts])
    w = 1.0 / sig**2
    X = np.stack([np.ones_like(x), x], axis=1)
    cov = np.linalg.inv(X.T @ (w[:, None] * X))
    beta = cov @ (X.T @ (w * y))
    res = y - X @ beta
    dof = len(pts) - 2
    chi2 = float(np.sum(w * res**2) / dof) if dof > 0 else float("nan")
    scale = math.sqrt(max(chi2, 1.0)) if math.isfinite(chi2) else 1.0
    a_half = float(np.sum(w * (y - 0.5 * x)) / np.sum(w))  # intercept with the slope fixed at 1/2
    chi2_half = float(np.sum(w * (y - 0.5 * x - a_half) ** 2) / (len(pts) - 1))
    a_sem = math.sqrt(max(chi2_half, 1.0)) / math.sqrt(float(np.sum(w)))  # scaled by its own χ², not the free fit's
    out.update(slope=float(beta[1]), slope_sem=float(math.sqrt(cov[1, 1]) * scale), intercept=float(beta[0]),
               intercept_sem=float(math.sqrt(cov[0, 0]) * scale), chi2_dof=chi2,
               overhead=float(math.exp(-a_half)), overhead_sem=float(math.exp(-a_half) * a_sem),
               half_chi2_dof=chi2_half)
    return out


def predicted_ratio(law: dict, c_l_over_q_l: float) -> float | None:
    """The fitted law's cost ratio for a problem with this c_l/q_l (omega_eff = (c_l/q_l)²)."""
    if law.get("slope") is None:
        return None
    return float(math.exp(law["intercept"]) * (c_l_over_q_l ** 2) ** law["slope"])


def problem_info(problem: str, *, qubits: Callable[[Any], int | None]) -> dict:
    """States, observations, actions and the belief-update circuit's qubits of ``problem``."""
    from ..problems import load

    ddn = load(problem)
    return {"states": int(ddn.n_states), "observations": int(ddn.n_observations),
            "actions": int(ddn.n_actions), "qubits": qubits(ddn)}
