"""``qbrl problems``: the bundled problems — the paper's networks and the shipped files — with
their kind, file and origin (from the data folder's ``SOURCES``).

Every name listed here is accepted wherever a problem is (``qbrl run 4x3.95``,
``qbrl.load("hallway")``); Bayesian networks (kind ``bif``) go to ``qbrl query`` and
:mod:`qbrl.bn`.
"""

from __future__ import annotations

import argparse
import json

HELP = "list the bundled problems (paper networks, Cassandra, POMDPX and BIF files) and their sources"

PAPER_ORIGIN = "the QBRL paper's problem (qbrl.problems.paper; every probability in docs/problems.md)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", nargs="?", default=None,
                   help="show one problem: its file, origin and terms (default: list them all)")
    p.add_argument("--sizes", action="store_true",
                   help="also load each POMDP and give its numbers of states, actions and observations (slower)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _rows(sizes: bool) -> list[dict]:
    from ..problems import BUNDLED, load
    from ..problems.bundled import bundled_files

    rows = [{"name": n, "kind": "paper", "file": None, "origin": PAPER_ORIGIN, "terms": "part of qbrl"}
            for n in BUNDLED]
    rows += [{"name": f.name, "kind": f.kind, "file": str(f.path), "origin": f.origin, "terms": f.terms}
             for f in bundled_files().values()]
    if sizes:
        for r in rows:
            if r["kind"] != "bif":
                d = load(r["name"])
                r.update(states=d.n_states, actions=len(d.action_labels), observations=len(d.observation_labels))
    return rows


def _short(text: str, n: int = 70) -> str:
    return text if len(text) <= n else text[: n - 1] + "…"


def _find(rows: list[dict], name: str) -> dict:
    """The row named ``name`` (exactly, else ignoring case); a ValueError listing them if none is."""
    match = [r for r in rows if r["name"] == name] or [r for r in rows if r["name"].lower() == name.lower()]
    if len(match) != 1:
        raise ValueError(f"no bundled problem {name!r}; bundled: {', '.join(r['name'] for r in rows)}")
    return match[0]


def _print_table(rows: list[dict], sizes: bool) -> None:
    """One problem a line: name, kind, (sizes,) origin."""
    size_cols = ("states", "actions", "observations") if sizes else ()
    head = ["name", "kind", *size_cols, "origin"]
    table = [[r["name"], r["kind"], *(str(r.get(c, "")) for c in size_cols), _short(r["origin"])] for r in rows]
    widths = [max(len(h), *(len(t[i]) for t in table)) for i, h in enumerate(head)]
    print("  ".join(h.ljust(w) for h, w in zip(head, widths)).rstrip())
    for t in table:
        print("  ".join(c.ljust(w) for c, w in zip(t, widths)).rstrip())


def run(args: argparse.Namespace) -> int:
    rows = _rows(args.sizes)
    if args.name is not None:
        row = _find(rows, args.name)
        if args.json:
            print(json.dumps(row, indent=1))
        else:
            for key, value in row.items():
                print(f"{key}: {value}")
        return 0
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    _print_table(rows, args.sizes)
    print("\nload any of them by name (qbrl run NAME, qbrl.load(NAME)); kind 'bif' is a Bayesian network "
          "for `qbrl query`. `qbrl problems NAME` shows a file, its origin and its terms.")
    return 0
