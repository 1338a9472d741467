"""docs/planning.md keeps its examples (they run once, as doctests of the page: pytest's
``--doctest-glob=*.md`` over ``docs``), and docs/nomenclature.md defines every word."""

from __future__ import annotations

from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "planning.md"


def test_planning_page_holds_examples():
    assert DOC.read_text().count(">>> ") >= 10


def test_nomenclature_defines_every_word():
    text = (DOC.parent / "nomenclature.md").read_text()
    for word in ("**B**", "**S_e**", "**S_0**", "**G**", "**k**", "**l**", "**c_l**", "**q_l**", "**β**",
                 "**query**", "**shot**", "**accepted**", "**P(e)**"):
        assert text.count(word) == 1, word
