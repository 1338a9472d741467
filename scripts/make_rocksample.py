#!/usr/bin/env python
"""Generate RockSample[n, k] (Smith & Simmons, UAI 2004) as a POMDPX file, in the exact encoding of
APPL's ``examples/POMDPX/RockSample_7_8.pomdpx`` (variable names, entry order, numbers):

- state: ``robot_0`` / ``robot_1`` (fully observed) over the cells ``s{x}{y}`` (x major) and the
  exit state ``st``; ``rock{i}_0`` / ``rock{i}_1`` over ``bad good``;
- actions ``amn ame ams amw`` (moves: north y+1, east x+1, south y-1, west x-1), ``ac0 … ac{k-1}``
  (check rock i), ``as`` (sample); a move off the grid, or ``as`` on a cell without a rock, goes to
  ``st``, which is absorbing; sampling a rock makes it bad;
- observation ``obs_sensor`` over ``ogood obad``: ``ogood`` after moves and sampling; checking rock i
  at Euclidean distance d is right with probability (1 + 2^(-d/20)) / 2, rounded to 6 decimals
  as in the APPL file (20 is its half-efficiency distance for every map size);
- reward: +10 for moving east off the grid, -100 for the other moves off the grid and for
  sampling where there is no rock, +10 / -10 for sampling a good / bad rock, 0 otherwise;
- initial belief: the robot at ``start`` (default (0, n // 2)), each rock good with probability 1/2;
  discount 0.95.

    python scripts/make_rocksample.py 4 2 --rocks 1,1 2,3 --out qbrl/problems/data/rocksample-4-2.pomdpx

``--rocks`` omitted: k distinct cells other than the start, drawn with ``--seed``.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

import numpy as np

from qbrl.io import check_output_file, write_text

HALF_EFFICIENCY_DISTANCE = 20.0  # APPL's RockSample files use 20 for the 7x7 and the 11x11 map
MOVES = {"amn": (0, 1), "ame": (1, 0), "ams": (0, -1), "amw": (-1, 0)}
Cell = tuple[int, int]


def _g(x: float) -> str:
    return "%.15g" % x  # noqa: UP031 (the APPL file's number format)


def _entry(instance: str, table: str, tag: str = "ProbTable") -> list[str]:
    return ["\t\t\t<Entry>", f"\t\t\t\t<Instance>{instance}</Instance>", f"\t\t\t\t\t<{tag}>{table}</{tag}>",
            "\t\t\t</Entry>"]


def _function(kind: str, var: str, parents: str, entries: list[str]) -> list[str]:
    return [f"\t<{kind}>", f"\t\t<Var>{var}</Var>", f"\t\t<Parent>{parents}</Parent>",
            '\t\t<Parameter type="TBL">', "", *entries, "", "\t\t</Parameter>", f"\t</{kind}>", ""]


def cell_names(n: int) -> dict[Cell, str]:
    """``s{x}{y}`` as APPL names them (``s{x}_{y}`` when that would be ambiguous, n > 11)."""
    names = {(x, y): f"s{x}{y}" for x in range(n) for y in range(n)}
    if len(set(names.values())) < len(names):
        names = {(x, y): f"s{x}_{y}" for x in range(n) for y in range(n)}
    return names


def sensor_accuracy(d: float) -> float:
    """P(the check reports the rock's true value) at distance ``d``, rounded as APPL writes it."""
    return round((1.0 + 2.0 ** (-d / HALF_EFFICIENCY_DISTANCE)) / 2.0, 6)


def _step(n: int, cell: Cell, action: str, rocks: Sequence[Cell]) -> tuple[Cell | None, float | None]:
    """Next cell (None: the exit state) and reward of a move or sample (None: rock-dependent)."""
    if action in MOVES:
        x, y = cell[0] + MOVES[action][0], cell[1] + MOVES[action][1]
        if 0 <= x < n and 0 <= y < n:
            return (x, y), 0.0
        return None, 10.0 if action == "ame" else -100.0
    if action == "as":
        return (cell, None) if cell in rocks else (None, -100.0)
    return cell, 0.0


def _transitions(n: int, rocks: Sequence[Cell], names: dict[Cell, str], actions: list[str]) -> list[str]:
    robot = []
    for cell, name in names.items():
        for a in actions:
            nxt, _ = _step(n, cell, a, rocks)
            robot += _entry(f"{a} {name} {names[nxt] if nxt else 'st'}", "1.0")
    out = _function("CondProb", "robot_1", "action_robot robot_0", robot + _entry("* st st", "1.0"))
    for i, rock in enumerate(rocks):
        entries = _entry("* * - -", "1 0 0 1") + _entry(f"as {names[rock]} * -", "1 0")
        out += _function("CondProb", f"rock{i}_1", f"action_robot robot_0 rock{i}_0", entries)
    return out


def _observations(rocks: Sequence[Cell], names: dict[Cell, str]) -> list[str]:
    k = len(rocks)
    entries = []
    for a in MOVES:
        entries += _entry(f"{a} {' '.join(['*'] * (k + 1))} -", "1.0 0.0")
    for i, rock in enumerate(rocks):
        free = " ".join("-" if j == i else "*" for j in range(k))
        for cell, name in names.items():
            p = sensor_accuracy(math.dist(cell, rock))
            entries += _entry(f"ac{i} {name} {free} -", f"{_g(1 - p)} {_g(p)} {_g(p)} {_g(1 - p)}")
        entries += _entry(f"ac{i} st {' '.join(['*'] * k)} -", "1 0")
    entries += _entry(f"as {' '.join(['*'] * (k + 1))} -", "1.0 0.0")
    parents = " ".join(["action_robot", "robot_1"] + [f"rock{i}_1" for i in range(k)])
    return _function("CondProb", "obs_sensor", parents, entries)


def _rewards(n: int, rocks: Sequence[Cell], names: dict[Cell, str], actions: list[str]) -> list[str]:
    k = len(rocks)
    entries = []
    for cell, name in names.items():
        for a in actions:
            _, r = _step(n, cell, a, rocks)
            if r is None:  # sampling rock i: +10 if good, -10 if bad
                i = rocks.index(cell)
                for value, reward in (("bad", -10), ("good", 10)):
                    rest = " ".join(value if j == i else "*" for j in range(k))
                    entries += _entry(f"{a} {name} {rest}", str(reward), "ValueTable")
            elif r != 0.0:
                entries += _entry(f"{a} {name} {' '.join(['*'] * k)}", _g(r), "ValueTable")
    parents = " ".join(["action_robot", "robot_0"] + [f"rock{i}_0" for i in range(k)])
    return _function("Func", "reward_robot", parents, entries)


def rocksample_pomdpx(n: int, rocks: Sequence[Cell], start: Cell | None = None) -> str:
    """The POMDPX text of RockSample[n, len(rocks)] with the rocks at ``rocks`` (see the module docstring)."""
    rocks = [tuple(map(int, r)) for r in rocks]
    start = (0, n // 2) if start is None else tuple(map(int, start))
    names = cell_names(n)
    for c in [*rocks, start]:
        if c not in names:
            raise ValueError(f"cell {c} is outside the {n} x {n} grid")
    if len(set(rocks)) != len(rocks) or not rocks:
        raise ValueError(f"rocks must be one or more distinct cells, got {rocks}")
    k = len(rocks)
    actions = [*MOVES, *(f"ac{i}" for i in range(k)), "as"]
    where = " ".join(f"Rock{i} is at ({x},{y})" for i, (x, y) in enumerate(rocks))
    out = ['<?xml version="1.0" encoding="ISO-8859-1"?>', "",
           f'<pomdpx version="1.0" id="RockSample{n}{k}" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"',
           ' xsi:noNamespaceSchemaLocation="pomdpx.xsd">', "",
           f"<Description>RockSample problem for map size {n} x {n}",
           f"Robot's initial position is at ({start[0]} {start[1]}).",
           "Generated by qbrl's scripts/make_rocksample.py in the encoding of APPL's RockSample_7_8.pomdpx.",
           f"{where} ", "</Description>", "", "<Discount>0.95</Discount>", "", "<Variable>"]
    out += ['\t<StateVar vnamePrev="robot_0" vnameCurr="robot_1" fullyObs="true">',
            f"\t\t<ValueEnum>{' '.join(names.values())} st</ValueEnum>", "\t</StateVar>", ""]
    for i in range(k):
        out += [f'\t<StateVar vnamePrev="rock{i}_0" vnameCurr="rock{i}_1" fullyObs="false">',
                "\t\t<ValueEnum>bad good</ValueEnum>", "\t</StateVar>", ""]
    out += ['\t<ObsVar vname="obs_sensor">', "\t\t<ValueEnum>ogood obad</ValueEnum>", "\t</ObsVar>", "",
            '\t<ActionVar vname="action_robot">', f"\t\t<ValueEnum>{' '.join(actions)}</ValueEnum>", "\t</ActionVar>",
            "", '\t<RewardVar vname="reward_robot"/>', "", "</Variable>", "", "<InitialStateBelief>"]
    first = " ".join("1" if c == start else "0" for c in names) + " 0"
    out += _function("CondProb", "robot_0", "null", _entry("-", first))
    for i in range(k):
        out += _function("CondProb", f"rock{i}_0", "null", _entry("-", "uniform"))
    out += ["</InitialStateBelief>", "", "<StateTransitionFunction>", ""]
    out += _transitions(n, rocks, names, actions) + ["</StateTransitionFunction>", "", "<ObsFunction>"]
    out += _observations(rocks, names) + ["</ObsFunction>", "", "<RewardFunction>"]
    out += _rewards(n, rocks, names, actions) + ["</RewardFunction>", "", "</pomdpx>"]
    return "\n".join(out) + "\n"


def _cell(text: str) -> Cell:
    try:
        x, y = (int(t) for t in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a cell 'x,y', got {text!r}") from None
    return x, y


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("n", type=int, help="grid size")
    ap.add_argument("k", type=int, help="number of rocks")
    ap.add_argument("--rocks", type=_cell, nargs="+", help="rock cells 'x,y' (k of them); default: drawn with --seed")
    ap.add_argument("--start", type=_cell, help="the robot's start cell 'x,y' (default 0,n//2)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the drawn rock cells")
    ap.add_argument("--out", help="output file (default: standard output)")
    ap.add_argument("--force", action="store_true", help="replace an existing --out file")
    args = ap.parse_args(argv)
    if args.n < 1 or args.k < 1 or args.k >= args.n * args.n:
        ap.error(f"need n >= 1 and 1 <= k < n*n, got n={args.n}, k={args.k}")
    start = args.start or (0, args.n // 2)
    rocks = args.rocks
    if rocks is None:
        cells = [c for c in cell_names(args.n) if c != start]
        rocks = [cells[i] for i in np.random.default_rng(args.seed).choice(len(cells), args.k, replace=False)]
    if len(rocks) != args.k:
        ap.error(f"--rocks gives {len(rocks)} cells, k is {args.k}")
    try:
        if args.out:
            check_output_file(args.out, force=args.force)
        text = rocksample_pomdpx(args.n, rocks, start)
    except ValueError as exc:  # OutputError is a ValueError too
        ap.error(str(exc))
    if args.out:
        write_text(args.out, text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
