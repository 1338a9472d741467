#!/usr/bin/env python
"""Benchmark lookahead decisions: H = 2, 5 samples, from the initial belief.

Agents timed (median seconds per decision over repetitions, each with its own seed):

- ``exact``: every estimator exact (tiger only, for the top-level ``median_s``);
- ``classical``: n = m = l = 5 (direct sampling for E[r | b, a] and P(o | b, a), classical
  rejection sampling for belief updates);
- ``quantum_ideal`` / ``quantum_aer``: as classical with quantum rejection sampling on the
  ``ideal`` backend (exact law, no circuits; gates counted from the compiled templates) / on
  Qiskit Aer (real circuits, one simulator call per round).

Per problem (``--problems``, default tiger, robot, the shipped ``4x3.95`` and an
observation-rich random network), every agent gets a freshly loaded network, so
``first_decision_s`` includes compiling every template the decision uses; then ``--warm``
decisions (other seeds) compile what later decisions touch, and the median of the timed
repetitions is the warm decision. ``belief_queries`` is the mean belief-update queries per
decision, ``aer_simulation_share`` the fraction of the Aer decisions' wall time that Aer itself
reports simulating (result metadata ``time_taken_execute``); the rest is Python: compiling,
binding, decoding, the planner. Where one Aer decision takes over ``--aer-single-s`` seconds
(default 60) only one is timed and ``aer_single`` says so.

``--json`` prints one object: ``median_s`` (tiger, keyed exact / classical / quantum_ideal /
quantum_aer), ``ratios``, ``problems`` ({name: {"median_s", "first_decision_s", "belief_queries",
"aer_simulation_share", "ratios", ...}}), the settings and platform. Ratios are measured in the
same run (compare ratios, not absolute times, across machines).
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import qbrl
from qbrl.planning import LookaheadPlanner

PAPER_TIGER_S = 0.25
ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PROBLEMS = ("tiger", "robot", "4x3.95",
                    "random:states=6,obs=6,max_parents=2,concentration=0.1")
AGENTS = ("classical", "quantum_ideal", "quantum_aer")


def make_planner(agent: str, ddn, horizon: int, samples: int, threads: int | None) -> LookaheadPlanner:
    sampled = dict(reward="direct", observation="direct", samples=samples)
    if agent == "exact":
        return LookaheadPlanner(ddn, horizon)
    if agent == "classical":
        return LookaheadPlanner(ddn, horizon, belief="classical", **sampled)
    if agent == "quantum_ideal":
        return LookaheadPlanner(ddn, horizon, belief="quantum", backend="ideal", **sampled)
    if agent == "quantum_aer":
        return LookaheadPlanner(ddn, horizon, belief="quantum", backend="aer", threads=threads, **sampled)
    raise ValueError(agent)


def time_agent(problem: str, agent: str, args) -> dict:
    ddn = qbrl.load(problem)  # a fresh network: its compile caches start empty
    planner = make_planner(agent, ddn, args.horizon, args.samples, args.aer_threads or None)
    b = ddn.initial_belief()
    t0 = time.perf_counter()
    first = planner.plan(b, rng=10**6)
    first_s = time.perf_counter() - t0
    aer = agent == "quantum_aer"
    single = aer and first_s > args.aer_single_s
    if single:
        return {"median_s": first_s, "first_decision_s": first_s, "belief_queries": first.stats["belief"].queries,
                "simulation_s": first.stats["belief"].simulation_s, "wall_s": first_s, "reps": 1, "single": True}
    for w in range(args.warm if not aer else min(args.warm, 3)):
        planner.plan(b, rng=10**6 + 1 + w)
    times, queries, sim = [], [], 0.0
    reps = args.aer_reps if aer else args.reps
    for seed in range(reps):
        t0 = time.perf_counter()
        rec = planner.plan(b, rng=seed)
        times.append(time.perf_counter() - t0)
        queries.append(rec.stats["belief"].queries)
        sim += rec.stats["belief"].simulation_s
    return {"median_s": statistics.median(times), "first_decision_s": first_s,
            "belief_queries": statistics.fmean(queries), "simulation_s": sim, "wall_s": sum(times),
            "reps": reps, "single": False}


def _ratio(a, b):
    return a / b if a and b else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="tiger", help="problem of the top-level median_s (default tiger)")
    ap.add_argument("--problems", default=";".join(DEFAULT_PROBLEMS),
                    help="';'-separated problems for the per-problem table ('' for none)")
    ap.add_argument("--horizon", type=int, default=2)
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--reps", type=int, default=50, help="timed decisions per agent (default 50)")
    ap.add_argument("--aer-reps", type=int, default=10, help="timed decisions for quantum_aer (default 10)")
    ap.add_argument("--warm", type=int, default=10, help="untimed decisions after the first (default 10)")
    ap.add_argument("--aer-single-s", type=float, default=60.0,
                    help="time only one Aer decision where the first takes longer (default 60 s)")
    ap.add_argument("--aer-threads", type=int, default=1,
                    help="Aer thread cap for quantum_aer (default 1; 0 = Aer's own default)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)

    top = {agent: time_agent(args.problem, agent, args)["median_s"] for agent in ("exact",) + AGENTS}
    ratios = {
        "classical_over_exact": _ratio(top["classical"], top["exact"]),
        "quantum_ideal_over_classical": _ratio(top["quantum_ideal"], top["classical"]),
        "quantum_aer_over_quantum_ideal": _ratio(top["quantum_aer"], top["quantum_ideal"]),
        "paper_code_over_classical": PAPER_TIGER_S / top["classical"] if args.problem == "tiger" else None,
    }
    problems = {}
    for spec in [p for p in args.problems.split(";") if p]:
        print(f"bench_planner: {spec} ...", file=sys.stderr, flush=True)
        name = Path(spec).name if spec.lower().endswith(".pomdp") else spec
        t0 = time.perf_counter()
        res = {agent: time_agent(spec, agent, args) for agent in AGENTS}
        ddn = qbrl.load(spec)
        aer = res["quantum_aer"]
        from qbrl.compile import belief_update_template

        problems[name] = {
            "states": ddn.n_states, "actions": ddn.n_actions, "observations": ddn.n_observations,
            "qubits": belief_update_template(ddn, 0, 0).layout.num_qubits,
            "median_s": {a: r["median_s"] for a, r in res.items()},
            "first_decision_s": {a: r["first_decision_s"] for a, r in res.items()},
            "belief_queries": {a: r["belief_queries"] for a, r in res.items()},
            "aer_simulation_share": aer["simulation_s"] / aer["wall_s"] if aer["wall_s"] else None,
            "aer_single": aer["single"], "aer_reps": aer["reps"],
            "ratios": {
                "quantum_ideal_over_classical": _ratio(res["quantum_ideal"]["median_s"], res["classical"]["median_s"]),
                "quantum_aer_over_quantum_ideal": _ratio(aer["median_s"], res["quantum_ideal"]["median_s"]),
                "first_over_warm": {a: _ratio(r["first_decision_s"], r["median_s"]) for a, r in res.items()},
            },
            "bench_wall_s": time.perf_counter() - t0,
        }
    result = {
        "problem": args.problem, "horizon": args.horizon, "samples": args.samples, "reps": args.reps,
        "aer_reps": args.aer_reps, "warm": args.warm, "aer_threads": args.aer_threads or None,
        "median_s": top, "ratios": ratios, "problems": problems,
        "paper_code_s": PAPER_TIGER_S if args.problem == "tiger" else None,
        "python": platform.python_version(), "machine": platform.machine(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{args.problem}, H={args.horizon}, {args.samples} samples: median seconds per decision")
    for name, t in top.items():
        print(f"  {name:<14} {t * 1e3:10.3f} ms")
    for name, r in ratios.items():
        if r is not None:
            print(f"  {name:<32} {r:8.2f}")
    for name, p in problems.items():
        print(f"{name}: {p['states']} states, {p['observations']} observations, {p['qubits']} qubits")
        for a in AGENTS:
            print(f"  {a:<14} warm {p['median_s'][a] * 1e3:9.2f} ms  first {p['first_decision_s'][a]:8.3f} s  "
                  f"belief queries {p['belief_queries'][a]:8.1f}")
        share = p["aer_simulation_share"]
        print(f"  ideal/classical {p['ratios']['quantum_ideal_over_classical']:.2f}  "
              f"aer/ideal {p['ratios']['quantum_aer_over_quantum_ideal']:.2f}  "
              f"Aer simulation share {share:.2f}" + ("  (one Aer decision timed)" if p["aer_single"] else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
