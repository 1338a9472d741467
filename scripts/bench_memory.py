#!/usr/bin/env python
"""Peak memory of Aer episodes: does an executor's memory grow with the episode's length?

For each problem, one quantum agent on Aer (``make_agent("quantum", ddn, backend="aer")``,
``run_agents``) plays one episode of 40 and one of 400 steps, each in a fresh Python process so
the peaks do not mix (two such processes at a time). The peak is the process's peak resident set
size (``resource.getrusage`` ``ru_maxrss``: imports, compiled circuits, Aer's own buffers,
everything), read at the end of the episode. ``ratio_to_40`` is a row's peak over the 40-step peak of the same problem; the goal
is at most 1.2: what the executor keeps is bounded (docs/quantum.md, "What the executors keep in
memory"), so a long episode costs time, not memory.

``--json PATH`` writes ``{"rows": [{problem, steps, peak_rss_mib, ratio_to_40, wall_s, ...}],
"settings": ..., "goal": ...}``; ``--quick`` runs tiger only (seconds).
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

PROBLEMS = ("tiger", "4x3.95")
STEPS = (40, 400)
SETTINGS = {"agent": "quantum", "backend": "aer", "horizon": 1, "samples": 3, "runs": 1, "seed": 0}
GOAL = 1.2


def measure(problem: str, steps: int) -> dict:
    """One episode in this process; the process's peak RSS at its end (MiB)."""
    import qbrl
    from qbrl.experiments import make_agent, run_agents

    ddn = qbrl.load(problem)
    agent = make_agent("quantum", ddn, backend="aer", horizon=SETTINGS["horizon"], samples=SETTINGS["samples"])
    start = time.perf_counter()
    run_agents([agent], runs=SETTINGS["runs"], steps=steps, seed=SETTINGS["seed"])
    wall = time.perf_counter() - start
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    exe = agent.planner.estimator.executor
    row = {"problem": problem, "steps": steps, "peak_rss_mib": round(peak_kib / 1024, 1),
           "wall_s": round(wall, 2), "fast_path": bool(getattr(exe, "fast_path", False))}
    asm = getattr(getattr(exe, "simulator", None), "_qbrl_assembled", None)
    if asm is not None:
        row["assembled_cache"] = {"entries": len(asm), "est_mib": round(asm.nbytes / 2**20, 1),
                                  "bound_mib": round(asm.max_bytes / 2**20, 1), "evictions": asm.evictions,
                                  "hits": asm.hits, "misses": asm.misses}
    return row


def run_fresh(problem: str, steps: int) -> dict:
    out = subprocess.run([sys.executable, __file__, "--one", problem, str(steps)], check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", metavar="PATH", help="write the rows as JSON to PATH")
    ap.add_argument("--quick", action="store_true", help="tiger only")
    ap.add_argument("--one", nargs=2, metavar=("PROBLEM", "STEPS"), help=argparse.SUPPRESS)
    ap.add_argument("--cache-mib", type=float, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one:
        if args.cache_mib is not None:  # for sizing the default bound
            import qbrl.quantum.aer as aer

            aer.ASSEMBLED_CACHE_BYTES = int(args.cache_mib * 2**20)
        print(json.dumps(measure(args.one[0], int(args.one[1]))))
        return 0
    start = time.perf_counter()
    jobs = [(p, n) for p in (PROBLEMS[:1] if args.quick else PROBLEMS) for n in STEPS]
    # two fresh processes at a time, longest first (each reads only its own peak)
    with ThreadPoolExecutor(max_workers=2) as pool:
        done = dict(zip(sorted(jobs, key=lambda j: -j[1]),
                        pool.map(lambda j: run_fresh(*j), sorted(jobs, key=lambda j: -j[1]))))
    rows = []
    for problem, steps in jobs:
        row = done[(problem, steps)]
        row["ratio_to_40"] = round(row["peak_rss_mib"] / done[(problem, STEPS[0])]["peak_rss_mib"], 3)
        rows.append(row)
        print(f"{problem:>8} {steps:>4} steps: peak RSS {row['peak_rss_mib']:7.1f} MiB "
              f"(x{row['ratio_to_40']:.2f} of 40 steps) in {row['wall_s']:.1f} s", file=sys.stderr)
    import qiskit
    import qiskit_aer

    report = {"rows": rows, "settings": SETTINGS, "goal": {"max_ratio_to_40": GOAL,
              "met": all(r["ratio_to_40"] <= GOAL for r in rows)},
              "measure": "peak resident set size of a fresh process (resource.getrusage ru_maxrss)",
              "machine": {"python": platform.python_version(), "qiskit": qiskit.__version__,
                          "qiskit_aer": qiskit_aer.__version__, "platform": platform.platform()},
              "wall_s": round(time.perf_counter() - start, 1)}
    text = json.dumps(report, indent=1)
    if args.json:
        Path(args.json).write_text(text + "\n")
    else:
        print(text)
    return 0 if report["goal"]["met"] else 1


if __name__ == "__main__":
    sys.exit(main())
