"""Exceptions raised by qbrl.

Every error names the culprit (a variable, a file and line, a query) so a user can fix the
input without reading our source.
"""

from __future__ import annotations

from typing import Any

__all__ = ["ModelError", "ImpossibleEvidence", "BudgetExhausted", "ParseError", "LimitExceeded", "OutputError"]


class ModelError(ValueError):
    """A network, CPT or belief is malformed; the message names the variable and the problem."""


class ImpossibleEvidence(ValueError):
    """The evidence of a query has probability exactly 0 under the network and belief."""


class BudgetExhausted(RuntimeError):
    """A sampler hit its query cap before it met its stop rule.

    ``stats`` holds the :class:`qbrl.stats.SamplingStats` spent so far, ``samples`` the
    accepted samples obtained before the cap (possibly empty).
    """

    def __init__(self, message: str, *, stats: Any = None, samples: Any = None) -> None:
        super().__init__(message)
        self.stats = stats
        self.samples = samples


class ParseError(ValueError):
    """A problem file is malformed; the message gives file, line, offending text and what was expected."""

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        line: int | None = None,
        text: str | None = None,
        expected: str | None = None,
    ) -> None:
        parts = []
        if path is not None:
            parts.append(str(path))
        if line is not None:
            parts.append(f"line {line}")
        where = ":".join(parts)
        full = f"{where}: {message}" if where else message
        if text is not None:
            full += f" (found {text!r})"
        if expected is not None:
            full += f"; expected {expected}"
        super().__init__(full)
        self.path = path
        self.line = line
        self.text = text
        self.expected = expected


class LimitExceeded(ValueError):
    """Work refused before it starts because it would pass a size limit (memory, circuit size,
    Grover power, planning tree, query cap); the message names the quantity, its estimate, the
    limit and the option that raises it.
    """

    def __init__(self, message: str, *, what: str = "", value: float | None = None,
                 limit: float | None = None, option: str | None = None) -> None:
        super().__init__(message)
        self.what, self.value, self.limit, self.option = what, value, limit, option


class OutputError(ValueError):
    """An output path cannot be written (a directory, a missing parent, no permission, an
    existing file without ``force``); checked before any work is done."""
