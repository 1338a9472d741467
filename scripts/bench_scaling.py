#!/usr/bin/env python
"""How circuit cost grows with N state variables and M parents (issue 7 item 5; paper: O(N 2^M)).

For random sparse DDNs ``random:states=N,obs=K,max_parents=M,seed=S`` (binary variables, every
next state with exactly min(M, N + 1) parents, the action counted; K = ``--obs``, default 2), one
belief-update template (action 0, observation 0) per network:

- ``qubits``; ``cx_B`` and ``cx_G``: CX of B and of one Grover iteration G, each transpiled to the
  basis cx, rz, sx, x at optimisation level 1; ``cx_belief``: CX of the belief block of B alone
  (the Parameter cascade that prepares any belief over the N slice-t qubits: 2^N − 1 − N CX);
  ``cx_B_network`` = ``cx_B`` − ``cx_belief``: the CPT part, the one the paper's O(N 2^M) counts;
- ``compile_s`` (building B, S_e, S_0, G) and ``transpile_s`` (transpiling B and G);
- up to ``--aer-max-qubits``: ``aer_s_per_shot`` (wall time of one Aer Sampler job of B·G with
  ``--shots`` shots, default 1, divided by the shots: one statevector simulation per shot run
  alone; Aer samples a batch of shots from one simulation, as qbrl's engine does with the shots of
  a round, so a batch costs about one shot) and ``aer_s_per_update`` (wall time of one quantum
  belief update with ``--samples`` accepted samples, exponential schedule, on Aer, ``--threads``
  OpenMP threads; ``update_shots`` / ``update_queries`` say what it took).

The belief is a product of random marginals (built once as an array; exact inference is never
called on the sweep's networks). ``cx_fit_constant`` is the least-squares c of
``cx_B_network ≈ c·N·2^M`` over the sweep's rows with N >= M (``cx_fit_constant_total`` fits
``cx_B`` itself, belief block included, which grows as 2^N). For each M, N grows until a row's
compile + transpile time exceeds ``--row-budget-s`` or N reaches ``--n-max``; Aer runs stop at
``--aer-max-qubits`` (statevector memory 16·2^q bytes, and time) or once the next update would
take longer than ``--aer-budget-s`` (predicted as 4x the last: 2 more qubits, twice the belief block). Every stop and its reason is reported.

The sweep's Aer cost is dominated by the belief block (2^N CX over the N slice-t qubits), so it
stops near 2N + K ≈ 23 qubits on a 2-core machine. The "wide" rows (``--wide 24,26``) reach the
given widths with few state variables and many observations instead: N = ``--wide-n`` (6),
M = 1, K = width − 2N (− 1 for S_0's ancilla), CPT rows ~ Dirichlet(``--wide-concentration`` = 0.1) so that the most
probable observation (computed exactly, N is small) has a high P(e), which is the evidence of
their belief update; they are flagged ``"wide": true`` and left out of the fit.

``--json`` prints one object (``rows``, ``cx_fit_constant``, ...); the same object goes to
``OUT/bench_scaling.json`` and a figure to ``OUT/bench_scaling.png`` (when matplotlib is there).
``--quick`` (N ≤ 4, small Aer runs) takes well under a minute.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

from qbrl.compile import belief_update_template, network_layout, resources, state_preparation
from qbrl.compile.oracles import wants_ancilla
from qbrl.exact import observation_probabilities
from qbrl.io import save_figure, write_text
from qbrl.problems.random_ddn import random_ddn
from qbrl.quantum import rejection_sample

BASIS = ["cx", "rz", "sx", "x"]


def product_belief(ddn, rng: np.random.Generator) -> np.ndarray:
    """A random product-of-marginals belief over the joint of ``ddn.states`` (shape state_shape)."""
    b = np.ones(())
    for s in ddn.states:
        b = np.multiply.outer(b, rng.dirichlet(np.ones(ddn.card(s))))
    return b


def measure_row(n: int, m: int, k: int, args, run_aer, *, concentration: float = 1.0,
                likely: bool = False) -> dict:
    """One network's row; ``run_aer(qubits)`` says whether to execute it on Aer. ``likely``: the
    evidence is the most probable observation (exact, only for the small-N "wide" rows) instead of 0."""
    ddn = random_ddn(n, k, m, args.seed, concentration=concentration)
    rng = np.random.default_rng(args.seed)
    belief = product_belief(ddn, rng)
    obs = int(np.argmax(observation_probabilities(ddn, belief, 0))) if likely else 0
    t0 = time.perf_counter()
    tpl = belief_update_template(ddn, 0, obs)
    _ = tpl.B, tpl.S_e, tpl.S_0, tpl.G
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rb, rg = tpl.resources("B"), tpl.resources("G")
    transpile_s = time.perf_counter() - t0
    cx_belief = resources(state_preparation(ddn, 0, network_layout(ddn, ddn.states))).cx
    row = {
        "N": n, "M": m, "K": k, "concentration": concentration, "wide": likely,
        "qubits": tpl.layout.num_qubits, "cx_B": rb.cx, "cx_G": rg.cx,
        "cx_belief": cx_belief, "cx_B_network": rb.cx - cx_belief, "size_B": rb.size, "size_G": rg.size,
        "compile_s": compile_s, "transpile_s": transpile_s,
        "aer_s_per_shot": None, "aer_s_per_update": None, "update_shots": None, "update_queries": None,
    }
    if run_aer(row["qubits"]):
        from qiskit_aer.primitives import SamplerV2

        bound = tpl.amplified(1).assign_parameters(tpl.belief_parameter_values(belief))
        sampler = SamplerV2(seed=args.seed, options={"backend_options": {"max_parallel_threads": args.threads}})
        t0 = time.perf_counter()
        sampler.run([bound], shots=args.shots).result()
        row["aer_s_per_shot"] = (time.perf_counter() - t0) / args.shots
        t0 = time.perf_counter()
        samples, stats = rejection_sample(ddn, belief, 0, obs, accepted=args.samples, backend="aer", rng=rng,
                                          threads=args.threads)
        row["aer_s_per_update"] = time.perf_counter() - t0
        row["update_shots"], row["update_queries"] = stats.shots, stats.queries
        assert samples.shape == (args.samples, n)
    return row


def fit(rows: list[dict], key: str) -> tuple[float | None, float | None]:
    """Least-squares c (through 0) of rows[key] ≈ c·N·2^M, and R², over the rows with N >= M
    (below that a variable cannot have M parents, so N·2^M overstates the structure)."""
    rows = [r for r in rows if r["N"] >= r["M"]]
    if not rows:
        return None, None
    x = np.array([r["N"] * 2 ** r["M"] for r in rows], dtype=float)
    y = np.array([r[key] for r in rows], dtype=float)
    c = float(x @ y / (x @ x))
    ss = float(((y - y.mean()) ** 2).sum())
    r2 = 1.0 - float(((y - c * x) ** 2).sum()) / ss if ss > 0 else None
    return c, r2


def summary(rows: list[dict], stops: list[dict], args, t_start: float) -> dict:
    sweep = [r for r in rows if not r["wide"]]
    c, r2 = fit(sweep, "cx_B_network")
    ct, r2t = fit(sweep, "cx_B")
    executed = [r for r in rows if r["aer_s_per_update"] is not None]
    return {
        "benchmark": "bench_scaling", "quick": args.quick, "obs": args.obs, "seed": args.seed,
        "basis": BASIS, "opt": 1, "shots": args.shots, "samples": args.samples, "threads": args.threads,
        "machine": {"python": platform.python_version(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count()},
        "rows": rows, "cx_fit_constant": c, "cx_fit_r2": r2,
        "cx_fit_constant_total": ct, "cx_fit_r2_total": r2t,
        "largest_aer_qubits": max((r["qubits"] for r in executed), default=None),
        "stops": stops, "wall_s": time.perf_counter() - t_start,
    }


def plot(result: dict, path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no PNG", file=sys.stderr)
        return False
    rows = [r for r in result["rows"] if not r["wide"]]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for m in sorted({r["M"] for r in rows}):
        rs = [r for r in rows if r["M"] == m]
        ax1.plot([r["N"] * 2 ** m for r in rs], [r["cx_B_network"] for r in rs], "o-", label=f"M={m}")
        ex = [r for r in rs if r["aer_s_per_update"] is not None]
        if ex:
            ax2.semilogy([r["qubits"] for r in ex], [r["aer_s_per_update"] for r in ex], "o-", label=f"M={m}, K=2")
    wide = [r for r in result["rows"] if r["wide"] and r["aer_s_per_update"] is not None]
    if wide:
        ax2.semilogy([r["qubits"] for r in wide], [r["aer_s_per_update"] for r in wide], "ks--",
                     label=f"wide: N={wide[0]['N']}, M=1, K=q-2N")
    c = result["cx_fit_constant"]
    if c is not None and rows:
        xs = np.array([0, max(r["N"] * 2 ** r["M"] for r in rows)])
        ax1.plot(xs, c * xs, "k--", label=f"{c:.2f}·N·2^M")
    ax1.set(xlabel="N·2^M", ylabel="CX of B without the belief block", title="CX(B) vs N·2^M")
    ax2.set(xlabel="qubits", ylabel="Aer seconds per belief update", title="Aer belief updates")
    for ax in (ax1, ax2):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
    return True


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--replot", metavar="JSON", help="only redraw the PNG of an earlier run's JSON (next to it)")
    p.add_argument("--quick", action="store_true", help="N <= 4, small Aer runs (well under a minute)")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--out", default="out", help="folder for bench_scaling.json and .png (default out/)")
    p.add_argument("--m", default="1,2,3,4", help="comma-separated M values (default 1,2,3,4)")
    p.add_argument("--n-min", type=int, default=2)
    p.add_argument("--n-max", type=int, default=24, help="largest N tried (default 24)")
    p.add_argument("--obs", type=int, default=2, help="observation variables K (default 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--shots", type=int, default=1, help="shots of the per-shot Aer timing (default 1)")
    p.add_argument("--threads", type=int, default=1, help="Aer OpenMP threads (default 1: best on a shared 2-core box)")
    p.add_argument("--samples", type=int, default=3, help="accepted samples per timed belief update (default 3)")
    p.add_argument("--aer-max-qubits", type=int, default=26, help="largest circuit run on Aer (default 26)")
    p.add_argument("--aer-budget-s", type=float, default=60.0,
                   help="stop Aer runs for this M once the next update would take longer (default 60 s)")
    p.add_argument("--wide", default="24,26", help="qubit counts of the extra wide rows (default 24,26; '' for none)")
    p.add_argument("--wide-n", type=int, default=6, help="state variables of the wide rows (default 6)")
    p.add_argument("--wide-concentration", type=float, default=0.1,
                   help="Dirichlet concentration of the wide rows (default 0.1: nearly deterministic CPTs)")
    p.add_argument("--row-budget-s", type=float, default=60.0, help="stop growing N past this compile+transpile time")
    args = p.parse_args(argv)
    if args.replot:
        src = Path(args.replot)
        return 0 if plot(json.loads(src.read_text()), src.with_suffix(".png")) else 1
    if args.quick:
        args.n_max, args.samples, args.row_budget_s, args.wide = min(args.n_max, 4), 2, 20.0, ""
    ms = [int(x) for x in args.m.split(",")]
    rows: list[dict] = []
    stops: list[dict] = []
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    def report(row: dict) -> None:
        rows.append(row)
        print(f"M={row['M']} N={row['N']:2d} K={row['K']:2d} qubits={row['qubits']:2d} cx_B={row['cx_B']:7d} "
              f"(network {row['cx_B_network']:5d}) cx_G={row['cx_G']:7d} compile {row['compile_s']:.2f}s "
              f"transpile {row['transpile_s']:.2f}s"
              + (f" aer {row['aer_s_per_shot']:.3f} s/shot {row['aer_s_per_update']:.2f} s/update"
                 if row["aer_s_per_update"] is not None else ""), file=sys.stderr, flush=True)
        write_text(out / "bench_scaling.json", json.dumps(summary(rows, stops, args, t_start), indent=1))

    for m in ms:
        state = {"on": True, "n": args.n_min}

        def run_aer(qubits: int, m=m, state=state) -> bool:
            if state["on"] and qubits > args.aer_max_qubits:
                state["on"] = False
                stops.append({"M": m, "N": state["n"], "what": "aer", "reason": (
                    f"{qubits} qubits > --aer-max-qubits {args.aer_max_qubits}: the statevector alone needs "
                    f"{16 * 2 ** qubits / 2 ** 30:.2f} GiB and each gate sweeps all of it")})
            return state["on"]

        for n in range(args.n_min, args.n_max + 1):
            state["n"] = n
            row = measure_row(n, m, args.obs, args, run_aer)
            report(row)
            # the next N adds 2 qubits (twice the amplitudes per gate) and doubles the belief block's CX
            if state["on"] and row["aer_s_per_update"] is not None and 4 * row["aer_s_per_update"] > args.aer_budget_s:
                state["on"] = False
                stops.append({"M": m, "N": n + 1, "what": "aer", "reason": (
                    f"one belief update at {row['qubits']} qubits took {row['aer_s_per_update']:.1f} s; the next N "
                    f"(2 more qubits, twice the belief block's CX) would take ~4x that > --aer-budget-s "
                    f"{args.aer_budget_s:g}")})
            if row["compile_s"] + row["transpile_s"] > args.row_budget_s:
                stops.append({"M": m, "N": n + 1, "what": "compile", "reason": (
                    f"compile + transpile took {row['compile_s'] + row['transpile_s']:.0f} s > --row-budget-s "
                    f"{args.row_budget_s:g} (the belief block alone has 2^N - 1 - N = {row['cx_belief']} CX)")})
                break
    for q in (int(x) for x in args.wide.split(",") if x.strip()):
        k = max(1, q - 2 * args.wide_n - 1)  # binary variables: 2N + K qubits, plus S_0's ancilla if it pays
        while 2 * args.wide_n + k + wants_ancilla(2 * args.wide_n + k) < q:
            k += 1
        report(measure_row(args.wide_n, 1, k, args, lambda qubits: qubits <= args.aer_max_qubits,
                           concentration=args.wide_concentration, likely=True))
    result = summary(rows, stops, args, t_start)
    write_text(out / "bench_scaling.json", json.dumps(result, indent=1))
    result["png"] = str(out / "bench_scaling.png") if plot(result, out / "bench_scaling.png") else None
    if args.json:
        print(json.dumps(result))
    else:
        def f(x):
            return "n/a" if x is None else f"{x:.3f}"

        print(f"CX(B) network part ≈ {f(result['cx_fit_constant'])} · N · 2^M (R² {f(result['cx_fit_r2'])}); "
              f"with the belief block {f(result['cx_fit_constant_total'])} (R² {f(result['cx_fit_r2_total'])})")
        print(f"largest circuit executed on Aer: {result['largest_aer_qubits']} qubits")
        for s in stops:
            print(f"stopped {s['what']} at M={s['M']} N={s['N']}: {s['reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
