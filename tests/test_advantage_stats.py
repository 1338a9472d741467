"""qbrl.experiments.advantage_stats: statistical code tested statistically (fixed seeds)."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from qbrl.experiments import advantage_stats as A
from qbrl.experiments.advantage import fit_law
from qbrl.experiments.summary import Estimate

BENCH = Path(__file__).resolve().parents[1] / "docs" / "bench" / "advantage.json"


def _binom_slack(p: float, n: int, k: float = 3.0) -> float:
    return k * math.sqrt(p * (1 - p) / n)


def _row(problem, omega, ratio, sem, backend="ideal", runs=8):
    return {"problem": problem, "backend": backend, "omega_eff": float(omega), "runs": runs,
            "cost_ratio": {"exponential": ratio}, "cost_ratio_sem": {"exponential": sem}, "reward_difference": {}}


def _synthetic_rows(rng, n=30, a=-0.5, b=0.45, omega_max=4000.0):
    """Rows on the law log r = a + b log omega, relative errors 2-10 %."""
    om = np.exp(np.linspace(0.3, math.log(omega_max), n))
    rel = rng.uniform(0.02, 0.1, n)
    ratio = np.exp(a + b * np.log(om) + rng.normal(0, rel))
    return [_row(f"p{i}", om[i], float(ratio[i]), float(rel[i] * ratio[i])) for i in range(n)]


# -- wls_fit -------------------------------------------------------------------------------------

def test_wls_recovers_an_exact_line():
    x = np.arange(6.0)
    fit = A.wls_fit(x, 1.5 + 0.25 * x, np.full(6, 0.1))
    assert fit["slope"] == pytest.approx(0.25) and fit["intercept"] == pytest.approx(1.5)
    assert fit["chi2"] == pytest.approx(0.0, abs=1e-18) and fit["dof"] == 4 and fit["points"] == 6
    assert fit["p_value"] == pytest.approx(1.0)
    assert fit["slope_sem_scaled"] == pytest.approx(fit["slope_sem"])  # chi2/dof < 1: no scaling
    json.dumps(fit)


def test_wls_matches_the_textbook_formulas():
    rng = np.random.default_rng(1)
    x, s = rng.uniform(0, 5, 12), rng.uniform(0.1, 0.5, 12)
    y = 0.3 - 0.7 * x + rng.normal(0, s)
    fit = A.wls_fit(x, y, s)
    w = 1 / s**2
    S, Sx, Sy, Sxx, Sxy = w.sum(), (w * x).sum(), (w * y).sum(), (w * x * x).sum(), (w * x * y).sum()
    D = S * Sxx - Sx**2
    b, a = (S * Sxy - Sx * Sy) / D, (Sxx * Sy - Sx * Sxy) / D
    assert fit["slope"] == pytest.approx(b) and fit["intercept"] == pytest.approx(a)
    assert fit["slope_sem"] == pytest.approx(math.sqrt(S / D)) and fit["intercept_sem"] == pytest.approx(math.sqrt(Sxx / D))
    chi2 = float(np.sum(w * (y - a - b * x) ** 2))
    assert fit["chi2"] == pytest.approx(chi2) and fit["p_value"] == pytest.approx(stats.chi2.sf(chi2, 10))
    scale = math.sqrt(max(chi2 / 10, 1))
    assert fit["slope_sem_scaled"] == pytest.approx(math.sqrt(S / D) * scale)


def test_wls_chi2_follows_dof_and_sem_matches_the_spread():
    """200 replications of Gaussian data on a known line: mean χ²/dof within 3 s.e. of 1 (s.e. =
    sqrt(2/dof/200)), the raw slope s.e.m. within 15 % of the slopes' empirical s.d. (whose own
    relative s.e. is ~5 %), p-values roughly uniform."""
    rng = np.random.default_rng(2024)
    n, reps = 20, 200
    x, s = np.linspace(0, 8, n), rng.uniform(0.05, 0.3, n)
    chis, slopes, sems, ps = [], [], [], []
    for _ in range(reps):
        f = A.wls_fit(x, -0.4 + 0.5 * x + rng.normal(0, s), s)
        chis.append(f["chi2_dof"]), slopes.append(f["slope"]), sems.append(f["slope_sem"]), ps.append(f["p_value"])
    dof = n - 2
    assert abs(np.mean(chis) - 1.0) < 3 * math.sqrt(2 / dof / reps)
    assert abs(np.mean(slopes) - 0.5) < 3 * np.std(slopes) / math.sqrt(reps)
    assert np.std(slopes, ddof=1) == pytest.approx(np.mean(sems), rel=0.15)
    assert abs(np.mean(np.array(ps) < 0.05) - 0.05) < _binom_slack(0.05, reps)


def test_wls_fixed_slope_and_degenerate_inputs():
    f = A.wls_fit([1.0, 2.0, 3.0], [1.0, 1.4, 2.1], [0.1, 0.2, 0.1], slope=0.5)
    assert f["slope"] == 0.5 and f["slope_sem"] is None and f["dof"] == 2
    assert A.wls_fit([2.0, 2.0, 2.0], [1.0, 2.0, 3.0], [1, 1, 1])["slope"] is None
    assert A.wls_fit([1.0], [1.0], [1.0])["slope"] is None
    two = A.wls_fit([1.0, 2.0], [1.0, 3.0], [1.0, 1.0])
    assert two["slope"] == pytest.approx(2.0) and two["chi2_dof"] is None and two["p_value"] is None


# -- the law's points, bootstrap, ranges, the √ law, held-out prediction, pulls ------------------

def test_law_points_follow_fit_law_conventions():
    rows = [_row("a", 4, 1.1, 0.011), _row("b", 16, 2.1, None), _row("c", 64, 3.5, 0.07),
            _row("low", 1.0, 0.8, 0.01), _row("none", 8, None, None), _row("aer", 32, 2.6, 0.3, backend="aer")]
    names, x, y, s = A.law_points(rows)
    assert names == ["a", "b", "c"]
    assert s == pytest.approx([0.01, 0.015, 0.02])  # b gets the median relative error of a and c
    assert x == pytest.approx(np.log([4, 16, 64])) and y == pytest.approx(np.log([1.1, 2.1, 3.5]))
    assert A.law_points(rows, exclude={"b"})[0] == ["a", "c"]
    f, ref = A.law_fit(rows), fit_law(rows)
    assert f["slope"] == pytest.approx(ref["slope"]) and f["slope_sem_scaled"] == pytest.approx(ref["slope_sem"])
    assert f["chi2_dof"] == pytest.approx(ref["chi2_dof"])


def test_bootstrap_interval_covers_the_true_slope():
    """100 seeded synthetic maps of 60 points, level 0.95: coverage >= 0.90, i.e. nominal 0.95
    less ~2.3 binomial s.e. (0.022 at 100 sets). The percentile pairs bootstrap under-covers at
    small n: measured over 1000 such sets, 0.92 at 15 points, 0.924 at 30, 0.94 at 60 (the
    Wald interval on the raw s.e.m.: 0.95 throughout), hence 60 points here."""
    hits = 0
    for seed in range(100):
        rows = _synthetic_rows(np.random.default_rng(seed), n=60)
        b = A.bootstrap_slope(rows, n_boot=1000, seed=seed)
        hits += b["low"] <= 0.45 <= b["high"]
        assert b["low"] <= b["slope"] <= b["high"] and b["n_valid"] == 1000
    assert hits >= 90


def test_bootstrap_is_seeded_and_leaves_the_global_rng_alone():
    rows = _synthetic_rows(np.random.default_rng(5), n=10)
    np.random.seed(123)
    state = np.random.get_state()[1].copy()
    one, two = A.bootstrap_slope(rows, n_boot=300, seed=4), A.bootstrap_slope(rows, n_boot=300, seed=4)
    assert one == two and np.array_equal(np.random.get_state()[1], state)
    assert A.bootstrap_slope(rows, n_boot=300, seed=5) != one


def test_slope_by_range_skips_small_ranges():
    rows = [_row(f"search:bits={k},noise=0.01,mix=1.0", 2.0**k, math.exp(-0.5 + 0.5 * k * math.log(2)), 0.05)
            for k in range(2, 9)] + [_row("search:bits=7,noise=0.0,mix=0.5", 90, 4.0, 0.2)]
    by = {e["range"]: e for e in A.slope_by_range(rows)}
    assert list(by) == ["1 <= omega_eff < 16", "16 <= omega_eff < inf", "1 <= omega_eff < 64",
                        "64 <= omega_eff < inf", "1 <= omega_eff < inf", "search bits>=6"]
    assert by["1 <= omega_eff < 16"]["points"] == 2 and by["1 <= omega_eff < 16"]["slope"] is None
    assert by["1 <= omega_eff < 64"]["points"] == 4 and by["1 <= omega_eff < 64"]["slope"] == pytest.approx(0.5)
    assert by["64 <= omega_eff < inf"]["points"] == 4
    assert by["search bits>=6"]["points"] == 3 and by["search bits>=6"]["slope"] == pytest.approx(0.5)
    custom = A.slope_by_range(rows, ranges=[("mid", 10, 100), (100, 1000)])
    assert [(e["range"], e["points"]) for e in custom] == [("mid", 4), ("100 <= omega_eff < 1000", 2)]
    assert custom[1]["slope"] is None and custom[0]["slope"] is not None


def test_half_law_chi2_by_hand():
    rows = [_row("a", 4.0, 1.0, 0.05), _row("b", 16.0, 1.8, 0.09), _row("c", 64.0, 4.0, 0.4)]
    xs, ys, ss = [math.log(4), math.log(16), math.log(64)], [math.log(1.0), math.log(1.8), math.log(4.0)], [0.05, 0.05, 0.1]
    ws = [1 / s**2 for s in ss]
    a = sum(w * (y - 0.5 * x) for w, x, y in zip(ws, xs, ys)) / sum(ws)
    chi2 = sum(w * (y - a - 0.5 * x) ** 2 for w, x, y in zip(ws, xs, ys))
    h = A.half_law(rows)
    assert h["intercept"] == pytest.approx(a) and h["chi2"] == pytest.approx(chi2) and h["dof"] == 2
    assert h["chi2_dof"] == pytest.approx(chi2 / 2) and h["p_value"] == pytest.approx(math.exp(-chi2 / 2))
    assert h["overhead"] == pytest.approx(math.exp(-a))
    sem = 1 / math.sqrt(sum(ws))
    assert h["overhead_sem"] == pytest.approx(math.exp(-a) * sem)
    assert h["overhead_sem_scaled"] == pytest.approx(math.exp(-a) * sem * math.sqrt(max(chi2 / 2, 1)))
    assert h["overhead"] == pytest.approx(fit_law(rows)["overhead"])


def test_out_of_sample_excludes_the_held_out_rows():
    rows = _synthetic_rows(np.random.default_rng(7), n=15)
    base = A.law_fit(rows)
    wild = rows + [_row("wild", 50.0, 500.0, 5.0), _row("fair", 50.0, math.exp(-0.5 + 0.45 * math.log(50)), 0.1)]
    pred = {e["problem"]: e for e in A.out_of_sample(wild, {"wild", "fair"})}
    assert set(pred) == {"wild", "fair"}
    law = math.exp(base["intercept"] + base["slope"] * math.log(50))
    assert pred["wild"]["predicted"] == pytest.approx(law) and pred["fair"]["predicted"] == pytest.approx(law)
    assert not pred["wild"]["within_2sigma"] and pred["wild"]["pull"] > 10
    assert pred["fair"]["within_2sigma"] and abs(pred["fair"]["pull"]) < 2
    assert pred["wild"]["measured"] == pytest.approx(500.0) and pred["wild"]["measured_sem"] == 5.0
    # a predicate works too, and the included fit is dragged by the wild point
    only = A.out_of_sample(wild, lambda p: p == "wild")
    with_fair = A.law_fit(wild, exclude={"wild"})
    assert [e["problem"] for e in only] == ["wild"]
    assert only[0]["predicted"] == pytest.approx(math.exp(with_fair["intercept"] + with_fair["slope"] * math.log(50)))
    assert A.law_fit(wild)["slope"] != pytest.approx(base["slope"], abs=1e-3)


def test_pulls_are_normalised_residuals():
    rng = np.random.default_rng(3)
    rows = _synthetic_rows(rng, n=40)
    p = A.pulls(rows, A.law_fit(rows))
    z = np.array([e["pull"] for e in p])
    assert len(p) == 40 and abs(z.mean()) < 3 / math.sqrt(40) and 0.6 < z.std() < 1.4
    assert [e["omega_eff"] for e in p] == sorted(e["omega_eff"] for e in p)
    assert A.pulls(rows, fit_law(rows))[0]["pull"] == pytest.approx(p[0]["pull"])
    assert A.pulls(rows, {"slope": None}) == []


# -- multiple testing ----------------------------------------------------------------------------

def _holm_ref(p, alpha):
    idx = [i for i, v in enumerate(p) if v is not None and not math.isnan(v)]
    m, out = len(idx), [False] * len(p)
    for k, i in enumerate(sorted(idx, key=lambda i: p[i])):
        if p[i] > alpha / (m - k):
            break
        out[i] = True
    return out


def _bh_ref(p, q):
    idx = [i for i, v in enumerate(p) if v is not None and not math.isnan(v)]
    m, order, out = len(idx), sorted(idx, key=lambda i: p[i]), [False] * len(p)
    kmax = max([k + 1 for k, i in enumerate(order) if p[i] <= (k + 1) * q / m], default=0)
    for i in order[:kmax]:
        out[i] = True
    return out


def test_holm_and_bh_hand_worked():
    p = [0.01, 0.04, 0.03, 0.005]
    # Holm: 0.005 <= .05/4, 0.01 <= .05/3, 0.03 > .05/2 stop
    assert A.holm(p, 0.05) == [True, False, False, True]
    # BH: 0.04 <= 4 * .05/4: all four
    assert A.benjamini_hochberg(p, 0.05) == [True, True, True, True]
    assert A.adjusted_pvalues(p, "holm") == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert A.adjusted_pvalues(p, "bh") == pytest.approx([0.02, 0.04, 0.04, 0.02])
    assert A.holm([None, float("nan"), 0.01]) == [False, False, True]  # m = 1
    assert A.benjamini_hochberg([None, 0.2]) == [False, False] and A.holm([]) == []
    with pytest.raises(ValueError):
        A.adjusted_pvalues(p, "bonferoni")


def test_holm_and_bh_against_references():
    rng = np.random.default_rng(11)
    for _ in range(300):
        m = int(rng.integers(1, 15))
        p = list(np.where(rng.random(m) < 0.4, rng.random(m) * 0.02, rng.random(m)))
        if rng.random() < 0.3:
            p[int(rng.integers(m))] = None
        for a in (0.05, 0.1):
            assert A.holm(p, a) == _holm_ref(p, a)
            assert A.benjamini_hochberg(p, a) == _bh_ref(p, a)


# -- paired tests and intervals ------------------------------------------------------------------

def test_sign_flip_exact_on_a_hand_case():
    t = A.paired_test([1.0, 2.0, 3.0])
    assert t["test"] == "sign-flip" and t["exact"] and t["p_sign_flip"] == pytest.approx(2 / 8)
    assert t["p_value"] == t["p_sign_flip"] and t["n"] == 3 and t["df"] == 2 and t["mean"] == pytest.approx(2.0)
    ref = stats.ttest_1samp([1.0, 2.0, 3.0], 0.0)
    assert t["t"] == pytest.approx(ref.statistic) and t["p_t"] == pytest.approx(ref.pvalue)
    assert t["sem"] == pytest.approx(1 / math.sqrt(3))
    d = [0.5, -1.0, 2.0, 1.5, -0.2]
    sums = [abs(sum(s * v for s, v in zip(signs, d))) for signs in itertools.product((1, -1), repeat=5)]
    assert A.paired_test(d)["p_sign_flip"] == pytest.approx(np.mean([v >= abs(sum(d)) - 1e-12 for v in sums]))


def test_sign_flip_degenerate_and_large_n():
    for d in ([], [1.0], [2.0, 2.0, 2.0], [0.0, 0.0]):
        t = A.paired_test(d)
        assert t["p_value"] is None and t["p_t"] is None
    assert A.paired_test([1.0, None, float("nan"), 2.0])["n"] == 2
    rng = np.random.default_rng(0)
    d = rng.normal(0.8, 1.0, 30)
    big = A.paired_test(d, n_random=5000, seed=1)
    assert not big["exact"] and big["p_value"] < 0.01 and big["p_value"] >= 1 / 5001
    assert big == A.paired_test(d, n_random=5000, seed=1)
    null = A.paired_test(rng.normal(0, 1, 20), n_random=5000)
    assert abs(null["p_value"] - null["p_t"]) < 0.1


def test_sign_flip_false_positive_rate_under_h0():
    """Symmetric noise (Laplace, t3, normal), n = 8, 500 seeds: rate <= α + 3 binomial s.e."""
    rng = np.random.default_rng(99)
    alpha, reps = 0.05, 500
    draws = (lambda: rng.laplace(0, 1, 8), lambda: rng.standard_t(3, 8), lambda: rng.normal(0, 2, 8))
    for draw in draws:
        rej = sum(A.paired_test(draw())["p_value"] <= alpha for _ in range(reps))
        assert rej / reps <= alpha + _binom_slack(alpha, reps)
    power = sum(A.paired_test(rng.normal(1.5, 1, 8))["p_value"] <= alpha for _ in range(100))
    assert power >= 80


def test_correct_reward_differences():
    def rd(p, mean=1.0):
        return {"mean": mean, "sem": 0.3, "significant": True, "p_value": p}

    rows = [{"problem": "a", "backend": "ideal", "reward_difference": {"q-c": rd(0.01), "w-c": rd(0.04)}},
            {"problem": "b", "backend": "ideal", "reward_difference": {"q-c": rd(0.03), "w-c": rd(0.005)}},
            {"problem": "c", "backend": "aer", "reward_difference": {"q-c": rd(None), "w-c": {"mean": 1, "sem": 1}}}]
    h = A.correct_reward_differences(rows)
    assert h["tests"] == 4 and h["method"] == "holm" and h["alpha"] == 0.05
    assert [(s["problem"], s["comparison"]) for s in h["significant"]] == [("a", "q-c"), ("b", "w-c")]
    assert [s["p_adjusted"] for s in h["significant"]] == pytest.approx([0.03, 0.02])
    bh = A.correct_reward_differences(rows, method="bh")
    assert len(bh["significant"]) == 4
    json.dumps(bh)


def test_mean_interval_student_t():
    m = A.mean_interval([1.0, 2.0, 3.0])
    lo, hi = stats.t.interval(0.95, 2, loc=2.0, scale=1 / math.sqrt(3))
    assert m["dof"] == 2 and m["n"] == 3 and m["low"] == pytest.approx(lo) and m["high"] == pytest.approx(hi)
    assert m["t_crit"] == pytest.approx(4.302652729911275)
    assert A.mean_interval(Estimate(2.0, 1 / math.sqrt(3), 3))["low"] == pytest.approx(lo)
    assert A.mean_interval([5.0])["low"] is None and A.mean_interval([5.0])["mean"] == 5.0
    # coverage of the t interval at n = 2 (the Aer rows): nominal 0.9 over 400 seeds
    rng = np.random.default_rng(8)
    cover = np.mean([(lambda r: r["low"] <= 0 <= r["high"])(A.mean_interval(rng.normal(0, 1, 2), level=0.9))
                     for _ in range(400)])
    assert abs(cover - 0.9) < _binom_slack(0.9, 400)


# -- the shipped map -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bench_rows():
    data = json.loads(BENCH.read_text())
    rows = data["rows"]
    assert rows and {"problem", "backend", "omega_eff", "cost_ratio", "cost_ratio_sem", "runs",
                     "reward_difference"} <= set(rows[0])
    return rows


def test_every_function_on_the_shipped_map(bench_rows):
    rows = bench_rows
    f, ref = A.law_fit(rows), fit_law(rows)
    assert f["slope"] == pytest.approx(ref["slope"]) and f["slope_sem_scaled"] == pytest.approx(ref["slope_sem"])
    assert 0.0 <= f["p_value"] <= 1.0 and f["dof"] == f["points"] - 2
    b = A.bootstrap_slope(rows, n_boot=500)
    assert b["low"] <= b["slope"] <= b["high"] and 0 < b["sd"] < 0.1 and b["points"] == f["points"]
    ranges = A.slope_by_range(rows)
    assert len(ranges) == 6 and all(e["slope"] is None or 0 < e["slope"] < 1 for e in ranges)
    assert ranges[4]["slope"] == pytest.approx(f["slope"])
    h = A.half_law(rows)
    assert h["overhead"] == pytest.approx(ref["overhead"]) and h["chi2_dof"] >= f["chi2_dof"]
    held = lambda p: p.startswith("sparse:") or p.lower().endswith(".pomdp")  # the committed rows name files by path
    oos = A.out_of_sample(rows, held)
    assert oos and all(held(e["problem"]) and e["predicted"] > 0 and math.isfinite(e["pull"]) for e in oos)
    p = A.pulls(rows, f)
    assert len(p) == f["points"] and all(math.isfinite(e["pull"]) for e in p)
    # the lead adds p-values from paired_test; here a stand-in from each difference's mean and sem
    with_p = json.loads(json.dumps(rows))
    for r in with_p:
        for d in r["reward_difference"].values():
            d["p_value"] = (float(2 * stats.norm.sf(abs(d["mean"] / d["sem"])))
                            if d.get("sem") and d.get("mean") is not None else None)
    for method in ("holm", "bh"):
        c = A.correct_reward_differences(with_p, method=method)
        assert c["tests"] > 0 and all(s["p_adjusted"] <= 0.05 for s in c["significant"])
    aer = [r for r in rows if r["backend"] == "aer"]
    for r in aer:
        e = Estimate(r["cost_ratio"]["exponential"], r["cost_ratio_sem"]["exponential"], r["runs"])
        m = A.mean_interval(e)
        assert m["dof"] == r["runs"] - 1 and m["low"] < m["mean"] < m["high"]
    json.dumps([f, b, ranges, h, oos, p])
