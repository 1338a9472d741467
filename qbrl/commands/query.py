"""``qbrl query``: P(X | e) on a Bayesian network by quantum rejection sampling, beside the exact answer.

The network is a bundled name (asia, sachs, child, insurance, alarm, ...) or a BIF / XMLBIF file;
the query runs on the one-slice DDN of :mod:`qbrl.bn.slicing` with the package's sampler.

Evidence is ``NAME=VALUE`` pairs separated by commas (``--evidence xray=yes,dysp=no``; the flag
may be repeated). A value is a label or its index (``xray=0``). A value is everything after the
first ``=``, and a comma continues the value where that spells the start of one of the variable's
labels, so labels holding ``=`` or ``,`` can be written as they are; any value can also be given
by its index.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Mapping, Sequence

from ..quantum.registry import backend_names, schedule_names

HELP = "P(X | e) on a Bayesian network (BIF/XMLBIF or bundled) by quantum rejection sampling, with the exact answer"

__all__ = ["HELP", "add_arguments", "run", "parse_evidence"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("network", help="bundled name (asia, cancer, earthquake, survey, sachs, child, insurance, "
                                   "alarm) or a .bif / XMLBIF file")
    p.add_argument("--target", required=True, help="variable to query; several as A,B (joint posterior)")
    p.add_argument("--evidence", action="append", default=[], metavar="A=x,B=y",
                   help="observed values as NAME=VALUE pairs (label or index); repeatable")
    p.add_argument("--backend", default="aer",
                   help=f"sampler backend: {', '.join(backend_names('cli'))} (default aer: real circuits on Qiskit Aer; "
                        "ideal: the circuits' exact law, no circuit)")
    p.add_argument("--schedule", default="exponential",
                   help=f"Grover-power schedule: {', '.join(schedule_names('cli'))} or an int k (default exponential)")
    p.add_argument("--samples", type=int, default=1000, help="accepted samples (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="seed of the schedule and the sampler (default 0)")
    p.add_argument("--max-queries", type=int, default=None, help="cap on queries (B or B† applications)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def parse_evidence(items: list[str], values: Mapping[str, Sequence[str]]) -> dict[str, str]:
    """``["A=x,B=y", ...]`` -> ``{"A": "x", "B": "y"}``; ``values`` are the network's labels by
    variable. A comma continues the previous value where that builds toward one of its labels."""
    out: dict[str, str] = {}
    for item in items:
        pairs: list[list[str]] = []
        for part in item.split(","):
            if pairs:
                grown = pairs[-1][1] + "," + part
                if any(str(v).startswith(grown) for v in values.get(pairs[-1][0], ())):
                    pairs[-1][1] = grown
                    continue
            name, eq, value = part.partition("=")
            if eq:
                pairs.append([name.strip(), value.strip()])
            elif part.strip():
                raise ValueError(f"--evidence: expected NAME=VALUE, got {part!r}")
        for name, value in pairs:
            if name in out:
                raise ValueError(f"--evidence names {name!r} twice")
            out[name] = value
    return out


def _schedule(text: str):
    return int(text) if text.isdigit() else text


def _table(answer) -> str:
    ev = ", ".join(f"{k}={v}" for k, v in answer.evidence.items())
    head = f"{answer.network}: P({','.join(answer.targets)}{' | ' + ev if ev else ''}) on {answer.backend}"
    width = max(len("value"), *(len(k) for k in answer.exact))
    lines = [head, f"  {'value':<{width}}  sampled    exact"]
    for key, p in answer.exact.items():
        lines.append(f"  {key:<{width}}  {answer.posterior[key]:.4f}   {p:.4f}")
    lines.append(f"  TVD {answer.tvd:.4f} | {answer.accepted} samples, {answer.queries} queries "
                 f"({answer.queries_per_sample:.2f} per sample), {answer.shots} shots, {answer.calls} sampler "
                 f"call(s) | {answer.qubits} qubits | P(e) {answer.p_evidence:.4g} | {answer.wall_s:.2f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..bn import query, read

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        net = read(args.network)
    for w in caught:
        print(f"qbrl query: note: {' '.join(str(w.message).split())}", file=sys.stderr)
    targets = [t.strip() for t in args.target.split(",")]
    evidence = parse_evidence(args.evidence, net.values)
    answer = query(net, targets, evidence, backend=args.backend, samples=args.samples, rng=args.seed,
                   schedule=_schedule(args.schedule), max_queries=args.max_queries)
    if args.json:
        out = {"target": ",".join(answer.targets), **answer.to_dict(), "seed": args.seed}
        print(json.dumps(out))
        return 0
    print(_table(answer))
    return 0
