"""Cassandra ``.pomdp`` files (the format of pomdp-solve, SARSOP, APPL and POMDPs.jl) in and out.

:func:`load_pomdp` reads the full grammar: the preamble (``discount``, ``values: reward|cost``,
``states`` / ``actions`` / ``observations`` as a count or a list of names, in any order), an
optional ``start:`` (a vector, a state, ``uniform``, ``start include:`` / ``start exclude:``
lists; none means uniform), then ``T:``, ``O:`` and ``R:`` statements in every form (single entry,
row, matrix; ``identity``, ``uniform``, ``reset``; ``*`` anywhere; names or indices; numbers on
the following lines), later statements overriding earlier ones, ``#`` comments.

Semantics (as pomdp-solve): unspecified T and O entries are 0 and unspecified rewards 0;
``values: cost`` negates the rewards; ``T: a : s reset`` makes the row the start distribution.
Rows and the start vector must sum to 1: within 1e-9 they are kept as written, within 1e-5
renormalised (files such as ``1d.POMDP`` write 0.333333), beyond refused. Extensions: numbers
such as ``1e-3`` or ``.5``, ``O: a identity`` when |S| = |O|, ``start: 3`` as a state index.

The result is the DDN of :class:`qbrl.problems.pomdp_tables.PomdpTables` (variables ``state``,
``state'``, ``action``, ``observation``, ``reward``). Any malformed input raises
:class:`qbrl.ParseError` naming the file, line, offending text and what was expected; the tokens
and numbers are read by :mod:`qbrl.problems.pomdp_tokens`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..errors import ModelError, ParseError
from ..model import SUM_TOL, DynamicDecisionNetwork
from .pomdp_tables import KEYWORDS, MAX_ENTRIES, NAME_RE, PomdpTables, RewardRule
from .pomdp_tokens import INT_RE, NUM_RE, Tokens, big_int, decoded
from .pomdp_write import flatten, format_pomdp, write_pomdp

__all__ = ["load_pomdp", "parse_pomdp", "parse_tables", "write_pomdp", "format_pomdp", "flatten",
           "ROW_TOL", "MAX_COUNT"]

ROW_TOL = 1e-5  # rows summing to 1 within this are renormalised; beyond, refused
_PREAMBLE = ("discount", "values", "states", "actions", "observations")
_KIND = {"states": "state", "actions": "action", "observations": "observation"}
MAX_COUNT = 1 << 16  # most states, actions or observations a count may declare
MAX_FILE_BYTES = 1 << 28  # 256 MiB: larger files are refused before reading


def load_pomdp(path: str | os.PathLike) -> DynamicDecisionNetwork:
    """Read a Cassandra ``.pomdp`` file into a DDN; the network is named after the file's stem."""
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(21, "is a folder, not a .pomdp file", str(p))
    size = p.stat().st_size
    if size > MAX_FILE_BYTES:
        raise ParseError(f"the file has {size} bytes, more than the {MAX_FILE_BYTES} qbrl reads", path=str(p),
                         expected="a Cassandra .pomdp file")
    text = decoded(p.read_bytes(), str(p))
    name = p.name[: -len(".pomdp")] if p.name.lower().endswith(".pomdp") else p.stem
    return parse_pomdp(text, path=str(p), name=name)


def parse_pomdp(text: str, *, path: str = "<string>", name: str = "pomdp") -> DynamicDecisionNetwork:
    """Parse ``.pomdp`` text (``path`` only labels error messages)."""
    tables = parse_tables(text, path=path, name=name)
    try:
        return tables.network()
    except ModelError as exc:  # should not happen after our checks; never leak a bare ModelError
        raise ParseError(f"the file does not define a valid network: {exc}", path=path) from None


def parse_tables(text: str, *, path: str = "<string>", name: str = "pomdp") -> PomdpTables:
    """Parse ``.pomdp`` text into :class:`PomdpTables` (validated, rows normalised)."""
    return _Parser(text, path, name).parse()


class _Parser(Tokens):
    def __init__(self, text: str, path: str, name: str):
        super().__init__(text, path)
        self.name = name
        self.pre: dict[str, object] = {}
        self.pre_line: dict[str, int] = {}
        self.sign = 1.0

    # ------------------------------------------------------------------ references
    def ref(self, kind: str) -> int | None:
        """A state, action or observation: name, index or '*' (None)."""
        names: tuple[str, ...] = self.pre[kind + "s"]  # type: ignore[assignment]
        tok = self.peek()
        exp = f"{'an' if kind[0] in 'ao' else 'a'} {kind} name, index 0..{len(names) - 1} or '*'"
        if tok == "*":
            self.i += 1
            return None
        if tok is not None and INT_RE.match(tok):
            if big_int(tok) >= len(names):
                self.fail(f"{kind} index {tok} out of range ({len(names)} {kind}s)", expected=exp)
            self.i += 1
            return int(tok)
        if tok is not None and tok in self.index[kind]:
            self.i += 1
            return self.index[kind][tok]
        if tok is None or tok == ":" or tok in KEYWORDS or NUM_RE.match(tok):
            self.fail(f"missing {kind}", expected=exp)
        self.fail(f"unknown {kind} {tok!r}", expected=exp)

    # ------------------------------------------------------------------ preamble
    def preamble(self) -> None:
        while self.peek() in _PREAMBLE and self.peek(1) == ":":
            self.preamble_item()
        self.require_preamble()
        self.index = {_KIND[k]: {n: i for i, n in enumerate(self.pre[k])} for k in _KIND}  # type: ignore[arg-type]
        self.empty_tables()

    def preamble_item(self) -> None:
        key, line = self.peek(), self.line()
        if key in self.pre:
            self.fail(f"{key!r} given twice (first on line {self.pre_line[key]})", expected="each preamble item once")
        self.i += 2
        self.pre_line[key] = line
        if key == "discount":
            self.pre[key] = self.discount(line)
        elif key == "values":
            self.pre[key] = self.values_type()
        else:
            self.pre[key] = self.name_list(key, line)

    def discount(self, line: int) -> float:
        vals = self.numbers()
        if len(vals) != 1:
            self.fail("discount needs one number", line=line, expected="discount: <number in (0, 1]>")
        if not 0.0 < vals[0][0] <= 1.0:
            self.fail("discount outside (0, 1]", line=line, text=vals[0][2], expected="a number in (0, 1]")
        return vals[0][0]

    def values_type(self) -> str:
        tok = self.peek()
        if tok not in ("reward", "cost"):
            self.fail("unknown values type", expected="'reward' or 'cost'")
        self.i += 1
        return tok

    def require_preamble(self) -> None:
        """Refuse a preamble without discount:, states:, actions: or observations:."""
        missing = [k for k in _PREAMBLE if k not in self.pre and k != "values"]
        if not missing:
            return
        tok = self.peek()
        if tok is not None and tok not in ("start", "T", "O", "R") and self.statement_start():
            self.fail(f"unknown keyword {tok!r}", expected="discount:, values:, states:, actions:, observations:")
        self.fail(f"missing {', '.join(repr(m + ':') for m in missing)} in the preamble",
                  expected="discount:, states:, actions: and observations: before start:, T:, O:, R:")

    def empty_tables(self) -> None:
        """The tables the statements fill in (T and O zero, the start uniform), bounded first."""
        nS, nA, nO = (len(self.pre[k]) for k in ("states", "actions", "observations"))  # type: ignore[arg-type]
        if nA * nS * nS > MAX_ENTRIES or nA * nS * nO > MAX_ENTRIES:
            self.fail(f"{nS} states, {nA} actions and {nO} observations are too many for dense tables",
                      line=self.pre_line["states"], text=str(nS),
                      expected=f"|A|·|S|² and |A|·|S|·|O| at most {MAX_ENTRIES}")
        self.T = np.zeros((nA, nS, nS))
        self.O = np.zeros((nA, nS, nO))
        self.T_line = np.zeros((nA, nS), dtype=np.int64)
        self.O_line = np.zeros((nA, nS), dtype=np.int64)
        self.start = np.full(nS, 1.0 / nS)
        self.rules: list[RewardRule] = []

    def name_list(self, key: str, line: int) -> tuple[str, ...]:
        kind = _KIND[key]
        items = self.until_statement()
        if len(items) == 1 and INT_RE.match(items[0][0]):
            names = self.counted_names(key, items[0][0], line)
        else:
            names = self.listed_names(kind, items, line)
        least = 1 if key == "actions" else 2  # one action: a hidden Markov model, fine for inference
        if len(names) < least:
            self.fail(f"qbrl needs at least {least} {key}", line=line, text=" ".join(t for t, _ in items) or "nothing",
                      expected=f"a count >= {least} or at least {least} {kind} name{'s' if least > 1 else ''}")
        return names

    def counted_names(self, key: str, tok: str, line: int) -> tuple[str, ...]:
        """``states: 3`` and the like: the names ``s0 s1 s2`` (first letter of the kind, index)."""
        n = big_int(tok)
        if n > MAX_COUNT:
            self.fail(f"too many {key}", line=line, text=tok, expected=f"a count of at most {MAX_COUNT}")
        return tuple(f"{_KIND[key][0]}{i}" for i in range(n))

    def listed_names(self, kind: str, items: list[tuple[str, int]], line: int) -> tuple[str, ...]:
        for tok, ln in items:
            if not NAME_RE.match(tok) or tok in KEYWORDS:
                why = "a keyword" if tok in KEYWORDS else "not a valid name (a letter, then letters, digits, '_' or '-')"
                self.fail(f"{kind} name {tok!r} is {why}", line=ln, text=tok,
                          expected=f"a count or a list of {kind} names")
        names = tuple(t for t, _ in items)
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            self.fail(f"duplicate {kind} name {dup!r}", line=line, text=dup, expected="distinct names")
        return names

    # ------------------------------------------------------------------ start
    def start_spec(self) -> None:
        line = self.line()
        self.i += 1  # 'start'
        mode = self.peek()
        if mode in ("include", "exclude"):
            self.i += 1
            self.colon(f"start {mode}")
            self.start = self.start_subset(mode, line)
        else:
            self.colon("start")
            self.start = self.start_distribution(line)

    def start_subset(self, mode: str, line: int) -> np.ndarray:
        """``start include:`` / ``start exclude:``: uniform over the states listed / not listed."""
        chosen = np.zeros(len(self.start), dtype=bool)
        count = 0
        while self.peek() is not None and not self.statement_start():
            idx = self.ref("state")
            chosen[slice(None) if idx is None else idx] = True
            count += 1
        if not count:
            self.fail(f"empty start {mode} list", expected="one or more states")
        mask = chosen if mode == "include" else ~chosen
        if not mask.any():
            self.fail("start exclude removes every state", line=line, text="start exclude",
                      expected="at least one state left")
        return mask / mask.sum()

    def start_distribution(self, line: int) -> np.ndarray:
        """``start:`` followed by ``uniform``, one state (name or index) or a vector of probabilities."""
        nS = len(self.start)
        tok = self.peek()
        if tok == "uniform":
            self.i += 1
            return self.start  # already uniform
        if tok == "reset":
            self.fail("'reset' is only allowed in a T: row", expected="probabilities, a state or 'uniform'")
        if self.one_state_here():
            one = np.zeros(nS)
            one[self.ref("state")] = 1.0
            return one
        vec = self.probs(nS, "start", line)
        if vec is None:
            self.fail("missing start distribution", expected=f"{nS} probabilities, a state or 'uniform'")
        return self.normalised(vec, "the start distribution", line)

    def one_state_here(self) -> bool:
        """True if a state's name, or an index that is not the first of several numbers, comes next."""
        tok = self.peek()
        return tok is not None and bool(NAME_RE.match(tok) and tok not in KEYWORDS
                                        or INT_RE.match(tok) and not NUM_RE.match(self.peek(1) or ""))

    def normalised(self, row: np.ndarray, what: str, line: int) -> np.ndarray:
        total = float(row.sum())
        if abs(total - 1.0) > ROW_TOL:
            self.fail(f"{what} sums to {total:.9g}", line=line, text=f"sum {total:.9g}",
                      expected=f"entries summing to 1 (within {ROW_TOL:g})")
        return row / total if abs(total - 1.0) > SUM_TOL else row

    # ------------------------------------------------------------------ T, O, R
    def matrix(self, rows: int, cols: int, what: str, line: int, *, identity: bool, reset: bool):
        named = self.named_matrix(rows, cols, what, identity=identity, reset=reset)
        if named is not None:
            return named
        vals = self.probs(rows * cols, what, line)
        if vals is None:
            shape = f"{rows * cols} probabilities" if rows > 1 else f"{cols} probabilities"
            extra = ", 'identity'" if identity and rows == cols else ""
            extra += ", 'reset'" if reset else ""
            self.fail(f"missing entries for {what}", expected=f"{shape}, 'uniform'{extra}")
        return vals.reshape(rows, cols) if rows > 1 else vals

    def named_matrix(self, rows: int, cols: int, what: str, *, identity: bool, reset: bool) -> np.ndarray | None:
        """The table a keyword here names (``uniform``, ``identity``, ``reset``), consumed; else None."""
        tok = self.peek()
        if tok == "uniform":
            table = np.full((rows, cols) if rows > 1 else (cols,), 1.0 / cols)
        elif tok == "identity" and identity and rows == cols:
            table = np.eye(rows)
        elif tok == "reset":
            if not reset:
                self.fail(f"'reset' is only allowed in T: rows, not in {what}", expected="probabilities or 'uniform'")
            table = self.start.copy()
        else:
            return None
        self.i += 1
        return table

    def prob_statement(self, key: str) -> None:
        line = self.line()
        self.i += 2  # 'T' ':' or 'O' ':'
        nS = self.T.shape[1]
        cols_kind = "state" if key == "T" else "observation"
        ncols = nS if key == "T" else self.O.shape[2]
        table, lines = (self.T, self.T_line) if key == "T" else (self.O, self.O_line)
        a = self.ref("action")
        asel = slice(None) if a is None else a
        if self.peek() == ":":
            self.i += 1
            s = self.ref("state")
            ssel = slice(None) if s is None else s
            if self.peek() == ":":
                self.i += 1
                c = self.ref(cols_kind)
                vals = self.probs(1, f"the {key}: entry", line)
                if vals is None:
                    self.fail(f"missing probability of the {key}: entry", expected="a probability")
                table[asel, ssel, slice(None) if c is None else c] = vals[0]
            else:
                table[asel, ssel, :] = self.matrix(1, ncols, f"the {key}: row", line,
                                                   identity=False, reset=key == "T")
            lines[asel, ssel] = line
        else:
            table[asel] = self.matrix(nS, ncols, f"the {key}: matrix", line, identity=True, reset=False)
            lines[asel] = line

    def reward_statement(self) -> None:
        line = self.line()
        self.i += 2
        nS, nO = self.O.shape[1:]
        a = self.ref("action")
        self.colon("R: <action>")
        s = self.ref("state")
        end = obs = None
        if self.peek() == ":":
            self.i += 1
            end = self.ref("state")
            if self.peek() == ":":
                self.i += 1
                obs = self.ref("observation")
                want, shape = 1, ()
            else:
                want, shape = nO, (nO,)
        else:
            want, shape = nS * nO, (nS, nO)
        vals = self.numbers()
        if len(vals) != want:
            found = " ".join(t for _, _, t in vals[:6]) + (" ..." if len(vals) > 6 else "") if vals else None
            self.fail(f"wrong number of entries for the R: statement: {len(vals)} given", line=line,
                      text=found, expected=f"{want} number{'s' if want != 1 else ''}")
        value: float | np.ndarray = np.array([v for v, _, _ in vals]).reshape(shape) if shape else vals[0][0]
        self.rules.append(RewardRule(a, s, end, obs, value, line))

    # ------------------------------------------------------------------ driver
    def parse(self) -> PomdpTables:
        self.preamble()
        if self.peek() == "start" and self.statement_start():
            self.start_spec()
        while self.peek() is not None:
            self.statement()
        self.check_rows("T", self.T, self.T_line, "state")
        self.check_rows("O", self.O, self.O_line, "end state")
        if self.pre.get("values") == "cost":
            self.sign = -1.0
        return PomdpTables(
            name=self.name, discount=float(self.pre["discount"]),  # type: ignore[arg-type]
            states=self.pre["states"], actions=self.pre["actions"],  # type: ignore[arg-type]
            observations=self.pre["observations"], start=self.start,  # type: ignore[arg-type]
            T=self.T, Z=self.O, rules=tuple(self.rules), sign=self.sign,
        )

    def statement(self) -> None:
        tok = self.peek()
        if tok in ("T", "O") and self.peek(1) == ":":
            self.prob_statement(tok)
        elif tok == "R" and self.peek(1) == ":":
            self.reward_statement()
        else:
            self.not_a_statement(tok)

    def not_a_statement(self, tok: str) -> NoReturn:
        if tok in _PREAMBLE and self.peek(1) == ":":
            self.fail(f"{tok + ':'!r} must come before start:, T:, O: and R:", expected="T:, O: or R:")
        if tok == "start" and self.statement_start():
            self.fail("start: must come right after the preamble, before T:, O: and R:",
                      expected="T:, O: or R:")
        if self.statement_start():
            self.fail(f"unknown keyword {tok!r}", expected="T:, O: or R:")
        self.fail("unexpected text", expected="T:, O: or R: (or too many numbers in the statement before)")

    def check_rows(self, key: str, table: np.ndarray, lines: np.ndarray, what: str) -> None:
        sums = table.sum(axis=2)
        err = np.abs(sums - 1.0)
        bad = np.argwhere(err > ROW_TOL)
        if bad.size:
            a, s = (int(x) for x in bad[0])
            an, sn = self.pre["actions"][a], self.pre["states"][s]  # type: ignore[index]
            if lines[a, s]:
                self.fail(f"{key}: row of action {an!r}, {what} {sn!r} sums to {sums[a, s]:.9g}",
                          line=int(lines[a, s]), text=f"sum {sums[a, s]:.9g}",
                          expected=f"rows summing to 1 (within {ROW_TOL:g})")
            self.fail(f"no {key}: entries for action {an!r}, {what} {sn!r} (the row sums to 0)",
                      line=self.last_line, text="end of file", expected=f"{'an' if key == 'O' else 'a'} {key}: row for every action and {what}")
        fix = err > SUM_TOL
        if fix.any():
            table[fix] /= sums[fix][:, None]
