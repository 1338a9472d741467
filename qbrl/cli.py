"""The qbrl command line: qbrl SUBCOMMAND ...

Each subcommand lives in its own module under :mod:`qbrl.commands` with ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; building the parser imports none of the
heavy layers (no qiskit, no numpy), so ``qbrl --help`` answers at once. :func:`guarded` is the
one error handler of every entry point (``qbrl``, ``scripts/inspect_circuits.py``,
``scripts/reproduce_paper.py``):

- input errors (qbrl's own errors, a bad value, a missing file, a refused size or output path):
  one line ``PROG: error: MESSAGE`` on stderr, exit status 2;
- Ctrl-C: one line saying what was kept and how to resume, exit status 130;
- anything else is a bug: one line naming it, exit status 1 (``--traceback`` shows the trace).
"""

from __future__ import annotations

import argparse
import difflib
import importlib
import sys
from collections.abc import Callable

__all__ = ["main", "COMMANDS", "build_parser", "guarded", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

# subcommand -> module under qbrl.commands
COMMANDS: dict[str, str] = {
    "track": "track",
    "inspect": "inspect",
    "run": "run",
    "compare": "compare",
    "reproduce": "reproduce",
    "advantage": "advantage",
    "problems": "problems",
    "query": "query",
}

DESCRIPTION = ("qbrl: POMDPs as dynamic decision networks, planned with quantum rejection sampling on "
               "Qiskit circuits (Aer or any SamplerV2). Start with `qbrl problems` and `qbrl run tiger`; "
               "`qbrl COMMAND --help` explains each command; the README and docs/ of the source "
               "repository tell the full story.")


def _version() -> str:
    from . import __version__

    return __version__


def _input_errors() -> tuple[type[BaseException], ...]:
    from .errors import (
        BudgetExhausted,
        ImpossibleEvidence,
        LimitExceeded,
        ModelError,
        OutputError,
        ParseError,
    )

    return (ModelError, ParseError, LimitExceeded, OutputError, ImpossibleEvidence, BudgetExhausted,
            ValueError, KeyError, OSError)


def _message(exc: BaseException) -> str:
    if isinstance(exc, KeyError) and exc.args:
        return str(exc.args[0])
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        return f"{exc.filename}: {exc.strerror}"
    text = " ".join(str(exc).split())  # one line, whatever the message held
    return text or type(exc).__name__


def _one_sigint() -> Callable[[], None] | None:
    """Make the first Ctrl-C raise KeyboardInterrupt and ignore every later one, so a second Ctrl-C
    while the first is handled (workers stopped, the note written, the process exiting) cannot
    print a traceback. Returns what restores the old handler; None (nothing changed) off the main
    thread or where SIGINT is not at Python's default (ignored in a background job, or an
    embedding application's own)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None
    old = signal.getsignal(signal.SIGINT)
    if old is not signal.default_int_handler:
        return None

    def first(signum, frame):
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, first)
    return lambda: signal.signal(signal.SIGINT, old)


def guarded(prog: str, fn: Callable[[], int | None], *, on_interrupt: Callable[[], str] | None = None,
            traceback: bool = False, exiting: bool = False) -> int:
    """Run ``fn()`` and map its outcome to an exit status (see the module docstring). ``exiting``:
    the process exits with this status (the command line), so after a Ctrl-C the SIGINT handler is
    left ignoring further ones through the exit; otherwise the caller's handler is put back."""
    restore = _one_sigint()
    try:
        return int(fn() or 0)
    except KeyboardInterrupt:
        if restore is not None:
            import signal

            signal.signal(signal.SIGINT, signal.SIG_IGN)  # also when fn raised it itself
            if exiting:
                restore = None
        print(f"{prog}: interrupted{_interrupt_note(on_interrupt)}", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        if traceback:
            raise
        line, status = _error_report(prog, exc)
        print(line, file=sys.stderr)
        return status
    finally:
        if restore is not None:
            restore()


def _interrupt_note(on_interrupt: Callable[[], str] | None) -> str:
    """``"; NOTE"`` from ``on_interrupt()`` (what was kept, how to resume), or "" without one."""
    note = ""
    if on_interrupt is not None:
        try:
            note = on_interrupt()
        except Exception:  # noqa: BLE001 - the note is best effort; the exit must be clean
            note = ""
    return f"; {note}" if note else ""


def _error_report(prog: str, exc: Exception) -> tuple[str, int]:
    """The one line and the exit status of an error: out of memory and input errors are the
    user's (2), anything else is a bug (1)."""
    if isinstance(exc, MemoryError):
        return f"{prog}: error: out of memory; use a smaller problem or fewer samples", EXIT_USAGE
    if isinstance(exc, _input_errors()):
        return f"{prog}: error: {_message(exc)}", EXIT_USAGE
    return (f"{prog}: internal error: {type(exc).__name__}: {_message(exc)} "
            "(this is a bug in qbrl; rerun with --traceback for details)"), 1


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose unknown-flag error suggests the closest flag of this command."""

    def unknown(self, extras: list[str]) -> None:
        flags = [s for a in self._actions for s in a.option_strings]
        hints = []
        for x in extras:
            if x.startswith("-"):
                close = difflib.get_close_matches(x.split("=", 1)[0], flags, n=1)
                if close:
                    hints.append(f"{x} (did you mean {close[0]}?)")
                    continue
            hints.append(x)
        self.error("unrecognized arguments: " + " ".join(hints))


def _available() -> dict[str, object]:
    mods = {}
    for name, mod in COMMANDS.items():
        try:
            mods[name] = importlib.import_module(f"qbrl.commands.{mod}")
        except ModuleNotFoundError as exc:
            if exc.name != f"qbrl.commands.{mod}":
                raise
    return mods


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="qbrl", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"qbrl {_version()}")
    parser.add_argument("--traceback", action="store_true", help="show the full Python traceback of an error")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)
    for name, mod in _available().items():
        p = sub.add_parser(name, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _module=mod)
    parser._subcommands = sub.choices  # type: ignore[attr-defined]
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status (so tests can call it)."""
    parser = build_parser()
    if not (sys.argv[1:] if argv is None else argv):  # `qbrl` alone: the commands, not just an error
        parser.print_help(sys.stderr)
        print("\nqbrl: error: choose a COMMAND (for example `qbrl problems` or `qbrl run tiger --steps 5`)",
              file=sys.stderr)
        return EXIT_USAGE
    args, extras = parser.parse_known_args(argv)
    if extras:
        parser._subcommands[args.command].unknown(extras)  # exits 2 with that subcommand's usage
    note = getattr(args._module, "on_interrupt", None)
    return guarded(f"qbrl {args.command}", lambda: args._run(args),
                   on_interrupt=(lambda: note(args)) if note else None, traceback=args.traceback,
                   exiting=argv is None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
