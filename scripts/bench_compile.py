#!/usr/bin/env python
"""Compile time of the quantum path: per action (the shared B) and per (action, observation).

On a random sparse Cassandra problem (``--states 60 --actions 5 --observations 21``: 18 qubits with
the ancilla) and the bundled ones, from a fresh network (empty compile cache) in one process:

- ``per_action_s``: building ``B`` over the pruned layout, transpiling it (basis cx, rz, sx, x,
  level 1), deriving ``B†`` gate by gate, and profiling both (what every observation of the action
  then shares);
- ``per_observation_s``: what each further (action, observation) adds: ``S_e`` (built,
  transpiled, profiled) and the composed profile of ``G``, with the resources of B·G^k for
  k = 0..4 composed (no circuit built);
- ``amplified_s``: building the Aer-basis B·G^1 circuit of one template (what executing needs);
- ``first_template_s``: the first template of the process (includes Qiskit's MCX synthesis
  choice for S_0, cached for the process).

``--json`` prints one object ``{"problems": {name: {...}}}``.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

import qbrl
from qbrl.compile import CompileCache, belief_update_template
from qbrl.compile.targets import as_target
from qbrl.io import write_text
from qbrl.problems.synthetic import sparse_pomdp_text


def measure(ddn, n_obs: int) -> dict:
    cache = CompileCache()
    t0 = time.perf_counter()
    first = belief_update_template(ddn, 0, 0, cache=cache)
    first.amplified_resources(4)
    first_s = time.perf_counter() - t0
    tgt = as_target(None)
    per_action, per_obs = [], []
    for a in range(1, ddn.n_actions):
        t0 = time.perf_counter()
        tpl = belief_update_template(ddn, a, 0, cache=cache)
        tpl.part.profile("B", tgt, 1)
        tpl.part.profile("B_dg", tgt, 1)
        for k in range(5):
            tpl.amplified_resources(k)
        per_action.append(time.perf_counter() - t0)
    for o in range(1, min(n_obs, ddn.n_observations)):
        t0 = time.perf_counter()
        tpl = belief_update_template(ddn, 0, o, cache=cache)
        for k in range(5):
            tpl.amplified_resources(k)
        per_obs.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    first.amplified(1, target=["cx", "u"])
    amp = time.perf_counter() - t0
    return {"states": ddn.n_states, "actions": ddn.n_actions, "observations": ddn.n_observations,
            "qubits": first.layout.num_qubits, "first_template_s": first_s,
            "per_action_s": statistics.median(per_action) if per_action else None,
            "per_observation_s": statistics.median(per_obs) if per_obs else None,
            "amplified_s": amp, "B_cx": first.resources("B").cx, "G_cx": first.resources("G").cx}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=60)
    ap.add_argument("--actions", type=int, default=5)
    ap.add_argument("--observations", type=int, default=21)
    ap.add_argument("--obs-timed", type=int, default=8, help="(action, observation) pairs timed (default 8)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = {}
    for name in ("tiger", "robot", "gridworld"):
        out[name] = measure(qbrl.load(name), args.obs_timed)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"sparse{args.states}.pomdp"
        write_text(path, sparse_pomdp_text(args.states, args.actions, args.observations, seed=1))
        out[f"sparse-{args.states}x{args.actions}x{args.observations}"] = measure(qbrl.load(path), args.obs_timed)
    result = {"problems": out, "python": platform.python_version(), "machine": platform.machine()}
    if args.json:
        print(json.dumps(result))
        return 0
    for name, r in out.items():
        print(f"{name}: {r['qubits']} qubits  first {r['first_template_s']:.3f} s  per action {r['per_action_s']}  "
              f"per (a, o) {r['per_observation_s']}  B·G^1 circuit {r['amplified_s']:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
