"""Guards before work: cheap estimates that refuse an input before it can hang or run out of memory.

Every check is a small pure function of sizes (qubits, cardinalities, k, |A|, |Ω|, H, P(e)) that
either returns the estimate or raises :class:`qbrl.errors.LimitExceeded` (for the query cap,
:class:`qbrl.BudgetExhausted`) with one message naming the quantity, its estimate, the limit and
the option that raises it. The limits (module constants, documented in ``docs/limits.md``):

========================================  ===================  ======================================
quantity                                  default limit        raised by
========================================  ===================  ======================================
statevector memory of a simulated circuit :data:`MEMORY_LIMIT` ``memory_limit=`` / ``--memory-limit``
  (16 bytes per amplitude × 2^qubits ×     (4 GiB: 27 qubits)
  :data:`AER_OVERHEAD`)
CX count of one state preparation B       2^20                 ``limit=`` of :func:`check_circuit_size`
Grover power k of one circuit              2^15                 ``limit=`` of :func:`check_grover_power`
instructions of one B·G^k                  5·10^6                ``max_instructions=``
lookahead tree size (|A|·|Ω|)^H            10^6                 ``max_tree_size=`` / ``--max-tree-size``
expected queries of a belief update        ``max_queries``      ``max_queries=``
========================================  ===================  ======================================

The module sits low in the import order (it needs only :mod:`qbrl.errors` and the model's
public accessors), imports no qiskit, and the estimates cost microseconds.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

from .errors import BudgetExhausted, LimitExceeded

__all__ = [
    "MEMORY_LIMIT", "AER_OVERHEAD", "BYTES_PER_AMPLITUDE", "MAX_STATE_PREPARATION_CX", "MAX_GROVER_POWER",
    "MAX_AMPLIFIED_INSTRUCTIONS", "MAX_TREE_SIZE", "MIN_QUERIES_PER_THETA",
    "statevector_bytes", "check_statevector_memory", "qubit_width", "pruned_names", "circuit_qubits", "belief_update_qubits",
    "state_preparation_cx", "check_circuit_size", "check_belief_update_circuit", "check_grover_power",
    "tree_size", "check_tree_size", "min_expected_queries", "check_expected_queries", "parse_bytes",
    "format_bytes",
]

BYTES_PER_AMPLITUDE = 16  # complex128
AER_OVERHEAD = 2.0  # the state plus Aer's working copies when it samples shots
MEMORY_LIMIT = 4 * 2**30  # 4 GiB: up to 27 qubits
MAX_STATE_PREPARATION_CX = 1 << 20  # about a minute of compiling; far above the bundled problems (< 300)
MAX_GROVER_POWER = 1 << 15
MAX_AMPLIFIED_INSTRUCTIONS = 5 * 10**6  # composing B·G^k in Python: about 8 s
MAX_TREE_SIZE = 10**6
# min over x > 0 of x / sin²(x) (at x ≈ 1.1656): with sin²θ = P(e), no Grover power k gets an
# accepted sample for fewer than this / θ queries in expectation ((2k+1)/sin²((2k+1)θ) ≥ it / θ)
MIN_QUERIES_PER_THETA = 1.38005

_UNITS = {"": 2**30, "b": 1, "k": 2**10, "kb": 10**3, "kib": 2**10, "m": 2**20, "mb": 10**6, "mib": 2**20,
          "g": 2**30, "gb": 10**9, "gib": 2**30, "t": 2**40, "tb": 10**12, "tib": 2**40}


def format_bytes(n: float) -> str:
    """``n`` bytes in the largest binary unit that keeps it >= 1 (``'4 GiB'``, ``'512 MiB'``)."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def parse_bytes(text: Any) -> int:
    """A memory size: an int of bytes, or a string such as ``"8"`` (GiB), ``"512MiB"``, ``"2GB"``."""
    if isinstance(text, bool):
        raise ValueError(f"memory size must be a number of bytes or a string like '8GiB', got {text!r}")
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        if not math.isfinite(text) or text <= 0:
            raise ValueError(f"memory size must be positive, got {text!r}")
        return int(text)
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([a-zA-Z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _UNITS:
        raise ValueError(f"memory size {text!r}: give a number with an optional unit (GiB by default), "
                         "e.g. 8, 512MiB, 2GB")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if value <= 0:
        raise ValueError(f"memory size must be positive, got {text!r}")
    return int(value)


# ---------------------------------------------------------------------- memory
def statevector_bytes(qubits: int) -> int:
    """Estimated memory of simulating ``qubits`` qubits: 16 bytes · 2^qubits · :data:`AER_OVERHEAD`."""
    return int(BYTES_PER_AMPLITUDE * AER_OVERHEAD * (1 << max(int(qubits), 0)))


def check_statevector_memory(qubits: int, *, limit: Any = None, what: str = "circuit") -> int:
    """Refuse a simulation whose statevector would pass ``limit`` bytes (default :data:`MEMORY_LIMIT`).

    Returns the estimate in bytes. ``limit`` may be a number of bytes or a string (``"16GiB"``);
    ``math.inf`` turns the check off (samplers that simulate nothing, such as a real device).
    """
    need = statevector_bytes(qubits)
    if isinstance(limit, float) and math.isinf(limit) and limit > 0:
        return need  # no limit: a real device, or a sampler that does not hold a statevector
    lim = MEMORY_LIMIT if limit is None else parse_bytes(limit)
    if need > lim:
        raise LimitExceeded(
            f"{what} has {qubits} qubits: simulating it needs about {format_bytes(need)} "
            f"(16 bytes x 2^{qubits} amplitudes x {AER_OVERHEAD:g}), above the memory limit of "
            f"{format_bytes(lim)}; refused before any job ran (raise it with memory_limit= / --memory-limit, "
            "or use backend 'ideal', which runs no circuit)",
            what="statevector memory", value=need, limit=lim, option="memory_limit")
    return need


# ---------------------------------------------------------------------- circuit size from the model
def qubit_width(card: int) -> int:
    """Qubits of a variable with ``card`` values: ``ceil(log2 card)``, at least 1 (a one-value
    variable still has its qubit). The one definition: the compiler's layout uses it too
    (:func:`qbrl.compile.layout.width`)."""
    if card < 1:
        raise ValueError(f"a variable needs at least one value, got card {card}")
    return max(1, (int(card) - 1).bit_length())


def pruned_names(ddn: Any, targets: Iterable[str]) -> tuple[str, ...]:
    """``targets`` and their ancestors in ``ddn`` without actions, in topological order: the
    variables that get qubits (the compiler prunes to these, :func:`qbrl.compile.pruned_variables`)."""
    keep: set[str] = set()
    todo = list(targets)
    while todo:
        n = todo.pop()
        if n in keep:
            continue
        keep.add(n)
        todo.extend(ddn.parents(n))
    keep -= set(ddn.actions)
    return tuple(n for n in ddn.topological_order if n in keep)


def circuit_qubits(ddn: Any, targets: Iterable[str], *, ancilla: bool = False) -> int:
    """Qubits of the compiled network for ``targets``: :func:`qubit_width` per variable (+1 ancilla)."""
    return sum(qubit_width(ddn.card(n)) for n in pruned_names(ddn, targets)) + int(ancilla)


def belief_update_qubits(ddn: Any) -> int:
    """Upper bound on the qubits of a belief-update circuit B·G^k (with its possible ancilla)."""
    return circuit_qubits(ddn, tuple(ddn.next_states) + tuple(ddn.observations), ancilla=True)


def state_preparation_cx(ddn: Any, targets: Iterable[str]) -> int:
    """CX count of B as uniformly controlled RY cascades: Σ over bits of 2^(controls) (paper's O(N 2^M)).

    The belief block (slice-t states) is one cascade over its m qubits (2^m − 1 CX); every other
    variable's bit j is controlled by its non-action parents' qubits and its own j lower bits.
    """
    names = pruned_names(ddn, targets)
    states = set(ddn.states)
    m = sum(qubit_width(ddn.card(n)) for n in names if n in states)
    total = (1 << m) - 1 if m else 0
    actions = set(ddn.actions)
    for n in names:
        if n in states:
            continue
        c = sum(qubit_width(ddn.card(p)) for p in ddn.parents(n) if p not in actions)
        total += sum(1 << (c + j) for j in range(qubit_width(ddn.card(n))))
    return total


def check_circuit_size(ddn: Any, targets: Sequence[str], *, limit: int | None = None,
                       what: str | None = None) -> int:
    """Refuse compiling B for ``targets`` when its CX count would pass ``limit`` (default 2^20)."""
    lim = MAX_STATE_PREPARATION_CX if limit is None else int(limit)
    cx = state_preparation_cx(ddn, targets)
    if cx > lim:
        names = pruned_names(ddn, targets)
        worst = max(names, key=lambda n: ddn.card(n))
        raise LimitExceeded(
            f"{what or getattr(ddn, 'name', 'network')}: the state preparation B of {list(targets)} would need "
            f"about {cx:.3g} CX gates ({len(names)} variables, largest {worst!r} with {ddn.card(worst)} values; "
            f"2^(controls) CX per bit), above the limit of {lim:.3g}; refused before compiling (use fewer "
            "values or parents, or backend 'ideal', which compiles nothing)",
            what="state preparation CX", value=cx, limit=lim, option="limit")
    return cx


def check_belief_update_circuit(ddn: Any, *, memory_limit: Any = None) -> int:
    """Both pre-compile checks of a simulated belief update: B's CX count and the statevector
    memory of B·G^k. Returns the qubit estimate."""
    check_circuit_size(ddn, tuple(ddn.next_states) + tuple(ddn.observations))
    q = belief_update_qubits(ddn)
    check_statevector_memory(q, limit=memory_limit, what=f"the belief-update circuit of {getattr(ddn, 'name', 'network')!r}")
    return q


# ---------------------------------------------------------------------- Grover power
def check_grover_power(k: Any, *, instructions_per_iteration: int = 0, limit: int | None = None,
                       max_instructions: int | None = None) -> int:
    """Refuse a Grover power k beyond ``limit`` (default 2^15), or one whose B·G^k would hold more
    than ``max_instructions`` (default 5·10^6) instructions; returns k as an int."""
    if isinstance(k, bool) or not isinstance(k, int) and not (hasattr(k, "__index__") and not isinstance(k, float)):
        raise ValueError(f"Grover power k must be a non-negative integer, got {k!r}")
    k = int(k)
    if k < 0:
        raise ValueError(f"Grover power k must be a non-negative integer, got {k}")
    lim = MAX_GROVER_POWER if limit is None else int(limit)
    if k > lim:
        raise LimitExceeded(f"Grover power k={k} is above the limit of {lim}; refused before composing "
                            f"{k} copies of G", what="Grover power", value=k, limit=lim, option="limit")
    top = MAX_AMPLIFIED_INSTRUCTIONS if max_instructions is None else int(max_instructions)
    size = k * int(instructions_per_iteration)
    if size > top:
        raise LimitExceeded(
            f"B·G^{k} would hold about {size:.3g} instructions ({instructions_per_iteration} per G), above the "
            f"limit of {top:.3g}; refused before composing it", what="amplified circuit size", value=size,
            limit=top, option="max_instructions")
    return k


# ---------------------------------------------------------------------- planning tree
def tree_size(n_actions: int, n_observations: int, horizon: int) -> int:
    """(|A|·|Ω|)^H: the order of the lookahead tree's node count (paper §3.3)."""
    return (int(n_actions) * int(n_observations)) ** int(horizon)


def check_tree_size(n_actions: int, n_observations: int, horizon: int, *, limit: int | None = None) -> int:
    """Refuse a lookahead tree of more than ``limit`` (default 10^6) nodes, (|A|·|Ω|)^H."""
    lim = MAX_TREE_SIZE if limit is None else int(limit)
    size = tree_size(n_actions, n_observations, horizon)
    if size > lim:
        raise LimitExceeded(
            f"lookahead tree of (|A|·|Ω|)^H = ({n_actions}·{n_observations})^{horizon} = {size:.3g} nodes is above "
            f"the limit of {lim:.3g}; use a smaller horizon, or raise max_tree_size= / --max-tree-size",
            what="tree size", value=size, limit=lim, option="max_tree_size")
    return size


# ---------------------------------------------------------------------- query cap
def min_expected_queries(p: float, accepted: int) -> float:
    """A lower bound on the expected queries of ``accepted`` samples at evidence probability ``p``
    by any Grover schedule: accepted · max(1, 1.38005 / θ), sin²θ = p (``inf`` for p = 0)."""
    if p <= 0:
        return math.inf
    theta = math.asin(math.sqrt(min(float(p), 1.0)))
    return int(accepted) * max(1.0, MIN_QUERIES_PER_THETA / theta)


def check_expected_queries(p: float | None, accepted: int | None, max_queries: int, *, label: str = "query",
                           stats: Any = None, samples: Any = None) -> None:
    """Raise :class:`qbrl.BudgetExhausted` at once when even the best schedule's expected cost of
    ``accepted`` samples at exact P(e) = ``p`` passes ``max_queries`` (nothing is run). No-op when
    ``p`` or ``accepted`` is unknown."""
    if p is None or not accepted or p <= 0:
        return
    need = min_expected_queries(p, accepted)
    if need > max_queries:
        raise BudgetExhausted(
            f"{label}: P(e) = {p:.3g}; {accepted} accepted samples need at least {need:.3g} queries in "
            f"expectation with any Grover schedule, more than max_queries={max_queries}; refused before any "
            "job ran (raise max_queries= or ask for fewer samples)", stats=stats, samples=samples)
