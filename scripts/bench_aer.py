#!/usr/bin/env python
"""Aer benchmark runs of quantum rejection sampling (the paper's Figure 2 a/b, measured).

1. Cost per accepted sample vs P(e) on the chain S → S' (copy) → O with
   P(O=1 | S') = (p/2, 3p/2), so P(e) = p exactly, executed on Aer for: classical rejection (k = 0
   shots), exponential search, warm-started exponential search, cost-optimal with known p, and the
   limit C*(p) = min_k (2k+1)/sin²((2k+1)θ). Log-log slopes are fitted over P(e) ∈ [1e-3, 0.1].
2. Throughput: the tiger belief update (listen, belief (0.5, 0.5), 5 accepted samples) on Aer
   and on the ideal backend, median of 20 repetitions, and their ratio.
3. Batching: sampler jobs and PUBs of one call with all robot belief updates.
4. Against qiskit-machine-learning's QBayesian (when installed): 1,000 samples of S' given O=1
   at p = 0.5, 0.077, 0.009, timed side by side, with each method's estimate of P(S'=1 | O=1);
   ours with the cost-optimal schedule (P(e) is known for this network) and exponential search.

``--json`` prints one object with ``points``, ``slopes``, ``max_ratio_to_limit``, ``throughput``,
``batching``, ``qbayesian`` and ``goals``; ``--png FILE`` draws both panels (plot extra);
``--quick`` is a reduced run (under a minute).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time

import numpy as np

import qbrl
from qbrl.experiments.cost_points import METHODS, RUNS_PER_POINT, chain, cost_points
from qbrl.io import save_figure
from qbrl.quantum import (
    BeliefQuery,
    QuantumSampler,
    cost_limit,
    rejection_sample,
    sample_many,
)

FULL_PS = (0.5, 0.3, 0.1, 0.03, 0.01, 0.003, 0.001)
QUICK_PS = (0.5, 0.1, 0.01, 0.001)



def fit_slopes(points, lo=1e-3, hi=0.1) -> dict:
    out = {}
    for method in METHODS:
        pts = [(x["p"], x["queries_per_accepted"]) for x in points if x["method"] == method and lo <= x["p"] <= hi]
        if len(pts) >= 2:
            lp, lc = np.log([a for a, _ in pts]), np.log([c for _, c in pts])
            out[method] = float(np.polyfit(lp, lc, 1)[0])
    return out


def throughput(reps: int, rng) -> dict:
    d = qbrl.load("tiger")
    out = {"accepted": 5, "repetitions": reps}
    for backend in ("aer", "ideal"):
        rejection_sample(d, [0.5, 0.5], "listen", 0, accepted=5, backend=backend, rng=rng)  # compile, warm
        times = []
        for _ in range(reps):
            t0 = time.perf_counter()
            rejection_sample(d, [0.5, 0.5], "listen", 0, accepted=5, backend=backend, rng=rng)
            times.append(time.perf_counter() - t0)
        out[f"{backend}_median_s"] = statistics.median(times)
    out["aer_over_ideal"] = out["aer_median_s"] / out["ideal_median_s"]
    out["aer_per_accepted_s"] = out["aer_median_s"] / 5
    out["speedup_vs_paper_code"] = 2.7 / out["aer_per_accepted_s"]  # paper's circuit path: 2.7–4.0 s per sample
    return out


def batching(rng) -> dict:
    d = qbrl.load("robot")
    b = d.initial_belief()
    qs = [BeliefQuery(d, b, a, o, accepted=5) for a in range(d.n_actions) for o in range(d.n_observations)]
    res = sample_many(qs, QuantumSampler.from_names("aer"), rng=rng)
    info = res.info
    return {"queries": len(qs), "accepted_each": 5, "rounds": info.rounds, "sampler_jobs": info.jobs,
            "pubs": info.pubs, "wall_s": info.wall_s,
            "shots": sum(st.shots for _, st in res)}


def qbayesian(n: int, rng) -> list[dict] | None:
    try:
        from qiskit import QuantumCircuit, QuantumRegister
        from qiskit.primitives import StatevectorSampler
        from qiskit_machine_learning.algorithms import QBayesian
    except ImportError:
        return None
    rows = []
    for p in (0.5, 0.077, 0.009):
        truth = 1.5 * p / (0.5 * p + 1.5 * p) if p else None  # P(S'=1 | O=1) = 0.75
        regs = [QuantumRegister(1, "S"), QuantumRegister(1, "S1"), QuantumRegister(1, "O")]
        qc = QuantumCircuit(*regs)
        qc.ry(math.pi / 2, 0)
        qc.cx(0, 1)
        lo, hi = 2 * math.asin(math.sqrt(p / 2)), 2 * math.asin(math.sqrt(1.5 * p))
        qc.x(1)
        qc.cry(lo, 1, 2)
        qc.x(1)
        qc.cry(hi, 1, 2)
        qb = QBayesian(qc, sampler=StatevectorSampler(default_shots=n, seed=int(rng.integers(2**31))))
        t0 = time.perf_counter()
        samples = qb.rejection_sampling({"O": 1})
        t_qb = time.perf_counter() - t0
        # its result maps bit strings (qubits O S1 S, S rightmost) to probabilities
        p_s1 = sum(v for key, v in samples.items() if key[-2] == "1") / max(sum(samples.values()), 1e-300)
        row = {"p": p, "truth": truth, "qbayesian_s": t_qb, "qbayesian_estimate": p_s1}
        d = chain(p)
        for name, sched in (("optimal", "optimal"), ("exponential", "exponential")):
            for phase in ("cold", "warm"):  # cold: includes compiling and transpiling the template
                t0 = time.perf_counter()
                s, st = rejection_sample(d, [0.5, 0.5], 0, 1, accepted=n, backend="aer", rng=rng, schedule=sched)
                row[f"qbrl_{name}_{phase}_s"] = time.perf_counter() - t0
            row[f"qbrl_{name}_estimate"] = float(s[:, 0].mean())
            row[f"qbrl_{name}_stderr"] = float(s[:, 0].std() / math.sqrt(n))
            row[f"qbrl_{name}_queries"] = st.queries
        row["speedup_optimal_cold"] = t_qb / row["qbrl_optimal_cold_s"]
        row["speedup_optimal_warm"] = t_qb / row["qbrl_optimal_warm_s"]
        rows.append(row)
    return rows


def draw(points, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    ps = sorted({x["p"] for x in points})
    for ax, log in zip(axes, (False, True)):
        for method in METHODS:
            pts = sorted((x["p"], x["queries_per_accepted"], x["stderr"]) for x in points if x["method"] == method)
            ax.errorbar([a for a, _, _ in pts], [c for _, c, _ in pts], yerr=[e for _, _, e in pts],
                        marker="o", ms=4, capsize=2, label=method)
        lim = [cost_limit(p) for p in ps]
        ax.plot(ps, lim, "k--", lw=1, label="limit C*(p)")
        if log:
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.plot(ps, [1 / p for p in ps], ":", color="grey", label="O(1/p)")
            ax.plot(ps, [1 / math.sqrt(p) for p in ps], "-.", color="grey", label="O(1/sqrt p)")
        ax.set_xlabel("acceptance probability P(e)")
        ax.set_ylabel("queries per accepted sample")
        ax.set_title("log-log" if log else "linear")
    axes[1].legend(fontsize=8)
    fig.suptitle("Quantum vs classical rejection sampling, executed on Aer")
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced run (under a minute)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--png", default=None, help="write both panels to this PNG (plot extra)")
    ap.add_argument("--accepted", type=int, default=None, help=f"accepted samples per run ({RUNS_PER_POINT} runs per point)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", default="aer", help="aer (default) or ideal")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    log = (lambda msg: print(msg, file=sys.stderr)) if args.json else print
    ps = QUICK_PS if args.quick else FULL_PS
    accepted = args.accepted or (25 if args.quick else 250)
    t0 = time.perf_counter()
    log(f"cost per accepted sample on {args.backend} ({accepted} x {RUNS_PER_POINT} samples per point)")
    points = cost_points(ps, accepted, rng, args.backend, log)
    slopes = fit_slopes(points)
    ratios = {m: max(x["queries_per_accepted"] / x["limit"] for x in points if x["method"] == m and x["p"] <= 0.1)
              for m in METHODS}
    warm_small = max((x["queries_per_accepted"] / x["limit"] for x in points
                      if x["method"] == "warm" and x["p"] <= 0.01), default=None)
    tp = throughput(5 if args.quick else 20, rng)
    out = {
        "backend": args.backend, "accepted_per_run": accepted, "runs_per_point": RUNS_PER_POINT,
        "points": points, "slopes": slopes, "max_ratio_to_limit": ratios,
        "throughput": tp, "batching": batching(rng),
        "qbayesian": None if args.quick else qbayesian(1000, rng),
        "machine": {"python": platform.python_version(), "processor": platform.machine()},
    }
    out["goals"] = {
        "classical_slope_-1.0±0.05": abs(slopes.get("classical", 0) + 1.0) <= 0.05,
        "optimal_slope_-0.50±0.05": abs(slopes.get("optimal", 0) + 0.5) <= 0.05,
        "optimal_within_10pct_of_limit": ratios["optimal"] <= 1.10,
        "exponential_at_most_2.5x_limit": ratios["exponential"] <= 2.5,
        "exponential_slope_in_[-0.65,-0.45]": -0.65 <= slopes.get("exponential", 0) <= -0.45,
        "warm_at_most_1.6x_limit_for_p<=0.01": warm_small is not None and warm_small <= 1.6,
        "aer_500x_faster_than_paper_code": tp["speedup_vs_paper_code"] >= 500,
    }
    out["wall_s"] = time.perf_counter() - t0
    if args.png:
        draw(points, args.png)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(json.dumps({k: out[k] for k in ("slopes", "max_ratio_to_limit", "throughput", "batching", "goals")}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
