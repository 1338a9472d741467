"""``qbrl advantage`` (also ``scripts/advantage_map.py``): where quantum rejection sampling pays.

For each problem of the suites (``--suite``: ``bundled``, ``size``, ``size-noisy``, ``mixing``,
``noise``, ``ring``, ``random``, ``hard``, ``sparse``, ``all``, ``quick``, or problems themselves:
bundled names, ``.pomdp`` paths, family specs), one sweep on common seeds measures every
estimator's cost (rejection, likelihood weighting, the evidence-aware proposal, the exact filter,
the quantum sampler) in queries, evaluations and CX, the verdict against the best classical
estimator, the real cost ratio of the quantum agent per schedule against classical rejection,
c_l/q_l and the final reward at equal query budget (:mod:`qbrl.experiments.advantage` and
:mod:`qbrl.experiments.verdict` say exactly what). ``--aer-problems`` re-runs the quantum
agents of some problems on Aer (real circuits) for fewer runs and steps; ``--backend aer`` puts
every quantum agent on Aer.

Outputs under ``--out``: ``advantage.csv`` (the sweep, resumable), ``advantage.json`` (``rows``
and the fitted ``law``), ``advantage.md`` and the figures ``advantage_ratio_vs_omega.png``,
``advantage_ratio_vs_mixing.png``, ``advantage_reward.png``, ``advantage_verdict.png`` (``--no-figures``:
none, and no matplotlib needed; without it matplotlib is checked before the first run). ``--json``
prints the JSON. Progress goes to stderr (``--no-progress`` silences it).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from ..quantum.registry import backend_names
from .argtypes import at_least, positive_int

HELP = ("map where the quantum belief update pays: every estimator's cost and the verdict against the best "
        "classical one, per problem")

__all__ = ["HELP", "add_arguments", "run", "main", "settings", "on_interrupt"]

_AER_METHODS = backend_names("aer")  # the backends on Qiskit Aer (qbrl.experiments.advantage accepts)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quick", action="store_true", help="the small CI version (5 problems, 2 runs x 3 steps, "
                   "one Aer row); well under 2 minutes")
    p.add_argument("--suite", default=None,
                   help="comma-separated suites (bundled, size, size-noisy, mixing, noise, ring, random, hard, sparse, "
                        "all, quick) and/or "
                        "problems (names, .pomdp paths, search:/random: specs); default all (quick: quick). "
                        "Separate with ';' when a spec contains commas")
    p.add_argument("--backend", default="ideal", choices=("ideal", *_AER_METHODS),
                   help="backend of the quantum agents of the main rows (default ideal: exact sampling of the "
                        "same acceptance law, no circuit simulated)")
    p.add_argument("--aer-problems", default=None,
                   help="problems (';'-separated) whose quantum agents are re-run on Aer; default: the full map's "
                        "two 18-qubit search problems (quick: one small one); 'none' for no Aer rows")
    p.add_argument("--aer-backend", default=None, choices=_AER_METHODS,
                   help="Aer method of the Aer rows: aer (statevector) or aer-mps (matrix product state, exact; "
                        "default in the full map, faster on these factored circuits)")
    p.add_argument("--runs", type=positive_int, default=None, help="runs per configuration (default 8; quick 2)")
    p.add_argument("--steps", type=positive_int, default=None, help="steps per run (default 10; quick 3)")
    p.add_argument("--aer-runs", type=positive_int, default=None, help="runs of the Aer rows (default 2; quick 1)")
    p.add_argument("--aer-steps", type=positive_int, default=None, help="steps of the Aer rows (default 3; quick 2)")
    p.add_argument("--samples", type=positive_int, default=None, help="l: effective samples per belief update, also n = m "
                   "(default 10; quick 5)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole map (default 0)")
    p.add_argument("--out", default="advantage", help="output folder (default ./advantage)")
    p.add_argument("--json", action="store_true", help="print advantage.json to stdout")
    p.add_argument("--no-figures", action="store_true",
                   help="write the CSV, JSON and Markdown but no figures (no matplotlib needed)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None, help="'serial', 'process' (default) or a Dask tcp://HOST:PORT")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress over runs on stderr (default on: a bar on a terminal, a line every few "
                   "seconds when piped)")
    p.add_argument("--no-resume", dest="resume", action="store_false", help="start advantage.csv afresh")
    p.add_argument("--force", action="store_true", help="with --no-resume: discard finished runs")


def _split(text: str) -> list[str]:
    sep = ";" if ";" in text else ","
    if sep == "," and (":" in text and "=" in text):  # one spec with commas, no ';' given
        return [text]
    return [t.strip() for t in text.split(sep) if t.strip()]


def settings(args: argparse.Namespace):
    """The :class:`~qbrl.experiments.advantage.AdvantageSettings` of the command line."""
    from ..experiments import advantage as adv

    base = adv.QUICK if args.quick else adv.FULL
    s = base.with_(**_overrides(args, adv))
    if s.aer_problems:
        s = s.with_(aer_runs=min(s.aer_runs, s.runs), aer_steps=min(s.aer_steps, s.steps))
        missing = [p for p in s.aer_problems if p not in s.problems]
        if missing:
            s = s.with_(problems=s.problems + tuple(missing))
    return s


def _overrides(args: argparse.Namespace, adv) -> dict[str, Any]:
    """The settings the flags replace in the preset."""
    kw: dict[str, Any] = {"seed": args.seed, "backend": args.backend}
    if args.suite is not None:
        kw["problems"] = adv.suite_problems(_split(args.suite), quick=args.quick)
    kw.update({name: getattr(args, name) for name in ("runs", "steps", "aer_runs", "aer_steps", "samples")
               if getattr(args, name) is not None})
    if args.aer_problems is not None:
        kw["aer_problems"] = () if args.aer_problems.strip().lower() == "none" else tuple(_split(args.aer_problems))
    if args.aer_backend is not None:
        kw["aer_backend"] = args.aer_backend
    if args.backend != "ideal":  # every quantum agent already on Aer: no separate Aer rows
        kw["aer_problems"] = ()
    return kw


def on_interrupt(args: argparse.Namespace) -> str:
    path = Path(args.out) / "advantage.csv"
    if not path.exists():
        return "nothing was kept; rerun the same command to start again"
    from ..experiments.sweeps import count_finished_runs

    return f"{count_finished_runs(path)} finished run(s) kept in {path}; rerun the same command to resume"


def _qubits(ddn) -> int | None:
    from ..compile import belief_update_template

    try:
        return int(belief_update_template(ddn, 0, 0).layout.num_qubits)
    except Exception:  # noqa: BLE001 - a network the compiler refuses still gets a row
        return None


def run(args: argparse.Namespace) -> int:
    from ..experiments import advantage as adv
    from ..experiments.sweeps import read_rows, sweep_rows
    from ..io import json_default, write_text
    from .sweeping import execute_sweep

    s = settings(args)
    out, csv_path = _check_before_work(args)
    infos = {p: adv.problem_info(p, qubits=_qubits) for p in s.problems}  # loads every problem first
    t0 = time.perf_counter()
    sweep = adv.advantage_sweep(s, {p: i["states"] for p, i in infos.items()})
    res = execute_sweep(sweep, csv_path, name="qbrl advantage", scheduler=args.scheduler, workers=args.workers,
                        resume=args.resume, progress=args.progress)
    wall = time.perf_counter() - t0
    invocations = _log_invocation(out / "sweep_log.jsonl", wall=wall, done=res.done, skipped=res.skipped)
    data = adv.series(sweep_rows(read_rows(res.path), sweep))
    rows = [adv.row_of(s, p, data, info=infos[p]) for p in s.problems]
    rows += [adv.row_of(s, p, data, info=infos[p], aer=True) for p in s.aer_problems]
    law = adv.fit_law([r for r in rows if not adv.held_out(r["problem"])])  # the held-out rows are predicted
    for r in rows:
        r["predicted_ratio"] = adv.predicted_ratio(law, r["c_l_over_q_l"])
    doc = _document(s, rows, law, sweep, res, wall=wall, invocations=invocations)
    text = json.dumps(doc, indent=2, default=json_default)
    write_text(out / "advantage.json", text)
    md = markdown(rows, law)
    write_text(out / "advantage.md", md)
    written = [] if args.no_figures else draw(out, rows, law)
    if args.json:
        print(text)
    else:
        print(md)
        print(f"sweep: {res.done} runs now, {res.skipped} resumed, {wall:.1f} s wall")
        figures = "; no figures (--no-figures)" if args.no_figures else f" and {len(written)} figures"
        print(f"wrote {out / 'advantage.json'}, {out / 'advantage.md'}, {res.path}{figures}")
    return 0


def _check_before_work(args: argparse.Namespace) -> tuple[Path, Path]:
    """Refuse what would fail at the end before any run: bad --workers, no matplotlib, the output
    folder, a --no-resume that would discard finished runs. Returns the folder and the CSV."""
    from ..io import check_output_dir
    from .sweeping import check_resume

    at_least("workers", args.workers, 1)
    if not args.no_figures:  # before any work, not after the whole map
        from .reproduce_figures import require_plotting

        require_plotting()
    out = check_output_dir(args.out, flag="--out")
    csv_path = out / "advantage.csv"
    check_resume(csv_path, resume=args.resume, force=args.force)
    return out, csv_path


def _document(s, rows: list[dict], law: dict, sweep, res, *, wall: float, invocations: list[dict]) -> dict:
    """``advantage.json``: the rows, the law, the verdict and statistics, the settings and the sweep."""
    from ..experiments import advantage as adv
    from .sweeping import machine_info

    reward_tests = adv.correct_rewards(rows)
    stats = adv.statistics(rows, seed=s.seed)
    verdict = adv.verdict_summary(rows)
    walls = _walls(res.runs_path, sweep)
    return {
        "rows": rows, "law": law, "verdict": verdict, "statistics": stats, "reward_tests": reward_tests,
        "settings": {"problems": list(s.problems), "runs": s.runs, "steps": s.steps, "samples": s.samples,
                     "horizon": s.horizon, "seed": s.seed, "backend": s.backend,
                     "aer_problems": list(s.aer_problems), "aer_runs": s.aer_runs, "aer_steps": s.aer_steps,
                     "aer_backend": s.aer_backend},
        "sweep": {"configurations": len(sweep.configs), "runs_total": res.total, "runs_done_now": res.done,
                  "runs_skipped": res.skipped, "wall_s": wall, "run_wall_s": walls,
                  "invocations": invocations, "wall_s_all": sum(i["wall_s"] for i in invocations)},
        "machine": machine_info(),
    }


def _log_invocation(path: Path, *, wall: float, done: int, skipped: int) -> list[dict]:
    """Append this invocation's sweep wall to ``sweep_log.jsonl`` beside the CSV (a resumed map
    keeps the walls of the runs that did the work) and return every invocation logged."""
    entry = {"finished": time.strftime("%Y-%m-%dT%H:%M:%S"), "wall_s": wall, "runs_done": done, "runs_resumed": skipped}
    with open(path, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def _walls(runs_path: Path, sweep) -> dict[str, float]:
    from ..experiments.sweeps import read_rows

    backend = {c.hash(): c.backend if c.agent == "quantum" else "classical" for c in sweep.configs}
    tot: dict[str, float] = {}
    for r in read_rows(runs_path):
        b = backend.get(r["config_hash"])
        if b is not None:
            tot[b] = tot.get(b, 0.0) + float(r["wall_s"])
    return tot


def _f(v, sem=None, digits=2) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}f}" + (f" ± {sem:.{digits}f}" if sem is not None else "")


def markdown(rows: list[dict], law: dict) -> str:
    """The map as a Markdown table, the law under it."""
    lines = ["| problem | \\|S\\| | \\|Ω\\| | qubits | backend | runs x steps | c_l/q_l | exponential | warm | "
             "optimal (P̂) | ceiling (exact P) | vs weighting | reward classical | weighted | quantum |",
             "|" + "---|" * 15]
    for r in rows:
        cr, cs = r["cost_ratio"], r["cost_ratio_sem"]
        rw = r["reward"]
        lines.append(
            f"| {r['problem']} | {r['states']} | {r['observations']} | {r['qubits'] if r['qubits'] else '-'} | "
            f"{r['simulator']} | {r['runs']} x {r['steps']} | {_f(r['c_l_over_q_l'])} | "
            + " | ".join(_f(cr[k], cs[k]) for k in ("exponential", "warm", "optimal", "ceiling"))
            + f" | {_f(r['weighted_ratio'], r['weighted_ratio_sem'])} | "
            + " | ".join(_f(rw[a]["mean"], rw[a]["sem"], 1) for a in ("classical", "weighted", "quantum")) + " |")
    lines += ["", "Verdict against the best classical estimator (per accepted or effective sample):", "",
              "| problem | backend | rejection q | weighting q | proposal q | quantum q | best (queries) | verdict "
              "queries | best (operations) | its evaluations | quantum CX | verdict operations |",
              "|" + "---|" * 12]
    for r in rows:
        c, v = r["cost"], r["verdict"]
        lines.append(
            f"| {r['problem']} | {r['simulator']} | " + " | ".join(_f(c[e]["queries"], None, 1) for e in
                                                              ("rejection", "weighting", "proposal", "quantum"))
            + f" | {r['best_classical']['estimator']} | {v['queries']} ({_f(v['queries_ratio'].get('mean'))}) | "
            f"{r['best_classical']['by_operations']['estimator']} | "
            f"{_f(r['best_classical']['by_operations']['evaluations'], None, 0)} | {_f(c['quantum']['cx'], None, 0)} | "
            f"{v['operations']} ({_f(v['operations_ratio'].get('mean'), None, 3)}) |")
    lines.append("")
    if law.get("slope") is not None:
        lines.append(f"Law (ideal rows, exponential search): log ratio = {law['intercept']:.2f} ± {law['intercept_sem']:.2f} "
                     f"+ ({law['slope']:.3f} ± {law['slope_sem']:.3f}) · log Ω_eff over {law['points']} rows "
                     f"(χ²/dof {law['chi2_dof']:.2f}: one power law is rejected, see statistics in the JSON); with "
                     f"the slope fixed at 1/2: ratio = √Ω_eff / {law['overhead']:.2f} ± {law['overhead_sem']:.2f} "
                     f"(its own χ²/dof {law['half_chi2_dof']:.1f}).")
    lines.append("")
    lines.append("Cost ratios: the classical rejection agent's belief-update queries per accepted sample over the "
                 "quantum agent's (every Grover iteration paid), mean ± s.e.m. over runs, paired by run; vs "
                 "weighting: the likelihood-weighting agent's queries per effective sample over the quantum "
                 "(exponential) agent's. Rewards: final cumulative reward at equal query budget ceil(l / P̂). "
                 "Ω_eff = (c_l/q_l)².")
    return "\n".join(lines) + "\n"


def draw(out: Path, rows: list[dict], law: dict) -> list[Path]:
    """The figures: ratio vs Ω_eff (with the ratio against weighting), ratio vs mixing, reward."""
    from .. import plots
    from ..io import save_figure
    from .reproduce_figures import _pyplot

    plt = _pyplot()
    written = []

    def save(fig, name):
        fig.tight_layout()
        save_figure(fig, out / name, dpi=110)
        plt.close(fig)
        written.append(out / name)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    plots.plot_advantage_ratio(a1, rows, law)
    plots.plot_weighted_ratio(a2, rows)
    save(fig, "advantage_ratio_vs_omega.png")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 5))
    plots.plot_verdict(a1, rows, "queries")
    plots.plot_verdict(a2, rows, "operations")
    save(fig, "advantage_verdict.png")
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    if plots.plot_ratio_vs_mixing(ax, rows):
        save(fig, "advantage_ratio_vs_mixing.png")
    else:
        plt.close(fig)
    fig, ax = plt.subplots(figsize=(9, 0.3 * len(rows) + 2))
    plots.plot_reward_differences(ax, rows)
    save(fig, "advantage_reward.png")
    return written


def main(argv: list[str] | None = None) -> int:
    """``python scripts/advantage_map.py ...`` (the same as ``qbrl advantage ...``)."""
    from ..cli import guarded

    p = argparse.ArgumentParser(prog="advantage_map.py", description=HELP)
    add_arguments(p)
    args = p.parse_args(argv)
    return guarded("advantage_map.py", lambda: run(args), on_interrupt=lambda: on_interrupt(args),
                   exiting=argv is None)
