"""``qbrl reproduce`` (also ``scripts/reproduce_paper.py``): the paper's table and figure types 1–4.

The paper's setting (§5–§6): tiger with l = 5 samples, robot with l = 50; H = 2; γ = 0.9 (the
bundled problems'); 50 steps; 100 runs. Agents: exact, classical, quantum on ``aer`` (real
circuits; fewer runs and steps: ``--aer-runs``, ``--aer-steps``), quantum on ``--backend``
(``ideal`` by default) and the paper's emulated agent. One sweep (``qbrl.experiments.sweeps``)
runs them on common seeds:

- fixed effective samples (``samples`` protocol): exact, classical, quantum (both backends),
  emulated — the real cost ratio, figure types 3 and 4;
- fixed query budget (``budget`` protocol, ceil(l / P̂) queries per belief update): classical and
  quantum for every l of ``--fig2-samples`` (plus the emulated agent and its classical partner
  under ``samples``) — the final rewards and figure type 2.

Outputs under ``--out``: ``sweep.csv`` (tidy, one row per step), ``sweep.runs.csv`` (per-run wall
times), ``table.md`` and ``table.json`` (written atomically); figures under ``--figures`` (default
``OUT/figures``; nothing goes to ``docs/`` unless asked): ``fig1_cost_vs_p``,
``fig2_reward_difference``, ``fig3_cost_difference``, ``fig4_cost_vs_reward``, each also as
``*_emulated.png`` drawn with the paper's emulation and accounting. Figure type 1 comes from
``scripts/bench_aer.py`` (its ``--json`` file via ``--bench-json``, or
:func:`qbrl.experiments.cost_points.cost_points` run here). ``--no-figures`` writes everything
but the figures (and measures no figure 1); without it, matplotlib (the ``plot`` extra) and the
``--bench-json`` file are checked before the first run.

Typed data (:mod:`qbrl.commands.reproduce_data`, shared with the table and figure modules): the
settings are a frozen :class:`ReproductionSettings` (:data:`FULL`, :data:`QUICK`, the flags replace
fields), configurations are :class:`Config` keys, and every seed comes from ``--seed``
(:func:`qbrl.commands.reproduce_table.seeds`). Only the quantum agent on ``aer`` simulates
circuits; the ``ideal`` backend draws from the circuits' exact law without simulating one.

Resume: an existing ``OUT/sweep.csv`` is resumed; finished runs of other seeds, run counts or
configurations are kept in it (the table uses this sweep's runs only). ``--no-resume`` on a file
with finished runs needs ``--force``. Ctrl-C exits 130 and says how many finished runs were kept.
"""

from __future__ import annotations

import argparse
import importlib
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from .argtypes import at_least, positive_ints
from .reproduce_data import BACKENDS, FULL, PAPER, QUICK, SCHEDULES, Config, ReproductionSettings
from .sweeping import machine_info

HELP = "reproduce the paper's table and its four figure types (ideal backend, a real-circuit subset on aer, emulation)"

__all__ = ["HELP", "add_arguments", "run", "main", "on_interrupt", "settings", "PAPER", "build_sweep",  # noqa: F822
           "compute_table", "label", "QUICK", "FULL", "BACKENDS", "Config", "ReproductionSettings"]
# build_sweep, compute_table: lazy

_HEAVY = ("build_sweep", "results", "compute_table", "table_markdown", "bench_points", "run_walls", "seeds")


def __getattr__(name: str) -> Any:  # the heavy half is imported on first use (keeps --help fast)
    if name in _HEAVY:
        return getattr(importlib.import_module(".reproduce_table", __package__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="a small version (CI): 3 runs x 6 steps, aer 1 x 2")
    p.add_argument("--problems", default="tiger,robot", help="comma-separated: tiger, robot (default both)")
    p.add_argument("--runs", type=int, default=None, help="runs per configuration (default 100; quick 3)")
    p.add_argument("--steps", type=int, default=None, help="steps per run (default 50; quick 6)")
    p.add_argument("--aer-runs", type=int, default=None, help="runs of the quantum agent on aer (default 5; quick 1)")
    p.add_argument("--aer-steps", type=int, default=None, help="steps of the aer runs (default 20; quick 2)")
    p.add_argument("--fig2-samples", type=positive_ints, default=None,
                   help="l values of figure type 2 (default 5,15,50,100; quick: each problem's own l)")
    p.add_argument("--backend", default="ideal", choices=BACKENDS,
                   help="backend of the second quantum agent (default ideal: no circuit, the circuits' exact law)")
    p.add_argument("--schedule", default="exponential", choices=SCHEDULES,
                   help="Grover-power schedule of the quantum agents (default exponential)")
    p.add_argument("--seed", type=int, default=0, help="sweep seed (run r of every agent: same hidden state)")
    p.add_argument("--out", default="reproduction",
                   help="folder for sweep.csv, table.md, table.json and the figures (default reproduction); "
                   "an existing sweep.csv there is resumed")
    p.add_argument("--figures", default=None,
                   help="folder for the PNGs (default: OUT/figures; docs/figures regenerates the committed ones)")
    p.add_argument("--force", action="store_true",
                   help="with --no-resume: replace an existing sweep.csv that holds finished runs")
    p.add_argument("--bench-json", default=None,
                   help="figure type 1 from this `scripts/bench_aer.py --json` file (checked before any work)")
    p.add_argument("--no-figures", action="store_true",
                   help="write the sweep and the table but no figures (no matplotlib needed; figure 1 not measured)")
    p.add_argument("--scheduler", default=None,
                   help="executor: 'process' (default, a local pool), 'serial', or a Dask scheduler tcp://HOST:PORT")
    p.add_argument("--scheduler-timeout", type=float, default=10.0, metavar="SECONDS",
                   help="seconds to wait for a Dask scheduler to answer (default 10)")
    p.add_argument("--workers", type=int, default=None, help="process-pool workers (default: cores)")
    p.add_argument("--resume", action=argparse.BooleanOptionalAction, default=True,
                   help="skip runs already in sweep.csv (default on)")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress over runs on stderr (default on: a bar on a terminal, a line every few "
                   "seconds when piped)")


def settings(args: argparse.Namespace) -> ReproductionSettings:
    """The effective settings: the quick or full preset with the explicit flags replaced."""
    over = {k: getattr(args, k) for k in ("runs", "steps", "aer_runs", "aer_steps", "fig2_samples")
            if getattr(args, k) is not None}
    problems = tuple(x.strip() for x in args.problems.split(",") if x.strip())
    return replace(QUICK if args.quick else FULL, **over, problems=problems, backend=args.backend,
                   schedule=args.schedule, seed=args.seed).clipped()


def label(problem: str, protocol: str, agent: str, backend: str | None, samples: int, schedule: str = "") -> str:
    """The sweep label of one configuration (kept name: :attr:`Config.label` makes it)."""
    return Config(problem, protocol, agent, samples, backend if agent == "quantum" else None, schedule or None).label


def _figure_dir(args: argparse.Namespace, out: Path) -> Path:
    return Path(args.figures) if args.figures else out / "figures"


def on_interrupt(args: argparse.Namespace) -> str:
    """The line printed on Ctrl-C: what sweep.csv keeps and how to resume."""
    path = Path(args.out) / "sweep.csv"
    if not path.exists():
        return "nothing was kept; rerun the same command to start again"
    from ..experiments.sweeps import count_finished_runs

    n = count_finished_runs(path)
    return (f"{path} keeps {n} finished run(s); rerun the same command to resume from them "
            "(table and figures are written at the end)")


def _check_flags(args: argparse.Namespace) -> None:
    at_least("workers", args.workers, 1)
    if not args.scheduler_timeout > 0:
        raise ValueError(f"--scheduler-timeout must be > 0, got {args.scheduler_timeout}")


def run(args: argparse.Namespace) -> int:
    from ..io import check_output_dir

    s = settings(args)
    _check_flags(args)
    from . import reproduce_table as rt
    from .reproduce_figures import draw_figures, require_plotting

    # everything the end needs is checked before the first run: the extra, the file, the folders
    figures = not args.no_figures
    if figures:
        require_plotting()
    bench = rt.read_bench_json(args.bench_json) if args.bench_json else None
    out = check_output_dir(args.out, flag="--out")
    figs = check_output_dir(_figure_dir(args, out), flag="--figures") if figures else None
    from ..experiments.sweeps import read_rows, sweep_rows
    from .sweeping import check_resume, execute_sweep

    csv_path = out / "sweep.csv"
    check_resume(csv_path, resume=args.resume, force=args.force)
    t_start = time.perf_counter()
    sd = rt.seeds(s)
    sweep = rt.build_sweep(s, sd)
    t0 = time.perf_counter()
    res = execute_sweep(sweep, csv_path, name="qbrl reproduce", scheduler=args.scheduler, workers=args.workers,
                        resume=args.resume, progress=args.progress, timeout=args.scheduler_timeout)
    sweep_wall = time.perf_counter() - t0
    results = rt.results(sweep_rows(read_rows(res.path), sweep), s)
    table = rt.compute_table(results, s)
    t1 = time.perf_counter()
    points, source = ([], "none (--no-figures)") if figs is None else bench or rt.bench_points(None, s, sd)
    bench_wall = time.perf_counter() - t1
    written = [] if figs is None else draw_figures(figs, results, points, s)
    walls = rt.run_walls(res.runs_path, sweep)
    meta = {
        "settings": s.to_json(),
        "sweep": {"configurations": len(sweep.configs), "runs_total": res.total, "runs_done_now": res.done,
                  "runs_skipped": res.skipped, "runs_kept_other": res.kept, "wall_s": sweep_wall,
                  "run_wall_s_aer": walls["aer"], "run_wall_s_other": walls["other"],
                  "executor": args.scheduler or "process"},
        "figure1": {"source": source, "wall_s": bench_wall},
        "machine": machine_info(),
        "files": {"csv": str(res.path), "runs": str(res.runs_path), "figures": [str(p) for p in written]},
        "wall_s_total": time.perf_counter() - t_start,  # sweep, table, figure 1 and the figures
    }
    _write_table(out, rt.table_markdown(table, s), table, meta)
    _print_summary(res, walls, meta, out=out, figs=figs, written=written)
    return 0


def _write_table(out: Path, md: str, table: dict, meta: dict) -> None:
    """``table.md`` and ``table.json`` (the table and ``meta``); the Markdown also to stdout."""
    from ..io import json_default, write_text

    write_text(out / "table.md", md)
    write_text(out / "table.json", json.dumps(
        {"table": {p: t.to_dict() for p, t in table.items()}, **meta}, indent=2, default=json_default))
    print(md)


def _print_summary(res, walls: dict, meta: dict, *, out: Path, figs: Path | None, written: list) -> None:
    """The sweep's counts and walls, and what was written."""
    sweep_wall, bench_wall = meta["sweep"]["wall_s"], meta["figure1"]["wall_s"]
    share = walls["aer"] / max(walls["aer"] + walls["other"], 1e-9)
    kept = f", {res.kept} other finished runs kept in sweep.csv" if res.kept else ""
    print(f"sweep: {res.done} runs now, {res.skipped} resumed{kept}, {sweep_wall:.1f} s wall; aer agent "
          f"{walls['aer']:.1f} s of {walls['aer'] + walls['other']:.1f} s run time ({100 * share:.0f}%); "
          f"figure 1 {bench_wall:.1f} s; {meta['wall_s_total']:.1f} s in all")
    if figs is None:
        print(f"wrote {out / 'table.md'}, {out / 'table.json'} and {res.path}; no figures (--no-figures)")
    else:
        print(f"wrote {out / 'table.md'}, {out / 'table.json'}, {res.path} and {len(written)} figures in {figs}")


def main(argv: list[str] | None = None) -> int:
    """``python scripts/reproduce_paper.py ...`` (the same as ``qbrl reproduce ...``)."""
    from ..cli import guarded

    p = argparse.ArgumentParser(prog="reproduce_paper.py", description=HELP)
    add_arguments(p)
    args = p.parse_args(argv)
    return guarded("reproduce_paper.py", lambda: run(args), on_interrupt=lambda: on_interrupt(args),
                   exiting=argv is None)
