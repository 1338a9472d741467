"""`qbrl query`: the JSON contract, the table, evidence parsing, and one-line errors (exit 2)."""

from __future__ import annotations

import json

import pytest

from qbrl.cli import main
from qbrl.commands.query import parse_evidence

pytest.importorskip("pgmpy")  # the bn extra

ODD_XML = """<?xml version="1.0" encoding="utf-8"?>
<BIF VERSION="0.3"><NETWORK><NAME>odd</NAME>
<VARIABLE TYPE="nature"><NAME>a</NAME><OUTCOME>p,q</OUTCOME><OUTCOME>r=s</OUTCOME><OUTCOME>&lt;5</OUTCOME></VARIABLE>
<VARIABLE TYPE="nature"><NAME>b</NAME><OUTCOME>x</OUTCOME><OUTCOME>y</OUTCOME></VARIABLE>
<DEFINITION><FOR>a</FOR><TABLE>0.2 0.3 0.5</TABLE></DEFINITION>
<DEFINITION><FOR>b</FOR><GIVEN>a</GIVEN><TABLE>1.0 0.0 0.5 0.5 0.1 0.9</TABLE></DEFINITION>
</NETWORK></BIF>
"""


def run_json(capsys, *argv):
    assert main(["query", *argv, "--json"]) == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1  # one JSON object on one line
    return json.loads(out)


def test_json_has_the_contract_keys(capsys):
    d = run_json(capsys, "asia", "--target", "lung", "--evidence", "xray=yes,dysp=yes", "--backend", "ideal",
                 "--samples", "400", "--seed", "3")
    for key in ("target", "evidence", "posterior", "exact", "tvd", "queries", "shots"):
        assert key in d
    assert d["target"] == "lung" and d["evidence"] == {"xray": "yes", "dysp": "yes"}
    assert set(d["posterior"]) == set(d["exact"]) == {"yes", "no"}
    assert sum(d["posterior"].values()) == pytest.approx(1.0) and d["accepted"] == 400
    assert d["tvd"] == pytest.approx(0.5 * sum(abs(d["posterior"][k] - d["exact"][k]) for k in d["exact"]))
    assert d["queries"] == sum((2 * int(k) + 1) * c for k, c in d["stats"]["k_histogram"].items())
    again = run_json(capsys, "asia", "--target", "lung", "--evidence", "xray=0", "--evidence", "dysp=0",
                     "--backend", "ideal", "--samples", "400", "--seed", "3")
    assert again["posterior"] == d["posterior"]  # indices address the same values; the seed fixes the draws


def test_table_on_aer_and_a_joint_target(capsys):
    assert main(["query", "sachs", "--target", "Raf,PKA", "--evidence", "Mek=HIGH", "--samples", "100"]) == 0
    out = capsys.readouterr()
    assert "P(Raf,PKA | Mek=HIGH) on aer" in out.out and "LOW,LOW" in out.out and "TVD" in out.out
    assert "renormalised" in out.err  # bnlearn's rounded tables are said once, as a note


def test_labels_with_commas_and_equals(tmp_path, capsys):
    path = tmp_path / "odd.xml"
    path.write_text(ODD_XML)
    values = {"a": ("p,q", "r=s", "<5"), "b": ("x", "y")}
    assert parse_evidence(["a=p,q,b=y"], values) == {"a": "p,q", "b": "y"}
    assert parse_evidence(["a=r=s", "b=0"], values) == {"a": "r=s", "b": "0"}
    for value in ("p,q", "0"):
        d = run_json(capsys, str(path), "--target", "b", "--evidence", f"a={value}", "--backend", "ideal",
                     "--samples", "50")
        assert d["evidence"] == {"a": "p,q"} and d["exact"] == {"x": 1.0, "y": 0.0} and d["posterior"]["y"] == 0
    d = run_json(capsys, str(path), "--target", "a", "--evidence", "b=y", "--backend", "ideal", "--samples", "50")
    assert list(d["exact"]) == ["p,q", "r=s", "<5"] and d["exact"]["p,q"] == 0.0


@pytest.mark.parametrize("argv, message", [
    (["nowhere", "--target", "lung"], "no such file, and no bundled network"),
    (["asia", "--target", "lungs"], "unknown target variable 'lungs'"),
    (["asia", "--target", "lung", "--evidence", "xray"], "expected NAME=VALUE, got 'xray'"),
    (["asia", "--target", "lung", "--evidence", "ghost=1"], "unknown evidence variable 'ghost'"),
    (["asia", "--target", "lung", "--evidence", "xray=maybe"], "unknown value 'maybe' of 'xray'"),
    (["asia", "--target", "lung", "--evidence", "lung=yes"], "'lung' is both a target and evidence"),
    (["asia", "--target", "lung", "--samples", "0"], "samples must be a positive int"),
    (["asia", "--target", "lung", "--backend", "qpu"], "unknown backend 'qpu'"),
    (["asia", "--target", "lung", "--schedule", "fast"], "unknown schedule 'fast'"),
    (["asia", "--target", "lung", "--evidence", "xray=yes", "--max-queries", "5", "--backend", "ideal"],
     "max_queries=5"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert main(["query", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("qbrl query: error: ") and message in err[-1]
    assert all(line.startswith("qbrl query: ") for line in err)


def test_bad_file_and_impossible_evidence_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.bif"
    bad.write_text("network x {\n}\nvariable a {\n  type discrete [ 2 ] { yes, no };\n}\nprobability ( a | b ) {\n")
    assert main(["query", str(bad), "--target", "a"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "bad.bif:line" in err
    odd = tmp_path / "odd.xml"
    odd.write_text(ODD_XML)
    assert main(["query", str(odd), "--target", "b", "--evidence", "a=p,q,b=y"]) == 2
    assert "'b' is both a target and evidence" in capsys.readouterr().err
    assert main(["query", str(odd), "--target", "a", "--evidence", "b=y", "--backend", "ideal"]) == 0
    capsys.readouterr()
    zero = tmp_path / "zero.xml"
    zero.write_text(ODD_XML.replace("0.2 0.3 0.5", "1.0 0.0 0.0"))
    assert main(["query", str(zero), "--target", "a", "--evidence", "b=y"]) == 2
    assert "has probability 0" in capsys.readouterr().err


def test_query_is_a_listed_command(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0 and "query" in capsys.readouterr().out
