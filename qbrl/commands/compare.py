"""``qbrl compare``: several agents side by side on common seeds under one of the paper's protocols.

Protocols: ``samples`` (l accepted samples per belief update; compare queries), ``budget`` (the
same queries per belief update, ``--budget`` or by default ceil(l / P̂(o)); compare rewards),
``emulated`` (the paper's own protocol: every quantum agent replaced by the classical agent given
round(l · c_l/q_l) samples, labelled "emulated"). Run r of every agent sees the same hidden state.
"""

from __future__ import annotations

import argparse

from .run import AGENT_KINDS, add_common_arguments, agent_options, check_out, on_interrupt, run_journaled

HELP = "compare agents (e.g. classical vs quantum) on common seeds under the samples/budget/emulated protocol"

__all__ = ["HELP", "add_arguments", "run", "on_interrupt", "PROTOCOLS"]

PROTOCOLS = ("samples", "budget", "emulated")  # as qbrl.experiments.PROTOCOLS (a test checks)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--agents", default="classical,quantum",
                   help=f"comma-separated agent kinds: {', '.join(AGENT_KINDS)} (default classical,quantum)")
    p.add_argument("--protocol", default="samples", choices=PROTOCOLS,
                   help="samples (fixed effective samples), budget (fixed query budget) or emulated (default samples)")
    add_common_arguments(p, runs=10)


def run(args: argparse.Namespace) -> int:
    from ..experiments import protocol_agents
    from ..problems import load

    check_out(args)
    kinds = [k.strip() for k in args.agents.split(",") if k.strip()]
    unknown = [k for k in kinds if k not in AGENT_KINDS]
    if unknown or not kinds:
        raise ValueError(f"--agents: unknown agent kind(s) {unknown or [args.agents]}; choose from {', '.join(AGENT_KINDS)}")
    ddn = load(args.problem)
    opts = agent_options(args, ddn)
    agents = protocol_agents(args.protocol, kinds, ddn, budget=args.budget, **opts)
    return run_journaled("compare", args, ddn, agents, protocol=args.protocol)
