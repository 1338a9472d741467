"""``qbrl run``: one agent planning with lookahead on a hidden-state simulation of a problem.

Prints a summary table (mean ± s.e.m. over runs) and optionally writes the tidy per-step CSV
(``--out``) or one JSON object (``--json``). A progress bar goes to stderr on long work.
"""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Mapping, Sequence

from ..experiments import (
    AGENT_KINDS,
    STEP_COLUMNS,
    Agent,
    Episode,
    make_agent,
    run_agents,
    step_rows,
    summarize,
)
from ..experiments.progress import Progress as _Progress
from ..model import DynamicDecisionNetwork
from ..problems import load

HELP = "run one lookahead agent (exact, classical, quantum, emulated) on a hidden-state simulation"

__all__ = ["HELP", "add_arguments", "run", "add_common_arguments", "agent_options", "Progress",
           "report"]


def _budget(text: str) -> int | str:
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"budget must be a positive int or 'auto', got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"budget must be a positive int or 'auto', got {text!r}")
    return value


def add_common_arguments(p: argparse.ArgumentParser, *, runs: int) -> None:
    """Flags shared by ``qbrl run`` and ``qbrl compare``."""
    p.add_argument("problem", help="bundled name (tiger, robot, gridworld), .pomdp path or random: spec")
    p.add_argument("--backend", default="aer",
                   help="quantum backend: aer (default), ideal (exact-distribution emulation of the circuits), statevector")
    p.add_argument("--noise", default=None, metavar="SPEC",
                   help="run the circuits on a noisy Aer simulator: e2=..,e1=..,ro=.. (gate and readout errors), "
                        "a two-qubit error (e1 = e2/10, readout 5*e2), or a fake IBM device name (ibm extra)")
    p.add_argument("--schedule", default="exponential", choices=["exponential", "warm", "optimal", "noise-aware"],
                   help="Grover-power schedule of the quantum sampler (default exponential)")
    p.add_argument("--threads", type=int, default=None,
                   help="cap on Aer's threads (default: 1 below 16 qubits, Aer's own choice above)")
    p.add_argument("--horizon", type=int, default=2, help="lookahead horizon H (default 2)")
    p.add_argument("--samples", type=int, default=5, help="l: accepted samples per belief update (default 5)")
    p.add_argument("--reward-samples", type=int, default=None,
                   help="n: direct samples per expected reward (default: --samples; 0 = exact)")
    p.add_argument("--observation-samples", type=int, default=None,
                   help="m: direct samples per observation distribution (default: --samples; 0 = exact)")
    p.add_argument("--budget", type=_budget, default=None,
                   help="queries per belief update (an int, or 'auto' = ceil(l / P̂(o)))")
    p.add_argument("--steps", type=int, default=50, help="steps per run (default 50)")
    p.add_argument("--runs", type=int, default=runs, help=f"independent runs (default {runs})")
    p.add_argument("--seed", type=int, default=0, help="seed: run r of every agent sees the same hidden-state stream")
    p.add_argument("--out", default=None, metavar="FILE.csv", help="write the tidy per-step records as CSV")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress bar on stderr (default: when stderr is a terminal)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agent", default="quantum", choices=AGENT_KINDS, help="agent kind (default quantum)")
    add_common_arguments(p, runs=1)


def agent_options(args: argparse.Namespace, ddn: DynamicDecisionNetwork | None = None) -> dict:
    """Keyword arguments of :func:`qbrl.experiments.make_agent` from the parsed flags (``ddn``
    calibrates the noise-aware schedule under ``--noise``)."""
    for flag in ("horizon", "samples", "steps", "runs"):
        if getattr(args, flag) < 1 and flag != "steps":
            raise ValueError(f"--{flag} must be >= 1, got {getattr(args, flag)}")
    if args.steps < 0:
        raise ValueError(f"--steps must be >= 0, got {args.steps}")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    backend, schedule = args.backend, args.schedule
    if getattr(args, "noise", None):
        from ..quantum.noise import noisy_options

        backend, schedule = noisy_options(args.noise, ddn, backend=backend, schedule=schedule)
    return {
        "horizon": args.horizon, "samples": args.samples, "backend": backend,
        "schedule": schedule, "reward_samples": args.reward_samples,
        "observation_samples": args.observation_samples, "threads": args.threads,
    }


def Progress(label: str, **options) -> _Progress:  # noqa: N802 - kept name
    """The progress bar over episodes (see :class:`qbrl.experiments.progress.Progress`)."""
    return _Progress(label, unit="episodes", interval=0.1, **options)


def write_csv(path: str, ddn: DynamicDecisionNetwork, results: Mapping[str, Sequence[Episode]]) -> int:
    """Write every step of every episode to ``path``; returns the number of rows."""
    n = 0
    with open(path, "w", newline="") as fh:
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
    summaries = summarize(results)
    if args.out:
        write_csv(args.out, ddn, results)
    if args.json:
        print(json.dumps({
            "command": command, "problem": ddn.name, "protocol": protocol, "seed": args.seed,
            "steps": args.steps, "runs": args.runs,
            "agents": [{"name": a.name, "kind": a.kind, "planner": a.planner.describe(),
                        "emulation": a.kind == "emulated"} for a in agents],
            "summary": [s.to_dict() for s in summaries],
            "episodes": [{"agent": e.agent, "run": e.run, "total_reward": e.total_reward,
                          "queries": e.queries, "belief_queries": e.belief_stats.queries,
                          "accepted": e.belief_stats.accepted} for eps in results.values() for e in eps],
            "csv": args.out,
        }, default=str))
        return 0
    head = f"{ddn.name}: {args.runs} run(s) x {args.steps} steps, H={args.horizon}, l={args.samples}"
    if protocol:
        head += f", protocol {protocol}"
    print(head + f", seed {args.seed}")
    cols = ("agent", "cum. reward", "belief queries", "all queries", "cost ratio", "c_l/q_l")
    rows = [(s.agent, s.reward.format(1), s.belief_queries.format(0), s.queries.format(0),
             s.cost_ratio.format(2), s.ideal_ratio.format(2)) for s in summaries]
    widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join(x.ljust(w) for x, w in zip(r, widths)))
    print("(mean ± s.e.m. over runs; cost ratio = classical queries per accepted belief sample / the agent's, "
          "paired by run; c_l/q_l from exact probabilities of the agent's trees)")
    if any(a.kind == "emulated" for a in agents):
        print("note: 'emulated' is the paper's emulation: the classical agent given round(l * c_l/q_l) samples; "
              "it runs no circuit")
    if args.out:
        print(f"wrote {args.out}")
    return 0


def run(args: argparse.Namespace) -> int:
    ddn = load(args.problem)
    agent = make_agent(args.agent, ddn, budget=args.budget, **agent_options(args, ddn))
    results = run_agents([agent], runs=args.runs, steps=args.steps, seed=args.seed,
                         progress=Progress("qbrl run", enabled=args.progress))
    return report("run", args, ddn, [agent], results)
