"""The heavy half of ``qbrl reproduce``: the sweep, its results per configuration, the table and
figure-1 points (imported by :func:`qbrl.commands.reproduce.run`, never by ``qbrl --help``).

- :func:`seeds` — every seed of a reproduction, built once from ``ReproductionSettings.seed``;
- :func:`build_sweep` — the :class:`~qbrl.experiments.sweeps.Sweep` of
  :func:`~qbrl.commands.reproduce_data.configurations` (:func:`sweep_config` maps one);
- :func:`results` — ``{Config: Series}`` from the sweep's CSV rows (matched by configuration hash);
- :func:`compute_table` — one :class:`ProblemTable` per problem (mean ± s.e.m. over runs, and
  paired differences: run r of every agent sees the same environment stream);
- :func:`table_markdown`, :func:`bench_points`, :func:`run_walls`.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..experiments.summary import Estimate
from ..experiments.sweeps import Sweep, SweepConfig, read_rows
from ..io import json_default
from ..problems import load
from .reproduce_data import AER, PAPER, Config, ReproductionSettings, configurations

__all__ = ["ReproductionSeeds", "seeds", "sweep_config", "build_sweep", "Series", "results", "ProblemTable",
           "compute_table", "table_markdown", "bench_points", "run_walls", "json_default", "backend_words",
           "paired", "significant", "DIFFERENCES", "read_bench_json"]


@dataclass(frozen=True)
class ReproductionSeeds:
    """Every seed of one reproduction, from its one ``seed``.

    ``sweep``: run r of every configuration uses :func:`qbrl.experiments.run_seeds` (sweep, r)
    (environment and agent streams; Aer's seeds are drawn from the agent's), so every agent sees
    the same hidden-state stream in run r. ``figure1``: figure type 1's cost points. What a seed
    does not fix: wall times, and which runs a resumed ``sweep.csv`` already held.
    """

    sweep: int
    figure1: np.random.SeedSequence


def seeds(s: ReproductionSettings) -> ReproductionSeeds:
    return ReproductionSeeds(sweep=s.seed, figure1=np.random.SeedSequence(s.seed))


def sweep_config(cfg: Config, s: ReproductionSettings) -> SweepConfig:
    """The sweep configuration of ``cfg`` (the Aer subset gets ``aer_runs`` × ``aer_steps``)."""
    return SweepConfig(
        problem=cfg.problem, agent=cfg.agent, backend=cfg.backend or "ideal", protocol=cfg.protocol,
        schedule=cfg.schedule or s.schedule, samples=cfg.samples, steps=s.aer_steps if cfg.aer else s.steps,
        runs=s.aer_runs if cfg.aer else None, label=cfg.label)


def build_sweep(s: ReproductionSettings, sd: ReproductionSeeds | None = None) -> Sweep:
    """The reproduction's sweep (see :mod:`qbrl.commands.reproduce`); Aer configurations first."""
    sd = sd or seeds(s)
    return Sweep(tuple(sweep_config(c, s) for c in configurations(s)), runs=s.runs, seed=sd.sweep)


_COLUMNS = ("cumulative_reward", "reward", "belief_queries", "update_queries", "belief_accepted",
            "update_accepted", "c_l_exact", "q_l_exact", "emulation_ratio")


@dataclass(frozen=True)
class Series:
    """One configuration's numeric step columns, each ``(runs, steps)``, rows ordered by run.

    ``run_ids`` are the run indices of the rows (0, 1, …: run r of every configuration shares
    the environment stream, so series compare paired by row).
    """

    run_ids: tuple[int, ...]
    cumulative_reward: np.ndarray
    reward: np.ndarray
    belief_queries: np.ndarray
    update_queries: np.ndarray
    belief_accepted: np.ndarray
    update_accepted: np.ndarray
    c_l_exact: np.ndarray
    q_l_exact: np.ndarray
    emulation_ratio: np.ndarray

    @classmethod
    def from_rows(cls, rows: Iterable[Mapping[str, str]]) -> Series:
        rs = sorted(rows, key=lambda r: (int(r["run"]), int(r["t"])))
        runs = sorted({int(r["run"]) for r in rs})
        if not runs or len(rs) % len(runs):
            raise ValueError(f"a configuration's rows are not runs x steps ({len(rs)} rows, {len(runs)} runs)")
        shape = (len(runs), len(rs) // len(runs))
        cols = {c: np.array([float(r[c]) if r[c] not in ("", "None") else np.nan for r in rs]).reshape(shape)
                for c in _COLUMNS}
        return cls(run_ids=tuple(runs), **cols)

    @property
    def runs(self) -> int:
        return len(self.run_ids)

    @property
    def steps(self) -> int:
        return int(self.reward.shape[1])

    @property
    def queries(self) -> np.ndarray:
        """Belief-update queries per step (the planner's and the agent's own update), ``(runs, steps)``."""
        return self.belief_queries + self.update_queries

    @property
    def accepted(self) -> np.ndarray:
        return self.belief_accepted + self.update_accepted

    def cut(self, runs: int, steps: int) -> Series:
        """The first ``runs`` runs and ``steps`` steps."""
        if runs > self.runs or steps > self.steps:
            raise ValueError(f"cannot cut a {self.runs} x {self.steps} series to {runs} x {steps}")
        return Series(self.run_ids[:runs], **{c: getattr(self, c)[:runs, :steps] for c in _COLUMNS})

    def final_reward(self) -> np.ndarray:
        """Per run, the cumulative reward after the last step, ``(runs,)``."""
        return self.cumulative_reward[:, -1]


def paired(a: Series, b: Series) -> tuple[Series, Series]:
    """``a`` and ``b`` cut to their common runs and steps (the same environment streams)."""
    runs, steps = min(a.runs, b.runs), min(a.steps, b.steps)
    a, b = a.cut(runs, steps), b.cut(runs, steps)
    if a.run_ids != b.run_ids:
        raise ValueError(f"runs do not pair: {a.run_ids[:5]}… vs {b.run_ids[:5]}…")
    return a, b


def results(rows: Iterable[Mapping[str, str]], s: ReproductionSettings) -> dict[Config, Series]:
    """``{Config: Series}`` of every configuration of ``s`` found in ``rows`` (by configuration hash)."""
    by_hash = {sweep_config(c, s).hash(): c for c in configurations(s)}
    grouped: dict[Config, list] = defaultdict(list)
    for r in rows:
        cfg = by_hash.get(r["config_hash"])
        if cfg is not None:
            grouped[cfg].append(r)
    return {c: Series.from_rows(rs) for c, rs in grouped.items()}


def _cost_ratio_per_run(ref: Series, mine: Series) -> list[float]:
    """Per run: (queries / accepted) of ``ref`` over that of ``mine``, on ``mine``'s runs and steps."""
    ref = ref.cut(mine.runs, mine.steps)
    a = ref.queries.sum(axis=1) / ref.accepted.sum(axis=1)
    b = mine.queries.sum(axis=1) / mine.accepted.sum(axis=1)
    return [float(x) for x in a / b]


def _final(x: Series) -> list[float]:
    return [float(v) for v in x.final_reward()]


def _difference(a: Series, b: Series) -> list[float]:
    """Per run, final cumulative reward of ``a`` minus ``b``, on their common runs and steps."""
    a, b = paired(a, b)
    return [float(v) for v in a.final_reward() - b.final_reward()]


# the paired reward differences of the table: key -> (A − B, protocol)
DIFFERENCES = {
    "reward_diff_quantum_classical": ("quantum {be} − classical", "fixed query budget"),
    "reward_diff_emulated_classical_samples": ("emulated − classical", "fixed effective samples"),
    "reward_diff_quantum_aer_classical": ("quantum aer − classical", "fixed query budget, aer subset"),
    "reward_diff_quantum_aer_ideal": ("quantum aer − quantum {be}", "fixed query budget, aer subset"),
}


@dataclass(frozen=True)
class ProblemTable:
    """One problem's row of the table: sizes, the paper's values and ours (``table.json``)."""

    S: int
    A: int
    O: int  # noqa: E741 - the paper's |Ω|
    R: int
    H: int
    samples: int
    runs: int
    steps: int
    aer_runs: int
    aer_steps: int
    paper: dict
    measured: dict[str, Estimate]

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["measured"] = {k: v.to_dict() for k, v in self.measured.items()}
        return d


def compute_table(res: Mapping[Config, Series], s: ReproductionSettings) -> dict[str, ProblemTable]:
    """The paper's table with our measured values beside it (mean ± s.e.m. over runs)."""
    out = {}
    for pr in s.problems:
        ddn = load(pr)
        l0, pap, be = PAPER[pr].samples, PAPER[pr], s.backend

        def g(protocol, agent, backend=None, schedule=None, pr=pr, l0=l0) -> Series:
            return res[Config(pr, protocol, agent, l0, backend, schedule)]

        cs, qs, em, ex = g("samples", "classical"), g("samples", "quantum", be), g("samples", "emulated"), g("samples", "exact")
        cb, qb = g("budget", "classical"), g("budget", "quantum", be)
        aer_s, aer_b = g("samples", "quantum", AER), g("budget", "quantum", AER)
        qs_other = g("samples", "quantum", be, s.other_schedule)
        ideal = cs.c_l_exact.sum(axis=1) / cs.q_l_exact.sum(axis=1)
        est = {
            "ideal_ratio": Estimate.of([float(x) for x in ideal]),
            "cost_ratio": Estimate.of(_cost_ratio_per_run(cs, qs)),
            "cost_ratio_other_schedule": Estimate.of(_cost_ratio_per_run(cs, qs_other)),
            "cost_ratio_aer": Estimate.of(_cost_ratio_per_run(cs, aer_s)),
            "cost_ratio_same_runs": Estimate.of(_cost_ratio_per_run(cs, qs.cut(aer_s.runs, aer_s.steps))),
            "reward_exact": Estimate.of(_final(ex)),
            "reward_classical": Estimate.of(_final(cb)),
            "reward_quantum": Estimate.of(_final(qb)),
            "reward_emulated": Estimate.of(_final(em)),
            "reward_classical_samples": Estimate.of(_final(cs)),
            "reward_quantum_aer": Estimate.of(_final(aer_b)),
            "reward_classical_aer_subset": Estimate.of(_final(cb.cut(aer_b.runs, aer_b.steps))),
            "reward_quantum_aer_subset": Estimate.of(_final(qb.cut(aer_b.runs, aer_b.steps))),
            # paired by run (common random numbers): A − B per run, then mean ± s.e.m.
            "reward_diff_quantum_classical": Estimate.of(_difference(qb, cb)),
            "reward_diff_emulated_classical_samples": Estimate.of(_difference(em, cs)),
            "reward_diff_quantum_aer_classical": Estimate.of(_difference(aer_b, cb)),
            "reward_diff_quantum_aer_ideal": Estimate.of(_difference(aer_b, qb)),
        }
        out[pr] = ProblemTable(
            S=ddn.n_states, A=ddn.n_actions, O=ddn.n_observations,
            R=int(np.prod([ddn.card(r) for r in ddn.rewards])), H=2, samples=l0,
            runs=cs.runs, steps=cs.steps, aer_runs=aer_s.runs, aer_steps=aer_s.steps,
            paper={"ratio": pap.ratio, "reward_classical": pap.classical, "reward_quantum": pap.quantum},
            measured=est)
    return out


def backend_words(backend: str) -> str:
    """What a backend's numbers are: simulated circuits, or the circuits' exact law without one."""
    return f"{backend} ({'no circuit' if backend == 'ideal' else 'circuits'})"


def significant(e: Estimate, z: float = 2.0) -> bool:
    """|mean| > z s.e.m. (about 95 % two-sided for z = 2 and many runs)."""
    return e.n > 1 and math.isfinite(e.sem) and abs(e.mean) > z * e.sem


def table_markdown(table: Mapping[str, ProblemTable], s: ReproductionSettings) -> str:
    """The table as Markdown: the paper's values beside ours, then the Aer subset and the paired differences."""
    be, other = s.backend, s.other_schedule
    any_t = next(iter(table.values()))
    aer_size = f"{any_t.aer_runs} x {any_t.aer_steps}"
    lines = [
        f"| case | \\|S\\| | \\|A\\| | \\|Ω\\| | \\|R\\| | H | samples | c_l/q_l paper | c_l/q_l ideal (ours, exact P(o)) "
        f"| real cost ratio {backend_words(be)} | real cost ratio {be}, {other} k | real cost ratio aer "
        f"(circuits, {aer_size}) | final reward classical paper | classical, budget (ours) "
        f"| final reward quantum paper | quantum {be}, budget (ours) | emulated, samples (ours) "
        f"| classical, samples (ours) | exact (ours) |",
        "|" + "---|" * 19,
    ]
    for pr, t in table.items():
        e = t.measured
        lines.append(
            f"| {pr} | {t.S} | {t.A} | {t.O} | {t.R} | {t.H} | {t.samples} | "
            f"{t.paper['ratio']} | {e['ideal_ratio'].format(2)} | {e['cost_ratio'].format(2)} | "
            f"{e['cost_ratio_other_schedule'].format(2)} | "
            f"{e['cost_ratio_aer'].format(2)} | {t.paper['reward_classical']:g} | {e['reward_classical'].format(1)} | "
            f"{t.paper['reward_quantum']:g} | {e['reward_quantum'].format(1)} | {e['reward_emulated'].format(1)} | "
            f"{e['reward_classical_samples'].format(1)} | {e['reward_exact'].format(1)} |")
    lines += ["", f"Real circuits (aer) on a subset, against the {be}-backend agents on the same runs and steps:", "",
              f"| case | runs x steps | cost ratio aer (circuits) | cost ratio {backend_words(be)} "
              f"| reward classical | reward quantum aer | reward quantum {be} |",
              "|" + "---|" * 7]
    for pr, t in table.items():
        e = t.measured
        lines.append(f"| {pr} | {t.aer_runs} x {t.aer_steps} | {e['cost_ratio_aer'].format(2)} | "
                     f"{e['cost_ratio_same_runs'].format(2)} | {e['reward_classical_aer_subset'].format(1)} | "
                     f"{e['reward_quantum_aer'].format(1)} | {e['reward_quantum_aer_subset'].format(1)} |")
    lines += ["", "Paired final-reward differences (run r of both agents sees the same environment stream; "
              "A − B per run, then mean ± s.e.m.; significant: |mean| > 2 s.e.m.):", "",
              "| case | A − B | protocol | runs x steps | difference | significant |", "|" + "---|" * 6]
    for pr, t in table.items():
        for key, (what, proto) in DIFFERENCES.items():
            e = t.measured[key]
            size = f"{t.aer_runs} x {t.aer_steps}" if "aer" in key else f"{t.runs} x {t.steps}"
            lines.append(f"| {pr} | {what.format(be=be)} | {proto} | {size} | {e.format(1)} | "
                         f"{'yes' if significant(e) else 'no'} |")
    lines.append("")
    sizes = ", ".join(f"{p}: {t.runs} runs x {t.steps} steps" for p, t in table.items())
    lines.append(
        f"Mean ± s.e.m. over runs ({sizes}; aer: {aer_size}). Backends: `ideal` simulates no circuit, it draws "
        "acceptance ~ Bernoulli(sin²((2k+1)θ)) and accepted values from the exact conditional (the circuits' "
        "law); `aer` simulates every shot of the compiled circuits. "
        "c_l/q_l ideal: Σ c_l / Σ q_l with exact P(o | b, a) over the classical agent's trees. Real cost ratio: "
        "the classical agent's belief-update queries per accepted sample over the quantum agent's, paired by run, "
        "under fixed effective samples (both accept l samples per update; every Grover iteration paid: 2k+1 "
        f"queries per shot), with the {s.schedule} schedule unless marked. Final rewards (cumulative, last step): "
        "classical and quantum under the fixed query budget ceil(l / P̂(o | b, a)) per belief update (budget); "
        "emulated: the paper's protocol (the classical agent given round(l · c_l/q_l) belief samples, no circuit; "
        "its reward and observation estimates keep l samples), compared with the classical agent of the same "
        "protocol (samples: l belief samples); exact: the quality ceiling.")
    return "\n".join(lines) + "\n"


_POINT_KEYS = ("method", "p", "queries_per_accepted")  # what figure type 1 draws of each point


def read_bench_json(path: str | Path) -> tuple[list[dict], str]:
    """The points of a ``scripts/bench_aer.py --json`` file and a line naming their source; one
    ``ValueError`` naming the file and what is wrong with it (``reproduce`` reads it before any work)."""
    where = f"--bench-json {str(path)!r}"
    data = _read_json(Path(path), where)
    kind = "not a scripts/bench_aer.py --json file"
    points = data.get("points") if isinstance(data, dict) else None
    if not isinstance(points, list) or not points:
        raise ValueError(f"{where}: {kind} (it needs a non-empty 'points' list)")
    for i, pt in enumerate(points):
        _check_point(i, pt, where, kind)
    return points, f"{path} (backend {data.get('backend', '?')})"


def _read_json(p: Path, where: str):
    """The JSON value of file ``p``; a ``ValueError`` for no file, a folder, unreadable or bad JSON."""
    if not p.exists():
        raise ValueError(f"{where}: no such file")
    if p.is_dir():
        raise ValueError(f"{where} is a folder; give the file that `scripts/bench_aer.py --json` printed")
    try:
        return json.loads(p.read_bytes().decode("utf-8"))
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a text file (not UTF-8)") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not valid JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None


def _check_point(i: int, pt, where: str, kind: str) -> None:
    """Point ``i`` of a bench file has figure 1's keys, 0 < p <= 1 and a positive cost."""
    missing = [k for k in _POINT_KEYS if not isinstance(pt, dict) or k not in pt]
    if missing:
        raise ValueError(f"{where}: {kind} (point {i} has no {', '.join(map(repr, missing))})")
    try:
        ok = 0 < float(pt["p"]) <= 1 and float(pt["queries_per_accepted"]) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{where}: point {i} needs 0 < p <= 1 and queries_per_accepted > 0, got "
                         f"p={pt['p']!r}, queries_per_accepted={pt['queries_per_accepted']!r}")


def bench_points(bench_json: str | None, s: ReproductionSettings, sd: ReproductionSeeds) -> tuple[list[dict], str]:
    """Figure type 1's points: from a ``scripts/bench_aer.py --json`` file, or measured here on Aer."""
    if bench_json:
        return read_bench_json(bench_json)
    from ..experiments.cost_points import RUNS_PER_POINT, cost_points

    pts = cost_points(s.bench_ps, s.bench_accepted, np.random.default_rng(sd.figure1), "aer", lambda msg: None)
    return pts, (f"qbrl.experiments.cost_points.cost_points(ps={list(s.bench_ps)}, "
                 f"accepted={s.bench_accepted} x {RUNS_PER_POINT}, aer), as scripts/bench_aer.py")


def run_walls(runs_path: Path, sweep: Sweep) -> dict:
    """Run time summed over runs: the quantum agent on Aer and everything else."""
    aer = {c.hash() for c in sweep.configs if c.backend == AER and c.agent == "quantum"}
    tot = {"aer": 0.0, "other": 0.0}
    for r in read_rows(runs_path):
        tot["aer" if r["config_hash"] in aer else "other"] += float(r["wall_s"])
    return tot
