#!/usr/bin/env python
"""POMCP (pomdp-py) beside qbrl's lookahead agents, at equal wall time per decision.

Per problem (``--problems``, default tiger.95, 4x3.95, network, 1d: bundled Cassandra files) and
run r = 0..R-1, every row acts for T steps on qbrl's own hidden-state environment with run r's
environment stream (:func:`qbrl.experiments.run_seeds`): the same s_0 and the same noise for
every row, so per-run differences are paired.

Rows:

- ``exact`` (every estimator exact: the quality ceiling of the depth-H lookahead), ``classical``,
  ``quantum_ideal``, ``quantum_aer`` (Aer only on ``--aer-problems``): qbrl's lookahead agents,
  H = ``--horizon``, n = m = l = ``--samples`` (the ``qbrl compare`` defaults); one untimed
  warm-up decision first (it compiles what later decisions reuse);
- ``pomcp@X`` for each of them: ``pomdp_py.POMCP`` with ``planning_time`` = X's mean wall time
  per decision (plan + real belief update) measured just before in the same process (the
  fairness rule), max_depth = H, the network's discount, ``--particles`` particles;
- ``pomcp_sims``: POMCP at a fixed ``--sims`` simulations per decision (default 1000, the count
  pomdp-py's own tiger example gives POMCP), max_depth = H.

Each row reports undiscounted and discounted (Σ γ^t r_t, t from 0) episode returns, mean ± s.e.m.
over runs, its mean wall time per decision split into plan and update, and its work per decision
(POMCP: simulations; qbrl: queries). ``paired`` holds POMCP − qbrl differences per run with a
Student-t 95% interval and the sign-flip permutation p-value. ``sarsop`` quotes SARSOP values we
read in a file here (APPL's Tiger.log), infinite-horizon discounted values from the initial
belief, beside our mean discounted returns over T steps (the comparable quantity, truncated at T).

``--json PATH`` writes one object (checked before any work, written atomically): ``settings``,
``platform`` (versions, machine, load average before and after), ``problems`` ({name: {"states",
"actions", "observations", "discount", "discount_pow_steps", "rows", "paired", "sarsop"}}), ``wall_s``. ``--table
PATH`` prints the Markdown table of an existing JSON file (docs/pomcp.md is made with it).
Progress goes to stderr. ``--quick``: tiger.95 only, 2 runs of 3 steps, 50 simulations, no Aer.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from collections import Counter
from importlib.metadata import PackageNotFoundError, version

import numpy as np

import qbrl
from qbrl.errors import OutputError
from qbrl.experiments import make_agent
from qbrl.experiments.advantage_stats import mean_interval, paired_test
from qbrl.experiments.pomcp import POMCPConfig, PomdpPyModel, run_agent_episode, run_pomcp_episode
from qbrl.experiments.progress import Progress
from qbrl.io import check_output_file, write_text

DEFAULT_PROBLEMS = ("tiger.95", "4x3.95", "network", "1d")
DEFAULT_AER = ("tiger.95", "1d")
PACKAGES = ("qbrl", "pomdp-py", "numpy", "scipy", "qiskit", "qiskit-aer")
SARSOP_COMMIT = "d9141104392fd0a7b35327fdf7d40ef4b71a13ca"
# Values read in github.com/AdaCompNUS/sarsop at SARSOP_COMMIT (mirrored here): examples/POMDPX/Tiger.log,
# a SARSOP run on examples/POMDPX/Tiger.pomdpx (discount 0.95, the model of tiger.95.POMDP). pomdpeval's
# "Exp Total Reward" is the mean discounted return over simLen steps (src/Simulator/SimulationEngine.cpp:
# expReward += mult * currReward; mult *= gamma).
SARSOP = {
    "tiger.95": {
        "source": f"AdaCompNUS/sarsop@{SARSOP_COMMIT[:7]} examples/POMDPX/Tiger.log",
        "discount": 0.95,
        "bounds_at_initial_belief": [19.3711, 19.3721],
        "pomdpeval": {"sim_len": 100, "sim_num": 1000, "mean_discounted_return": 19.262, "ci95": [18.9875, 19.5366]},
        "pomdpsim": {"sim_len": 100, "sim_num": 1000, "mean_discounted_return": 18.2641, "ci95": [16.3827, 20.1455]},
    },
}


def _versions() -> dict:
    out = {}
    for p in PACKAGES:
        try:
            out[p] = version(p)
        except PackageNotFoundError:
            out[p] = None
    return out


def _platform() -> dict:
    return {"python": platform.python_version(), "machine": platform.machine(), "system": platform.system(),
            "processor": platform.processor() or None, "cpu_count": os.cpu_count(),
            "affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "packages": _versions(), "loadavg_start": list(os.getloadavg())}


def _f(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def summarise(name: str, kind: str, episodes: list, discount: float, budget: dict) -> dict:
    """One row of the table: returns, times and work over the row's episodes."""
    ret = [e.total_reward for e in episodes]
    disc = [e.discounted_reward(discount) for e in episodes]
    plan = np.concatenate([e.plan_s for e in episodes])
    upd = np.concatenate([e.update_s for e in episodes])
    work = np.concatenate([e.work for e in episodes])
    return {
        "row": name, "kind": kind, "budget": budget, "runs": len(episodes),
        "return": mean_interval(ret), "discounted_return": mean_interval(disc),
        "decision_s": _f(float((plan + upd).mean())), "plan_s": _f(float(plan.mean())),
        "update_s": _f(float(upd.mean())), "work_per_decision": _f(float(work.mean())),
        "updates": dict(Counter(k for e in episodes for k in e.updates)),
        "per_run": {"return": ret, "discounted_return": disc},
    }


def paired(a: dict, b: dict) -> dict:
    """Per-run differences a − b (POMCP − qbrl) of both returns: t interval and sign-flip p."""
    out = {"a": a["row"], "b": b["row"]}
    for key in ("return", "discounted_return"):
        d = [x - y for x, y in zip(a["per_run"][key], b["per_run"][key])]
        test = paired_test(d)
        out[key] = {**mean_interval(d), "p_sign_flip": test["p_value"], "p_t": test["p_t"]}
    return out


def _episodes(label: str, run_one, runs: int, progress: bool) -> list:
    bar = Progress(label, unit="runs", enabled=progress)
    out = []
    for r in range(runs):
        out.append(run_one(r))
        bar(r + 1, runs)
    return out


def bench_problem(spec: str, args, aer: bool) -> dict:
    """Every row on one problem (see the module docstring)."""
    t0 = time.perf_counter()
    ddn = qbrl.load(spec)
    rows: dict[str, dict] = {}
    kinds = [("exact", "exact", {}), ("classical", "classical", {}), ("quantum_ideal", "quantum", {"backend": "ideal"})]
    if aer:
        kinds.append(("quantum_aer", "quantum", {"backend": "aer", "threads": 1}))
    for name, kind, extra in kinds:
        agent = make_agent(kind, ddn, horizon=args.horizon, samples=args.samples, name=name, **extra)
        agent.act(ddn.initial_belief(), rng=10**6)  # warm-up, untimed: compiles the templates it uses
        eps = _episodes(f"{spec} {name}", lambda r, a=agent: run_agent_episode(a, steps=args.steps, seed=args.seed, run=r),
                        args.runs, args.progress)
        rows[name] = summarise(name, "qbrl", eps, ddn.discount, {"horizon": args.horizon, "samples": args.samples, **extra})
    model = PomdpPyModel(ddn)
    configs = [(f"pomcp@{name}", POMCPConfig(horizon=args.horizon, planning_time=rows[name]["decision_s"],
                                             num_particles=args.particles)) for name, _, _ in kinds]
    configs.append(("pomcp_sims", POMCPConfig(horizon=args.horizon, num_sims=args.sims, num_particles=args.particles)))
    for name, cfg in configs:
        eps = _episodes(f"{spec} {name}", lambda r, c=cfg, n=name: run_pomcp_episode(
            model, c, steps=args.steps, seed=args.seed, run=r, name=n), args.runs, args.progress)
        budget = {"horizon": cfg.horizon, "planning_time": cfg.planning_time, "num_sims": cfg.num_sims,
                  "num_particles": cfg.num_particles, "exploration_const": model.default_exploration}
        rows[name] = summarise(name, "pomcp", eps, ddn.discount, budget)
    pairs = [paired(rows[f"pomcp@{n}"], rows[n]) for n, _, _ in kinds]
    pairs += [paired(rows["pomcp_sims"], rows[n]) for n in ("exact", "classical")]
    return {"states": ddn.n_states, "actions": ddn.n_actions, "observations": ddn.n_observations,
            "discount": ddn.discount, "discount_pow_steps": ddn.discount ** args.steps,  # weight of the value after T
            "rows": rows, "paired": pairs, "sarsop": SARSOP.get(spec),
            "wall_s": time.perf_counter() - t0}


def _pm(est: dict, digits: int = 2) -> str:
    if est.get("mean") is None:
        return "-"
    sem = est.get("sem")
    return f"{est['mean']:.{digits}f} ± {sem:.{digits}f}" if sem is not None else f"{est['mean']:.{digits}f}"


def format_table(result: dict) -> str:
    """Markdown tables of a result: rows per problem, then the paired differences."""
    out = ["| problem | row | return | discounted return | ms / decision (plan + update) | work / decision |",
           "|---|---|---|---|---|---|"]
    for prob, p in result["problems"].items():
        for name, r in p["rows"].items():
            ms = f"{r['decision_s'] * 1e3:.1f} ({r['plan_s'] * 1e3:.1f} + {r['update_s'] * 1e3:.1f})"
            unit = "sims" if r["kind"] == "pomcp" else "queries"
            out.append(f"| {prob} | {name} | {_pm(r['return'])} | {_pm(r['discounted_return'])} | {ms} | "
                       f"{r['work_per_decision']:.0f} {unit} |")
    out += ["", "| problem | POMCP − qbrl | Δ return [95% CI] | Δ discounted [95% CI] | p (sign flip, disc.) |",
            "|---|---|---|---|---|"]
    for prob, p in result["problems"].items():
        for d in p["paired"]:
            cells = []
            for key in ("return", "discounted_return"):
                e = d[key]
                ci = f" [{e['low']:.2f}, {e['high']:.2f}]" if e.get("low") is not None else ""
                cells.append(f"{e['mean']:.2f}{ci}")
            p_val = d["discounted_return"]["p_sign_flip"]
            out.append(f"| {prob} | {d['a']} − {d['b']} | {cells[0]} | {cells[1]} | "
                       f"{'-' if p_val is None else f'{p_val:.3g}'} |")
    sarsop = [(prob, p["sarsop"], p["discount_pow_steps"]) for prob, p in result["problems"].items() if p.get("sarsop")]
    if sarsop:
        out += ["", "| problem | SARSOP bounds at b0 | pomdpeval, 100 steps [95% CI] | γ^T of our episodes | source |",
                "|---|---|---|---|---|"]
        for prob, v, tail in sarsop:
            ev = v["pomdpeval"]
            out.append(f"| {prob} | [{v['bounds_at_initial_belief'][0]}, {v['bounds_at_initial_belief'][1]}] | "
                       f"{ev['mean_discounted_return']} [{ev['ci95'][0]}, {ev['ci95'][1]}] | {tail:.3f} | {v['source']} |")
    return "\n".join(out)


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="write the result object to PATH (atomically)")
    ap.add_argument("--table", metavar="PATH", help="print the Markdown table of an existing result JSON and exit")
    ap.add_argument("--force", action="store_true", help="replace an existing --json file")
    ap.add_argument("--quick", action="store_true", help="tiger.95, 2 runs of 3 steps, 50 simulations, no Aer")
    ap.add_argument("--problems", default=",".join(DEFAULT_PROBLEMS), help="comma-separated problems")
    ap.add_argument("--aer-problems", default=",".join(DEFAULT_AER),
                    help="problems that also get the Aer quantum agent ('' for none)")
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--steps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--horizon", type=int, default=2)
    ap.add_argument("--samples", type=int, default=5)
    ap.add_argument("--particles", type=int, default=100, help="POMCP particles (pomdp-py's tiger example: 100)")
    ap.add_argument("--sims", type=int, default=1000, help="simulations per decision of the pomcp_sims row")
    ap.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    args = ap.parse_args(argv)
    if args.quick:
        args.problems, args.aer_problems, args.runs, args.steps, args.sims = "tiger.95", "", 2, 3, 50
    if args.table is None and args.json is None:
        ap.error("give --json PATH (or --table PATH)")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    if args.table is not None:
        with open(args.table, encoding="utf-8") as fh:
            print(format_table(json.load(fh)))
        return 0
    try:
        out = check_output_file(args.json, force=args.force, flag="--json")
    except OutputError as exc:
        print(f"bench_pomcp: {exc}", file=sys.stderr)
        return 2
    problems = [p for p in args.problems.split(",") if p]
    aer = {p for p in args.aer_problems.split(",") if p}
    t0 = time.perf_counter()
    info = _platform()
    result = {"settings": {k: getattr(args, k) for k in ("runs", "steps", "seed", "horizon", "samples", "particles",
                                                          "sims", "quick")}
              | {"problems": problems, "aer_problems": sorted(aer & set(problems)),
                 "fairness": "pomcp@X gets planning_time = X's mean wall seconds per decision (plan + update) "
                             "measured in the same run"},
              "platform": info, "problems": {}}
    for spec in problems:
        print(f"bench_pomcp: {spec} ...", file=sys.stderr, flush=True)
        result["problems"][spec] = bench_problem(spec, args, spec in aer)
    info["loadavg_end"] = list(os.getloadavg())
    result["wall_s"] = time.perf_counter() - t0
    write_text(out, json.dumps(result, indent=1) + "\n")
    print(format_table(result))
    print(f"bench_pomcp: wrote {out} in {result['wall_s']:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
