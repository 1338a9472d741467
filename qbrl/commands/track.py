"""``qbrl track``: exact belief tracking in a hidden-state simulation of a problem.

The hidden state is drawn from the prior and advanced by the network's own CPTs; the agent sees
only actions and observations and prints its exact belief after every step, as ``value=probability``
pairs over the joint states (a joint state's label joins its variables' values with ``,``, as
action and observation labels do). ``--json`` gives the same: ``state_labels`` in the order of each
step's ``belief`` list.
"""

from __future__ import annotations

import argparse
import json

from .argtypes import at_least

HELP = "exact belief tracking on a problem with a hidden state, one printed belief per step"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", help="bundled name (tiger, robot, gridworld, or a shipped file: `qbrl problems`), .pomdp/.pomdpx path, or a family spec")
    p.add_argument("--actions", default=None,
                   help="comma-separated actions (labels or indices) cycled over the steps; default: the first action")
    p.add_argument("--steps", type=int, default=8, help="number of steps (default 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of the hidden state and observations")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")


def run(args: argparse.Namespace) -> int:
    from ..problems import load

    at_least("steps", args.steps, 0)
    at_least("seed", args.seed, 0)
    ddn = load(args.problem)
    rows = _simulate(ddn, _actions(ddn, args.actions), steps=args.steps, seed=args.seed)
    labels = state_labels(ddn)
    if args.json:
        print(json.dumps({"problem": ddn.name, "seed": args.seed, "state_variables": list(ddn.states),
                          "state_labels": labels, "steps": rows}))
        return 0
    over = (f"the {len(labels)} values of {ddn.states[0]}" if len(ddn.states) == 1 else
            f"the {len(labels)} joint values of ({', '.join(ddn.states)})")
    print(f"{ddn.name}: exact belief over {over}, printed as value=probability (hidden state seed {args.seed})")
    for row in rows:
        b = " ".join(f"{lab}={p:.4f}" for lab, p in zip(labels, row["belief"]))
        print(f"t={row['t']:>3}  {row['action']:<14} -> {row['observation']:<14} "
              f"reward {row['reward']:>6.1f}  belief {b}")
    return 0


def _actions(ddn, text: str | None) -> list[int]:
    """The indices of ``--actions`` (labels or indices, comma-separated); None: the first action."""
    if text is not None and not text.strip(",").strip():
        raise ValueError(f"--actions {text!r} names no action; give labels or indices such as "
                         f"{','.join(ddn.action_labels[:2])} (or leave --actions out for the first action)")
    return [ddn.action_index(a) for a in text.split(",")] if text else [0]


def _simulate(ddn, actions: list[int], *, steps: int, seed: int) -> list[dict]:
    """The hidden-state simulation: per step the action (cycling over ``actions``), the drawn
    observation and reward, the expected reward and the exact belief after the update."""
    import numpy as np

    from ..exact import belief_update, expected_reward
    from ..rng import as_generator
    from ..sampling import direct_sample, sample_columns

    gen = as_generator(seed)
    cols = {c: i for i, c in enumerate(sample_columns(ddn))}
    belief = ddn.initial_belief()
    state = np.unravel_index(gen.choice(ddn.n_states, p=belief.reshape(-1)), ddn.state_shape)
    rows = []
    for t in range(steps):
        a = actions[t % len(actions)]
        onehot = np.zeros(ddn.state_shape)
        onehot[state] = 1.0
        x, _ = direct_sample(ddn, onehot, a, 1, rng=gen)
        o = int(np.ravel_multi_index([x[0, cols[n]] for n in ddn.observations], ddn.observation_shape))
        r = sum(float(ddn.variables[n].values[x[0, cols[n]]]) for n in ddn.rewards)
        er = expected_reward(ddn, belief, a)
        belief = belief_update(ddn, belief, a, o)
        state = tuple(int(x[0, cols[n]]) for n in ddn.next_states)
        rows.append({
            "t": t, "action": ddn.action_labels[a], "observation": ddn.observation_labels[o],
            "reward": r, "expected_reward": er, "belief": belief.reshape(-1).round(6).tolist(),
        })
    return rows


def state_labels(ddn) -> list[str]:
    """Labels of the joint states in the order of a flattened belief (values joined by ',')."""
    import numpy as np

    values = [ddn.variables[n].values for n in ddn.states]
    return [",".join(str(v[i]) for v, i in zip(values, idx)) for idx in np.ndindex(*ddn.state_shape)]
