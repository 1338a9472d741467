"""Statistics for the advantage map (:mod:`qbrl.experiments.advantage`) that a referee accepts.

The law is log(ratio) = intercept + slope · log(omega_eff), weighted least squares over the ideal
rows with the conventions of :func:`~qbrl.experiments.advantage.fit_law` (:func:`law_points`).
Around it: the raw and the χ²-scaled standard errors with the goodness-of-fit p-value
(:func:`wls_fit`), a bootstrap over rows (:func:`bootstrap_slope`), the slope on sub-ranges of
omega_eff (:func:`slope_by_range`), the √ law with the slope fixed at 1/2 (:func:`half_law`),
held-out prediction (:func:`out_of_sample`) and normalised residuals (:func:`pulls`).

For the paired reward differences: a named test (:func:`paired_test`: exact sign-flip
permutation test, with the t-test beside it), multiple-testing corrections (:func:`holm`,
:func:`benjamini_hochberg`, :func:`correct_reward_differences`) and Student-t intervals for the
small-n Aer rows (:func:`mean_interval`). Every function returns plain JSON-ready values.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Callable, Iterable, Sequence

import numpy as np
from scipy import stats

from .summary import Estimate

__all__ = ["wls_fit", "law_points", "law_fit", "bootstrap_slope", "slope_by_range", "half_law", "out_of_sample",
           "pulls", "holm", "benjamini_hochberg", "adjusted_pvalues", "paired_test", "correct_reward_differences",
           "mean_interval"]

DEFAULT_RANGES = ((1.0, 16.0), (16.0, math.inf), (1.0, 64.0), (64.0, math.inf), (1.0, math.inf))
_TOL = 1e-9  # omega_eff = 16.000000000000007 and 63.99999999999996 sit on their boundaries


def _f(v) -> float | None:
    """A JSON float (None for missing, nan or inf)."""
    return None if v is None or not math.isfinite(float(v)) else float(v)


def wls_fit(x, y, sigma, *, slope: float | None = None) -> dict:
    """Weighted least squares of ``y`` on ``x`` with weights 1/sigma² (``slope`` given: the
    intercept only). ``*_sem`` are the raw standard errors (the error bars taken at face value),
    ``*_sem_scaled`` those times sqrt(max(χ²/dof, 1)); ``p_value`` is the χ² survival probability
    at ``dof`` (goodness of fit: small = scatter beyond the error bars or a wrong model); ``cov``
    is the raw covariance of (intercept, slope)."""
    x, y, s = (np.asarray(v, dtype=float).ravel() for v in (x, y, sigma))
    n, k = x.size, 1 if slope is not None else 2
    out = {"slope": _f(slope), "slope_sem": None, "intercept": None, "intercept_sem": None, "chi2": None,
           "dof": max(n - k, 0), "chi2_dof": None, "p_value": None, "slope_sem_scaled": None,
           "intercept_sem_scaled": None, "cov": None, "points": int(n)}
    if n < k:
        return out
    w = 1.0 / s**2
    if slope is not None:
        a = float(np.sum(w * (y - slope * x)) / np.sum(w))
        cov = np.array([[1.0 / np.sum(w), 0.0], [0.0, 0.0]])
        beta = np.array([a, float(slope)])
    else:
        X = np.stack([np.ones_like(x), x], axis=1)
        A = X.T @ (w[:, None] * X)
        if np.linalg.cond(A) > 1e12:  # one distinct x: no slope
            return out
        cov = np.linalg.inv(A)
        beta = cov @ (X.T @ (w * y))
    chi2 = float(np.sum(w * (y - beta[0] - beta[1] * x) ** 2))
    dof = n - k
    chi2_dof = chi2 / dof if dof > 0 else None
    scale = math.sqrt(max(chi2_dof, 1.0)) if chi2_dof is not None else 1.0
    out.update(intercept=float(beta[0]), intercept_sem=math.sqrt(cov[0, 0]), chi2=chi2, chi2_dof=chi2_dof,
               p_value=float(stats.chi2.sf(chi2, dof)) if dof > 0 else None,
               intercept_sem_scaled=math.sqrt(cov[0, 0]) * scale, cov=cov.tolist())
    if slope is None:
        out.update(slope=float(beta[1]), slope_sem=math.sqrt(cov[1, 1]), slope_sem_scaled=math.sqrt(cov[1, 1]) * scale)
    return out


def _in(p: str, exclude) -> bool:
    return exclude(p) if callable(exclude) else p in exclude


def law_row(row: dict, schedule: str) -> bool:
    """Whether the law fits ``row``: an ideal row with a cost ratio for ``schedule`` and omega_eff > 1."""
    return row["backend"] == "ideal" and bool(row["cost_ratio"].get(schedule)) and row["omega_eff"] > 1.0


def law_sigma(ratios: Sequence[float], sems: Sequence[float | None]) -> np.ndarray:
    """The law's sigma of each point: the ratio's relative s.e.m.; points without one get the
    median of the others (else 0.1); floor 1e-3."""
    rel = np.array([e / r if e else np.nan for r, e in zip(ratios, sems)], dtype=float)
    fill = np.nanmedian(rel) if np.any(np.isfinite(rel)) else 0.1
    return np.maximum(np.where(np.isfinite(rel) & (rel > 0), rel, fill), 1e-3)


def law_points(rows: Sequence[dict], *, schedule: str = "exponential",
               exclude: Iterable[str] | Callable[[str], bool] = ()) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
    """``(names, x, y, sigma)`` of the law: the ideal rows with a ratio and omega_eff > 1 (less
    the problems in ``exclude``, a set of names or a predicate); x = log omega_eff, y = log ratio,
    sigma = relative s.e.m. (rows without one: the median of the others, else 0.1; floor 1e-3),
    exactly as :func:`~qbrl.experiments.advantage.fit_law` (:func:`law_row`, :func:`law_sigma`)."""
    ex = exclude if callable(exclude) else set(exclude)
    pts = [(r["problem"], r["omega_eff"], r["cost_ratio"][schedule], r["cost_ratio_sem"].get(schedule))
           for r in rows if law_row(r, schedule) and not _in(r["problem"], ex)]
    names = [p[0] for p in pts]
    x = np.log(np.array([p[1] for p in pts], dtype=float))
    y = np.log(np.array([p[2] for p in pts], dtype=float))
    return names, x, y, law_sigma([p[2] for p in pts], [p[3] for p in pts])


def law_fit(rows: Sequence[dict], *, schedule: str = "exponential", exclude=(), slope: float | None = None) -> dict:
    """:func:`wls_fit` on :func:`law_points`, with ``schedule`` and ``exclude`` recorded (for :func:`pulls`)."""
    names, x, y, s = law_points(rows, schedule=schedule, exclude=exclude)
    return {**wls_fit(x, y, s, slope=slope), "schedule": schedule,
            "exclude": exclude if callable(exclude) else sorted(set(exclude))}


def _boot_slopes(x, y, s, idx) -> np.ndarray:
    """Closed-form WLS slopes of the resamples ``idx`` (n_boot, n); nan where all x coincide."""
    X, Y, W = x[idx], y[idx], 1.0 / s[idx] ** 2
    S, Sx, Sy = W.sum(1), (W * X).sum(1), (W * Y).sum(1)
    Sxx, Sxy = (W * X * X).sum(1), (W * X * Y).sum(1)
    D = S * Sxx - Sx**2
    ok = D > 1e-12 * S * Sxx
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ok, (S * Sxy - Sx * Sy) / D, np.nan)


def bootstrap_slope(rows: Sequence[dict], *, schedule: str = "exponential", n_boot: int = 2000, seed: int = 0,
                    level: float = 0.95, exclude=()) -> dict:
    """The free law's slope resampling rows with replacement (pairs bootstrap, robust to scatter
    beyond the error bars): ``slope`` (all rows), ``sd`` of the replicates, the percentile interval
    ``low``..``high`` at ``level``; degenerate resamples (one distinct omega_eff) are dropped
    (``n_valid``)."""
    names, x, y, s = law_points(rows, schedule=schedule, exclude=exclude)
    fit = wls_fit(x, y, s)
    out = {"slope": fit["slope"], "sd": None, "low": None, "high": None, "n_boot": int(n_boot), "n_valid": 0,
           "level": level, "points": len(names)}
    if fit["slope"] is None:
        return out
    rng = np.random.default_rng(seed)
    b = _boot_slopes(x, y, s, rng.integers(0, len(x), size=(n_boot, len(x))))
    b = b[np.isfinite(b)]
    if b.size < 2:
        return out
    lo, hi = np.quantile(b, [(1 - level) / 2, (1 + level) / 2])
    out.update(sd=float(b.std(ddof=1)), low=float(lo), high=float(hi), n_valid=int(b.size))
    return out


def _params(problem: str) -> dict[str, str]:
    return dict(re.findall(r"(\w+)=([^,]+)", problem.split(":", 1)[-1]))


def _size_row(problem: str, min_bits: int = 6) -> bool:
    """A ``size``/``size-noisy`` row (cube layout, full mixing) with at least ``min_bits`` bits."""
    p = _params(problem)
    return (problem.startswith("search:") and "layout" not in p and p.get("mix") in ("1.0", "1")
            and p.get("bits", "").isdigit() and int(p["bits"]) >= min_bits)


def slope_by_range(rows: Sequence[dict], *, schedule: str = "exponential", ranges=None) -> list[dict]:
    """The free fit on sub-ranges lo <= omega_eff < hi (``ranges``: (lo, hi) or (label, lo, hi);
    default 1-16, 16-inf, 1-64, 64-inf, 1-inf) and on the ``search:`` size rows (cube layout,
    mix=1.0) with bits >= 6 ("search bits>=6"); fewer than 3 points: slope None."""
    names, x, y, s = law_points(rows, schedule=schedule)
    om = np.exp(x)
    sel = []
    for r in DEFAULT_RANGES if ranges is None else ranges:
        label, lo, hi = r if len(r) == 3 else (f"{r[0]:g} <= omega_eff < {r[1]:g}", *r)
        sel.append((label, (om >= lo * (1 - _TOL)) & (om < hi * (1 - _TOL))))
    if ranges is None:
        sel.append(("search bits>=6", np.array([_size_row(n) for n in names], dtype=bool)))
    out = []
    for label, m in sel:
        fit = wls_fit(x[m], y[m], s[m]) if m.sum() >= 3 else {}
        out.append({"range": label, "points": int(m.sum()), "slope": fit.get("slope"),
                    "slope_sem": fit.get("slope_sem"), "slope_sem_scaled": fit.get("slope_sem_scaled"),
                    "chi2_dof": fit.get("chi2_dof")})
    return out


def half_law(rows: Sequence[dict], *, schedule: str = "exponential") -> dict:
    """The √ law (slope fixed at 1/2): its χ²/dof and p-value, and overhead = exp(-intercept)
    (ratio = sqrt(omega_eff) / overhead) with its s.e.m. raw and scaled (delta method)."""
    fit = law_fit(rows, schedule=schedule, slope=0.5)
    a = fit["intercept"]
    oh = math.exp(-a) if a is not None else None
    return {**{k: fit[k] for k in ("slope", "intercept", "intercept_sem", "intercept_sem_scaled", "chi2", "dof",
                                   "chi2_dof", "p_value", "points")},
            "overhead": oh, "overhead_sem": oh * fit["intercept_sem"] if oh else None,
            "overhead_sem_scaled": oh * fit["intercept_sem_scaled"] if oh else None}


def out_of_sample(rows: Sequence[dict], held_out: Iterable[str] | Callable[[str], bool], *,
                  schedule: str = "exponential") -> list[dict]:
    """Fit the free law without the ``held_out`` problems (names or a predicate), then predict
    each held-out ideal row (omega_eff > 1) from its omega_eff: ratio = exp(a) · omega_eff^b,
    ``predicted_sem`` by the delta method on the log scale with the χ²-scaled covariance, ⊕ the
    row's own s.e.m. (without one: the fit's fill relative error) for the ``pull``.
    ``pull_scaled`` also inflates the row's own error by sqrt(max(χ²/dof, 1)) (the scatter the
    fit itself shows beyond the error bars)."""
    ho = held_out if callable(held_out) else set(held_out)
    fit = law_fit(rows, schedule=schedule, exclude=ho)
    if fit["slope"] is None:
        return []
    chi = max(fit["chi2_dof"] or 1.0, 1.0)
    cov = np.array(fit["cov"]) * chi
    names, x, y, s = law_points(rows, schedule=schedule, exclude=lambda p: not _in(p, ho))
    out = []
    for name, xi, yi, si in zip(names, x, y, s):
        g = np.array([1.0, xi])
        pred = math.exp(fit["intercept"] + fit["slope"] * xi)
        psem = pred * math.sqrt(float(g @ cov @ g))
        meas = math.exp(yi)
        row = next(r for r in rows if r["problem"] == name and r["backend"] == "ideal")
        msem = row["cost_ratio_sem"].get(schedule) or float(si) * meas
        comb, comb_s = math.hypot(psem, msem), math.hypot(psem, msem * math.sqrt(chi))
        out.append({"problem": name, "omega_eff": float(math.exp(xi)), "predicted": pred, "predicted_sem": psem,
                    "measured": meas, "measured_sem": float(msem), "pull": (meas - pred) / comb,
                    "within_2sigma": bool(abs(meas - pred) <= 2 * comb), "pull_scaled": (meas - pred) / comb_s})
    return out


def pulls(rows: Sequence[dict], fit: dict) -> list[dict]:
    """Per point of ``fit`` (a :func:`law_fit` or :func:`~qbrl.experiments.advantage.fit_law`
    result: its ``schedule`` and ``exclude`` pick the points), (y - fitted) / sigma, ordered by
    omega_eff: runs of one sign show systematic structure (curvature) rather than noise."""
    if fit.get("slope") is None:
        return []
    names, x, y, s = law_points(rows, schedule=fit.get("schedule", "exponential"), exclude=fit.get("exclude", ()))
    yf = fit["intercept"] + fit["slope"] * x
    out = [{"problem": n, "omega_eff": float(math.exp(xi)), "log_ratio": float(yi), "fitted": float(fi),
            "sigma": float(si), "pull": float((yi - fi) / si)} for n, xi, yi, fi, si in zip(names, x, y, yf, s)]
    return sorted(out, key=lambda e: e["omega_eff"])


def adjusted_pvalues(pvalues: Sequence[float | None], method: str = "holm") -> list[float | None]:
    """Holm (step-down, family-wise) or Benjamini-Hochberg (step-up, FDR) adjusted p-values;
    None/NaN p-values stay None and do not count in the family size m."""
    p = np.array([np.nan if v is None else float(v) for v in pvalues], dtype=float)
    ok = np.flatnonzero(np.isfinite(p))
    m, adj = ok.size, [None] * len(p)
    if m == 0:
        return adj
    order = ok[np.argsort(p[ok], kind="stable")]
    ps = p[order]
    if method == "holm":
        a = np.maximum.accumulate(np.minimum(1.0, (m - np.arange(m)) * ps))
    elif method in ("bh", "fdr", "benjamini-hochberg"):
        a = np.minimum.accumulate(np.minimum(1.0, m * ps / np.arange(1, m + 1))[::-1])[::-1]
    else:
        raise ValueError(f"unknown method {method!r}: 'holm' or 'bh'")
    for i, v in zip(order, a):
        adj[i] = float(v)
    return adj


def holm(pvalues: Sequence[float | None], alpha: float = 0.05) -> list[bool]:
    """Holm's step-down rejections at family-wise error ``alpha`` (None/NaN: not rejected)."""
    return [a is not None and a <= alpha for a in adjusted_pvalues(pvalues, "holm")]


def benjamini_hochberg(pvalues: Sequence[float | None], q: float = 0.05) -> list[bool]:
    """Benjamini-Hochberg step-up rejections at false discovery rate ``q`` (None/NaN: not rejected)."""
    return [a is not None and a <= q for a in adjusted_pvalues(pvalues, "bh")]


def paired_test(differences: Sequence[float], *, n_random: int = 20000, seed: int = 0) -> dict:
    """Is the mean of paired per-run differences zero? The primary test (``test``, ``p_value``)
    is the two-sided sign-flip permutation test on the mean: exact over all 2^n sign flips for
    n <= 16, else ``n_random`` seeded random flips (p = (1 + hits) / (1 + n_random)). It assumes
    only that each difference is symmetric about 0 under H0 (no normality: right for 2-8 runs).
    The one-sample t-test (``t``, ``p_t``, ``df`` = n - 1) is reported beside it. Non-finite
    values are dropped; n < 2 or zero variance: p None."""
    d = np.array([v for v in differences if v is not None and math.isfinite(v)], dtype=float)
    e = Estimate.of(d.tolist())
    n = int(d.size)
    out = {"test": "sign-flip", "n": n, "mean": _f(e.mean), "sem": _f(e.sem), "t": None, "p_t": None,
           "p_sign_flip": None, "p_value": None, "df": n - 1 if n else None, "exact": n <= 16}
    if n < 2 or not e.sem > 0:
        return out
    t = stats.ttest_1samp(d, 0.0)
    obs = abs(d.sum()) * (1 - 1e-12)
    if n <= 16:
        signs = np.array(list(itertools.product((1.0, -1.0), repeat=n)))
        p = float(np.mean(np.abs(signs @ d) >= obs))
    else:
        signs = np.random.default_rng(seed).choice((-1.0, 1.0), size=(n_random, n))
        p = float((1 + np.sum(np.abs(signs @ d) >= obs)) / (1 + n_random))
    out.update(t=float(t.statistic), p_t=float(t.pvalue), p_sign_flip=p, p_value=p)
    return out


def correct_reward_differences(rows: Sequence[dict], *, alpha: float = 0.05, method: str = "holm") -> dict:
    """Multiple-testing correction over every row's ``reward_difference[name]["p_value"]`` (one
    family: all rows and comparisons with a finite p): Holm (family-wise ``alpha``) or "bh"
    (false discovery rate ``alpha``); returns the surviving differences with adjusted p."""
    tests = [(r, name, d) for r in rows for name, d in (r.get("reward_difference") or {}).items()
             if _f(d.get("p_value")) is not None]
    adj = adjusted_pvalues([d["p_value"] for _, _, d in tests], method)
    sig = [{"problem": r["problem"], "backend": r.get("backend"), "comparison": name, "mean": d.get("mean"),
            "sem": d.get("sem"), "p_value": float(d["p_value"]), "p_adjusted": a}
           for (r, name, d), a in zip(tests, adj) if a <= alpha]
    return {"method": method, "alpha": alpha, "tests": len(tests), "significant": sig}


def mean_interval(values: Sequence[float] | Estimate, *, level: float = 0.95) -> dict:
    """Mean, s.e.m. and the Student-t interval mean ± t_{dof}((1+level)/2) · sem with dof = n - 1
    stated (``values``: the per-run values, or an :class:`Estimate`); n < 2: no interval."""
    e = values if isinstance(values, Estimate) else Estimate.of([float(v) for v in values])
    out = {"mean": _f(e.mean), "sem": _f(e.sem), "dof": e.n - 1 if e.n else None, "low": None, "high": None,
           "level": level, "n": e.n, "t_crit": None, "method": "Student t"}
    if e.n < 2 or not math.isfinite(e.sem):
        return out
    tc = float(stats.t.ppf((1 + level) / 2, e.n - 1))
    out.update(low=e.mean - tc * e.sem, high=e.mean + tc * e.sem, t_crit=tc)
    return out
