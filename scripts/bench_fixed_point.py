#!/usr/bin/env python
"""Fixed-point amplitude amplification (issue 19, item 2): measured queries per accepted sample.

For each lower bound w of ``--w`` and each P(e) = p on a grid over [w, 2/3] (the network is
:func:`qbrl.problems.synthetic.evidence_chain`, P(e) = p exactly), ``--samples`` accepted samples
are drawn with

- ``fixed-point``: :class:`qbrl.quantum.fixed_point.FixedPoint` (w, δ = None: the δ that minimises
  the worst expected queries per accepted sample over [w, 1]; and ``--delta``, a fixed δ);
- ``exponential``: BBHT exponential search (the package's default schedule, λ = 6/5), which
  needs no w;

and compared with C*(p) = min_k (2k+1)/sin²((2k+1)θ), the least expected cost of any fixed k
when P(e) is known (≈ 1.38/sqrt(p)). Each row has the measured ``queries_per_accepted`` (total
queries / total accepted samples, every shot counted as the engine charges it) with a 95 %
interval from the spread of ``measure``'s 8 equal, independently seeded batches, the prediction
L/P_L(p) for the fixed-point rows, and the ratio to C*(p). ``backend``: ``ideal`` for the grid, and
``--aer`` points on Aer.

``--json PATH`` writes ``{"config", "versions", "delta_choice", "rows", "goals"}``;
:func:`rows` is what another bench may call.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np

from qbrl.problems.synthetic import evidence_chain
from qbrl.quantum import rejection_sample
from qbrl.quantum.costs import cost_limit
from qbrl.quantum.fixed_point import FixedPoint, length_delta, optimal_length


def _grid(w: float) -> list[float]:
    ps = [w, 1.5 * w, 2 * w, 4 * w, 10 * w, 30 * w, 100 * w, 0.3, 0.6]
    return sorted({round(p, 12) for p in ps if w <= p <= 2 / 3})


def measure(p: float, schedule, *, samples: int, backend: str, rng: int, batches: int = 8) -> dict:
    """Measured queries per accepted sample of ``schedule`` at P(e) = p (``batches`` equal batches,
    the interval from their spread; every shot counted as the engine charges it)."""
    d = evidence_chain(p)
    costs, q_tot, a_tot, shots, t0 = [], 0, 0, 0, time.perf_counter()
    per = max(1, samples // batches)
    for b in range(batches):
        _s, st = rejection_sample(d, [0.5, 0.5], 0, 1, accepted=per, schedule=schedule, backend=backend,
                                  rng=np.random.SeedSequence([rng, b]))
        costs.append(st.queries / st.accepted)
        q_tot += st.queries
        a_tot += st.accepted
        shots += st.shots
    mean = q_tot / a_tot
    half = 1.96 * float(np.std(costs, ddof=1)) / math.sqrt(batches) if batches > 1 else float("nan")
    return {"queries_per_accepted": mean, "ci95": [mean - half, mean + half], "accepted": a_tot,
            "shots": shots, "acceptance": a_tot / shots, "wall_s": time.perf_counter() - t0}


def rows(ws=(1e-3, 1e-2, 0.1), *, samples: int = 4000, backend: str = "ideal", rng: int = 0,
         delta: float | None = 0.1, grid=None, exponential: bool = True) -> list[dict]:
    """One row per (w, p, schedule); ``grid(w)`` gives the P(e) values (default :func:`_grid`)."""
    out = []
    for i, w in enumerate(ws):
        fps = [FixedPoint(lower_bound=w)] + ([FixedPoint(lower_bound=w, delta=delta)] if delta else [])
        for j, p in enumerate((grid or _grid)(w)):
            cstar = cost_limit(p)
            for s, fp in enumerate(fps):
                c = fp.circuit
                m = measure(p, fp, samples=samples, backend=backend, rng=1000 * i + 10 * j + s)
                pred = c.L / float(c.success(p))
                out.append({"schedule": "fixed-point", "w": w, "delta_asked": fp.delta, "delta": c.delta,
                            "L": c.L, "p": p, "backend": backend, "c_star": cstar,
                            "predicted_queries_per_accepted": pred, "predicted_success": float(c.success(p)),
                            "guaranteed_success": 1 - c.delta ** 2, **m,
                            "ratio_to_c_star": m["queries_per_accepted"] / cstar})
                print(f"w={w:g} p={p:g} FP(δ={fp.delta}) L={c.L}: {m['queries_per_accepted']:.2f} "
                      f"(pred {pred:.2f}) = {m['queries_per_accepted'] / cstar:.2f} C*", file=sys.stderr)
            if exponential:
                m = measure(p, "exponential", samples=samples, backend=backend, rng=1000 * i + 10 * j + 9)
                out.append({"schedule": "exponential", "w": w, "p": p, "backend": backend, "c_star": cstar, **m,
                            "ratio_to_c_star": m["queries_per_accepted"] / cstar})
                print(f"w={w:g} p={p:g} exponential: {m['queries_per_accepted']:.2f} = "
                      f"{m['queries_per_accepted'] / cstar:.2f} C*", file=sys.stderr)
    return out


def delta_choice(ws) -> list[dict]:
    """Worst expected queries per accepted sample over [w, 1], L/(1 − δ_L²), against L: how δ
    is chosen (its minimum is FixedPoint's delta=None)."""
    out = []
    for w in ws:
        Lopt = optimal_length(w)
        for L in range(max(1, Lopt - 8) | 1, Lopt + 12, 2):
            dl = length_delta(L, w)
            out.append({"w": w, "L": L, "delta_L": dl, "worst_queries_per_accepted": L / (1 - dl ** 2),
                        "ratio_to_c_star_at_w": L / (1 - dl ** 2) / cost_limit(w), "chosen": L == Lopt})
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--w", type=float, nargs="+", default=[1e-3, 1e-2, 0.1])
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--delta", type=float, default=0.1, help="a fixed δ beside the cost-optimal one (0: none)")
    ap.add_argument("--aer", type=int, default=400, help="accepted samples of each Aer point (0: none)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--quick", action="store_true", help="w = 0.01 only, 800 samples, no Aer")
    a = ap.parse_args(argv)
    if a.quick:
        a.w, a.samples, a.aer = [0.01], 800, 0
    t0 = time.perf_counter()
    out = rows(a.w, samples=a.samples, backend="ideal", rng=a.seed, delta=a.delta or None)
    if a.aer:
        for w in (0.01, 0.1):
            if w in a.w:
                out += rows([w], samples=a.aer, backend="aer", rng=a.seed + 7, delta=None,
                            grid=lambda w: [w, min(10 * w, 0.6)])
    goals = []
    for r in out:
        if r["schedule"] == "fixed-point" and r["delta_asked"] is None and r["p"] == r["w"]:
            goals.append({"w": r["w"], "backend": r["backend"], "ratio_to_c_star": r["ratio_to_c_star"],
                          "goal": 1.5, "met": r["ratio_to_c_star"] <= 1.5,
                          "success_seen": r["acceptance"], "guaranteed_success": r["guaranteed_success"]})
    doc = {"config": {"w": a.w, "samples": a.samples, "delta": a.delta, "aer": a.aer, "seed": a.seed,
                      "network": "evidence_chain(p) (3 qubits, P(e) = p exactly)",
                      "wall_s": time.perf_counter() - t0},
           "versions": {k: metadata.version(k) for k in ("qiskit", "qiskit-aer", "numpy")},
           "delta_choice": delta_choice(a.w), "rows": out, "goals": goals}
    text = json.dumps(doc, indent=1)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = a.json.with_suffix(".tmp")
        tmp.write_text(text + "\n")
        tmp.replace(a.json)
    else:
        print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
