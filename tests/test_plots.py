"""Plot functions: binning of figure type 4 on hand-made data, and what each function draws."""

from __future__ import annotations

import math

import numpy as np
import pytest

from qbrl import plots

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def test_bin_means_hand_made():
    # bins of width 2.5 over [0, 10]: [0, 2.5) [2.5, 5) [5, 7.5) [7.5, 10]; the third is empty
    x = [0.0, 1.0, 2.0, 3.0, 4.0, 10.0, 9.0]
    y = [10.0, 20.0, 30.0, 1.0, 3.0, 7.0, 5.0]
    xm, ym, n = plots.bin_means(x, y, bins=4)
    assert xm.tolist() == [1.0, 3.5, 9.5]            # hand: (0+1+2)/3, (3+4)/2, (10+9)/2
    assert ym.tolist() == [20.0, 2.0, 6.0]           # hand: (10+20+30)/3, (1+3)/2, (7+5)/2
    assert n.tolist() == [3, 2, 2]                   # x = 10 falls in the last, closed bin
    xm, ym, n = plots.bin_means(x, y, bins=4, min_count=3)
    assert xm.tolist() == [1.0] and n.tolist() == [3]
    # [0, 2) and [2, 4]; x = 9, 10 lie outside the range and are left out
    xm, ym, n = plots.bin_means(x, y, bins=2, range=(0.0, 4.0))
    assert xm.tolist() == [0.5, 3.0] and np.allclose(ym, [15.0, 34 / 3]) and n.tolist() == [2, 3]
    xm, ym, n = plots.bin_means([2.0, 2.0], [1.0, 3.0], bins=3)  # zero-width range: one bin
    assert xm.tolist() == [2.0] and ym.tolist() == [2.0] and n.tolist() == [2]
    assert plots.bin_means([], [], bins=3)[0].size == 0


def test_bin_means_errors():
    with pytest.raises(ValueError, match="same length"):
        plots.bin_means([1, 2], [1])
    with pytest.raises(ValueError, match="bins must be a positive int"):
        plots.bin_means([1], [1], bins=0)
    with pytest.raises(ValueError, match="finite"):
        plots.bin_means([1, math.nan], [1, 2])
    with pytest.raises(ValueError, match="low <= high"):
        plots.bin_means([1], [1], range=(2, 1))


def test_paired_cumulative_difference():
    a = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]])
    b = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    assert plots.paired_cumulative_difference(a, b).tolist() == [[0.0, 1.0, 3.0], [-1.0, -2.0, -2.0]]
    with pytest.raises(ValueError, match="runs, steps"):
        plots.paired_cumulative_difference(a, b[:1])


def test_plot_difference_draws_mean_and_std_band():
    fig, ax = plt.subplots()
    arr = np.array([[0.0, 1.0, 2.0], [2.0, 3.0, 6.0]])
    plots.plot_difference(ax, [0, 1, 2], {"q - c": arr}, ylabel="Δ", title="t")
    line = ax.get_lines()[0]
    assert line.get_ydata().tolist() == [1.0, 2.0, 4.0]
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    sd = arr.std(axis=0, ddof=1)
    assert np.isclose(band.max(), (arr.mean(axis=0) + sd).max())
    assert "2 runs" in ax.get_legend().get_texts()[0].get_text()
    with pytest.raises(ValueError, match="need"):
        plots.plot_difference(ax, [0, 1], {"bad": arr}, ylabel="Δ")
    plt.close(fig)


def test_plot_difference_sem_band_and_none():
    fig, ax = plt.subplots()
    arr = np.array([[0.0, 1.0, 2.0], [2.0, 3.0, 6.0]])
    plots.plot_difference(ax, [0, 1, 2], {"q - c": arr}, ylabel="Δ", band="sem")
    band = ax.collections[0].get_paths()[0].vertices[:, 1]
    sem = arr.std(axis=0, ddof=1) / math.sqrt(2)
    assert np.isclose(band.max(), (arr.mean(axis=0) + sem).max())
    ax2 = fig.add_subplot(2, 1, 2)
    plots.plot_difference(ax2, [0, 1, 2], {"q - c": arr}, ylabel="Δ", band=None)
    assert not ax2.collections
    with pytest.raises(ValueError, match="band"):
        plots.plot_difference(ax2, [0, 1, 2], {"q - c": arr}, ylabel="Δ", band="ci")
    plt.close(fig)


def test_plot_sampling_cost_log_has_reference_lines():
    pts = [{"method": m, "p": p, "queries_per_accepted": c, "stderr": 0.1, "limit": 1.38 / math.sqrt(p)}
           for m, f in (("classical", lambda p: 1 / p), ("exponential", lambda p: 2 / math.sqrt(p)))
           for p in (0.5, 0.1, 0.01) for c in [f(p)]]
    fig, (a1, a2) = plt.subplots(1, 2)
    plots.plot_sampling_cost(a1, pts)
    plots.plot_sampling_cost(a2, pts, log=True)
    assert a1.get_xscale() == "linear" and a2.get_xscale() == "log" and a2.get_yscale() == "log"
    labels = [t.get_text() for t in a2.get_legend().get_texts()]
    assert {"classical", "exponential", "limit C*(p)", "O(1/P)", "O(1/sqrt P)"} <= set(labels)
    ref = [ln for ln in a2.get_lines() if ln.get_label() == "O(1/sqrt P)"][0]
    assert np.allclose(ref.get_ydata(), [1.38 / math.sqrt(p) for p in (0.01, 0.1, 0.5)])
    plt.close(fig)


def test_plot_cost_vs_reward_uses_binned_means():
    fig, ax = plt.subplots()
    x, y = np.array([0.0, 1.0, 9.0, 10.0]), np.array([1.0, 3.0, 5.0, 7.0])
    plots.plot_cost_vs_reward(ax, {"classical": (x, y)}, bins=2)
    line = ax.get_lines()[0]
    assert line.get_xdata().tolist() == [0.5, 9.5] and line.get_ydata().tolist() == [2.0, 6.0]
    plt.close(fig)
