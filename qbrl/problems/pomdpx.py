"""POMDPX files (the XML format of APPL / SARSOP) in: a POMDPX file *is* a factored DDN.

Parsed with the standard library's expat (DTDs refused; :mod:`qbrl.problems.pomdpx_tree`), keeping
each element's line, so every :class:`qbrl.ParseError` names the file, the line and what was
expected. The mapping (docs/pomdpx.md):
a ``StateVar`` gives the slice-t state ``vnamePrev`` and its t+1 copy ``vnameCurr`` (``fullyObs`` is
checked, then ignored); ``ActionVar`` (one or several), ``ObsVar`` and ``RewardVar`` their DDN
variables; each ``CondProb`` a CPT whose axes are its ``Parent`` list then its ``Var``; the
initial belief is the product of the ``InitialStateBelief`` CondProbs; each ``Func`` (several of one
``RewardVar`` are summed) a reward variable whose values are its distinct numbers, sorted, with a
deterministic CPT. Tables: ``Parameter type="TBL"`` only; in an ``Instance`` a value name or index,
``*`` (every value) or ``-`` (an axis the table enumerates, row-major); ``identity`` and ``uniform``;
later entries overwrite earlier ones. A CondProb must give every parent configuration (cells not
given are 0) and rows must sum to 1 (within SUM_TOL kept, within RENORM_TOL renormalised with a
warning, beyond refused); a Func's configurations not given are worth 0, as in APPL.
"""

from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import NoReturn

import numpy as np

from ..errors import ModelError, ParseError
from ..model import MAX_CPT_ENTRIES, DynamicDecisionNetwork
from ..variables import MAX_VALUES, RENORM_TOL, SUM_TOL, Variable
from .pomdpx_tree import Node, element_tree
from .pomdpx_write import format_pomdpx, write_pomdpx

__all__ = ["load_pomdpx", "parse_pomdpx", "format_pomdpx", "write_pomdpx", "MAX_FILE_BYTES"]

MAX_FILE_BYTES = 1 << 28  # 256 MiB: larger files are refused before reading
_SECTIONS = ("Description", "Discount", "Variable", "InitialStateBelief", "StateTransitionFunction",
             "ObsFunction", "RewardFunction")
_PREFIX = {"StateVar": "s", "ObsVar": "o", "ActionVar": "a"}


def load_pomdpx(path: str | os.PathLike) -> DynamicDecisionNetwork:
    """Read a POMDPX file into a DDN; the network is named after the file's stem."""
    p = Path(path)
    if p.is_dir():
        raise IsADirectoryError(21, "is a folder, not a .pomdpx file", str(p))
    if (size := p.stat().st_size) > MAX_FILE_BYTES:
        raise ParseError(f"the file has {size} bytes, more than the {MAX_FILE_BYTES} qbrl reads", path=str(p),
                         expected="a POMDPX file")
    return _Reader(element_tree(p.read_bytes(), str(p), encoding=None), str(p), p.stem).network()


def parse_pomdpx(text: str, *, path: str = "<string>", name: str = "pomdpx") -> DynamicDecisionNetwork:
    """Parse POMDPX text (``path`` only labels error messages)."""
    return _Reader(element_tree(text.encode("utf-8"), path, encoding="utf-8"), path, name).network()


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


class _Reader:
    def __init__(self, root: Node, path: str, name: str):
        self.root, self.path, self.name = root, path, name
        self.kind: dict[str, str] = {}  # name -> "state", "next", "action", "observation", "reward"
        self.values: dict[str, tuple[str, ...]] = {}
        self.index: dict[str, dict[str, int]] = {}  # name -> {value name: index}
        self.line: dict[str, int] = {}
        self.prev: dict[str, str] = {}  # t+1 name -> slice-t name

    def fail(self, message: str, node: Node | None = None, *, line: int | None = None,
             expected: str | None = None, text: str | None = None) -> NoReturn:
        at = line if line is not None else (node or self.root).line
        raise ParseError(message, path=self.path, line=at, text=text, expected=expected)

    def child(self, node: Node, tag: str) -> Node:
        found = [c for c in node.children if c.tag == tag]
        if len(found) != 1:
            what = f"a second <{tag}>" if found else f"no <{tag}>"
            self.fail(f"<{node.tag}> has {what}", found[1] if found else node, expected=f"exactly one <{tag}>")
        return found[0]

    # ------------------------------------------------------------------ the document
    def network(self) -> DynamicDecisionNetwork:
        root = self.root
        if root.tag != "pomdpx":
            self.fail(f"the root element is <{root.tag}>", root, expected="<pomdpx>")
        sections = self.sections()
        discount = self.discount(self.child(root, "Discount"))
        variables = self.variables(self.child(root, "Variable"))
        self.require_sections(sections)
        belief = self.belief(sections["InitialStateBelief"])
        parents, cpts = self.cond_probs(sections)
        rewards = self.rewards(sections["RewardFunction"], parents, cpts)
        try:
            return DynamicDecisionNetwork(variables + rewards, parents, cpts, initial_belief=belief,
                                          discount=discount, name=self.name)
        except ModelError as exc:
            self.fail(f"the file does not define a valid network: {exc}", root)

    def sections(self) -> dict[str, list[Node]]:
        """The root's children by tag; an unknown one is refused."""
        sections: dict[str, list[Node]] = {t: [] for t in _SECTIONS}
        for node in self.root.children:
            if node.tag not in sections:
                self.fail(f"unknown element <{node.tag}>", node, expected=" or ".join(f"<{t}>" for t in _SECTIONS))
            sections[node.tag].append(node)
        return sections

    def require_sections(self, sections: dict[str, list[Node]]) -> None:
        """The belief and transitions, and the observations and rewards when such variables exist."""
        kinds = set(self.kind.values())
        for tag in ("InitialStateBelief", "StateTransitionFunction") + ("ObsFunction",) * ("observation" in kinds) \
                + ("RewardFunction",) * ("reward" in kinds):
            if not sections[tag]:
                self.fail(f"missing <{tag}>", self.root, expected=f"a <{tag}> section")

    def cond_probs(self, sections: dict[str, list[Node]]) -> tuple[dict[str, list[str]], dict[str, np.ndarray]]:
        """Parents and CPT of every next-state and observation variable, one CondProb each."""
        parents: dict[str, list[str]] = {}
        cpts: dict[str, np.ndarray] = {}
        for tag, kind in (("StateTransitionFunction", "next"), ("ObsFunction", "observation")):
            for node in (n for sec in sections[tag] for n in sec.children):
                var, ps, table = self.cond_prob(node, tag, kind)
                if var in cpts:
                    self.fail(f"a second CondProb for {var!r}", node, expected="one CondProb per variable")
                parents[var], cpts[var] = ps, table
            for var in (n for n, k in self.kind.items() if k == kind and n not in cpts):
                self.fail(f"{tag} has no CondProb for {var!r}", sections[tag][0], expected=f"a CondProb with <Var>{var}</Var>")
        return parents, cpts

    def discount(self, node: Node) -> float:
        value = _float(text := node.text.strip())
        if not 0.0 < value <= 1.0:
            self.fail("the discount is not a number in (0, 1]", node, text=text, expected="a number in (0, 1]")
        return value

    # ------------------------------------------------------------------ variables
    def declare(self, name: str | None, kind: str, values: tuple, node: Node) -> None:
        if not name or len(name.split()) != 1:
            self.fail(f"<{node.tag}> needs a variable name", node, text=name, expected="a name without spaces")
        if name in self.kind or name == "null":
            why = f"first declared on line {self.line[name]}" if name in self.kind else "a reserved word"
            self.fail(f"duplicate variable name {name!r} ({why})", node, expected="distinct variable names")
        self.kind[name], self.values[name], self.line[name] = kind, values, node.line
        self.index[name] = {v: i for i, v in enumerate(values)}

    def value_names(self, node: Node) -> tuple[str, ...]:
        found = [c for c in node.children if c.tag in ("ValueEnum", "NumValues")]
        if len(found) != 1:
            self.fail(f"<{node.tag}> needs one <ValueEnum> or <NumValues>", node, expected="its values")
        el = found[0]
        if el.tag == "ValueEnum":
            names = tuple(t for t, _ in el.tokens())
            seen: set[str] = set()
            for v in names:
                if v in seen or v in ("*", "-"):
                    self.fail(f"value {v!r} is repeated or reserved", el, expected="distinct value names, not * or -")
                seen.add(v)
            return names
        text = el.text.strip()
        if not text.isdigit() or not 1 <= int(text) <= MAX_VALUES:
            self.fail("<NumValues> is not a count qbrl reads", el, text=text, expected=f"an integer in 1..{MAX_VALUES}")
        return tuple(f"{_PREFIX[node.tag]}{i}" for i in range(int(text)))

    def variables(self, section: Node) -> list[Variable]:
        out: dict[str, list[Variable]] = {"state": [], "next": [], "action": [], "observation": []}
        for node in section.children:
            if node.tag == "RewardVar":
                self.declare(node.attrib.get("vname"), "reward", (), node)
                continue
            if node.tag not in _PREFIX:
                self.fail(f"unknown variable element <{node.tag}>", node,
                          expected="<StateVar>, <ObsVar>, <ActionVar> or <RewardVar>")
            values = self.value_names(node)
            try:
                if node.tag == "StateVar":
                    prev, curr = node.attrib.get("vnamePrev"), node.attrib.get("vnameCurr")
                    if (obs := node.attrib.get("fullyObs", "false")) not in ("true", "false", "1", "0"):
                        self.fail("fullyObs is not a boolean", node, text=obs, expected="true or false")
                    self.declare(prev, "state", values, node)
                    self.declare(curr, "next", values, node)
                    self.prev[curr] = prev
                    out["state"].append(Variable(prev, values, "state"))
                    out["next"].append(Variable(curr, values, "state", prev=prev))
                else:
                    kind = "action" if node.tag == "ActionVar" else "observation"
                    self.declare(node.attrib.get("vname"), kind, values, node)
                    out[kind].append(Variable(node.attrib["vname"], values, kind))
            except ModelError as exc:
                self.fail(str(exc), node, expected="values usable as labels")
        if not out["state"]:
            self.fail("<Variable> declares no <StateVar>", section, expected="at least one state variable")
        return [v for vs in out.values() for v in vs]

    # ------------------------------------------------------------------ functions
    def header(self, node: Node, tag: str, kinds: tuple[str, ...], parent_kinds: tuple[str, ...]):
        """``(var, parents, parameter node)`` of a CondProb or Func, checked."""
        if node.tag != (want := "Func" if tag == "RewardFunction" else "CondProb"):
            self.fail(f"<{tag}> holds <{node.tag}>", node, expected=f"<{want}> elements")
        var_node, par_node = self.child(node, "Var"), self.child(node, "Parent")
        var = self.header_var(var_node, tag, kinds)
        parents = self.header_parents(par_node, tag, var, parent_kinds)
        param = self.child(node, "Parameter")
        if param.attrib.get("type", "TBL") != "TBL":
            self.fail(f"Parameter type {param.attrib['type']!r} is not supported", param,
                      expected='type="TBL" (tables); decision-diagram parameters are not read')
        return var, parents, param

    def header_var(self, var_node: Node, tag: str, kinds: tuple[str, ...]) -> str:
        """The one variable of ``<Var>``, of one of ``kinds``."""
        names = [t for t, _ in var_node.tokens()]
        if len(names) != 1 or self.kind.get(names[0]) not in kinds:
            allowed = [n for n, k in self.kind.items() if k in kinds]
            what = "unknown variable" if len(names) == 1 and names[0] not in self.kind else "wrong variable"
            self.fail(f"{what} in <Var> of {tag}", var_node, text=" ".join(names), expected=f"one of {allowed}")
        return names[0]

    def header_parents(self, par_node: Node, tag: str, var: str, parent_kinds: tuple[str, ...]) -> list[str]:
        """The variables of ``<Parent>`` (``null``: none), distinct, of ``parent_kinds``, not ``var``."""
        parents = [t for t, _ in par_node.tokens() if par_node.text.split() != ["null"]]
        for p in parents:
            if self.kind.get(p) not in parent_kinds or p == var or parents.count(p) > 1:
                why = "repeated" if parents.count(p) > 1 else "unknown" if p not in self.kind else "not allowed"
                allowed = [n for n, k in self.kind.items() if k in parent_kinds and n != var]
                self.fail(f"{why} parent {p!r} of {var!r} in {tag}", par_node, expected=f"'null' or names among {allowed}")
        return parents

    def fill(self, param: Node, axes: list[str], *, prob: bool) -> tuple[np.ndarray, np.ndarray]:
        """Apply the Entries in order: the table over ``axes`` and per row the line of the last
        ProbTable / ValueTable that wrote it (0: none)."""
        shape = tuple(len(self.values[a]) for a in axes)
        if math.prod(shape) > MAX_CPT_ENTRIES:
            self.fail(f"the table over {axes} would have {math.prod(shape)} entries", param,
                      expected=f"at most {MAX_CPT_ENTRIES}")
        table = np.zeros(shape)
        rows = np.zeros(shape[:-1] if prob else shape, dtype=np.int64)  # 0: never given
        bad = next((c for c in param.children if c.tag != "Entry"), None if param.children else param)
        if bad is not None:
            self.fail("<Parameter> needs <Entry> elements only", bad, text=bad.tag, expected="one or more <Entry>")
        for entry in param.children:
            self.fill_entry(entry, axes, table, rows, prob=prob)
        return table, rows

    def fill_entry(self, entry: Node, axes: list[str], table: np.ndarray, rows: np.ndarray, *, prob: bool) -> None:
        """Write one Entry into ``table`` (and its ProbTable / ValueTable's line into ``rows``)."""
        index, free = self.instance(self.child(entry, "Instance"), axes)
        body = self.child(entry, "ProbTable" if prob else "ValueTable")
        child = axes[-1] if prob and free and free[-1] == len(axes) - 1 else None
        values = self.numbers(body, [axes[i] for i in free], prob=prob, child=child)
        sub = [len(self.values[a]) if i in free else 1 for i, a in enumerate(axes) if index[i] == -1]
        pos = tuple(slice(None) if i == -1 else i for i in index)
        table[pos] = values.reshape(sub)
        rows[pos[:-1] if prob else pos] = body.line

    def instance(self, inst: Node, axes: list[str]) -> tuple[list[int], list[int]]:
        """Per axis the value index (-1 for * and -) and the positions of the free (-) axes."""
        toks = inst.tokens()
        if len(toks) != len(axes):
            self.fail(f"<Instance> has {len(toks)} tokens", inst, text=" ".join(t for t, _ in toks),
                      expected=f"{len(axes)}: one per variable of {axes}")
        index, free = [], []
        for i, ((tok, line), a) in enumerate(zip(toks, axes)):
            vals = self.values[a]
            if tok in ("*", "-"):
                index.append(-1)
                free += [i] if tok == "-" else []
            elif tok in self.index[a]:
                index.append(self.index[a][tok])
            elif tok.isdigit() and int(tok) < len(vals):
                index.append(int(tok))
            else:
                self.fail(f"unknown value {tok!r} of {a!r} in <Instance>", line=line, text=tok,
                          expected=f"one of {list(vals)[:8]}{' ...' if len(vals) > 8 else ''}, an index, * or -")
        return index, free

    def numbers(self, body: Node, free: list[str], *, prob: bool, child: str | None) -> np.ndarray:
        """The numbers of a ProbTable / ValueTable over the ``free`` axes (``child``: the free child)."""
        cards = [len(self.values[a]) for a in free]
        text = body.text.strip().lower()
        if prob and text in ("identity", "uniform"):
            return self.named_table(body, text, free, cards, child)
        toks = body.tokens()
        if len(toks) != math.prod(cards):
            self.fail(f"wrong number of entries in <{body.tag}>: {len(toks)} given", body,
                      expected=f"{math.prod(cards)} (the sizes of the free axes {free} multiplied)"
                      + (", 'identity' or 'uniform'" if prob else ""))
        return np.array([self.number(tok, line, body, prob=prob) for tok, line in toks])

    def named_table(self, body: Node, text: str, free: list[str], cards: list[int], child: str | None) -> np.ndarray:
        """``uniform`` (over the free child) or ``identity`` (a free parent and the free child, one size)."""
        if text == "uniform" and child is not None:
            return np.full(math.prod(cards), 1.0 / cards[-1])
        if text == "uniform" or len(cards) != 2 or cards[0] != cards[1] or child is None:
            need = "the child free (-)" if text == "uniform" else "one free (-) parent and the free child, of one size"
            self.fail(f"{text!r} needs {need}", body, text=f"free axes {free}", expected="an Instance such as 'a - -'")
        return np.eye(cards[0])

    def number(self, tok: str, line: int, body: Node, *, prob: bool) -> float:
        """One entry of ``body``: a finite number (a probability when ``prob``)."""
        x = _float(tok)
        if not math.isfinite(x) or prob and not 0.0 <= x <= 1.0:
            why = "negative probability" if prob and x < 0 else "probability above 1" if prob and x > 1 else "not a number"
            self.fail(f"{why} in <{body.tag}>", line=line, text=tok,
                      expected="a probability in [0, 1]" if prob else "a finite number")
        return x

    def cond_prob(self, node: Node, tag: str, kind: str) -> tuple[str, list[str], np.ndarray]:
        if tag == "InitialStateBelief":
            var, parents, param = self.header(node, tag, ("state", "next"), ("state",))
            var = self.prev.get(var, var)
        else:
            var, parents, param = self.header(node, tag, (kind,), ("action", "state", "next", "observation"))
        table, rows = self.fill(param, parents + [var], prob=True)
        if (rows == 0).any():
            first = np.argwhere(rows == 0)[0]
            config = ", ".join(f"{p}={self.values[p][i]}" for p, i in zip(parents, first))
            self.fail(f"no <Entry> gives the row {config} of {var!r} ({int((rows == 0).sum())} rows missing)",
                      node, expected="an Entry for every parent configuration (use * to cover many)")
        err = np.abs((sums := table.sum(axis=-1)) - 1.0)
        worst = np.unravel_index(int(np.argmax(err)), err.shape) if err.size else ()
        if err.size and err[worst] > RENORM_TOL:
            config = ", ".join(f"{p}={self.values[p][i]}" for p, i in zip(parents, worst)) or "(no parents)"
            self.fail(f"the row {config} of {var!r} sums to {sums[worst]:.9g}", line=int(rows[worst]),
                      expected="probabilities summing to 1")
        if err.size and err[worst] > SUM_TOL:
            warnings.warn(f"{self.path}:{node.line}: rows of {var!r} off from 1 by up to {err[worst]:.2g}; "
                          "renormalised", stacklevel=4)
            table = table / sums[..., None]
        return var, parents, table

    def belief(self, sections: list[Node]) -> np.ndarray:
        """The initial belief: the product of the InitialStateBelief CondProbs, one per state."""
        states = [n for n, k in self.kind.items() if k == "state"]
        factors = self.belief_factors(sections, states)
        self.require_dag(states, {s: factors[s][0] for s in states}, sections[0])
        ops = [x for s in states for x in (factors[s][1], [states.index(p) for p in factors[s][0] + [s]])]
        return np.einsum(*ops, list(range(len(states))), optimize="greedy")

    def belief_factors(self, sections: list[Node], states: list[str]) -> dict[str, tuple[list[str], np.ndarray]]:
        """Per state, the parents and table of its one initial CondProb."""
        factors: dict[str, tuple[list[str], np.ndarray]] = {}
        for node in (n for sec in sections for n in sec.children):
            var, parents, table = self.cond_prob(node, "InitialStateBelief", "state")
            if var in factors:
                self.fail(f"a second initial CondProb for {var!r}", node, expected="one CondProb per state")
            factors[var] = (parents, table)
        for s in (s for s in states if s not in factors):
            self.fail(f"InitialStateBelief has no CondProb for {s!r}", sections[0], expected=f"<Var>{s}</Var>")
        return factors

    def require_dag(self, states: list[str], parents: dict[str, list[str]], node: Node) -> None:
        """Refuse initial CondProbs whose parents form a cycle."""
        done: set[str] = set()
        while len(done) < len(states):  # parents first; a cycle leaves states undone
            ready = {s for s in states if s not in done and set(parents[s]) <= done}
            if not ready:
                self.fail("the initial belief's CondProbs form a cycle", node,
                          text=" ".join(s for s in states if s not in done), expected="parents forming a DAG")
            done |= ready

    def rewards(self, sections: list[Node], parents: dict, cpts: dict) -> list[Variable]:
        tables: dict[str, tuple[list[str], np.ndarray]] = {}
        for node in (n for sec in sections for n in sec.children):
            var, ps, param = self.header(node, "RewardFunction", ("reward",),
                                         ("action", "state", "next", "observation"))
            table, _ = self.fill(param, ps, prob=False)
            if var in tables:  # several Funcs of one RewardVar add up
                old_ps, old = tables[var]
                union = old_ps + [p for p in ps if p not in old_ps]
                table = self.spread(old, old_ps, union) + self.spread(table, ps, union)
                ps = union
            tables[var] = (ps, table)
        out: list[Variable] = []
        for var in (n for n, k in self.kind.items() if k == "reward"):
            if var not in tables:
                self.fail(f"RewardFunction has no Func for {var!r}", sections[0], expected=f"<Var>{var}</Var>")
            ps, table = tables[var]  # no parent: the network refuses it
            values, inverse = np.unique(table + 0.0, return_inverse=True)
            parents[var] = ps
            cpts[var] = np.eye(values.size)[inverse.reshape(table.shape)]
            out.append(Variable(var, tuple(float(v) for v in values), "reward"))
        return out

    def spread(self, table: np.ndarray, axes: list[str], union: list[str]) -> np.ndarray:
        """``table`` over ``axes`` as an array over ``union`` (a superset), repeated along new axes."""
        order = sorted(range(len(axes)), key=lambda i: union.index(axes[i]))
        shape = [len(self.values[a]) if a in axes else 1 for a in union]
        return np.broadcast_to(np.transpose(table, order).reshape(shape), [len(self.values[a]) for a in union])
