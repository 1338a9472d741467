#!/usr/bin/env python
"""Noisy execution of quantum rejection sampling: what survives per Grover power k (issue 13).

For each backend (the parameterised Aer noise model ``NoiseSpec.device_like(e2)``: depolarising
two-qubit error e2 on cx, e2/10 on sx and x, readout 5·e2; and, when qiskit-ibm-runtime is
installed and the run is not ``--quick``, the fake IBM devices Kingston and Fez), for each query
(the chain S → S' → O with P(e) = p exactly, ``evidence_chain(p)``; tiger: listen, hear-door-1 at
belief (0.02, 0.98); robot: pull-lever-1, treasure at its initial belief) and each fixed k:

- ``acceptance`` (noisy) vs ``acceptance_ideal`` = sin²((2k+1)θ),
- ``tvd``: total-variation distance of the accepted samples' empirical law from the exact
  posterior (its sampling floor at n accepted samples is about 0.4/sqrt(n) for a binary query),
- ``queries_per_sample`` = Σ(2k+1) / accepted, and ``cx_per_sample`` (executed two-qubit gates).

Then the ``noise-aware`` schedule (calibrated from the same noise model: ``qbrl.quantum.calibrate``)
on each query, rows with ``schedule`` = "noise-aware". Classical rejection on a (noiseless)
classical computer costs 1/p queries per accepted sample in expectation.

``--json`` prints ``{"rows": [...], "summary": {...}}``; the summary is taken at e2 = 2e-3 and
P(e) = 0.02: ``gain_vs_classical`` = (1/p) / the noise-aware queries per sample, its ``tvd``, and
``aware_vs_best_fixed`` = its queries per sample / those of the best fixed k whose measured
TVD ≤ 0.05. ``--png F`` draws acceptance, TVD and queries per sample vs k at P(e) = 0.02.
``--quick``: three errors, two queries, fewer shots (under a minute).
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
from qbrl.compile import belief_update_template
from qbrl.exact import belief_update
from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import (
    BeliefQuery,
    NoiseAware,
    NoiseSpec,
    acceptance_probability,
    calibrate,
    noisy_backend,
    rejection_sample,
)
from qbrl.quantum.noise import empirical_distribution, measure_k, total_variation

ERRORS = (0.0, 5e-4, 1e-3, 2e-3, 4e-3, 8e-3)
CHAIN_P = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)
SUMMARY_E2, SUMMARY_P, TVD_GOAL = 2e-3, 0.02, 0.05
DEVICES = ("kingston", "fez")


def queries(quick: bool):
    """(name, ddn, belief, action, observation) of every measured belief update."""
    out = [(f"chain-p{p}", evidence_chain(p), [0.5, 0.5], 0, 1) for p in ((0.02,) if quick else CHAIN_P)]
    tiger = qbrl.load("tiger")
    out.append(("tiger", tiger, [0.02, 0.98], "listen", "hear-door-1"))
    if not quick:
        robot = qbrl.load("robot")
        out.append(("robot", robot, robot.initial_belief(), "pull-lever-1", "treasure"))
    return out


def k_range(p: float) -> list[int]:
    """0 … two past the ideal peak of sin²((2k+1)θ)."""
    return list(range(int(math.ceil(math.pi / (4 * math.asin(math.sqrt(p))))) + 2))


def cx_of(ddn, action, observation, target):
    """k -> CX count of the executed B·G^k (transpiled as it runs)."""
    tpl = belief_update_template(ddn, action, observation)
    return lambda k: tpl.resources("BG^k", k=k, target=target).cx


def measure_backend(name, backend, spec_or_device, qs, *, accepted, cap, gen, ks_for=k_range):
    rows = []
    e2 = spec_or_device.error_2q if isinstance(spec_or_device, NoiseSpec) else None
    target = getattr(backend, "qbrl_target", None)
    for qname, ddn, belief, a, o in qs:
        cx = cx_of(ddn, a, o, target)
        p = BeliefQuery(ddn, belief, a, o, accepted=1).p_exact
        for k in ks_for(p):
            acc = max(float(acceptance_probability(k, p)), p)
            shots = int(min(cap, math.ceil(accepted / acc)))
            pt = measure_k(ddn, belief, a, o, k=k, shots=shots, backend=backend, rng=gen)
            rows.append({
                "backend": name, "error_2q": e2, "problem": qname, "schedule": "fixed", "p": round(p, 6),
                "k": k, "shots": pt.shots, "accepted": pt.accepted, "queries": pt.queries,
                "acceptance": pt.acceptance, "acceptance_ideal": pt.acceptance_ideal,
                "tvd": None if math.isnan(pt.tvd) else pt.tvd,
                "queries_per_sample": pt.queries_per_sample if pt.accepted else None,
                "cx_per_sample": pt.shots * cx(k) / pt.accepted if pt.accepted else None,
            })
        cal = calibrate(ddn, backend if not isinstance(spec_or_device, NoiseSpec) else spec_or_device)
        sched = NoiseAware(calibration=cal, tvd_bound=TVD_GOAL)
        s, st = rejection_sample(ddn, belief, a, o, accepted=accepted, schedule=sched, backend=backend, rng=gen)
        post = belief_update(ddn, ddn.validate_belief(belief), ddn.action_index(a), ddn.observation_index(o))
        hist = dict(st.k_histogram)
        k_main = max(hist, key=hist.get)
        rows.append({
            "backend": name, "error_2q": e2, "problem": qname, "schedule": "noise-aware", "p": round(p, 6),
            "k": k_main, "k_histogram": {str(k): v for k, v in sorted(hist.items())},
            "shots": st.shots, "accepted": st.accepted, "queries": st.queries,
            "acceptance": st.accepted / st.shots, "acceptance_ideal": float(acceptance_probability(k_main, p)),
            "tvd": total_variation(empirical_distribution(s, ddn.state_shape), post),
            "queries_per_sample": st.queries / st.accepted,
            "cx_per_sample": sum(c * cx(k) for k, c in hist.items()) / st.accepted,
            "predicted_tvd_bound": float(cal.tvd_bound(k_main, p)),
        })
    return rows


def summarize(rows) -> dict:
    sel = [r for r in rows if r["backend"] == "model" and r["error_2q"] == SUMMARY_E2
           and abs(r["p"] - SUMMARY_P) < 1e-9 and r["problem"].startswith("chain")]
    aware = next(r for r in sel if r["schedule"] == "noise-aware")
    fixed = [r for r in sel if r["schedule"] == "fixed" and r["tvd"] is not None and r["tvd"] <= TVD_GOAL]
    best = min(fixed, key=lambda r: r["queries_per_sample"]) if fixed else None
    classical = 1 / SUMMARY_P
    gain = classical / aware["queries_per_sample"]
    ratio = aware["queries_per_sample"] / best["queries_per_sample"] if best else None
    return {
        "error_2q": SUMMARY_E2, "p": SUMMARY_P, "gain_vs_classical": gain, "tvd": aware["tvd"],
        "aware_vs_best_fixed": ratio,
        "aware_k": aware["k"], "aware_queries_per_sample": aware["queries_per_sample"],
        "classical_queries_per_sample": classical,
        "best_fixed_k": best["k"] if best else None,
        "best_fixed_queries_per_sample": best["queries_per_sample"] if best else None,
        "goal": "tvd <= 0.05, gain_vs_classical >= 3, aware_vs_best_fixed <= 1.2",
        "goal_met": bool(aware["tvd"] <= TVD_GOAL and gain >= 3 and ratio is not None and ratio <= 1.2),
    }


def draw(rows, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    sel = [r for r in rows if r["problem"] == f"chain-p{SUMMARY_P}" and r["schedule"] == "fixed"]
    labels = sorted({(r["backend"], r["error_2q"] if r["error_2q"] is not None else -1) for r in sel},
                    key=lambda t: (t[0] != "model", t[1]))
    cmap = plt.get_cmap("viridis")
    for i, (be, e2) in enumerate(labels):
        rs = sorted((r for r in sel if r["backend"] == be and (r["error_2q"] if r["error_2q"] is not None else -1) == e2),
                    key=lambda r: r["k"])
        ks = [r["k"] for r in rs]
        lab = f"e2={e2:g}" if be == "model" else be
        style = dict(color=cmap(i / max(1, len(labels) - 1)), marker="o", ms=3,
                     ls="-" if be == "model" else "--", label=lab)
        axes[0].plot(ks, [r["acceptance"] for r in rs], **style)
        axes[1].plot(ks, [r["tvd"] for r in rs], **style)
        axes[2].plot(ks, [r["queries_per_sample"] for r in rs], **style)
    ks = np.arange(0, max(r["k"] for r in sel) + 1)
    axes[0].plot(ks, acceptance_probability(ks, SUMMARY_P), "k:", label="ideal sin²((2k+1)θ)")
    axes[1].axhline(TVD_GOAL, color="grey", ls=":", label="TVD 0.05")
    axes[2].axhline(1 / SUMMARY_P, color="red", ls=":", label="classical 1/p")
    aw = [r for r in rows if r["schedule"] == "noise-aware" and r["problem"] == f"chain-p{SUMMARY_P}"
          and r["backend"] == "model"]
    axes[2].scatter([r["k"] for r in aw], [r["queries_per_sample"] for r in aw], marker="*", s=120,
                    color="black", zorder=5, label="noise-aware")
    axes[0].set(xlabel="Grover power k", ylabel="acceptance", title=f"acceptance, P(e) = {SUMMARY_P}")
    axes[1].set(xlabel="Grover power k", ylabel="TVD from exact posterior", title="posterior error of accepted samples")
    axes[2].set(xlabel="Grover power k", ylabel="queries per accepted sample", yscale="log",
                title="cost per accepted sample")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="reduced run (under a minute)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--png", default=None, help="write the three panels to this PNG (plot extra)")
    ap.add_argument("--accepted", type=int, default=None, help="accepted samples wanted per point")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    gen = np.random.default_rng(args.seed)
    accepted = args.accepted or (1500 if args.quick else 20_000)
    cap = 1 << (15 if args.quick else 19)
    errors = (0.0, SUMMARY_E2, 8e-3) if args.quick else ERRORS
    qs = queries(args.quick)
    rows = []
    for e2 in errors:
        spec = NoiseSpec.device_like(e2)
        rows += measure_backend("model", noisy_backend(spec=spec), spec, qs, accepted=accepted, cap=cap, gen=gen)
    devices = []
    if not args.quick:
        try:
            import qiskit_ibm_runtime  # noqa: F401
        except ImportError:
            pass
        else:
            chain = [q for q in qs if q[0] == f"chain-p{SUMMARY_P}"]
            for dev in DEVICES:
                be = noisy_backend(device=dev)
                devices.append(be.qbrl_label)
                rows += measure_backend(f"fake_{dev}", be, be.noise, chain, accepted=min(accepted, 4000),
                                        cap=1 << 15, gen=gen, ks_for=lambda p: list(range(7)))
    out = {
        "rows": rows,
        "summary": summarize(rows),
        "config": {"quick": args.quick, "accepted_per_point": accepted, "shot_cap": cap, "seed": args.seed,
                   "noise": "NoiseSpec.device_like(e2): e1 = e2/10, readout = 5*e2", "devices": devices,
                   "python": sys.version.split()[0], "platform": platform.platform(),
                   "wall_s": time.perf_counter() - t0},
    }
    if args.png:
        draw(rows, args.png)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(json.dumps(out["summary"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
