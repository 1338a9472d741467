"""docs/problems.md keeps its examples. They run once, as doctests of the page itself (pytest's
``--doctest-glob=*.md`` over ``docs``, pyproject.toml), so the page cannot drift from the code;
this test only checks that the page still holds them and that pytest collects it."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "problems.md"


def test_problems_page_holds_examples_that_pytest_runs():
    assert DOC.read_text().count(">>> ") >= 10
    opts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert "docs" in opts["testpaths"] and "--doctest-glob=*.md" in opts["addopts"]
