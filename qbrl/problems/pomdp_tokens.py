"""The token stream of a Cassandra ``.pomdp`` file, the lower half of :mod:`qbrl.problems.pomdp`'s parser.

:func:`decoded` turns the file's bytes into text (refusing binary and non-UTF-8 files);
:class:`Tokens` splits the text into tokens (``:``, ``*`` and runs of other non-blank characters,
``#`` comments dropped), each with its line, and reads what every statement is made of: numbers
(a lone ``+`` or ``-`` before a number is its sign) and probabilities. Every mistake raises
:class:`qbrl.ParseError` naming the file, line, offending text and what was expected.
"""

from __future__ import annotations

import math
import re
from typing import NoReturn

import numpy as np

from ..errors import ParseError

__all__ = ["Tokens", "INT_RE", "NUM_RE", "big_int", "decoded"]

_TOKEN = re.compile(r"[:*]|[^\s:*]+")
INT_RE = re.compile(r"\d+\Z")
NUM_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")


def big_int(tok: str) -> int:
    """A digit string as an int (huge ones as a number larger than any table)."""
    return int(tok) if len(tok) <= 18 else 10**18


def decoded(data: bytes, path: str) -> str:
    """The bytes of the file ``path`` as text; refused when binary (NUL bytes) or not UTF-8."""
    if b"\x00" in data:
        raise ParseError("the file holds NUL bytes: it is binary, not a Cassandra POMDP file", path=path,
                         line=data[: data.index(b"\x00")].count(b"\n") + 1, expected="a text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise ParseError("the file is not UTF-8 text", path=path, line=line,
                         text=repr(data[exc.start: exc.start + 1])[1:], expected="a text file") from None


def _looks_numeric(tok: str) -> bool:
    """True if ``tok`` starts like a number (a digit or '.', after an optional sign)."""
    return tok[0] in "0123456789." or tok[0] in "+-" and tok[1:2] in tuple("0123456789.")


class Tokens:
    """The tokens of ``text`` with their lines and a read position ``i``."""

    def __init__(self, text: str, path: str):
        self.path = path
        self.toks: list[tuple[str, int]] = []
        for n, line in enumerate(text.split("\n"), start=1):
            self.toks += [(m.group(), n) for m in _TOKEN.finditer(line.split("#", 1)[0])]
        self.last_line = text.count("\n") + 1
        self.i = 0

    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.toks[j][0] if j < len(self.toks) else None

    def line(self, k: int = 0) -> int:
        j = self.i + k
        return self.toks[j][1] if j < len(self.toks) else self.last_line

    def fail(self, message: str, *, expected: str | None = None, k: int = 0, line: int | None = None,
             text: str | None = None) -> NoReturn:
        found = text if text is not None else (self.peek(k) if self.peek(k) is not None else "end of file")
        raise ParseError(message, path=self.path, line=line if line is not None else self.line(k),
                         text=found, expected=expected)

    def colon(self, after: str) -> None:
        if self.peek() != ":":
            self.fail(f"missing ':' after {after!r}", expected="':'")
        self.i += 1

    def statement_start(self, k: int = 0) -> bool:
        return self.peek(k + 1) == ":" or (self.peek(k) == "start" and self.peek(k + 1) in ("include", "exclude"))

    def until_statement(self) -> list[tuple[str, int]]:
        """Every token (with its line) up to the next statement or the end."""
        items = []
        while self.peek() is not None and not self.statement_start():
            items.append((self.peek(), self.line()))
            self.i += 1
        return items

    # ------------------------------------------------------------------ numbers
    def numbers(self) -> list[tuple[float, int, str]]:
        """Every number from here on (a lone '+' or '-' before a number is its sign)."""
        out = []
        while (item := self.number()) is not None:
            out.append(item)
        return out

    def number(self) -> tuple[float, int, str] | None:
        """The number here as ``(value, line, text)``, consumed; None (nothing consumed) if none."""
        tok, after = self.peek(), self.peek(1)
        if tok in ("+", "-") and after is not None and NUM_RE.match(after) and after[0] not in "+-":
            text, width = tok + after, 2
        elif tok is not None and NUM_RE.match(tok):
            text, width = tok, 1
        else:
            if tok is not None and _looks_numeric(tok):
                self.fail("not a number", line=self.line(), text=tok, expected="a number such as 0.25 or 1e-3")
            return None
        line = self.line()
        self.i += width
        value = float(text)
        if not math.isfinite(value):
            self.fail("number out of range", line=line, text=text, expected="a finite number")
        return value, line, text

    def probs(self, n: int, what: str, line: int) -> np.ndarray | None:
        """Exactly ``n`` probabilities (or None when no number follows)."""
        vals = self.numbers()
        if not vals:
            return None
        if len(vals) != n:
            self.fail(f"wrong number of entries for {what}: {len(vals)} given", line=line,
                      text=" ".join(t for _, _, t in vals[:6]) + (" ..." if len(vals) > 6 else ""),
                      expected=f"{n} number{'s' if n != 1 else ''}")
        for v, ln, t in vals:
            if not 0.0 <= v <= 1.0:
                self.fail(f"probability outside [0, 1] in {what}", line=ln, text=t,
                          expected="a probability in [0, 1]")
        return np.array([v for v, _, _ in vals])
