"""Writing a DDN as a POMDPX file (factored: one POMDPX variable per DDN variable).

- each state pair becomes a ``StateVar`` (``vnamePrev`` = the slice-t name, ``vnameCurr`` = the
  t+1 name), each observation an ``ObsVar``, each action an ``ActionVar`` (several for a factored
  action), each reward variable a ``RewardVar`` with one ``Func``;
- every CPT is one ``CondProb`` with the DDN's parents in their order; its entries are split on
  the first parent's values, and in each block a parent it does not depend on is written ``*``,
  the others ``-`` (``ProbTable`` ``identity`` where the block is one);
- the initial belief: independent ``null``-parent marginals when the joint is their product (to
  1e-14), otherwise the chain rule b(s1) b(s2 | s1) … over the states in order (a row whose
  condition has probability 0 is written uniform);
- a reward variable's ``Func`` is a ``ValueTable`` over its parents. POMDPX rewards are numbers,
  not distributions: ``reward="exact"`` (default) writes each row's one value and refuses a reward
  whose CPT is not deterministic (a row without an entry within 1e-12 of 1) with a ValueError;
  ``reward="expected"`` writes E[r | parents] instead, which keeps every expected reward (hence
  every planning value) but not the reward CPT.

Reading the text back gives the same network (CPTs to 1e-12), with the labels as strings and each
reward variable's values the sorted distinct values it takes. Numbers are written with ``repr``,
so they round-trip exactly. Names and labels must be XML tokens (no spaces), labels not ``*`` or ``-``.
"""

from __future__ import annotations

import os
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..io import write_text
from ..model import DynamicDecisionNetwork

__all__ = ["format_pomdpx", "write_pomdpx"]

_EXACT = 1e-12


def _num(x: float) -> str:
    """Shortest exact text of ``x`` (integers without a decimal point)."""
    x = float(x) + 0.0
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)


def _check_names(ddn: DynamicDecisionNetwork) -> None:
    for name, var in ddn.variables.items():
        if len(name.split()) != 1 or name != name.strip() or name == "null":
            raise ValueError(f"network {ddn.name!r}: variable name {name!r} cannot be written in POMDPX "
                             "(it needs one token without spaces, not 'null')")
        if var.role == "reward":
            continue
        for v in var.values:
            text = str(v)
            if len(text.split()) != 1 or text != text.strip() or text in ("*", "-"):
                raise ValueError(f"network {ddn.name!r}: value {text!r} of {name!r} cannot be written in POMDPX "
                                 "(a value is one token without spaces, not * or -)")


def _values(ddn: DynamicDecisionNetwork, name: str) -> str:
    return f"<ValueEnum>{escape(' '.join(str(v) for v in ddn.variables[name].values))}</ValueEnum>"


def _variables(ddn: DynamicDecisionNetwork) -> list[str]:
    out = ["<Variable>"]
    for s, s1 in zip(ddn.states, ddn.next_states):
        out += [f"  <StateVar vnamePrev={quoteattr(s)} vnameCurr={quoteattr(s1)}>", f"    {_values(ddn, s)}",
                "  </StateVar>"]
    for tag, names in (("ObsVar", ddn.observations), ("ActionVar", ddn.actions)):
        for n in names:
            out += [f"  <{tag} vname={quoteattr(n)}>", f"    {_values(ddn, n)}", f"  </{tag}>"]
    out += [f"  <RewardVar vname={quoteattr(r)}/>" for r in ddn.rewards]
    return out + ["</Variable>"]


def _rows(table: np.ndarray) -> str:
    """A table's numbers, one row (last axis) per line."""
    flat = table.reshape(-1, table.shape[-1]) if table.ndim else table.reshape(1, 1)
    return "\n".join(" ".join(_num(x) for x in row) for row in flat)


def _entry(instance: list[str], table: np.ndarray | str, tag: str) -> list[str]:
    body = table if isinstance(table, str) else _rows(table)
    return ["      <Entry>", f"        <Instance>{escape(' '.join(instance))}</Instance>",
            f"        <{tag}>{body}</{tag}>", "      </Entry>"]


def _block(table: np.ndarray, n_parents: int, prob: bool) -> tuple[list[str], np.ndarray | str]:
    """Instance tokens and table of one block over ``n_parents`` parents (+ the child if ``prob``):
    ``*`` for each parent the block does not depend on, ``-`` for the others (``identity`` if it is one)."""
    tokens = ["*" if np.all(table == table.take([0], axis=j)) else "-" for j in range(n_parents)]
    sub = table[tuple(0 if t == "*" else slice(None) for t in tokens)]
    if prob and tokens.count("-") == 1 and sub.shape[0] == sub.shape[1] and np.array_equal(sub, np.eye(sub.shape[0])):
        return tokens + ["-"], "identity"
    return tokens + (["-"] if prob else []), sub


def _function(ddn: DynamicDecisionNetwork, var: str, parents: tuple[str, ...], table: np.ndarray,
              *, kind: str) -> list[str]:
    """One CondProb (``kind="CondProb"``) or Func (``kind="Func"``) over ``parents`` in order."""
    prob = kind == "CondProb"
    tag = "ProbTable" if prob else "ValueTable"
    out = [f"  <{kind}>", f"    <Var>{escape(var)}</Var>",
           f"    <Parent>{escape(' '.join(parents) if parents else 'null')}</Parent>", '    <Parameter type="TBL">']
    inst, body = _block(table, len(parents), prob)
    if len(parents) >= 2 and not isinstance(body, str) and inst[0] == "-":  # split on the first parent
        for i, label in enumerate(ddn.variables[parents[0]].values):
            sub_inst, sub = _block(table[i], len(parents) - 1, prob)
            out += _entry([str(label)] + sub_inst, sub, tag)
    else:
        out += _entry(inst, body, tag)
    return out + ["    </Parameter>", f"  </{kind}>"]


def _belief(ddn: DynamicDecisionNetwork) -> list[str]:
    b = ddn.initial_belief()
    states = ddn.states
    axes = range(b.ndim)
    marginals = [b.sum(axis=tuple(j for j in axes if j != i)) for i in axes]
    product = marginals[0]
    for m in marginals[1:]:
        product = np.multiply.outer(product, m)
    out = ["<InitialStateBelief>"]
    independent = np.allclose(product, b, rtol=0, atol=1e-14)
    for i, s in enumerate(states):
        if independent:
            table, parents = marginals[i], ()
        else:  # chain rule: b(s_i | s_0 .. s_{i-1})
            upto = b.sum(axis=tuple(range(i + 1, b.ndim)))
            cond = upto.sum(axis=-1, keepdims=True)
            table = np.where(cond > 0, upto / np.where(cond > 0, cond, 1.0), 1.0 / ddn.card(s))
            parents = states[:i]
        if not parents and np.all(table == 1.0 / ddn.card(s)):
            out += ["  <CondProb>", f"    <Var>{escape(s)}</Var>", "    <Parent>null</Parent>",
                    '    <Parameter type="TBL">', *_entry(["-"], "uniform", "ProbTable"), "    </Parameter>",
                    "  </CondProb>"]
        else:
            out += _function(ddn, s, parents, table, kind="CondProb")
    return out + ["</InitialStateBelief>"]


def _reward_table(ddn: DynamicDecisionNetwork, r: str, reward: str) -> np.ndarray:
    cpt = ddn.cpt(r)
    values = np.asarray(ddn.variables[r].values, dtype=float)
    if reward == "expected":
        return cpt @ values
    top = cpt.argmax(axis=-1)
    if cpt.max(axis=-1).min() < 1.0 - _EXACT:
        row = np.unravel_index(int(np.argmin(cpt.max(axis=-1))), cpt.shape[:-1])
        config = ", ".join(f"{p}={ddn.variables[p].values[i]}" for p, i in zip(ddn.parents(r), row))
        raise ValueError(f"network {ddn.name!r}: reward variable {r!r} is stochastic (row {config or '()'} is "
                         f"{np.round(cpt[row], 6).tolist()}); a POMDPX Func holds one number per row: "
                         "write_pomdpx(..., reward='expected') writes E[r | parents] instead")
    return values[top]


def format_pomdpx(ddn: DynamicDecisionNetwork, *, reward: str = "exact") -> str:
    """The POMDPX text of ``ddn`` (see the module docstring)."""
    if reward not in ("exact", "expected"):
        raise ValueError(f"reward must be 'exact' or 'expected', got {reward!r}")
    _check_names(ddn)
    tables = {r: _reward_table(ddn, r, reward) for r in ddn.rewards}
    title = " ".join(str(ddn.name).split())
    out = ['<?xml version="1.0" encoding="UTF-8"?>', '<pomdpx version="1.0">',
           f"<Description>{escape(title)}: written by qbrl.problems.pomdpx.write_pomdpx (reward={reward})"
           "</Description>", f"<Discount>{_num(ddn.discount)}</Discount>"]
    out += _variables(ddn) + _belief(ddn)
    for section, names in (("StateTransitionFunction", ddn.next_states), ("ObsFunction", ddn.observations)):
        if names:
            out.append(f"<{section}>")
            for n in names:
                out += _function(ddn, n, ddn.parents(n), ddn.cpt(n), kind="CondProb")
            out.append(f"</{section}>")
    if ddn.rewards:
        out.append("<RewardFunction>")
        for r in ddn.rewards:
            out += _function(ddn, r, ddn.parents(r), tables[r], kind="Func")
        out.append("</RewardFunction>")
    return "\n".join(out + ["</pomdpx>"]) + "\n"


def write_pomdpx(ddn: DynamicDecisionNetwork, path: str | os.PathLike, *, reward: str = "exact") -> None:
    """Write ``ddn`` as a POMDPX file, atomically (:func:`qbrl.io.write_text`)."""
    write_text(path, format_pomdpx(ddn, reward=reward))

