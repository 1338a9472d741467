"""The heavy half of ``qbrl reproduce``: the sweep, the table and figure-1 points (imported by
:func:`qbrl.commands.reproduce.run`, never by ``qbrl --help``)."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..experiments.summary import Estimate
from ..experiments.sweeps import Sweep, SweepConfig, read_rows
from ..problems import load
from .reproduce import PAPER, _other, label

__all__ = ["build_sweep", "matrices", "compute_table", "table_markdown"]


def build_sweep(s: dict) -> Sweep:
    """The reproduction's configurations (see the module docstring); aer configurations first."""
    cfgs: list[SweepConfig] = []

    def add(problem, protocol, agent, n, backend="ideal", aer=False, schedule=""):
        cfgs.append(SweepConfig(
            problem=problem, agent=agent, backend=backend, protocol=protocol, schedule=schedule or s["schedule"],
            samples=n, steps=s["aer_steps"] if aer else s["steps"], runs=s["aer_runs"] if aer else None,
            label=label(problem, protocol, agent, backend, n, schedule)))

    for pr in s["problems"]:
        l0 = PAPER[pr]["samples"]
        add(pr, "samples", "quantum", l0, "aer", aer=True)
        add(pr, "budget", "quantum", l0, "aer", aer=True)
    for pr in s["problems"]:
        l0 = PAPER[pr]["samples"]
        for agent in ("exact", "classical", "emulated"):
            add(pr, "samples", agent, l0)
        add(pr, "samples", "quantum", l0, s["backend"])
        add(pr, "samples", "quantum", l0, s["backend"], schedule=_other(s["schedule"]))
        for n in sorted(set(s["fig2_samples"] or (l0,)) | {l0}):
            add(pr, "budget", "classical", n)
            add(pr, "budget", "quantum", n, s["backend"])
            if n != l0:
                add(pr, "samples", "classical", n)
                add(pr, "samples", "emulated", n)
    return Sweep(tuple(cfgs), runs=s["runs"], seed=s["seed"])


def matrices(rows: list[dict]) -> dict[str, dict[str, np.ndarray]]:
    """``{label: {column: (runs, steps) array}}`` of the numeric step columns, ordered by run, t."""
    by: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by[r["label"]].append(r)
    out = {}
    cols = ("cumulative_reward", "reward", "belief_queries", "update_queries", "belief_accepted",
            "update_accepted", "c_l_exact", "q_l_exact", "emulation_ratio")
    for lab, rs in by.items():
        rs.sort(key=lambda r: (int(r["run"]), int(r["t"])))
        runs = sorted({int(r["run"]) for r in rs})
        steps = len(rs) // len(runs)
        out[lab] = {c: np.array([float(r[c]) if r[c] not in ("", "None") else np.nan for r in rs]).reshape(len(runs), steps)
                    for c in cols}
        m = out[lab]
        m["queries"] = m["belief_queries"] + m["update_queries"]
        m["accepted"] = m["belief_accepted"] + m["update_accepted"]
    return out


def _ratio_per_run(ref: dict, mine: dict, runs: int, steps: int) -> list[float]:
    """Per run: (queries / accepted) of ``ref`` over that of ``mine``, first ``runs`` x ``steps``."""
    out = []
    for r in range(runs):
        a = ref["queries"][r, :steps].sum() / ref["accepted"][r, :steps].sum()
        b = mine["queries"][r, :steps].sum() / mine["accepted"][r, :steps].sum()
        out.append(float(a / b))
    return out


def _final(mat: dict, steps: int | None = None) -> list[float]:
    """Per run, the cumulative reward after ``steps`` steps (default: all)."""
    cum = mat["cumulative_reward"]
    return [float(x) for x in cum[:, (steps or cum.shape[1]) - 1]]


def compute_table(rows: list[dict], s: dict) -> dict:
    """The paper's table with our measured values beside it (mean ± s.e.m. over runs)."""
    m = matrices(rows)
    out = {}
    for pr in s["problems"]:
        ddn = load(pr)
        l0, pap, be = PAPER[pr]["samples"], PAPER[pr], s["backend"]

        def g(proto, agent, backend=None, pr=pr, l0=l0):
            return m[label(pr, proto, agent, backend, l0)]

        cs, qs, em = g("samples", "classical"), g("samples", "quantum", be), g("samples", "emulated")
        cb, qb = g("budget", "classical"), g("budget", "quantum", be)
        aer_s, aer_b = g("samples", "quantum", "aer"), g("budget", "quantum", "aer")
        ra, sa = aer_s["queries"].shape
        ideal = [float(cs["c_l_exact"][r].sum() / cs["q_l_exact"][r].sum()) for r in range(cs["c_l_exact"].shape[0])]
        est = {
            "ideal_ratio": Estimate.of(ideal),
            "cost_ratio": Estimate.of(_ratio_per_run(cs, qs, *cs["queries"].shape)),
            "cost_ratio_other_schedule": Estimate.of(_ratio_per_run(
                cs, m[label(pr, "samples", "quantum", be, l0, _other(s["schedule"]))], *cs["queries"].shape)),
            "cost_ratio_aer": Estimate.of(_ratio_per_run(cs, aer_s, ra, sa)),
            "cost_ratio_same_runs": Estimate.of(_ratio_per_run(cs, qs, ra, sa)),
            "reward_exact": Estimate.of(_final(g("samples", "exact"))),
            "reward_classical": Estimate.of(_final(cb)),
            "reward_quantum": Estimate.of(_final(qb)),
            "reward_emulated": Estimate.of(_final(em)),
            "reward_classical_samples": Estimate.of(_final(cs)),
            "reward_quantum_aer": Estimate.of(_final(aer_b)),
            "reward_classical_aer_subset": Estimate.of(_final({"cumulative_reward": cb["cumulative_reward"][:ra]}, sa)),
            "reward_quantum_aer_subset": Estimate.of(_final({"cumulative_reward": qb["cumulative_reward"][:ra]}, sa)),
        }
        out[pr] = {
            "S": ddn.n_states, "A": ddn.n_actions, "O": ddn.n_observations,
            "R": int(np.prod([ddn.card(r) for r in ddn.rewards])), "H": 2, "samples": l0,
            "runs": int(cs["queries"].shape[0]), "steps": int(cs["queries"].shape[1]),
            "aer_runs": int(ra), "aer_steps": int(sa),
            "paper": {"ratio": pap["ratio"], "reward_classical": pap["classical"], "reward_quantum": pap["quantum"]},
            "measured": {k: v.to_dict() for k, v in est.items()},
            "_est": est,
        }
    return out


def table_markdown(table: dict, s: dict) -> str:
    """The table as Markdown: the paper's values beside ours."""
    be = s["backend"]
    lines = [
        f"| case | \\|S\\| | \\|A\\| | \\|Ω\\| | \\|R\\| | H | samples | c_l/q_l paper | c_l/q_l ideal (ours) "
        f"| real cost ratio {be} | real cost ratio {be}, {_other(s['schedule'])} k | real cost ratio aer | final reward classical paper | classical (ours) "
        f"| final reward quantum paper | quantum {be} (ours) | emulated (ours) | exact (ours) |",
        "|" + "---|" * 18,
    ]
    for pr, t in table.items():
        e = t["_est"]
        lines.append(
            f"| {pr} | {t['S']} | {t['A']} | {t['O']} | {t['R']} | {t['H']} | {t['samples']} | "
            f"{t['paper']['ratio']} | {e['ideal_ratio'].format(2)} | {e['cost_ratio'].format(2)} | "
            f"{e['cost_ratio_other_schedule'].format(2)} | "
            f"{e['cost_ratio_aer'].format(2)} | {t['paper']['reward_classical']:g} | {e['reward_classical'].format(1)} | "
            f"{t['paper']['reward_quantum']:g} | {e['reward_quantum'].format(1)} | {e['reward_emulated'].format(1)} | "
            f"{e['reward_exact'].format(1)} |")
    lines.append("")
    lines.append("Real circuits (aer) on a subset, against the ideal-backend agents on the same runs and steps:")
    lines.append("")
    lines.append(f"| case | runs x steps | cost ratio aer | cost ratio {be} | reward classical | reward quantum aer | reward quantum {be} |")
    lines.append("|" + "---|" * 7)
    for pr, t in table.items():
        e = t["_est"]
        lines.append(f"| {pr} | {t['aer_runs']} x {t['aer_steps']} | {e['cost_ratio_aer'].format(2)} | "
                     f"{e['cost_ratio_same_runs'].format(2)} | {e['reward_classical_aer_subset'].format(1)} | "
                     f"{e['reward_quantum_aer'].format(1)} | {e['reward_quantum_aer_subset'].format(1)} |")
    lines.append("")
    sizes = ", ".join(f"{p}: {t['runs']} runs x {t['steps']} steps" for p, t in table.items())
    lines.append(
        f"Mean ± s.e.m. over runs ({sizes}). "
        "c_l/q_l ideal: Σ c_l / Σ q_l with exact P(o | b, a) over the classical agent's trees. Real cost ratio: "
        "the classical agent's belief-update queries per accepted sample over the quantum agent's, paired by run, "
        "under fixed effective samples (both accept l samples per update; every Grover iteration paid: 2k+1 "
        f"queries per shot), with the {s['schedule']} schedule unless marked. Final rewards (cumulative, last step): classical and quantum under the fixed query "
        "budget ceil(l / P̂(o | b, a)) per belief update; emulated: the paper's protocol (the classical agent "
        "given round(l · c_l/q_l) samples, no circuit); exact: the quality ceiling.")
    return "\n".join(lines) + "\n"


def _bench_points(args, s: dict) -> tuple[list[dict], str]:
    if args.bench_json:
        try:
            data = json.loads(Path(args.bench_json).read_text())
            points = data["points"]
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
            raise ValueError(f"--bench-json {args.bench_json}: not a scripts/bench_aer.py --json file ({exc})") from None
        return points, f"{args.bench_json} (backend {data.get('backend', '?')})"
    from ..experiments.cost_points import cost_points

    pts = cost_points(s["bench_ps"], s["bench_accepted"], np.random.default_rng(s["seed"]), "aer", lambda msg: None)
    return pts, (f"qbrl.experiments.cost_points.cost_points(ps={list(s['bench_ps'])}, "
                 f"accepted={s['bench_accepted']} x 4, aer), as scripts/bench_aer.py")


def _walls(runs_path: Path, sweep: Sweep) -> dict:
    aer = {c.hash() for c in sweep.configs if c.backend == "aer" and c.agent == "quantum"}
    tot = {"aer": 0.0, "other": 0.0}
    for r in read_rows(runs_path):
        tot["aer" if r["config_hash"] in aer else "other"] += float(r["wall_s"])
    return tot


def _json_default(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, np.generic):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


