"""Plot functions for the paper's four figure types (§5): each takes an ``ax`` and data.

They never create figures or decide file names (the caller does), and import no plotting
library themselves: ``ax`` is any matplotlib ``Axes``.

1. :func:`plot_sampling_cost` — queries per accepted sample vs acceptance probability P(e),
   linear or log-log with O(1/P) and O(1/sqrt P) reference lines (paper Fig. 2 a/b).
2. :func:`plot_difference` with cumulative reward differences quantum − classical under a fixed
   query budget (paper Figs. 3, 6a); :func:`paired_cumulative_difference` makes the data.
3. :func:`plot_difference` with cumulative query differences under fixed effective samples
   (paper Fig. 6b).
4. :func:`plot_cost_vs_reward` — cumulative cost vs cumulative reward, binned by
   :func:`bin_means` (equal-width bins, each coordinate averaged within its bin; paper Fig. 7).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "bin_means", "paired_cumulative_difference", "plot_sampling_cost", "plot_difference",
    "plot_cost_vs_reward",
]


def bin_means(x: Any, y: Any, *, bins: int = 12, range: tuple[float, float] | None = None,
              min_count: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Equal-width bins over ``x``; per non-empty bin the mean x, mean y and count.

    ``range`` defaults to (min x, max x); the last bin is closed on the right. Bins with fewer
    than ``min_count`` points are dropped. Returns ``(x_mean, y_mean, count)``, ordered by bin.
    """
    x, y = np.asarray(x, dtype=float).reshape(-1), np.asarray(y, dtype=float).reshape(-1)
    if x.shape != y.shape:
        raise ValueError(f"x and y must have the same length, got {x.size} and {y.size}")
    if isinstance(bins, bool) or int(bins) != bins or bins < 1:
        raise ValueError(f"bins must be a positive int, got {bins!r}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError("x and y must be finite")
    if x.size == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0, dtype=int)
    lo, hi = (float(x.min()), float(x.max())) if range is None else map(float, range)
    if not hi >= lo:
        raise ValueError(f"range must be (low, high) with low <= high, got {(lo, hi)}")
    keep = (x >= lo) & (x <= hi)
    x, y = x[keep], y[keep]
    width = (hi - lo) / bins
    idx = np.zeros(x.size, dtype=int) if width == 0 else np.minimum(((x - lo) / width).astype(int), bins - 1)
    count = np.bincount(idx, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = np.bincount(idx, weights=x, minlength=bins) / count
        ym = np.bincount(idx, weights=y, minlength=bins) / count
    ok = count >= max(int(min_count), 1)
    return xm[ok], ym[ok], count[ok]


def paired_cumulative_difference(a: Any, b: Any) -> np.ndarray:
    """Per run, the cumulative sum over steps of ``a − b``; inputs ``(runs, steps)``, paired by run."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape or a.ndim != 2:
        raise ValueError(f"need two (runs, steps) arrays of one shape, got {a.shape} and {b.shape}")
    return np.cumsum(a - b, axis=1)


def plot_sampling_cost(ax, points: Sequence[Mapping[str, Any]], *, log: bool = False,
                       methods: Sequence[str] | None = None, limit: bool = True,
                       labels: Mapping[str, str] | None = None) -> None:
    """Figure type 1: queries per accepted sample vs P(e), one line per ``method``.

    ``points`` are dicts with ``method``, ``p``, ``queries_per_accepted`` and optionally
    ``stderr`` and ``limit`` (C*(p)), as written by ``scripts/bench_aer.py --json``. With
    ``log`` the axes are log-log and O(1/P), O(1/sqrt P) reference lines (scaled to the
    classical and limit curves at the largest p) are drawn.
    """
    _method_lines(ax, points, methods, dict(labels or {}))
    ps = sorted({float(p["p"]) for p in points})
    lim = {float(p["p"]): float(p["limit"]) for p in points if p.get("limit") is not None}
    if limit and lim:
        ax.plot(sorted(lim), [lim[p] for p in sorted(lim)], "k--", lw=1, label="limit C*(p)")
    if log and ps:
        _reference_lines(ax, ps, lim)
    ax.set_xlabel("acceptance probability P(e)")
    ax.set_ylabel("queries per accepted sample")
    ax.set_title("log-log" if log else "linear")
    ax.legend(fontsize=7)


def _method_lines(ax, points: Sequence[Mapping[str, Any]], methods: Sequence[str] | None,
                  labels: Mapping[str, str]) -> None:
    """One line with error bars per method of figure type 1 (None: every method of ``points``, in
    order of appearance; a method with no points: no line)."""
    if methods is None:
        methods = list(dict.fromkeys(p["method"] for p in points))
    for m in methods:
        pts = sorted((float(p["p"]), float(p["queries_per_accepted"]), float(p.get("stderr") or 0.0))
                     for p in points if p["method"] == m)
        if not pts:
            continue
        ps, cs, es = zip(*pts)
        ax.errorbar(ps, cs, yerr=es, marker="o", ms=4, capsize=2, label=labels.get(m, m))


def _reference_lines(ax, ps: Sequence[float], lim: Mapping[float, float]) -> None:
    """Log-log axes and the O(1/P), O(1/sqrt P) lines, the latter through the limit at the largest p."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    top = ps[-1]
    q0 = lim.get(top, 1.0 / math.sqrt(top))
    ax.plot(ps, [1.0 / p for p in ps], ":", color="grey", label="O(1/P)")
    ax.plot(ps, [q0 * math.sqrt(top / p) for p in ps], "-.", color="grey", label="O(1/sqrt P)")


def plot_difference(ax, t: Any, curves: Mapping[str, Any], *, ylabel: str, title: str = "",
                    band: str | None = "std") -> None:
    """Figure types 2 and 3: mean over runs of each ``(runs, steps)`` array vs ``t``, with a band.

    ``curves`` maps a label to per-run cumulative differences (e.g. from
    :func:`paired_cumulative_difference`). ``band``: ``"std"`` shades ± 1 standard deviation over
    runs, ``"sem"`` ± 1 standard error of the mean, None nothing; say which in the figure. A zero
    line marks no difference.
    """
    if band not in ("std", "sem", None):
        raise ValueError(f"band must be 'std', 'sem' or None, got {band!r}")
    t = np.asarray(t, dtype=float)
    for label, arr in curves.items():
        arr = np.asarray(arr, dtype=float)
        if arr.ndim != 2 or arr.shape[1] != t.size:
            raise ValueError(f"{label}: need (runs, {t.size}) values, got shape {arr.shape}")
        if arr.shape[0] == 0:
            continue
        mean = arr.mean(axis=0)
        line, = ax.plot(t, mean, label=f"{label} ({arr.shape[0]} runs)")
        if band and arr.shape[0] > 1:
            sd = arr.std(axis=0, ddof=1) / (math.sqrt(arr.shape[0]) if band == "sem" else 1.0)
            ax.fill_between(t, mean - sd, mean + sd, color=line.get_color(), alpha=0.2, lw=0)
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_xlabel("time step")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7)


def plot_cost_vs_reward(ax, series: Mapping[str, tuple[Any, Any]], *, bins: int = 12,
                        min_count: int = 1, title: str = "") -> None:
    """Figure type 4: binned cumulative cost (y) vs cumulative reward (x), one line per series.

    Each series is ``(reward, cost)`` arrays over all (run, step) points; bins are equal-width
    over that series' own reward range (:func:`bin_means`), as in the paper.
    """
    for label, (x, y) in series.items():
        xm, ym, _ = bin_means(x, y, bins=bins, min_count=min_count)
        if xm.size:
            ax.plot(xm, ym, marker="o", ms=3, label=label)
    ax.set_xlabel("cumulative reward")
    ax.set_ylabel("cumulative belief-update queries")
    if title:
        ax.set_title(title)
    ax.legend(fontsize=7)


# ------------------------------------------------------------------ the advantage map
def _spec_value(problem: str, key: str) -> str | None:
    """The value of ``key=`` in a family spec such as ``search:bits=6,mix=0.5`` (None if absent)."""
    for part in problem.split(":", 1)[-1].split(","):
        k, _, v = part.partition("=")
        if k.strip() == key:
            return v.strip()
    return None


def _mixing(problem: str) -> float | None:
    """The ``mix=`` of a ``search:`` spec (None for other problems)."""
    v = _spec_value(problem, "mix") if problem.startswith("search:") else None
    return None if v is None else float(v)


OMEGA_EFF = "effective observations Ω_eff = (c_l / q_l)²"


def _omega_errorbar(ax, rows: Sequence[Any], value, sem, **style) -> None:
    """Error bars of ``value(row)`` ± ``sem(row)`` (None: 0) at each row's Ω_eff."""
    ax.errorbar([r["omega_eff"] for r in rows], [value(r) for r in rows], yerr=[sem(r) or 0.0 for r in rows],
                **style)


def _on_aer(row: Mapping[str, Any]) -> bool:
    return row["backend"] != "ideal"


def _ideal_then_aer(items: Sequence[Any], row=lambda item: item):
    """``(aer, group)``: the items of ideal rows, then those of Aer rows (empty groups left out)."""
    for aer in (False, True):
        group = [x for x in items if _on_aer(row(x)) == aer]
        if group:
            yield aer, group


def _backend_style(aer: bool) -> dict[str, Any]:
    """Ideal rows drawn as filled circles, Aer rows as hollow squares."""
    return {"fmt": "s", "mfc": "none"} if aer else {"fmt": "o", "mfc": None}


def _aer_label(label: str, aer: bool) -> str:
    return label + (" (Aer circuits)" if aer else "")


def _log_log_omega(ax, ylabel: str, title: str) -> None:
    """Log-log axes over Ω_eff, their labels, title and legend."""
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(OMEGA_EFF)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=7)


def plot_advantage_ratio(ax, rows: Sequence[Mapping[str, Any]], law: Mapping[str, Any], *,
                         schedule: str = "exponential") -> None:
    """Cost ratio (classical rejection ÷ quantum) vs Ω_eff = (c_l/q_l)², log-log, error bars ± 1
    s.e.m. over runs; ideal and Aer rows, the ceiling (optimal k at the exact P(e)), the fitted law
    and the no-overhead line c_l/q_l = √Ω_eff."""
    measured = [r for r in rows if r["cost_ratio"].get(schedule)]
    xs = [r["omega_eff"] for r in rows if r["omega_eff"] > 0]
    if not xs:
        return
    labels = {False: f"{schedule} search, ideal backend", True: f"{schedule} search, Aer circuits"}
    for aer, group in _ideal_then_aer(measured):
        style = _backend_style(aer)
        _omega_errorbar(ax, group, lambda r: r["cost_ratio"][schedule], lambda r: r["cost_ratio_sem"][schedule],
                        fmt=style["fmt"], ms=5, capsize=2, label=labels[aer], mfc=style["mfc"])
    ceil = [r for r in measured if not _on_aer(r) and r["cost_ratio"].get("ceiling")]
    if ceil:
        _omega_errorbar(ax, ceil, lambda r: r["cost_ratio"]["ceiling"], lambda r: r["cost_ratio_sem"]["ceiling"],
                        fmt="^", ms=4, capsize=2, alpha=0.7, label="ceiling: optimal k given the exact P(e), ideal")
    _law_lines(ax, np.geomspace(min(xs + [1.0]), max(xs) * 1.3, 50), law)
    ax.axhline(1.0, color="grey", lw=0.6)
    _log_log_omega(ax, "cost ratio: classical ÷ quantum queries per sample",
                   "Real cost ratio vs effective |Ω| (error bars: ± 1 s.e.m. over runs)")


def _law_lines(ax, grid: np.ndarray, law: Mapping[str, Any]) -> None:
    """The no-overhead line √Ω_eff and, where fitted, the √ law and the free power law."""
    ax.plot(grid, np.sqrt(grid), "k:", lw=1, label="c_l/q_l = √Ω_eff (no schedule overhead)")
    if law.get("overhead"):
        ax.plot(grid, np.sqrt(grid) / law["overhead"], "k--", lw=1,
                label=f"√ law: √Ω_eff / {law['overhead']:.2f} (fit, slope 1/2)")
    if law.get("slope") is not None:
        ax.plot(grid, np.exp(law["intercept"]) * grid ** law["slope"], "C3-", lw=0.8, alpha=0.7,
                label=f"free fit: slope {law['slope']:.2f} ± {law['slope_sem']:.2f}")


def _noise_group(problem: str) -> str:
    """The legend group of a row in :func:`plot_weighted_ratio`: a ``search:`` row's sensor noise."""
    noise = _spec_value(problem, "noise") if problem.startswith("search:") else None
    return f"search, sensor noise {float(noise):g}" if noise is not None else "other problems"


def plot_weighted_ratio(ax, rows: Sequence[Mapping[str, Any]]) -> None:
    """Ratio against likelihood weighting (weighting's queries per effective sample ÷ quantum's)
    vs Ω_eff; above 1 the quantum sampler wins. ``search:`` rows are grouped by sensor noise,
    Aer rows drawn hollow. Error bars ± 1 s.e.m. over runs."""
    groups: dict[str, list] = {}
    for r in rows:
        if r.get("weighted_ratio"):
            groups.setdefault(_noise_group(r["problem"]), []).append(r)
    order = sorted(groups, key=lambda k: (k == "other problems", k))
    for i, key in enumerate(order):
        for aer, g in _ideal_then_aer(groups[key]):
            _omega_errorbar(ax, g, lambda r: r["weighted_ratio"], lambda r: r["weighted_ratio_sem"], ms=5,
                            capsize=2, color=f"C{i}", label=_aer_label(key, aer), **_backend_style(aer))
    ax.axhline(1.0, color="grey", lw=0.8)
    _log_log_omega(ax, "weighting ÷ quantum (queries per effective sample)",
                   "Against likelihood weighting (> 1: quantum wins; ± 1 s.e.m.)")


def _verdict_families(rows: Sequence[Mapping[str, Any]], key: str) -> dict[str, list]:
    """``family -> [(row, interval)]`` of the rows whose verdict has a ``key`` mean."""
    fams: dict[str, list] = {}
    for r in rows:
        iv = r.get("verdict", {}).get(key, {})
        if iv.get("mean") is not None:
            fam = r["problem"].split(":")[0] if ":" in r["problem"] else "bundled / files"
            fams.setdefault(fam, []).append((r, iv))
    return fams


def _interval_bars(intervals: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, list]:
    """Means and asymmetric error bars of the intervals (a missing end: the mean; the low end kept
    above 10⁻³ of the mean, for the log axis)."""
    y = np.array([iv["mean"] for iv in intervals])
    lo = np.array([iv["low"] if iv.get("low") is not None else iv["mean"] for iv in intervals])
    hi = np.array([iv["high"] if iv.get("high") is not None else iv["mean"] for iv in intervals])
    lo = np.minimum(lo, y)
    return y, [y - np.maximum(lo, y * 1e-3), hi - y]


def plot_verdict(ax, rows: Sequence[Mapping[str, Any]], unit: str = "queries") -> None:
    """The verdict's paired ratio best classical ÷ quantum (``unit`` "queries": queries against
    queries; "operations": evaluations against CX) vs Ω_eff, one colour per family, Aer rows
    hollow; error bars the Student-t 95 % intervals. Above 1 the quantum sampler wins."""
    fams = _verdict_families(rows, f"{unit}_ratio")
    for i, fam in enumerate(sorted(fams)):
        for aer, g in _ideal_then_aer(fams[fam], row=lambda item: item[0]):
            y, yerr = _interval_bars([iv for _, iv in g])
            ax.errorbar([r["omega_eff"] for r, _ in g], y, yerr=yerr, ms=5, capsize=2, color=f"C{i % 10}",
                        label=_aer_label(fam, aer), **_backend_style(aer))
    ax.axhline(1.0, color="grey", lw=0.8)
    if unit == "queries":
        ax.axhline(2.0, color="grey", lw=0.6, ls=":")
    what = "queries ÷ queries" if unit == "queries" else "evaluations ÷ CX"
    _log_log_omega(ax, f"best classical ÷ quantum ({what})", f"Verdict in {unit} (> 1: quantum wins; 95 % t intervals)")


def _mixing_families(rows: Sequence[Mapping[str, Any]]) -> dict[tuple, list]:
    """``search:`` ideal rows grouped by their spec without ``mix=``: ``spec -> [(mix, row)]``."""
    fam: dict[tuple, list] = {}
    for r in rows:
        m = _mixing(r["problem"])
        if m is not None and not _on_aer(r):
            key = tuple(p for p in r["problem"].split(":", 1)[1].split(",") if not p.startswith("mix="))
            fam.setdefault(key, []).append((m, r))
    return fam


def plot_ratio_vs_mixing(ax, rows: Sequence[Mapping[str, Any]]) -> bool:
    """Cost ratios vs the mixing probability of the ``search:`` rows that differ only in ``mix``
    (the largest such family); error bars ± 1 s.e.m. over runs. False if there is none."""
    fam = _mixing_families(rows)
    if not fam:
        return False
    key, pts = max(fam.items(), key=lambda kv: len(kv[1]))
    pts.sort(key=lambda t: t[0])
    mix = [m for m, _ in pts]
    for what, lab, fmt in (("exponential", "vs rejection, exponential search", "o-"),
                           ("ceiling", "vs rejection, ceiling (exact P(e))", "^-")):
        ax.errorbar(mix, [r["cost_ratio"][what] for _, r in pts],
                    yerr=[r["cost_ratio_sem"][what] or 0.0 for _, r in pts], fmt=fmt, capsize=2, label=lab)
    ax.errorbar(mix, [r["weighted_ratio"] for _, r in pts], yerr=[r["weighted_ratio_sem"] or 0.0 for _, r in pts],
                fmt="s--", capsize=2, label="vs likelihood weighting (exponential)")
    ax.plot(mix, [r["c_l_over_q_l"] for _, r in pts], "k:", label="c_l/q_l (exact P)")
    ax.axhline(1.0, color="grey", lw=0.6)
    ax.set_yscale("log")
    ax.set_xlabel("mixing probability (search: mix=)")
    ax.set_ylabel("cost ratio (log scale)")
    ax.set_title(f"search:{','.join(key)}: ratio vs mixing (± 1 s.e.m. over runs)", fontsize=9)
    ax.legend(fontsize=7)
    return True


def plot_reward_differences(ax, rows: Sequence[Mapping[str, Any]]) -> None:
    """Final reward at equal query budget: the paired differences to the classical agent per
    problem (weighted − classical, quantum − classical) in units of their s.e.m. over runs, so
    problems of any reward scale share one axis; |z| > 2 (dotted lines) is significant."""
    rs = [r for r in rows if r.get("reward_difference")]
    y = np.arange(len(rs))
    for j, (key, lab) in enumerate((("weighted-classical", "weighted − classical"),
                                    ("quantum-classical", "quantum − classical"))):
        z = []
        for r in rs:
            d = r["reward_difference"][key]
            m, e = d["mean"] or 0.0, d["sem"]
            z.append(m / e if e else (0.0 if m == 0 else math.copysign(5.0, m)))
        ax.plot(np.clip(z, -6, 6), y + (j - 0.5) * 0.3, "o" if j else "s", ms=4, label=lab)
    for x0 in (-2.0, 2.0):
        ax.axvline(x0, color="grey", lw=0.8, ls=":")
    ax.axvline(0.0, color="grey", lw=0.8)
    ax.set_yticks(y)
    names = [r["problem"].rsplit("/", 1)[-1] for r in rs]
    ax.set_yticklabels([f"{n} [{r['simulator']}]" for n, r in zip(names, rs)], fontsize=6)
    ax.set_xlabel("paired final-reward difference / its s.e.m. (equal budget; clipped at ±6)")
    ax.set_title("Reward at equal budget vs the classical agent (|z| > 2: significant)", fontsize=9)
    ax.legend(fontsize=7)
