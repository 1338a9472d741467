"""The verdict of the advantage map: every estimator's cost in every unit, the best classical
estimator, "quantum wins / loses / tie" per unit, the reward tests and the law's statistics.

Used by :mod:`qbrl.experiments.advantage` (one row per problem) and ``qbrl advantage`` (the
map's summaries). The estimators (``docs/nomenclature.md``): rejection (``classical`` agent),
likelihood weighting (``weighted``), the evidence-aware proposal (``proposal``), the exact
filter (``filter``) and the quantum sampler. The verdict in *queries* compares the quantum
sampler's queries per accepted sample with the fewest queries per effective sample among the
classical samplers (the exact filter spends none: it needs the CPT values and the whole belief);
in *operations* it compares the quantum sampler's executed CX per sample with the fewest
evaluations per effective sample among all four classical estimators.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np

from ..problems.bundled import bundled_file
from .advantage_stats import (
    adjusted_pvalues,
    bootstrap_slope,
    correct_reward_differences,
    half_law,
    law_fit,
    mean_interval,
    out_of_sample,
    paired_test,
    pulls,
    slope_by_range,
)
from .summary import Estimate

__all__ = ["CLASSICAL", "QUERY_ESTIMATORS", "verdict_of", "verdict_summary", "correct_rewards", "statistics",
           "held_out"]

# the classical belief updates the verdict compares with: agent kind -> name in the rows
CLASSICAL = {"classical": "rejection", "weighted": "weighting", "proposal": "proposal", "filter": "exact"}
QUERY_ESTIMATORS = ("rejection", "weighting", "proposal")  # those that spend generative draws


def _est(x: Iterable[float]) -> Estimate:
    return Estimate.of([float(v) for v in x])


def _num(e: Estimate) -> float | None:
    return None if e.n == 0 or not math.isfinite(e.mean) else float(e.mean)


def _sem(e: Estimate) -> float | None:
    return None if e.n < 2 or not math.isfinite(e.sem) else float(e.sem)


def _difference(values: np.ndarray, e: Estimate) -> dict:
    """A paired reward difference: mean, s.e.m., the sign-flip test's p (``paired_test``) and,
    until the map corrects for multiple tests (:func:`correct_rewards`), ``significant`` False."""
    test = paired_test([float(v) for v in values])
    return {"mean": _num(e), "sem": _sem(e), "p_value": test["p_value"], "test": "sign-flip permutation (exact)",
            "p_t": test["p_t"], "significant": False}


def correct_rewards(rows: list[dict], *, alpha: float = 0.05) -> dict:
    """Holm's correction over every reward difference of the map (all rows, all comparisons) of
    the exact sign-flip test: sets each entry's ``significant`` and ``p_adjusted``; returns the
    summary, with the smallest p the sign-flip test can give at the map's run counts (2 / 2^n)
    and, for comparison, Holm over the t-test's p (which assumes normal differences)."""
    out = correct_reward_differences(rows, alpha=alpha, method="holm")
    t_rows = [{**r, "reward_difference": {k: {**d, "p_value": d.get("p_t")} for k, d in r["reward_difference"].items()}}
              for r in rows]
    t_out = correct_reward_differences(t_rows, alpha=alpha, method="holm")
    out["t_test_holm"] = {"tests": t_out["tests"], "significant": t_out["significant"]}
    runs = sorted({int(r["runs"]) for r in rows})
    out["smallest_sign_flip_p"] = {str(n): 2.0 / 2 ** n for n in runs}
    keyed = {(e["problem"], e.get("backend"), e["comparison"]): e for e in out["significant"]}
    entries = [(r, k, d) for r in rows for k, d in r["reward_difference"].items()]
    adjusted = adjusted_pvalues([d.get("p_value") for _, _, d in entries], method="holm")
    for (r, k, d), p_adj in zip(entries, adjusted):
        d["p_adjusted"] = p_adj
        d["significant"] = (r["problem"], r.get("backend"), k) in keyed
    return out


def _interval_verdict(values: np.ndarray) -> tuple[str, dict]:
    """'quantum wins' if the Student-t 95 % interval of the paired per-run ratio (best classical
    cost / quantum cost) lies above 1, 'quantum loses' if below, else 'tie'."""
    v = [float(x) for x in values if np.isfinite(x)]
    if not v:
        return "tie", {"mean": None, "n": 0}
    iv = mean_interval(v)
    low, high = iv["low"], iv["high"]
    if low is None or high is None:  # one run: no interval
        low = high = iv["mean"]
    word = "quantum wins" if low > 1 else "quantum loses" if high < 1 else "tie"
    return word, {k: iv[k] for k in ("mean", "sem", "dof", "low", "high", "n")}


def verdict_of(samples: int, get: dict, qexp) -> dict:
    """``cost``, ``cost_fixed_budget``, ``best_classical`` and ``verdict`` of one row: ``get`` maps
    ``(protocol, agent, schedule)`` to the row's :class:`~qbrl.experiments.advantage.Series`,
    ``qexp`` is the quantum (exponential) agent's, ``samples`` is l.

    ``cost[estimator]`` = {queries, evaluations, cx} per accepted or effective sample under the
    samples protocol (the weighted samplers stop at ESS >= l, which favours them slightly:
    heavy-tailed weights reach the target at lucky moments); ``cost_fixed_budget[estimator]`` =
    queries per effective sample of the budget protocol's fixed ceil(l / P̂) draws per update, Σ
    over a run (no stop rule; note that these agents plan their own trees and walk their own
    belief trajectories, so the two protocols meet different P(o | b, a)). The verdict uses
    ``cost``.
    """
    per: dict[str, dict[str, np.ndarray | None]] = {}
    for kind, name in CLASSICAL.items():
        ser = get[("samples", kind, "")]
        if name == "exact":
            per[name] = {"queries": None, "evaluations": ser.exact_per_sample(samples), "cx": None}
        else:
            per[name] = {"queries": ser.per_effective("queries"), "evaluations": ser.per_effective("evaluations"),
                         "cx": None}
    per["quantum"] = {"queries": qexp.per_effective("queries"), "evaluations": None, "cx": qexp.per_effective("cx")}
    cost = {e: {u: (None if v is None else _num(_est(v))) for u, v in units.items()} for e, units in per.items()}
    by_q = min(QUERY_ESTIMATORS, key=lambda e: cost[e]["queries"] if cost[e]["queries"] is not None else math.inf)
    by_ops = min(CLASSICAL.values(), key=lambda e: cost[e]["evaluations"] if cost[e]["evaluations"] is not None
                 else math.inf)
    wq, q_iv = _interval_verdict(per[by_q]["queries"] / per["quantum"]["queries"])
    wo, o_iv = _interval_verdict(per[by_ops]["evaluations"] / per["quantum"]["cx"])
    fixed = {name: _num(_est(get[("budget", kind, "")].per_effective("queries")))
             for kind, name in (("classical", "rejection"), ("weighted", "weighting"), ("proposal", "proposal"))}
    fixed["quantum"] = _num(_est(get[("budget", "quantum", "exponential")].per_effective("queries")))
    return {
        "cost": cost,
        "cost_fixed_budget": fixed,
        "best_classical": {"estimator": by_q, "queries": cost[by_q]["queries"], "evaluations": cost[by_q]["evaluations"],
                           "by_operations": {"estimator": by_ops, "evaluations": cost[by_ops]["evaluations"]}},
        "verdict": {"queries": wq, "operations": wo, "queries_ratio": q_iv, "operations_ratio": o_iv,
                    "against": {"queries": by_q, "operations": by_ops},
                    "rule": "paired per-run ratio best classical / quantum; Student-t 95 % interval above 1: "
                            "quantum wins, below 1: quantum loses, else tie"},
    }


def is_file(problem: str) -> bool:
    """A problem read from a file: a ``.pomdp``/``.pomdpx`` path or a shipped file's name."""
    return problem.lower().endswith((".pomdp", ".pomdpx")) or bundled_file(problem) is not None


def held_out(problem: str) -> bool:
    """Rows the law is not fitted on, so that it predicts them out of sample: the flat sparse
    POMDPs, problem files (by path or shipped name) and the families built against the classical
    baselines."""
    return problem.startswith(("sparse:", "static:", "parity:", "needle:")) or is_file(problem)


def statistics(rows: Sequence[dict], *, schedule: str = "exponential", seed: int = 0) -> dict:
    """What a referee asks of the law (:mod:`qbrl.experiments.advantage_stats`): the free fit on
    the tuning rows with its own χ² and p-value, a bootstrap interval of the slope over rows, the
    slope on sub-ranges, the slope-½ law with its own χ², out-of-sample predictions of the
    held-out rows (:func:`held_out`) and the pulls of every fitted row."""
    fit = law_fit(rows, schedule=schedule, exclude=held_out)
    return {
        "fit": {k: v for k, v in fit.items() if k not in ("cov", "exclude")},
        "bootstrap": bootstrap_slope(rows, schedule=schedule, seed=seed),
        "by_range": slope_by_range(rows, schedule=schedule),
        "half_law": half_law(rows, schedule=schedule),
        "out_of_sample": out_of_sample(rows, held_out, schedule=schedule),
        "pulls": pulls(rows, fit),
        "held_out": sorted({r["problem"] for r in rows if held_out(r["problem"])}),
    }


def verdict_summary(rows: Sequence[dict]) -> dict:
    """Per family (the spec prefix, 'bundled' or 'file'): rows, how many the quantum sampler wins,
    ties and loses in queries and in operations, and which classical estimator is best."""
    out: dict[str, dict] = {}
    for r in rows:
        p = r["problem"]
        fam = p.split(":")[0] if ":" in p else ("file" if is_file(p) else "bundled")
        if r["backend"] != "ideal":
            fam += " (aer)"
        f = out.setdefault(fam, {"rows": 0, "queries": {}, "operations": {}, "best_queries": {}, "best_operations": {},
                                 "max_queries_ratio": None})
        f["rows"] += 1
        for unit in ("queries", "operations"):
            w = r["verdict"][unit]
            f[unit][w] = f[unit].get(w, 0) + 1
        bq, bo = r["best_classical"]["estimator"], r["best_classical"]["by_operations"]["estimator"]
        f["best_queries"][bq] = f["best_queries"].get(bq, 0) + 1
        f["best_operations"][bo] = f["best_operations"].get(bo, 0) + 1
        m = r["verdict"]["queries_ratio"].get("mean")
        if m is not None and (f["max_queries_ratio"] is None or m > f["max_queries_ratio"]["mean"]):
            f["max_queries_ratio"] = {"problem": p, "mean": m}
    return out


