"""Variables of a DDN and the one check that a table holds probability distributions."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from .errors import ModelError

__all__ = ["Variable", "ROLES", "next_name", "check_distribution", "SUM_TOL", "RENORM_TOL", "MAX_VALUES",
           "LABEL_RULE", "as_float_array"]

ROLES = ("state", "action", "observation", "reward")
SUM_TOL = 1e-9  # rows within this of 1 are accepted as they are
RENORM_TOL = 1e-6  # rows within this are renormalised with a warning; beyond, refused
MAX_VALUES = 1 << 20  # values of one variable

LABEL_RULE = """Labels vs indices (one rule everywhere): an int is always an index; a string is a label,
and a digit string that is no label is read as an index (so "2" works on the command line).
To keep this unambiguous, a value whose text is a decimal integer must equal its position:
integer labels are 0..d-1 in order."""


def _hashable(v: object) -> bool:
    try:
        hash(v)
    except TypeError:
        return False
    return True


def next_name(state: str) -> str:
    """The default name of the t+1 copy of slice-t state variable ``state`` (``"s" -> "s'"``)."""
    return f"{state}'"


def _value_tuple(name: str, values: object) -> tuple:
    """``values`` as a tuple: a list of values, not a string, of at most :data:`MAX_VALUES`."""
    if isinstance(values, (str, bytes)):
        raise ModelError(f"variable {name!r}: values must be a list of values, got the string "
                         f"{values!r} (write [{', '.join(repr(c) for c in str(values)[:3])}, ...] "
                         "if you meant its characters)")
    try:
        out = tuple(values)
    except TypeError:
        raise ModelError(f"variable {name!r}: values must be a list, got {type(values).__name__} "
                         f"{values!r}") from None
    if len(out) > MAX_VALUES:
        raise ModelError(f"variable {name!r} has {len(out)} values; at most {MAX_VALUES} are allowed")
    return out


def _check_distinct(name: str, values: tuple) -> None:
    """The values are hashable and distinct."""
    try:
        distinct = len(set(values))
    except TypeError:
        bad = next(v for v in values if not _hashable(v))
        raise ModelError(f"variable {name!r}: value {bad!r} is not a plain label "
                         "(use strings or numbers)") from None
    if distinct != len(values):
        raise ModelError(f"variable {name!r} has duplicate values {values!r}")


def _check_labels(name: str, values: tuple) -> None:
    """Labels are usable, and one whose text is an integer stands at that position (see
    :data:`LABEL_RULE`: one meaning for "1" and 1)."""
    for i, v in enumerate(values):
        if isinstance(v, bool) or isinstance(v, float) and not math.isfinite(v):
            raise ModelError(f"variable {name!r}: value {v!r} is not a usable label (use strings)")
        text = str(v)
        if text.isdigit() and int(text) != i:
            raise ModelError(
                f"variable {name!r}: value {v!r} at position {i} looks like an index; integer "
                f"labels must be 0..{len(values) - 1} in order (an int is always an index), "
                "so use non-numeric labels such as 'v1' or list them in order")


def _check_rewards(name: str, values: tuple) -> None:
    """Reward values are finite numbers."""
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise ModelError(f"reward variable {name!r} has non-numeric value {v!r}")
        if not math.isfinite(float(v)):
            raise ModelError(f"reward variable {name!r} has non-finite value {v!r}")


@dataclass(frozen=True)
class Variable:
    """A discrete variable of a DDN.

    ``values`` are labels (any hashable, shown with ``str``) except for reward variables, whose
    values are the numeric rewards. ``prev`` is set only on slice-(t+1) state variables and names
    their slice-t copy.
    """

    name: str
    values: tuple
    role: str
    prev: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"variable name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "values", _value_tuple(self.name, self.values))
        if self.role not in ROLES:
            raise ModelError(f"variable {self.name!r}: role must be one of {ROLES}, got {self.role!r}")
        if self.prev is not None and self.role != "state":
            raise ModelError(f"variable {self.name!r}: only state variables have a 'prev' copy")
        least = 1 if self.role in ("reward", "action") else 2
        if len(self.values) < least:
            raise ModelError(
                f"variable {self.name!r} ({self.role}) needs at least {least} values, "
                f"got {len(self.values)}"
            )
        _check_distinct(self.name, self.values)
        if self.role == "reward":
            _check_rewards(self.name, self.values)
        else:
            _check_labels(self.name, self.values)

    @property
    def card(self) -> int:
        """Number of values."""
        return len(self.values)


def as_float_array(x: object, what: str) -> np.ndarray:
    """``x`` as a float array, or a :class:`ModelError` naming ``what`` (ragged lists, words, None)."""
    if isinstance(x, np.ndarray) and x.dtype.kind in "fiub":
        return x.astype(float, copy=False)
    if isinstance(x, (str, bytes)):
        raise ModelError(f"{what}: expected numbers, got the string {x!r}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", np.exceptions.VisibleDeprecationWarning)
            arr = np.asarray(x, dtype=float)
    except (ValueError, TypeError, np.exceptions.VisibleDeprecationWarning) as exc:
        why = "rows of different lengths" if "inhomogeneous" in str(exc) or "sequence" in str(exc) else str(exc)
        raise ModelError(f"{what}: not a table of numbers ({why})") from None
    return arr


def _small_and_normalised(arr: np.ndarray) -> bool:
    """Whether ``arr`` is a vector of at most 64 non-negative entries summing to 1 within :data:`SUM_TOL`."""
    if arr.ndim != 1 or arr.size > 64:
        return False
    vals = arr.tolist()
    total = sum(vals)
    return math.isfinite(total) and min(vals) >= 0 and abs(total - 1.0) <= SUM_TOL


def _check_entries(arr: np.ndarray, sums: np.ndarray, what: str) -> None:
    """Entries are finite and non-negative (``sums``: ``arr``'s sums, finite unless an entry is not)."""
    if not np.isfinite(sums).all() and not np.all(np.isfinite(arr)):
        raise ModelError(f"{what}: contains NaN or infinite entries")
    if arr.size and arr.min() < 0:
        raise ModelError(f"{what}: contains negative entries (min {arr.min():.3g})")


def check_distribution(p: np.ndarray, what: str, *, axis: int = -1) -> np.ndarray:
    """Validate non-negative finite entries summing to 1 along ``axis``; return a float copy.

    Sums within 1e-9 pass; within 1e-6 they are renormalised with a warning; beyond, a
    :class:`ModelError` naming ``what`` is raised.
    """
    arr = np.array(p if isinstance(p, np.ndarray) and p.dtype.kind in "fiub" else as_float_array(p, what),
                   dtype=float)
    if _small_and_normalised(arr):  # fast path for small beliefs (hot in planning)
        return arr
    sums = arr.sum(axis=axis, keepdims=True)
    _check_entries(arr, sums, what)
    err = np.abs(sums - 1.0)
    worst = float(err.max()) if err.size else 0.0
    if worst > RENORM_TOL:
        idx = np.unravel_index(int(np.argmax(err)), err.shape)
        raise ModelError(
            f"{what}: entries must sum to 1 along the last axis; row {tuple(int(i) for i in idx[:-1])} "
            f"sums to {float(sums[idx]):.9g}"
        )
    if worst > SUM_TOL:
        warnings.warn(f"{what}: rows off from 1 by up to {worst:.2g}; renormalised", stacklevel=3)
        arr = arr / sums
    return arr
