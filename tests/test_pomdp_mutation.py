"""Property: random byte and line mutations of the shipped files either load or raise ParseError,
in bounded time, and nothing else (no other exception, no warning, no hang)."""

from __future__ import annotations

import tempfile
import time
import warnings
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pomdp_helpers import DATA, shipped_files

from qbrl import DynamicDecisionNetwork, ParseError
from qbrl.problems.pomdp import load_pomdp

SOURCES = shipped_files()
SOURCES += sorted(DATA.glob("*.pomdp"))  # the hand-written files too (always present)
TEXTS = [p.read_bytes() for p in SOURCES]
# bytes that matter to the grammar, plus a few that do not belong in a text file
POOL = list(b"0123456789.:*#-+e \n\tTORabsuniformidentityreset") + [0, 0xFF, 0xC3, 0x0B]
TIME_LIMIT_S = 5.0

byte_op = st.tuples(st.sampled_from(["replace", "insert", "delete"]), st.floats(0, 1, exclude_max=True),
                    st.sampled_from(POOL))
line_op = st.tuples(st.sampled_from(["drop", "duplicate", "swap"]), st.floats(0, 1, exclude_max=True),
                    st.floats(0, 1, exclude_max=True))


def _mutate(data: bytes, byte_ops, line_ops) -> bytes:
    lines = data.split(b"\n")
    for op, x, y in line_ops:
        i, j = int(x * len(lines)), int(y * len(lines))
        if op == "drop" and len(lines) > 1:
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "swap":
            lines[i], lines[j] = lines[j], lines[i]
    buf = bytearray(b"\n".join(lines))
    for op, x, b in byte_ops:
        i = int(x * len(buf)) if buf else 0
        if op == "insert" or not buf:
            buf.insert(i, b)
        elif op == "replace":
            buf[i] = b
        else:
            del buf[i]
    return bytes(buf)


_DIR = tempfile.TemporaryDirectory()


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(src=st.integers(0, len(TEXTS) - 1), byte_ops=st.lists(byte_op, max_size=4),
       line_ops=st.lists(line_op, max_size=2))
def test_mutations_load_or_raise_parse_error(src, byte_ops, line_ops):
    data = _mutate(TEXTS[src], byte_ops, line_ops)
    path = Path(_DIR.name) / "mutant.pomdp"
    path.write_bytes(data)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # renormalising must not warn either
        try:
            result = load_pomdp(path)
        except ParseError as exc:
            assert str(path) in str(exc) and exc.expected
        else:
            assert isinstance(result, DynamicDecisionNetwork)
    assert time.perf_counter() - t0 < TIME_LIMIT_S
