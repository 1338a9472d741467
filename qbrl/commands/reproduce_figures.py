"""The figures of ``qbrl reproduce``: one function per figure type, drawing in :mod:`qbrl.plots`.

Each ``figN_*`` function takes typed data (figure 1: cost points; the others: the sweep's
``{Config: Series}`` and the :class:`~qbrl.commands.reproduce_data.ReproductionSettings`) and
returns a matplotlib figure; :func:`draw_figures` writes them all. Two versions of every figure
type: *real* (measured queries of the classical and quantum agents, the quantum agent on the
``ideal`` backend — the circuits' exact law, no circuit simulated — for every run, and on ``aer``
— simulated circuits — for a subset) and *emulated* (``emulated=True``: the paper's emulation and
accounting; a quantum sample costs q_l/c_l of a classical one, the emulated agent is the
classical agent given round(l · c_l/q_l) belief samples). Every figure says what its bands or
error bars are.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .. import plots
from ..io import save_figure
from .reproduce_data import AER, PAPER, Config, ReproductionSettings
from .reproduce_table import Series, backend_words, paired

__all__ = ["draw_figures", "FIGURES", "fig1_cost_vs_p", "fig2_reward_difference", "fig3_cost_difference",
           "fig4_cost_vs_reward", "require_plotting"]

FIGURES = ("fig1_cost_vs_p", "fig2_reward_difference", "fig3_cost_difference", "fig4_cost_vs_reward")
Results = Mapping[Config, Series]
SEM = "bands: ± 1 s.e.m. over runs (runs per curve in the legend)"


def require_plotting(skip_flag: str = "--no-figures"):
    """matplotlib's ``pyplot`` on the Agg backend, or one clear error naming the fix; commands that
    write figures call it before any work, so a missing extra is not found after an hour of runs."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # not installed (ModuleNotFoundError), or a broken install
        why = "which is not installed" if isinstance(exc, ModuleNotFoundError) else f"which fails to import ({exc})"
        raise ValueError(f"the figures need matplotlib, {why}: pip install 'qbrl[plot]', or pass "
                         f"{skip_flag} to write everything except the figures") from None
    return plt


def _pyplot():
    return require_plotting()


def _panels(s: ReproductionSettings, title: str, rows: int = 1):
    plt = _pyplot()
    n = len(s.problems)
    fig, axes = plt.subplots(rows, n, figsize=(5.6 * n, 4.2 * rows), squeeze=False)
    fig.suptitle(title)
    return fig, axes


def _emulated_points(points: Sequence[Mapping]) -> list[dict]:
    """The paper's accounting of figure type 1: classical measured, quantum = 1/sqrt(P(e))."""
    out = [dict(p) for p in points if p["method"] == "classical"]
    for p in sorted({float(x["p"]) for x in points}):
        out.append({"method": "quantum (paper: 1/sqrt P)", "p": p, "queries_per_accepted": 1 / math.sqrt(p),
                    "stderr": 0.0})
    return out


FIG1_LABELS = {"classical": "classical rejection (k = 0)", "exponential": "exponential search (BBHT)",
               "warm": "exponential search, warm start", "optimal": "optimal k (given the exact P(e))"}


def fig1_cost_vs_p(points: Sequence[Mapping], *, emulated: bool = False):
    """Type 1: queries per accepted sample vs P(e), linear and log-log (paper Fig. 2 a/b)."""
    plt = _pyplot()
    pts = _emulated_points(points) if emulated else list(points)
    runs = sorted({int(p.get("runs", 4)) for p in points if p["method"] == "classical"}) or [4]
    bars = f"error bars: ± 1 s.e. over {'/'.join(map(str, runs))} independent runs per point"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.4))
    for ax, log in zip(axes, (False, True)):
        plots.plot_sampling_cost(ax, pts, log=log, limit=not emulated, labels=FIG1_LABELS)
    fig.suptitle(f"Cost per accepted sample on Aer ({bars})" if not emulated
                 else f"Cost per accepted sample: the paper's accounting, quantum = 1/sqrt P\n"
                 f"(classical measured on Aer, {bars}; quantum drawn, not measured)")
    return fig


def _sem_band(ax, t, curves, ylabel, title):
    plots.plot_difference(ax, t, curves, ylabel=ylabel, title=title, band="sem")


def fig2_reward_difference(res: Results, s: ReproductionSettings, *, emulated: bool = False):
    """Type 2: cumulative reward difference, paired by run, for every l of ``s.l_values``."""
    be = s.backend
    if emulated:
        fig, axes = _panels(s, f"Cumulative reward emulated − classical, fixed effective samples (the paper's "
                            f"protocol, no circuit)\n{SEM}")
    else:
        fig, axes = _panels(s, f"Cumulative reward quantum − classical, fixed query budget "
                            f"({backend_words(be)}: every run; aer (circuits): a subset)\n{SEM}")
    for ax, pr in zip(axes[0], s.problems):
        curves: dict[str, np.ndarray] = {}
        for n in s.l_values(pr):
            if emulated:
                a, c = res[Config(pr, "samples", "emulated", n)], res[Config(pr, "samples", "classical", n)]
                curves[f"l={n} emulated"] = plots.paired_cumulative_difference(a.reward, c.reward)
            else:
                a, c = res[Config(pr, "budget", "quantum", n, be)], res[Config(pr, "budget", "classical", n)]
                curves[f"l={n} {be}"] = plots.paired_cumulative_difference(a.reward, c.reward)
        steps = next(iter(curves.values())).shape[1]
        ylabel = "Σ r_emulated − Σ r_classical" if emulated else "Σ r_quantum − Σ r_classical"
        _sem_band(ax, np.arange(steps), curves, ylabel, pr)
        if not emulated:
            l0 = PAPER[pr].samples
            a, c = paired(res[Config(pr, "budget", "quantum", l0, AER)], res[Config(pr, "budget", "classical", l0)])
            _sem_band(ax, np.arange(a.steps), {f"l={l0} aer": plots.paired_cumulative_difference(a.reward, c.reward)},
                      ylabel, pr)
    return fig


def fig3_cost_difference(res: Results, s: ReproductionSettings, *, emulated: bool = False):
    """Type 3: cumulative belief-update queries quantum − classical, fixed effective samples."""
    be = s.backend
    if emulated:
        fig, axes = _panels(s, f"Cumulative query difference, the paper's accounting "
                            f"(quantum = classical · q_l/c_l)\n{SEM}")
    else:
        fig, axes = _panels(s, f"Cumulative belief-update queries quantum − classical, fixed effective samples "
                            f"({backend_words(be)}, aer (circuits))\n{SEM}")
    for ax, pr in zip(axes[0], s.problems):
        l0 = PAPER[pr].samples
        c = res[Config(pr, "samples", "classical", l0)]
        title = f"{pr} (l={l0})"
        if emulated:
            q_paper = c.queries * c.q_l_exact / c.c_l_exact
            _sem_band(ax, np.arange(c.steps), {"emulated": plots.paired_cumulative_difference(q_paper, c.queries)},
                      "Σ queries_q − Σ queries_c", title)
            continue
        for backend in (be, AER):
            q, cc = paired(res[Config(pr, "samples", "quantum", l0, backend)], c)
            _sem_band(ax, np.arange(q.steps), {backend: plots.paired_cumulative_difference(q.queries, cc.queries)},
                      "Σ queries_q − Σ queries_c", title)
    return fig


def _xy(x: Series, cost: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """All (run, step) points: (cumulative reward, cumulative belief-update queries)."""
    cost = x.queries if cost is None else cost
    return x.cumulative_reward.reshape(-1), np.cumsum(cost, axis=1).reshape(-1)


def fig4_cost_vs_reward(res: Results, s: ReproductionSettings, *, emulated: bool = False):
    """Type 4: cumulative cost vs cumulative reward, binned (paper Fig. 7), fixed effective samples.

    The real version has two rows: every run (classical, quantum on ``s.backend``), and the Aer
    subset with the classical and ideal series cut to the same runs and steps (a shorter series
    has a lower cumulative cost only because it is shorter).
    """
    be = s.backend
    bins = "points: means of (run, step) points in 12 equal-width bins of cumulative reward; no error bars"
    if emulated:
        fig, axes = _panels(s, f"Cumulative cost vs cumulative reward, the paper's emulation and accounting\n{bins}")
    else:
        fig, axes = _panels(s, f"Cumulative cost vs cumulative reward, fixed effective samples\n{bins}", rows=2)
    for j, pr in enumerate(s.problems):
        l0 = PAPER[pr].samples
        c = res[Config(pr, "samples", "classical", l0)]
        if emulated:
            e = res[Config(pr, "samples", "emulated", l0)]
            plots.plot_cost_vs_reward(axes[0][j], {
                "classical": _xy(c), "emulated (cost / (c_l/q_l))": _xy(e, e.queries / e.emulation_ratio)},
                title=f"{pr} (l={l0}), {c.runs} runs x {c.steps} steps")
            continue
        q = res[Config(pr, "samples", "quantum", l0, be)]
        plots.plot_cost_vs_reward(axes[0][j], {"classical": _xy(c), f"quantum {be}": _xy(q)},
                                  title=f"{pr} (l={l0}), all runs: {c.runs} x {c.steps} steps")
        a = res[Config(pr, "samples", "quantum", l0, AER)]
        a, cc = paired(a, c)
        _, qq = paired(a, q)
        plots.plot_cost_vs_reward(axes[1][j], {"classical": _xy(cc), f"quantum {be}": _xy(qq), "quantum aer": _xy(a)},
                                  title=f"{pr} (l={l0}), aer subset: the same {a.runs} runs x {a.steps} steps")
    return fig


def draw_figures(figs: Path, res: Results, points: Sequence[Mapping], s: ReproductionSettings) -> list[Path]:
    """Write every figure type, real and emulated, into ``figs``; returns the paths written."""
    plt = _pyplot()
    written: list[Path] = []
    draw = {"fig1_cost_vs_p": lambda em: fig1_cost_vs_p(points, emulated=em),
            "fig2_reward_difference": lambda em: fig2_reward_difference(res, s, emulated=em),
            "fig3_cost_difference": lambda em: fig3_cost_difference(res, s, emulated=em),
            "fig4_cost_vs_reward": lambda em: fig4_cost_vs_reward(res, s, emulated=em)}
    for name in FIGURES:
        for suffix in ("", "_emulated"):
            fig = draw[name](bool(suffix))
            fig.tight_layout()
            path = figs / f"{name}{suffix}.png"
            save_figure(fig, path, dpi=110)
            plt.close(fig)
            written.append(path)
    return written
