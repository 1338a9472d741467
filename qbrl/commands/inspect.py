"""``qbrl inspect``: compile a belief update, print the resources of B, S_e, S_0, G and B·G^k.

``scripts/inspect_circuits.py`` runs the same :func:`run` (through :func:`main`).
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = "compile a belief update (B, S_e, S_0, G, B·G^k) and print its gate counts; --write regenerates circuits/"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("problem", nargs="?", help="bundled name (tiger, robot, gridworld, or a shipped file: `qbrl problems`) or .pomdp/.pomdpx path; "
                   "not needed with --write")
    p.add_argument("--action", default="0", help="action label or index (default 0)")
    p.add_argument("--observation", default="0", help="observation label or index (default 0)")
    p.add_argument("--k", type=int, default=1, help="Grover power of the B·G^k component (default 1)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--basis", default=None, help="comma-separated basis gates (default cx,rz,sx,x)")
    g.add_argument("--target", default=None,
                   help="generic-line | generic-heavyhex | a fake IBM backend name (needs qiskit-ibm-runtime)")
    p.add_argument("--opt", type=int, default=1, help="transpiler optimisation level 0-3 (default 1)")
    p.add_argument("--json", action="store_true", help="print one JSON object keyed by component")
    p.add_argument("--qasm", metavar="FILE", help="write B·G^k (initial belief bound, measured) as OpenQASM 3")
    p.add_argument("--draw", action="store_true", help="print a text drawing of B·G^k")
    p.add_argument("--png", metavar="FILE", help="draw B·G^k to a PNG (needs matplotlib and pylatexenc)")
    p.add_argument("--write", metavar="DIR", help="regenerate DIR (e.g. circuits/) for tiger, robot, gridworld")
    p.add_argument("--force", action="store_true", help="replace existing --qasm / --png files")


def _check_first(args: argparse.Namespace) -> None:
    """Refuse a bad --k and every output path before any compiling."""
    from ..guards import check_grover_power
    from ..io import check_output_dir, check_output_file

    if args.k < 0:
        raise ValueError(f"--k must be >= 0, got {args.k}")
    check_grover_power(args.k)  # before any compiling: --k 100000 is refused at once
    for flag in ("qasm", "png"):
        if getattr(args, flag):
            check_output_file(getattr(args, flag), force=args.force, flag=f"--{flag}")
    if args.write:
        check_output_dir(args.write, flag="--write")


def run(args: argparse.Namespace) -> int:
    _check_first(args)
    from ..compile.inspect import format_report, inspect_query, resolve_target, write_circuits
    from ..compile.template import belief_update_template
    from ..problems import load

    if args.write:
        entries = write_circuits(args.write)
        print(f"wrote {len(entries)} circuits and manifest.json to {args.write}")
        if args.problem is None:
            return 0
    if args.problem is None:
        raise ValueError("give a PROBLEM (e.g. tiger), or --write DIR")
    ddn = load(args.problem)
    tpl = belief_update_template(ddn, args.action, args.observation)
    target = resolve_target(args.basis, args.target, num_qubits=tpl.layout.num_qubits)
    rep = inspect_query(ddn, tpl.action, tpl.observation, k=args.k, target=target, opt=args.opt)
    if args.json:
        print(json.dumps(rep))
    else:
        print(format_report(rep))
    if args.qasm or args.draw or args.png:
        _circuit_outputs(args, tpl, target)
    return 0


def _circuit_outputs(args: argparse.Namespace, tpl, target) -> None:
    """B·G^k bound to the initial belief: --qasm, --draw and --png (notes on stderr under --json)."""
    from ..compile.inspect import COMPONENTS, bound_circuit

    qc = bound_circuit(tpl, k=args.k, target=target, opt=args.opt)
    notes = sys.stderr if args.json else sys.stdout
    if args.qasm:
        from qiskit import qasm3

        from ..io import write_text

        write_text(args.qasm, qasm3.dumps(qc))
        print(f"wrote OpenQASM 3 of {COMPONENTS[-1].replace('^k', f'^{args.k}')} to {args.qasm}", file=notes)
    if args.draw:
        print(qc.draw(output="text", fold=-1), file=notes)
    if args.png:
        _png(qc, args.png)


def _png(qc, path: str) -> None:
    from ..io import atomic_write

    try:
        import matplotlib

        matplotlib.use("Agg")
        fig = qc.draw(output="mpl", fold=60)
    except ImportError as exc:  # MissingOptionalLibraryError is an ImportError
        raise ValueError(f"--png needs the plot extra: {exc}") from None
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=80, bbox_inches="tight")


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point (``scripts/inspect_circuits.py``), same arguments as ``qbrl inspect``."""
    parser = argparse.ArgumentParser(prog="inspect_circuits.py", description=HELP)
    add_arguments(parser)
    args = parser.parse_args(argv)
    from ..cli import guarded

    return guarded("inspect", lambda: run(args))
