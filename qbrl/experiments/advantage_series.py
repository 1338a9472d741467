"""The sweep rows of the advantage map as matrices: a :class:`Series` per configuration (runs ×
steps of its numeric step columns), from :func:`series`; used by :mod:`qbrl.experiments.advantage`
and :mod:`qbrl.experiments.verdict`."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Series", "series"]


@dataclass(frozen=True, eq=False)
class Series:
    """The (runs, steps) matrices of one configuration's numeric step columns."""

    columns: dict[str, np.ndarray] = field(repr=False)

    def cut(self, runs: int, steps: int) -> Series:
        return Series({k: v[:runs, :steps] for k, v in self.columns.items()})

    @property
    def shape(self) -> tuple[int, int]:
        return next(iter(self.columns.values())).shape

    def per_run(self, name: str) -> np.ndarray:
        return self.columns[name].sum(axis=1)

    def queries_per_effective(self) -> np.ndarray:
        """Per run: belief-update queries (trees and real updates) per effective sample."""
        return self.per_effective("queries")

    def per_effective(self, unit: str) -> np.ndarray:
        """Per run: belief-update ``unit`` ("queries", "evaluations", "cx"; trees and real updates)
        per effective sample."""
        q = self.per_run(f"belief_{unit}") + self.per_run(f"update_{unit}")
        e = self.per_run("belief_effective") + self.per_run("update_effective")
        with np.errstate(divide="ignore", invalid="ignore"):
            return q / e

    def exact_per_sample(self, samples: int) -> np.ndarray:
        """Per run, for the exact filter: evaluations per update (trees and real updates) over l,
        plus one lookup per sample drawn from the exact posterior: what l samples of it cost."""
        ev = self.per_run("belief_evaluations") + self.per_run("update_evaluations")
        n = self.per_run("belief_updates") + self.shape[1]  # tree updates, plus one real update per step
        with np.errstate(divide="ignore", invalid="ignore"):
            return ev / n / samples + 1.0

    def executed(self) -> dict:
        """What the runs executed: circuits, shots and simulation seconds (the proof an Aer row ran)."""
        return {"circuits": int(np.nansum(self.columns["executed_circuits"])),
                "shots": int(np.nansum(self.columns["executed_shots"])),
                "simulation_s": float(np.nansum(self.columns["simulation_s"]))}

    def final_reward(self) -> np.ndarray:
        return self.columns["cumulative_reward"][:, -1]


_NUMERIC = ("cumulative_reward", "belief_queries", "update_queries", "belief_effective", "update_effective",
            "belief_accepted", "update_accepted", "c_l_exact", "q_l_exact", "belief_evaluations",
            "update_evaluations", "belief_cx", "update_cx", "belief_updates", "executed_circuits",
            "executed_shots", "simulation_s")


def series(rows: Sequence[dict]) -> dict[str, Series]:
    """``{config_hash: Series}`` from sweep rows (ordered by run, then t)."""
    by: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by[r["config_hash"]].append(r)
    out = {}
    for h, rs in by.items():
        rs.sort(key=lambda r: (int(r["run"]), int(r["t"])))
        runs = len({int(r["run"]) for r in rs})
        steps = len(rs) // runs
        cols = {}
        for c in _NUMERIC:
            vals = [float(r[c]) if r.get(c) not in (None, "", "None") else math.nan for r in rs]
            cols[c] = np.array(vals).reshape(runs, steps)
        out[h] = Series(cols)
    return out
