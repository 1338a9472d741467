"""``qbrl compare``: several agents side by side on common seeds under one of the paper's protocols.

Protocols: ``samples`` (l accepted samples per belief update; compare queries), ``budget`` (the
same queries per belief update, ``--budget`` or by default ceil(l / P̂(o)); compare rewards),
``emulated`` (the paper's own protocol: every quantum agent replaced by the classical agent given
round(l · c_l/q_l) samples, labelled "emulated"). Run r of every agent sees the same hidden state.
"""

from __future__ import annotations

import argparse

from ..experiments import PROTOCOLS, protocol_agents, run_agents
from ..problems import load
from .run import Progress, add_common_arguments, agent_options, report

HELP = "compare agents (e.g. classical vs quantum) on common seeds under the samples/budget/emulated protocol"

__all__ = ["HELP", "add_arguments", "run"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agents", default="classical,quantum",
                   help="comma-separated agent kinds: exact, classical, quantum, emulated (default classical,quantum)")
    p.add_argument("--protocol", default="samples", choices=PROTOCOLS,
                   help="samples (fixed effective samples), budget (fixed query budget) or emulated (default samples)")
    add_common_arguments(p, runs=10)


def run(args: argparse.Namespace) -> int:
    ddn = load(args.problem)
    kinds = [k.strip() for k in args.agents.split(",") if k.strip()]
    agents = protocol_agents(args.protocol, kinds, ddn, budget=args.budget, **agent_options(args, ddn))
    results = run_agents(agents, runs=args.runs, steps=args.steps, seed=args.seed,
                         progress=Progress("qbrl compare", enabled=args.progress))
    return report("compare", args, ddn, agents, results, protocol=args.protocol)
