"""The examples of docs/planning.md run as doctests, so the page cannot drift from the code."""

from __future__ import annotations

import doctest
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "planning.md"


def test_planning_page_examples():
    result = doctest.testfile(str(DOC), module_relative=False, optionflags=doctest.ELLIPSIS)
    assert result.attempted >= 10
    assert result.failed == 0


def test_nomenclature_defines_every_word():
    text = (DOC.parent / "nomenclature.md").read_text()
    for word in ("**B**", "**S_e**", "**S_0**", "**G**", "**k**", "**l**", "**c_l**", "**q_l**", "**β**",
                 "**query**", "**shot**", "**accepted**", "**P(e)**"):
        assert text.count(word) == 1, word
