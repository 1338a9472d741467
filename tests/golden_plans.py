"""Seeded plans whose records must not change when the quantum path is re-engineered.

The ideal, Aer (statevector and MPS), statevector, weighted, proposal, shots and noise-aware paths
are pinned; `python tests/golden_plans.py NAME ...` (re)writes only the cases named.

``python tests/golden_plans.py`` rewrites ``tests/data/golden_plans.json`` (only do that on
purpose: the file pins what a seeded plan samples). ``test_golden_plans.py`` replays every case.
Records keep everything but wall times and the executed gates (gates have their own exact test:
composed counts equal a direct count of the circuit that runs).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import qbrl
from qbrl.planning import LookaheadPlanner

DATA = Path(__file__).parent / "data" / "golden_plans.json"
SAMPLED = {"reward": "direct", "observation": "direct", "samples": 5}

CASES = {  # name -> (problem, planner keywords, seed)
    "tiger-exact-h3": ("tiger", {"horizon": 3}, 0),
    "tiger-classical": ("tiger", {"belief": "classical", **SAMPLED}, 1),
    "tiger-quantum-exponential": ("tiger", {"belief": "quantum", "backend": "ideal", **SAMPLED}, 2),
    "tiger-quantum-warm": ("tiger", {"belief": "quantum", "backend": "ideal", "schedule": "warm", **SAMPLED}, 3),
    "tiger-quantum-optimal": ("tiger", {"belief": "quantum", "backend": "ideal", "schedule": "optimal", **SAMPLED}, 4),
    "tiger-quantum-fixed1-budget": ("tiger", {"belief": "quantum", "backend": "ideal", "schedule": 1,
                                              "budget": 40, **SAMPLED}, 5),
    "robot-quantum-auto": ("robot", {"belief": "quantum", "backend": "ideal", "budget": "auto", **SAMPLED}, 6),
    "robot-classical-h3": ("robot", {"belief": "classical", "horizon": 3, **SAMPLED}, 7),
    "gridworld-quantum": ("gridworld", {"belief": "quantum", "backend": "ideal", **SAMPLED}, 8),
    "random-quantum": ("random:states=3,obs=2,max_parents=2,seed=4",
                       {"belief": "quantum", "backend": "ideal", "schedule": "exponential", **SAMPLED}, 9),
    "random-obs-rich-quantum": ("random:states=4,obs=3,max_parents=2,concentration=0.1,seed=1",
                                {"belief": "quantum", "backend": "ideal", "schedule": "warm", **SAMPLED}, 10),
    # the circuit paths (issue 17): real Aer circuits, seeded from the planner's rng; re-pinned when
    # ladders became Aer's default at every width (same law, other draws; the counts path below
    # keeps the first records)
    "tiger-aer-exponential": ("tiger", {"belief": "quantum", "backend": "aer", **SAMPLED}, 11),
    "robot-aer-optimal-budget": ("robot", {"belief": "quantum", "backend": "aer", "schedule": "optimal",
                                           "budget": 30, **SAMPLED}, 12),
    "tiger-aer-mps-warm": ("tiger", {"belief": "quantum", "backend": "aer-mps", "schedule": "warm", **SAMPLED}, 13),
    "tiger-statevector": ("tiger", {"belief": "quantum", "backend": "statevector", **SAMPLED}, 14),
    # the particle estimators
    "tiger-weighted": ("tiger", {"belief": "weighted", **SAMPLED}, 15),
    "robot-proposal-h3": ("robot", {"belief": "proposal", "horizon": 3, **SAMPLED}, 16),
    "gridworld-weighted-budget": ("gridworld", {"belief": "weighted", "budget": 20, **SAMPLED}, 17),
    # Aer's counts path (one circuit per (template, k), shots from Aer): the default path before
    # ladders became the default at every width; these records equal the cases above as first pinned
    "tiger-aer-counts-exponential": ("tiger", "aer-counts:exponential", 11),
    "robot-aer-counts-optimal-budget": ("robot", "aer-counts:optimal:30", 12),
    "tiger-aer-mps-counts-warm": ("tiger", "aer-mps-counts:warm", 13),
    # the noise-aware schedule on a noisy Aer sampler, calibrated for the network
    "tiger-noise-aware": ("tiger", "noise-aware", 18),
    "tiger-shots": ("tiger", {"belief": "quantum", "backend": "ideal", "observation": "shots", "reward": "direct",
                              "samples": 5}, 19),
}


def _noise_aware(ddn) -> dict:
    from qbrl.quantum import NoiseAware, calibrate, noisy_backend

    sampler = noisy_backend(error_2q=1e-2, error_1q=1e-3, readout=2e-2)
    return {"belief": "quantum", "backend": sampler, "schedule": NoiseAware(calibration=calibrate(ddn, sampler)),
            **SAMPLED}


def _aer_counts(spec: str):
    """``"aer-counts:SCHEDULE[:BUDGET]"``: quantum rejection on Aer with ``ladder=False``."""
    def build(ddn) -> dict:
        from qbrl.planning import QuantumRejection
        from qbrl.quantum import AerExecutor, make_schedule

        name, schedule, *budget = spec.split(":")
        method = {"method": "matrix_product_state", "label": "aer-mps"} if name == "aer-mps-counts" else {}
        kw = {"belief": QuantumRejection(AerExecutor(ladder=False, **method), make_schedule(schedule)), **SAMPLED}
        return {**kw, "budget": int(budget[0])} if budget else kw
    return build


KEYWORDS = {"noise-aware": _noise_aware}  # cases whose keywords are objects built for the network
KEYWORDS.update({spec: _aer_counts(spec) for spec in
                 ("aer-counts:exponential", "aer-counts:optimal:30", "aer-mps-counts:warm")})


def record(problem: str, kw: dict, seed: int) -> dict:
    ddn = qbrl.load(problem)
    if isinstance(kw, str):
        kw = KEYWORDS[kw](ddn)
    planner = LookaheadPlanner.from_names(ddn, **kw)
    r = planner.plan(ddn.initial_belief(), rng=seed)
    u = r.updates
    out = {
        "action": r.action, "q_values": r.q_values.tolist(), "value": r.value,
        "c_l": r.c_l, "q_l": r.q_l, "c_l_exact": r.c_l_exact, "q_l_exact": r.q_l_exact,
        "root_observation": None if r.root_observation is None else r.root_observation.tolist(),
        "stats": {k: {f: v for f, v in vars(s).items() if f != "wall_s"} for k, s in r.stats.items()},
        "updates": {f: getattr(u, f).tolist() for f in u.__dataclass_fields__},
    }
    if planner.belief != "exact":  # one real belief update after the decision, same planner
        obs = int(np.argmax(r.root_observation[r.action])) if r.root_observation is not None else 0
        up = planner.update(ddn.initial_belief(), r.action, obs, rng=seed + 100)
        out["update"] = {"belief": up.belief.reshape(-1).tolist(), "queries": up.queries,
                         "accepted": up.accepted, "p_estimate": up.p_estimate,
                         "stats": {f: v for f, v in vars(up.stats).items() if f != "wall_s"}}
    return json.loads(json.dumps(out, default=list))


def main(names: list[str] | None = None) -> int:
    """Rewrite the cases ``names`` (default: all) and keep the others as they are."""
    data = json.loads(DATA.read_text()) if names and DATA.exists() else {}
    for name in names or CASES:
        data[name] = record(*CASES[name])
    DATA.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(data)} cases to {DATA}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:] or None))
