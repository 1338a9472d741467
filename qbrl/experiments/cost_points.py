"""Cost per accepted sample against P(e): the measurement behind figure type 1.

Used by ``qbrl reproduce`` (so it works from an installed package) and by ``scripts/bench_aer.py``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from ..problems.synthetic import evidence_chain
from ..quantum import Exponential, Fixed, Optimal, Warm, cost_limit, rejection_sample
from ..stats import SamplingStats

__all__ = ["METHODS", "RUNS_PER_POINT", "cost_points", "chain"]

METHODS = {
    "classical": lambda p: Fixed(0),
    "exponential": lambda p: Exponential(),
    "warm": lambda p: Warm(),
    "optimal": lambda p: Optimal(p_estimate=p),
}

chain = evidence_chain  # S → S' → O with P(O=1) = p
RUNS_PER_POINT = 4  # independent runs of `accepted` samples per (method, p): their spread gives the s.e.


def cost_points(ps: Sequence[float], accepted: int, rng: np.random.Generator, backend: str,
                log: Callable[[str], None]) -> list[dict]:
    """Queries per accepted sample with its standard error, per (method, p), from :data:`RUNS_PER_POINT` runs."""
    points = []
    for p in ps:
        d = chain(p)
        for method, make in METHODS.items():
            t0 = time.perf_counter()
            # independent runs of `accepted` samples each: the spread between runs gives the s.e.
            runs = [rejection_sample(d, [0.5, 0.5], 0, 1, accepted=accepted, schedule=make(p),
                                     backend=backend, rng=rng)[1] for _ in range(RUNS_PER_POINT)]
            per = np.array([s.queries / s.accepted for s in runs])
            tot = sum(runs, start=SamplingStats())
            points.append({
                "method": method, "p": p, "queries_per_accepted": tot.queries / tot.accepted,
                "stderr": float(per.std(ddof=1) / math.sqrt(len(per))), "limit": cost_limit(p), "runs": RUNS_PER_POINT,
                "accepted": tot.accepted, "shots": tot.shots, "jobs": tot.sampler_jobs,
                "max_k": max(tot.k_counts), "wall_s": time.perf_counter() - t0,
            })
            log(f"  p={p:<6} {method:<12} {points[-1]['queries_per_accepted']:9.2f} queries/sample "
                f"(C* {cost_limit(p):7.2f})  {points[-1]['wall_s']:.2f}s")
    return points
