#!/usr/bin/env python
"""Benchmark lookahead decisions: H = 2, 5 samples, from the initial belief.

Agents timed (median seconds per decision over repetitions, each with its own seed):

- ``exact``: every estimator exact (tiger only, for the top-level ``median_s``);
- ``classical``: n = m = l = 5 (direct sampling for E[r | b, a] and P(o | b, a), classical
  rejection sampling for belief updates);
- ``quantum_ideal`` / ``quantum_aer``: as classical with quantum rejection sampling on the
  ``ideal`` backend (exact law, no circuits; gates counted from the compiled templates) / on
  Qiskit Aer (real circuits, one simulator call per round).

Per problem (``--problems``, default tiger, robot, the shipped Cassandra files of up to 60 states
— tiger.95, 1d, network, shuttle.95, 4x3.95, hallway — and an observation-rich random network),
every agent gets a freshly loaded network, so
``first_decision_s`` includes compiling every template the decision uses; then ``--warm``
decisions (other seeds) compile what later decisions touch, and the median of the timed
repetitions is the warm decision (Qiskit's plugins are loaded by one tiny transpile before any
timing). ``belief_queries`` is the mean belief-update queries per
decision, ``aer_simulation_share`` the fraction of the Aer decisions' wall time that Aer itself
reports simulating (result metadata ``time_taken_execute``); the rest is Python: compiling,
binding, decoding, the planner. Where one Aer decision takes over ``--aer-single-s`` seconds
(default 60) only one is timed and ``aer_single`` says so.

The Aer agent runs only where the belief-update circuit has at most ``--aer-max-qubits`` qubits
(default 12; wider ones are the ladder's and ``docs/benchmarks.md``'s business).
``string_path`` times ``rejection_sample`` on tiger with ``backend="aer"`` (a name, each call)
against one reused executor. ``goals`` holds issue 17's speed goals with the measured values:
the tiger Aer decision ≤ 3× the ideal one, the ideal decision ≤ 10× the classical one on every
problem up to 60 states, a first decision ≤ 20× a warm one (ideal and Aer agents), and the
string path as fast as a reused executor (≤ 1.2×).

``--json`` prints one object: ``median_s`` (tiger, keyed exact / classical / quantum_ideal /
quantum_aer), ``ratios``, ``problems`` ({name: {"median_s", "first_decision_s", "belief_queries",
"aer_simulation_share", "ratios", ...}}), ``string_path``, ``goals``, the settings and platform.
Ratios are measured in the same run (compare ratios, not absolute times, across machines).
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
DEFAULT_PROBLEMS = ("tiger", "robot", "tiger.95", "1d", "network", "shuttle.95", "4x3.95", "hallway",
                    "random:states=6,obs=6,max_parents=2,concentration=0.1")
AGENTS = ("classical", "quantum_ideal", "quantum_aer")


def make_planner(agent: str, ddn, horizon: int, samples: int, threads: int | None) -> LookaheadPlanner:
    sampled = dict(reward="direct", observation="direct", samples=samples)
    if agent == "exact":
        return LookaheadPlanner(ddn, horizon)
    if agent == "classical":
        return LookaheadPlanner.from_names(ddn, horizon, belief="classical", **sampled)
    if agent == "quantum_ideal":
        return LookaheadPlanner.from_names(ddn, horizon, belief="quantum", backend="ideal", **sampled)
    if agent == "quantum_aer":
        return LookaheadPlanner.from_names(ddn, horizon, belief="quantum", backend="aer", threads=threads, **sampled)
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
    ap.add_argument("--aer-max-qubits", type=int, default=12,
                    help="run the Aer agent only on problems of at most this many qubits (default 12)")
    ap.add_argument("--string-reps", type=int, default=100, help="rejection_sample calls per string-path timing")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    _load_qiskit()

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
        from qbrl.compile import belief_update_template

        ddn = qbrl.load(spec)
        qubits = belief_update_template(ddn, 0, 0).layout.num_qubits
        agents = [a for a in AGENTS if a != "quantum_aer" or qubits <= args.aer_max_qubits]
        res = {agent: time_agent(spec, agent, args) for agent in agents}
        aer = res.get("quantum_aer", {"simulation_s": 0.0, "wall_s": 0.0, "single": None, "reps": 0, "median_s": None})
        problems[name] = {
            "states": ddn.n_states, "actions": ddn.n_actions, "observations": ddn.n_observations,
            "qubits": qubits,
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
    string = string_path(args.string_reps)
    result = {
        "string_path": string, "goals": goals(ratios, problems, string),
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
        aer_ratio = p["ratios"]["quantum_aer_over_quantum_ideal"]
        print(f"  ideal/classical {p['ratios']['quantum_ideal_over_classical']:.2f}" +
              (f"  aer/ideal {aer_ratio:.2f}  Aer simulation share {p['aer_simulation_share']:.2f}" if aer_ratio else "") +
              ("  (one Aer decision timed)" if p["aer_single"] else ""))
    print(f"string path: rejection_sample(backend='aer') {string['string_s'] * 1e3:.2f} ms, one reused executor "
          f"{string['reused_s'] * 1e3:.2f} ms ({string['string_over_reused']:.2f}x)")
    for g in result["goals"]:
        print(f"goal {g['goal']}: {g['value']} (limit {g['limit']}) {'met' if g['met'] else 'NOT met'}")
    return 0


def _load_qiskit() -> None:
    """One tiny transpile first: a fresh process loads Qiskit's plugins (~3 s) on its first
    transpile, which is not the first decision's own compile time."""
    from qiskit import QuantumCircuit, transpile

    transpile(QuantumCircuit(1), basis_gates=["cx", "rz", "sx", "x"])


def string_path(reps: int) -> dict:
    """``rejection_sample`` by name against one reused executor (tiger, 5 accepted, same rng)."""
    import numpy as np

    from qbrl.quantum import make_executor, rejection_sample

    d = qbrl.load("tiger")
    out = {}
    for key, backend in (("string_s", "aer"), ("reused_s", make_executor("aer"))):
        rng = np.random.default_rng(0)
        rejection_sample(d, [0.5, 0.5], "listen", 0, accepted=5, backend=backend, rng=rng)  # compile, warm
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            rejection_sample(d, [0.5, 0.5], "listen", 0, accepted=5, backend=backend, rng=rng)
            times.append(time.perf_counter() - t0)
        out[key] = statistics.median(times)
    out["string_over_reused"] = out["string_s"] / out["reused_s"]
    out["reps"] = reps
    return out


def goals(ratios: dict, problems: dict, string: dict) -> list[dict]:
    """Issue 17's speed goals, each with the value measured in this run."""
    out = [{"goal": "tiger Aer decision / ideal decision", "value": ratios["quantum_aer_over_quantum_ideal"],
            "limit": 3.0}]
    small = {n: p for n, p in problems.items() if p["states"] <= 60}
    worst = max(small.items(), key=lambda kv: kv[1]["ratios"]["quantum_ideal_over_classical"] or 0, default=None)
    if worst:
        out.append({"goal": f"ideal / classical decision, worst problem up to 60 states ({worst[0]})",
                    "value": worst[1]["ratios"]["quantum_ideal_over_classical"], "limit": 10.0})
    for agent in ("quantum_ideal", "quantum_aer"):
        vals = {n: p["ratios"]["first_over_warm"].get(agent) for n, p in problems.items()}
        vals = {n: v for n, v in vals.items() if v and not problems[n]["aer_single"]}
        if vals:
            n = max(vals, key=vals.get)
            out.append({"goal": f"first / warm decision, {agent}, worst problem ({n})", "value": vals[n],
                        "limit": 20.0})
    out.append({"goal": "rejection_sample by name / with a reused executor", "value": string["string_over_reused"],
                "limit": 1.2})
    for g in out:
        g["met"] = bool(g["value"] is not None and g["value"] <= g["limit"])
    return out


if __name__ == "__main__":
    raise SystemExit(main())
