"""``qbrl run``: one agent planning with lookahead on a hidden-state simulation of a problem.

Prints a summary table (mean ± s.e.m. over runs) and optionally writes the tidy per-step CSV
(``--out``) or one JSON object (``--json``). A progress bar goes to stderr on long work.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from ..quantum import registry
from ..quantum.registry import backend_names, schedule_names
from .argtypes import at_least, budget, strategy_help

if TYPE_CHECKING:  # the heavy layers are imported in run(), so --help stays fast
    from ..experiments import Agent, Episode
    from ..experiments.progress import Progress as _ProgressType
    from ..model import DynamicDecisionNetwork

HELP = ("run one lookahead agent (exact, filter, classical, weighted, proposal, quantum, emulated) on a "
        "hidden-state simulation")

__all__ = ["HELP", "add_arguments", "run", "add_common_arguments", "agent_options", "Progress",
           "report", "write_csv", "check_out", "AGENT_KINDS", "BACKENDS", "SCHEDULES"]

# the choices of the flags (tests check them against qbrl.experiments and qbrl.quantum)
AGENT_KINDS = ("exact", "filter", "classical", "weighted", "proposal", "quantum", "emulated")
BACKENDS = backend_names("cli")
SCHEDULES = schedule_names("cli")
RESULTS_DOC = "docs/results.md"


def add_common_arguments(p: argparse.ArgumentParser, *, runs: int) -> None:
    """Flags shared by ``qbrl run`` and ``qbrl compare``."""
    p.add_argument("problem", help="bundled name (tiger, robot, gridworld, or a shipped file: see `qbrl problems`), "
                   ".pomdp/.pomdpx path, or a family spec such as random:states=6 or search:bits=4")
    p.add_argument("--backend", default="aer", choices=BACKENDS,
                   help=f"quantum backend. {strategy_help(registry.BACKENDS, BACKENDS)}")
    p.add_argument("--noise", default=None, metavar="SPEC",
                   help="run the circuits on a noisy Aer simulator: e2=..,e1=..,ro=.. (gate and readout errors), "
                        "a two-qubit error (e1 = e2/10, readout 5*e2), or a fake IBM device name (ibm extra)")
    p.add_argument("--schedule", default="exponential", choices=SCHEDULES,
                   help=f"Grover-power schedule of the quantum sampler. {strategy_help(registry.SCHEDULES, SCHEDULES)}")
    p.add_argument("--threads", type=int, default=None,
                   help="cap on Aer's threads (default: 1 below 16 qubits, Aer's own choice above)")
    p.add_argument("--horizon", type=int, default=2, help="lookahead horizon H (default 2)")
    p.add_argument("--samples", type=int, default=5, help="l: accepted samples per belief update (default 5)")
    p.add_argument("--reward-samples", type=int, default=None,
                   help="n: direct samples per expected reward (default: --samples; 0 = exact)")
    p.add_argument("--observation-samples", type=int, default=None,
                   help="m: direct samples per observation distribution (default: --samples; 0 = exact)")
    p.add_argument("--observation", default=None, choices=("direct", "exact", "shots"),
                   help="P(o | b, a) of the tree: direct (m samples, the default), exact, or shots (from the "
                        "belief updates' own shots, no samples of its own; classical and quantum agents)")
    p.add_argument("--budget", type=budget, default=None,
                   help="queries per belief update (an int, or 'auto' = ceil(l / P̂(o)))")
    p.add_argument("--steps", type=int, default=50, help="steps per run (default 50)")
    p.add_argument("--runs", type=int, default=runs, help=f"independent runs (default {runs})")
    p.add_argument("--seed", type=int, default=0, help="seed: run r of every agent sees the same hidden-state stream")
    p.add_argument("--out", default=None, metavar="FILE.csv",
                   help="write the tidy per-step records as CSV (checked before any work; written atomically). "
                        "Finished episodes are kept in FILE.csv.partial/ as they finish, so a killed run "
                        "loses none: continue it with --resume")
    p.add_argument("--force", action="store_true",
                   help="replace an existing --out file (and discard an interrupted run's FILE.csv.partial/)")
    p.add_argument("--resume", action="store_true",
                   help="continue the interrupted run of --out: keep its finished episodes, run the others "
                        "(the same flags are required; --runs may grow)")
    p.add_argument("--memory-limit", default=None, metavar="SIZE",
                   help="statevector memory a simulated circuit may take, e.g. 16GiB (default 4GiB)")
    p.add_argument("--max-tree-size", type=int, default=None, metavar="N",
                   help="largest lookahead tree (|A|·|Ω|)^H the planner accepts (default 1000000)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress on stderr (default on: a bar on a terminal, a line every few seconds when piped)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agent", default="quantum", choices=AGENT_KINDS, help="agent kind (default quantum)")
    add_common_arguments(p, runs=1)


# lower bounds of the numeric flags, checked in this order (None: a flag not given)
_AT_LEAST = (("horizon", 1), ("samples", 1), ("runs", 1), ("steps", 0), ("seed", 0), ("reward_samples", 0),
             ("observation_samples", 0), ("threads", 1))


def agent_options(args: argparse.Namespace, ddn: DynamicDecisionNetwork | None = None) -> dict:
    """Keyword arguments of :func:`qbrl.experiments.make_agent` from the parsed flags (``ddn``
    calibrates the noise-aware schedule under ``--noise``)."""
    for flag, low in _AT_LEAST:
        at_least(flag, getattr(args, flag, None), low)
    backend, schedule = args.backend, args.schedule
    if getattr(args, "noise", None):
        from .noise_args import noisy_options

        backend, schedule = noisy_options(args.noise, ddn, backend=backend, schedule=schedule)
    opts = {
        "horizon": args.horizon, "samples": args.samples, "backend": backend,
        "schedule": schedule, "reward_samples": args.reward_samples,
        "observation_samples": args.observation_samples, "threads": args.threads,
    }
    return {**opts, **_optional_options(args)}


def _optional_options(args: argparse.Namespace) -> dict:
    """The options of the flags given only sometimes (``--observation``, ``--memory-limit``,
    ``--max-tree-size``)."""
    opts: dict = {}
    if getattr(args, "observation", None) is not None:
        opts["observation"] = args.observation
    if getattr(args, "memory_limit", None) is not None:
        from ..guards import parse_bytes

        opts["memory_limit"] = parse_bytes(args.memory_limit)
    if getattr(args, "max_tree_size", None) is not None:
        at_least("max_tree_size", args.max_tree_size, 1)
        opts["max_tree_size"] = args.max_tree_size
    return opts


def check_out(args: argparse.Namespace) -> None:
    """Refuse a bad ``--out`` before any work (a folder, a missing folder, no permission, an
    existing file without ``--force``; ``--resume`` without ``--out``)."""
    if getattr(args, "resume", False) and not args.out:
        raise ValueError("--resume continues an interrupted --out run; give --out FILE.csv")
    if args.out:
        from ..io import check_output_file

        # with --resume the journal decides what an existing output means
        check_output_file(args.out, force=getattr(args, "force", False) or getattr(args, "resume", False))


def run_journaled(command: str, args: argparse.Namespace, ddn: DynamicDecisionNetwork, agents: Sequence[Agent], *,
                  protocol: str | None = None) -> int:
    """Run ``agents``, report, and with ``--out`` keep every finished episode in the journal
    (:mod:`qbrl.experiments.journal`) until the CSV is written; shared by ``run`` and ``compare``."""
    from ..experiments import run_agents
    from ..experiments.journal import EpisodeJournal, command_config

    progress = Progress(f"qbrl {command}", enabled=args.progress)
    if not args.out:
        results = run_agents(agents, runs=args.runs, steps=args.steps, seed=args.seed, progress=progress)
        return report(command, args, ddn, agents, results, protocol=protocol)
    config = command_config(command, ddn, agents, seed=args.seed, steps=args.steps, protocol=protocol)
    with EpisodeJournal(args.out, config, resume=args.resume, force=args.force) as journal:
        if journal.complete:
            print(f"qbrl {command}: {args.out} is already complete (no interrupted run to resume): nothing was "
                  "run; pass --force to run it again", file=sys.stderr)
            return 0
        results = run_agents(agents, runs=args.runs, steps=args.steps, seed=args.seed, progress=progress,
                             done=journal.finished, on_episode=journal.add)
        status = report(command, args, ddn, agents, results, protocol=protocol)
        journal.done()
    return status


def Progress(label: str, **options) -> _ProgressType:  # noqa: N802 - kept name
    """The progress bar over episodes (see :class:`qbrl.experiments.progress.Progress`)."""
    from ..experiments.progress import Progress as _Progress

    return _Progress(label, unit="episodes", interval=0.1, **options)


def write_csv(path: str, ddn: DynamicDecisionNetwork, results: Mapping[str, Sequence[Episode]]) -> int:
    """Write every step of every episode to ``path`` atomically; returns the number of rows."""
    import csv

    from ..experiments import STEP_COLUMNS, step_rows
    from ..io import atomic_write

    n = 0
    with atomic_write(path, newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(STEP_COLUMNS))
        w.writeheader()
        for eps in results.values():
            for ep in eps:
                for row in step_rows(ddn, ep):
                    w.writerow(row)
                    n += 1
    return n


def report(command: str, args: argparse.Namespace, ddn: DynamicDecisionNetwork, agents: Sequence[Agent],
           results: Mapping[str, Sequence[Episode]], *, protocol: str | None = None) -> int:
    """Summary table or JSON, plus the CSV; shared by ``run`` and ``compare``."""
    from ..experiments import summarize

    summaries = summarize(results)
    if args.out:
        write_csv(args.out, ddn, results)
    if args.json:
        print(json.dumps(_json_report(command, args, ddn, agents, results, summaries, protocol), default=str))
        return 0
    head = f"{ddn.name}: {args.runs} run(s) x {args.steps} steps, H={args.horizon}, l={args.samples}"
    if protocol:
        head += f", protocol {protocol}"
    print(head + f", seed {args.seed}")
    _print_table(summaries, with_ratio=_has_cost_ratio(results))
    import textwrap

    for line in explain(args, results):
        print(textwrap.fill(line, width=100, subsequent_indent="  "))
    if any(a.kind == "emulated" for a in agents):
        print("note: 'emulated' is the paper's emulation: the classical agent given round(l * c_l/q_l) samples; "
              "it runs no circuit")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def _json_report(command: str, args: argparse.Namespace, ddn: DynamicDecisionNetwork, agents: Sequence[Agent],
                 results: Mapping[str, Sequence[Episode]], summaries: Sequence, protocol: str | None) -> dict:
    """The ``--json`` object of :func:`report`."""
    return {
        "command": command, "problem": ddn.name, "protocol": protocol, "seed": args.seed,
        "steps": args.steps, "runs": args.runs,
        "agents": [{"name": a.name, "kind": a.kind, "planner": a.planner.describe(),
                    "emulation": a.kind == "emulated"} for a in agents],
        "summary": [s.to_dict() for s in summaries],
        "episodes": [{"agent": e.agent, "run": e.run, "total_reward": e.total_reward,
                      "queries": e.queries, "belief_queries": e.belief_stats.queries,
                      "accepted": e.belief_stats.accepted} for eps in results.values() for e in eps],
        "csv": args.out,
    }


def _has_cost_ratio(results: Mapping[str, Sequence[Episode]]) -> bool:
    """Whether the table has a cost-ratio column: several agents, the classical one among them."""
    return len(results) > 1 and "classical" in results


def _print_table(summaries: Sequence, *, with_ratio: bool) -> None:
    """The summary table, one agent a row (no cost ratio for one agent, or with no reference)."""
    cols = ("agent", "cum. reward", "belief queries", "all queries", "cost ratio", "c_l/q_l")
    rows = [(s.agent, s.reward.format(1), s.belief_queries.format(0), s.queries.format(0),
             s.cost_ratio.format(2), s.ideal_ratio.format(2)) for s in summaries]
    if not with_ratio:
        cols, rows = cols[:4] + cols[5:], [r[:4] + r[5:] for r in rows]
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join(x.ljust(w) for x, w in zip(r, widths)))


def paired_difference(results: Mapping[str, Sequence[Episode]], agent: str, reference: str) -> tuple[float, float, int]:
    """Mean and s.e.m. of the per-run total-reward difference ``agent − reference`` (paired by run)."""
    ref = {e.run: e.total_reward for e in results[reference]}
    d = [e.total_reward - ref[e.run] for e in results[agent] if e.run in ref]
    if not d:
        return math.nan, math.nan, 0
    mean = sum(d) / len(d)
    if len(d) < 2:
        return mean, math.nan, len(d)
    var = sum((x - mean) ** 2 for x in d) / (len(d) - 1)
    return mean, math.sqrt(var / len(d)), len(d)


_PROTOCOL_LINES = {
    "samples": "protocol samples = every agent accepts the same l samples per belief update, so compare "
               "their queries (the cost of the same quality)",
    "budget": "protocol budget = every agent gets the same queries per belief update (--budget, by default "
              "ceil(l / P̂(o)) for P̂(o) the estimated probability of the observation), so compare their "
              "rewards",
    "emulated": "protocol emulated = the paper's own protocol: every quantum agent is replaced by the "
                "classical agent given round(l · c_l/q_l) samples, no circuit",
}


def explain(args: argparse.Namespace, results: Mapping[str, Sequence[Episode]]) -> list[str]:
    """The lines under the table that make it readable for someone who read only the README."""
    has_ratio = _has_cost_ratio(results)  # as in report: the cost-ratio column
    runs = max((len(eps) for eps in results.values()), default=0)
    table = ("Table: one run: no error bar (the numbers are that run's; --runs 5 or more gives mean ± s.e.m.)."
             if runs <= 1 else f"Table: mean ± s.e.m. over {runs} runs.")
    lines = [
        f"H = {args.horizon}: lookahead depth of the planner; l = {args.samples}: accepted samples per belief update.",
        f"{table} A query is one use of the state preparation B: a classical sample costs 1, a quantum shot "
        "with k Grover iterations 2k + 1. belief queries = those spent sampling beliefs (the planner's lookahead "
        "trees and the real update after each step); all queries = belief queries plus those of the expected "
        "rewards and observation probabilities (--reward-samples, --observation-samples).",
    ]
    if getattr(args, "protocol", None) in _PROTOCOL_LINES:
        lines.append(_PROTOCOL_LINES[args.protocol] + ".")
    ratio = ("cost ratio = the classical agent's belief-update queries per accepted sample divided by this "
             "agent's, paired by run (run r of every agent sees the same hidden state): the honest, measured ratio "
             "(every Grover iteration paid; above 1 the quantum agent paid less, below 1 it paid more). "
             if has_ratio else "")
    lines.append(f"{ratio}c_l/q_l = the paper's ideal ratio from exact probabilities of the agent's trees "
                 "(no circuit overhead).")
    lines += _kind_lines({e.kind for eps in results.values() for e in eps[:1]}, has_ratio=has_ratio)
    lines += _difference_lines(results)
    lines.append(f"Full results, on the paper's settings and real circuits: {RESULTS_DOC}.")
    return lines


def _kind_lines(kinds: set[str], *, has_ratio: bool) -> list[str]:
    """What the table's numbers mean for the weighted, proposal and filter agents."""
    lines = []
    if kinds & {"weighted", "proposal"}:
        lines.append("weighted (likelihood weighting) and proposal (the evidence-aware particle update): l is an "
                     "effective sample size (Σw)²/Σw²" + (", and their cost ratio uses queries per effective sample."
                                                          if has_ratio else "."))
    if "filter" in kinds:
        lines.append("filter: exact belief updates (no queries; their cost is counted in evaluations, "
                     "docs/nomenclature.md).")
    return lines


def _difference_lines(results: Mapping[str, Sequence[Episode]]) -> list[str]:
    """Per agent, its paired cumulative-reward difference to the classical agent and a verdict."""
    ref = "classical" if "classical" in results else None
    if ref is None:
        return []
    lines = []
    for name in results:
        if name == ref or not results[name]:
            continue
        mean, sem, n = paired_difference(results, name, ref)
        if n == 0:
            continue
        err = "" if not math.isfinite(sem) else f" ± {sem:.1f}"
        lines.append(f"cum. reward {name} − {ref}: {mean:+.1f}{err} over {n} paired run(s); "
                     f"{_verdict(name, mean, sem, n)}.")
    return lines


def _verdict(name: str, mean: float, sem: float, n: int) -> str:
    """Whether a paired difference of ``n`` runs is outside its error (2 s.e.m.)."""
    if n < 2 or not math.isfinite(sem):
        return "one run: no error bar, so no verdict (use --runs 5 or more)"
    if abs(mean) <= 2 * sem:
        return "inside its error (|difference| <= 2 s.e.m.): no clear difference"
    return f"outside its error (> 2 s.e.m.): {name} {'better' if mean > 0 else 'worse'}"


def on_interrupt(args: argparse.Namespace) -> str:
    """The line printed on Ctrl-C: finished episodes are in the journal, the old --out is intact."""
    if getattr(args, "out", None):
        from ..experiments.journal import journal_path

        part = journal_path(args.out)
        n = sum(1 for _ in part.glob("*.episode")) if part.is_dir() else 0
        if not n:
            return f"no episode had finished ({args.out} is unchanged); rerun the command to start again"
        return (f"{args.out} is unchanged; {n} finished episode(s) kept in {part}: rerun the same command "
                "with --resume to continue")
    return "nothing was written; rerun the command to start again"


def run(args: argparse.Namespace) -> int:
    from ..experiments import make_agent
    from ..problems import load

    check_out(args)
    ddn = load(args.problem)
    opts = agent_options(args, ddn)
    agent = make_agent(args.agent, ddn, budget=args.budget, **opts)
    return run_journaled("run", args, ddn, [agent])
