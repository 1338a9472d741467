"""The flag values the commands check, written once: argparse ``type=`` parsers, the range checks
of parsed flags and the help lines of the registered strategies.

- :func:`positive_int`, :func:`budget`, :func:`positive_ints` — argparse types: a bad value is an
  ``argparse.ArgumentTypeError`` (the usage and ``argument --flag: MESSAGE``, exit status 2);
- :func:`at_least` — a parsed flag's lower bound, checked in a command's ``run``: a bad value is
  a ``ValueError`` ``--flag must be >= LOW, got VALUE`` (one line from :func:`qbrl.cli.guarded`);
- :func:`strategy_help` — ``name: summary`` of each registered backend or schedule
  (:mod:`qbrl.quantum.registry`), for a flag's help.

It imports nothing heavy, so building the parser stays fast.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable, Mapping
from typing import Any

__all__ = ["positive_int", "budget", "positive_ints", "at_least", "strategy_help"]


def _positive(text: str, message: str) -> int:
    """``int(text)`` if it is >= 1; otherwise ``ArgumentTypeError(message)``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(message) from None
    if value < 1:
        raise argparse.ArgumentTypeError(message)
    return value


def positive_int(text: str) -> int:
    """argparse type: a positive int."""
    return _positive(text, f"expected a positive int, got {text!r}")


def budget(text: str) -> int | str:
    """argparse type of ``--budget``: a positive int, or ``auto``."""
    if text == "auto":
        return text
    return _positive(text, f"budget must be a positive int or 'auto', got {text!r}")


def positive_ints(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated positive ints (at least one)."""
    try:
        out = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated ints, got {text!r}") from None
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f"expected positive ints, got {text!r}")
    return out


def at_least(flag: str, value: Any, low: int) -> None:
    """Refuse ``value`` of ``--flag`` below ``low`` (None: the flag was not given, nothing to check);
    ``flag`` is the argparse dest (``reward_samples`` is ``--reward-samples``)."""
    if value is not None and value < low:
        raise ValueError(f"--{flag.replace('_', '-')} must be >= {low}, got {value}")


def strategy_help(table: Mapping[str, Any], names: Iterable[str]) -> str:
    """``name: summary; ...`` of the strategies ``names`` of a registry ``table``."""
    return "; ".join(f"{n}: {table[n].summary}" for n in names)
