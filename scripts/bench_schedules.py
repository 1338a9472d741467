#!/usr/bin/env python
"""Every schedule's queries per accepted sample, divided by the limit C*(p) (docs/quantum.md,
"Every shot counts").

1. Schedules on the chain S → S' → O of ``qbrl.problems.synthetic.evidence_chain(p)``, whose
   P(e) = p exactly, over a log grid of p ∈ [1e-4, 0.5]: each point is ``queries`` belief-update
   queries of l accepted samples (one ``sample_many`` call); ratio = mean over queries of
   (queries / l) / C*(p), ± its standard error; ideal backend, and Aer on a few points.
   Schedules: exponential, warm, optimal (k* from P̂ = the frequency of m = 10 direct samples,
   floored at 1/(m + 1) as the planner floors it), oracle (k* from the exact p), adaptive (no
   P(e)), and fixed-point (``make_schedule("fixed-point", lower_bound=w)`` with w the grid's
   smallest p, a known floor; recorded as not available when it does not import).
3. observation="shots" against "direct" (m = 10, and m = 40 for reference) on tiger, robot and 4x3.95: how often the
   planner's action is the exact planner's, and total queries per decision, at beliefs along an
   exact agent's trajectory (H = 2, l = 10, exact rewards, quantum updates, adaptive, ideal).
2. The size suite of the advantage map (``search:bits=K,noise=0.01,mix=1.0``): one lookahead
   decision (H = 2, n = m = l = 10, ideal) per seed at the prior belief, adaptive against
   exponential: the tree's belief-update queries per accepted sample.

``--json PATH`` writes one object {settings, rows, size_suite, observation_shots, fixed_point, goals}; ``--quick``
is a reduced run (under a minute); ``--table JSON`` prints the markdown tables of docs/quantum.md.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np

import qbrl
from qbrl.experiments.advantage import SUITES
from qbrl.planning import LookaheadPlanner
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import BeliefQuery, QuantumSampler, cost_limit, make_schedule, sample_many

SCHEDULES = ("exponential", "warm", "optimal", "oracle", "adaptive", "fixed-point")
M_DIRECT = 10


def fixed_point_schedule(w: float):
    """``make_schedule("fixed-point", lower_bound=w)`` or the reason it is not available."""
    try:
        return make_schedule("fixed-point", lower_bound=w), None
    except Exception as exc:  # another module; absent or failing: recorded, not fatal
        return None, f"{type(exc).__name__}: {exc}"


def point(schedule_name: str, sched, p: float, *, backend: str, queries: int, accepted: int, seed: int) -> dict:
    d = evidence_chain(p)
    g = np.random.default_rng(seed)
    est = None
    if schedule_name == "optimal":  # the planner's P̂: m direct samples, 0 floored at 1/(m + 1)
        est = g.binomial(M_DIRECT, p, size=queries) / M_DIRECT
        est = np.where(est > 0, est, 1 / (M_DIRECT + 1))
    qs = [BeliefQuery(d, d.initial_belief(), 0, 1, accepted=accepted, p_estimate=None if est is None else float(est[i]))
          for i in range(queries)]
    t0 = time.perf_counter()
    res = sample_many(qs, QuantumSampler.from_names(backend, sched), rng=seed)
    wall = time.perf_counter() - t0
    per = np.array([st.queries / st.accepted for _, st in res])
    c = cost_limit(p)
    extra = law_check(sched, res, p) if schedule_name == "fixed-point" else {}
    return {**extra,
        "schedule": schedule_name, "p": p, "backend": backend, "l": accepted, "queries": queries,
        "samples": int(sum(st.accepted for _, st in res)), "shots": int(sum(st.shots for _, st in res)),
        "queries_per_sample": float(per.mean()), "queries_per_sample_sem": float(per.std(ddof=1) / math.sqrt(queries)),
        "cstar": c, "ratio_to_cstar": float(per.mean() / c),
        "ratio_sem": float(per.std(ddof=1) / math.sqrt(queries) / c),
        "rounds": res.info.rounds, "wall_s": round(wall, 3),
    }


def law_check(sched, res, p: float) -> dict:
    """Which acceptance law the fixed-point shots followed: the schedule's own (its circuits ran)
    or sin²((2k+1)θ) (the executor ran the ordinary B·G^k at the recorded k: not a fixed-point
    measurement). Log-likelihood of the pooled acceptances under each."""
    from qbrl.stats import SamplingStats

    tot = SamplingStats.total([st for _, st in res])
    hist, acc = tot.k_counts, tot.k_accepted_counts
    ll = {"fixed_point": 0.0, "grover": 0.0}
    for k, n in hist.items():
        a = acc.get(k, 0)
        for law, q in (("fixed_point", sched.acceptance(k, p)),
                       ("grover", math.sin((2 * k + 1) * math.asin(math.sqrt(p))) ** 2)):
            q = min(max(q, 1e-300), 1 - 1e-16)
            ll[law] += a * math.log(q) + (n - a) * math.log(1 - q)
    return {"log_likelihood": ll, "fixed_point_L": int(2 * sched.k + 1)}


def size_suite(ks, seeds: int) -> list[dict]:
    rows = []
    problems = [s for s in SUITES["size"]]
    for spec in problems:
        bits = int(spec.split("bits=")[1].split(",")[0])
        if bits not in ks:
            continue
        d = qbrl.load(spec)
        for sch in ("exponential", "adaptive"):
            pl = LookaheadPlanner.from_names(d, 2, reward="direct", observation="direct", belief="quantum", backend="ideal",
                                  schedule=sch, samples=10)
            per, q_tot, a_tot, c_tot = [], 0, 0, 0.0
            t0 = time.perf_counter()
            for s in range(seeds):
                r = pl.plan(d.initial_belief(), rng=1000 + s)
                st, u = r.stats["belief"], r.updates
                per.append(st.queries / st.accepted)
                q_tot += st.queries
                a_tot += st.accepted
                c_tot += float(sum(a * cost_limit(p) for a, p in zip(u.accepted.tolist(), u.p_exact.tolist())))
            per = np.array(per)
            rows.append({"problem": spec, "K": bits, "schedule": sch, "decisions": seeds, "samples": a_tot,
                         "queries": q_tot, "queries_per_sample": q_tot / a_tot,
                         "cstar_per_sample": c_tot / a_tot, "ratio_to_cstar": q_tot / c_tot,
                         "queries_per_sample_sem": float(per.std(ddof=1) / math.sqrt(seeds)) if seeds > 1 else None,
                         "wall_s": round(time.perf_counter() - t0, 2)})
    for k in sorted({r["K"] for r in rows}):
        e, a = (next(r for r in rows if r["K"] == k and r["schedule"] == s) for s in ("exponential", "adaptive"))
        a["exponential_over_adaptive"] = e["queries_per_sample"] / a["queries_per_sample"]
    return rows


def visited_beliefs(d, count: int, seed: int) -> list[np.ndarray]:
    """Beliefs along one trajectory of the exact planner (exact updates, observations drawn from
    the exact P(o | b, a)): the beliefs an agent meets, not only the prior."""
    from qbrl.exact import belief_update, observation_probabilities

    g = np.random.default_rng(seed)
    exact = LookaheadPlanner(d, 2)
    b, out = d.initial_belief(), []
    while len(out) < count:
        out.append(b)
        a = exact.plan(b).action
        po = observation_probabilities(d, b, a).reshape(-1)
        o = int(g.choice(po.size, p=po / po.sum()))
        b = belief_update(d, b, a, o)
    return out


def observation_comparison(problems, beliefs: int, seeds: int) -> list[dict]:
    """observation="shots" against "direct" (m = 10 and 40): agreement with the exact planner's action
    and total queries per decision (H = 2, l = 10, exact rewards, quantum updates, adaptive, ideal)."""
    rows = []
    for name in problems:
        d = qbrl.load(name)
        bs = visited_beliefs(d, beliefs, seed=3)
        exact = [LookaheadPlanner(d, 2).plan(b) for b in bs]
        for obs, m in (("direct", M_DIRECT), ("direct", 4 * M_DIRECT), ("shots", None)):
            samples = {"belief": 10, "observation": m} if obs == "direct" else {"belief": 10}
            pl = LookaheadPlanner.from_names(d, 2, reward="exact", observation=obs, belief="quantum", backend="ideal",
                                  schedule="adaptive", samples=samples)
            agree, tie_agree, regret, queries = [], [], [], []
            t0 = time.perf_counter()
            for i, b in enumerate(bs):
                q_ex = exact[i].q_values
                for s in range(seeds):
                    r = pl.plan(b, rng=10_000 * i + s + (0 if m is None else m))
                    agree.append(r.action == exact[i].action)
                    tie_agree.append(q_ex[r.action] >= q_ex.max() - 1e-9 * max(1.0, abs(q_ex.max())))
                    regret.append(float(q_ex.max() - q_ex[r.action]))
                    queries.append(sum(st.queries for st in r.stats.values()))
            n = len(agree)
            agree, tie_agree, queries = np.array(agree), np.array(tie_agree), np.array(queries, dtype=float)
            rows.append({"problem": name, "observation": obs, "m": m, "l": 10,
                         "decisions": n, "beliefs": beliefs, "agreement": float(agree.mean()),
                         "agreement_sem": float(agree.std(ddof=1) / math.sqrt(n)),
                         "agreement_within_ties": float(tie_agree.mean()), "mean_regret": float(np.mean(regret)),
                         "queries_per_decision": float(queries.mean()),
                         "queries_per_decision_sem": float(queries.std(ddof=1) / math.sqrt(n)),
                         "wall_s": round(time.perf_counter() - t0, 2)})
    return rows


def shots_goal(rows) -> dict:
    """Per problem: does observation="shots" agree at least as often as direct (m = 10) at fewer
    total queries per decision (point estimates; the s.e. are in the rows)?"""
    out = {}
    for name in sorted({r["problem"] for r in rows}):
        sh = next(r for r in rows if r["problem"] == name and r["observation"] == "shots")
        di = next(r for r in rows if r["problem"] == name and r["observation"] == "direct" and r["m"] == M_DIRECT)
        out[name] = {"agreement_at_least": sh["agreement"] >= di["agreement"],
                     "fewer_queries": sh["queries_per_decision"] < di["queries_per_decision"]}
    return out


def tables(data: dict) -> str:
    """The markdown tables of docs/quantum.md ("Every shot counts") from a written JSON."""
    rows = data["rows"]
    scheds = [s for s in SCHEDULES if any(r["schedule"] == s for r in rows)]
    valid_fp = data.get("fixed_point", {}).get("executed") == "fixed-point circuits"
    head = [("fixed-point" + ("" if valid_fp else " †")) if s == "fixed-point" else s for s in scheds]
    out = ["| backend | P(e) | " + " | ".join(head) + " |", "|---|---|" + "---|" * len(scheds)]
    for backend in ("ideal", "aer"):
        for p in sorted({r["p"] for r in rows if r["backend"] == backend}):
            cells = []
            for s in scheds:
                r = next((r for r in rows if r["backend"] == backend and r["p"] == p and r["schedule"] == s), None)
                cells.append("" if r is None else f"{r['ratio_to_cstar']:.2f} ± {r['ratio_sem']:.2f}")
            out.append(f"| {backend} | {p:.3g} | " + " | ".join(cells) + " |")
    out += ["", "| K | C*-weighted limit | exponential | adaptive | exponential / adaptive |", "|---|---|---|---|---|"]
    for k in sorted({r["K"] for r in data["size_suite"]}):
        e, a = (next(r for r in data["size_suite"] if r["K"] == k and r["schedule"] == s)
                for s in ("exponential", "adaptive"))
        out.append(f"| {k} | {a['cstar_per_sample']:.1f} | {e['queries_per_sample']:.1f} ({e['ratio_to_cstar']:.2f}×) | "
                   f"{a['queries_per_sample']:.1f} ({a['ratio_to_cstar']:.2f}×) | {a['exponential_over_adaptive']:.2f} |")
    out += ["", "| problem | P̂(o \\| b, a) | agreement with exact | within ties | mean regret | queries / decision |",
            "|---|---|---|---|---|---|"]
    for r in data["observation_shots"]:
        label = "shots" if r["observation"] == "shots" else f"direct, m = {r['m']}"
        out.append(f"| {r['problem']} | {label} | {r['agreement']:.3f} ± {r['agreement_sem']:.3f} | "
                   f"{r['agreement_within_ties']:.3f} | {r['mean_regret']:.4f} | "
                   f"{r['queries_per_decision']:.0f} ± {r['queries_per_decision_sem']:.0f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="PATH", help="write the measurements here")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--table", metavar="JSON", help="print the markdown tables of a written JSON and exit")
    args = ap.parse_args(argv)
    if args.table:
        with open(args.table) as fh:
            print(tables(json.load(fh)))
        return 0
    if not args.json:
        ap.error("--json PATH is required (or --table JSON)")
    t0 = time.perf_counter()
    if args.quick:
        ps, aer_ps, nq, aer_nq, ks, seeds = (1e-4, 1e-3, 1e-2, 0.1, 0.5), (0.01,), 60, 10, (2, 4), 2
    else:
        ps = tuple(float(x) for x in np.geomspace(1e-4, 0.5, 12))
        aer_ps, nq, aer_nq, ks, seeds = (0.1, 0.01, 0.001), 300, 30, tuple(range(2, 12)), 5
    n_acc = 10
    fp, fp_error = fixed_point_schedule(min(ps))
    rows = []
    for i, p in enumerate(ps):
        for name in SCHEDULES:
            sched = fp if name == "fixed-point" else make_schedule(name)
            if sched is None:
                continue
            rows.append(point(name, sched, p, backend="ideal", queries=nq, accepted=n_acc, seed=10 * i + SCHEDULES.index(name)))
            print(f"ideal p={p:.3g} {name:12s} ratio {rows[-1]['ratio_to_cstar']:.3f} ± {rows[-1]['ratio_sem']:.3f}",
                  file=sys.stderr)
    for i, p in enumerate(aer_ps):
        for name in ("exponential", "optimal", "oracle", "adaptive"):
            rows.append(point(name, make_schedule(name), p, backend="aer", queries=aer_nq, accepted=n_acc,
                              seed=500 + 10 * i + SCHEDULES.index(name)))
            print(f"aer p={p:.3g} {name:12s} ratio {rows[-1]['ratio_to_cstar']:.3f} ± {rows[-1]['ratio_sem']:.3f}",
                  file=sys.stderr)
    fp_rows = [r for r in rows if r["schedule"] == "fixed-point"]
    executed = None
    if fp_rows:  # pooled over the grid: at some p both laws accept alike
        lf = sum(r["log_likelihood"]["fixed_point"] for r in fp_rows)
        lg = sum(r["log_likelihood"]["grover"] for r in fp_rows)
        executed = "fixed-point circuits" if lf >= lg else "B·G^k at the recorded k (executor not wired)"
        for r in fp_rows:
            r["valid"] = executed == "fixed-point circuits"
    suite = size_suite(ks, seeds)
    obs_rows = observation_comparison(("tiger", "robot", "4x3.95"), *((4, 3) if args.quick else (20, 10)))
    goal = [r for r in rows if r["schedule"] == "adaptive" and r["backend"] == "ideal" and 1e-3 <= r["p"] <= 0.1]
    worst = max(goal, key=lambda r: r["ratio_to_cstar"]) if goal else None
    out = {
        "settings": {"l": n_acc, "queries_per_point": nq, "aer_queries_per_point": aer_nq, "m_direct": M_DIRECT,
                     "p_grid": list(ps), "aer_p": list(aer_ps), "size_suite_K": list(ks), "size_suite_seeds": seeds,
                     "quick": args.quick, "python": platform.python_version(), "wall_s": None},
        "rows": rows,
        "size_suite": suite,
        "observation_shots": obs_rows,
        "fixed_point": {"available": fp is not None, "lower_bound": min(ps) if fp is not None else None,
                        "error": fp_error, "executed": executed,
                        "note": "rows are fixed-point measurements only where valid is true"},
        "goals": {"shots_vs_direct_m10": shots_goal(obs_rows),"adaptive_ratio_max_1e-3_to_0.1": None if worst is None else worst["ratio_to_cstar"],
                  "adaptive_ratio_max_at_p": None if worst is None else worst["p"],
                  "adaptive_le_1.3": None if worst is None else worst["ratio_to_cstar"] <= 1.3},
    }
    out["settings"]["wall_s"] = round(time.perf_counter() - t0, 1)
    with open(args.json, "w") as fh:
        json.dump(out, fh, indent=1)
        fh.write("\n")
    print(f"wrote {args.json} in {out['settings']['wall_s']} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
