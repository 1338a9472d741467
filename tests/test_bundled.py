"""The shipped problem files: SOURCES describes each, every one loads by name, files are read by
their content, and ``qbrl problems`` lists them."""

from __future__ import annotations

import json

import pytest

import qbrl
from qbrl.cli import main
from qbrl.problems import BUNDLED
from qbrl.problems.bundled import DATA, bundled_file, bundled_files, file_kind, sniff, sources

POMDP_TEXT = "discount: 0.9\nvalues: reward\nstates: 2\nactions: 1\nobservations: 2\nT: * identity\nO: * uniform\nR: * : * : * : * 1\n"


def test_sources_describe_every_shipped_file_and_nothing_else():
    described = sources()
    shipped = {p.name for p in DATA.iterdir() if file_kind(p) is not None}
    assert shipped == set(described), (sorted(shipped - set(described)), sorted(set(described) - shipped))
    for name, entry in described.items():
        for key in ("origin", "via", "terms"):
            assert entry.get(key, "").strip(), f"SOURCES: {name} has no {key!r}"
    others = {p.name for p in DATA.iterdir()} - shipped
    assert others == {"SOURCES"}, f"files in {DATA} that are neither problems nor SOURCES: {others}"


def test_names_are_file_names_without_suffix_and_do_not_collide():
    files = bundled_files()
    assert {f.path.name[: -len(f.path.suffix)] for f in files.values()} == set(files)
    assert len(files) == sum(1 for p in DATA.iterdir() if file_kind(p) is not None)  # no name hides another
    assert not set(files) & set(BUNDLED), "a shipped file shadows a paper problem"
    assert len({n.lower() for n in files}) == len(files)
    assert bundled_file("4X3.95") is files["4x3.95"]  # case-insensitive when unambiguous
    assert bundled_file("no-such") is None


@pytest.mark.parametrize("name", [n for n, f in bundled_files().items() if f.kind != "bif"])
def test_every_bundled_pomdp_loads_by_name(name):
    d = qbrl.load(name)
    assert d.n_states >= 2 and d.n_actions >= 1
    assert d.name == name or d.name.lower() == name.lower()


def test_issue_example_names_load():
    assert qbrl.load("4x3.95").n_states == 11
    assert qbrl.load("tiger.95").n_states == 2


@pytest.mark.parametrize("name", [n for n, f in bundled_files().items() if f.kind == "bif"])
def test_a_bayesian_network_name_points_to_qbrl_bn(name):
    with pytest.raises(ValueError, match=r"Bayesian network.*qbrl\.bn"):
        qbrl.load(name)


def test_files_are_read_by_content_whatever_their_name(tmp_path):
    pomdpx = tmp_path / "a.txt"
    pomdpx.write_text("\ufeff<?xml version='1.0'?>\n<!-- a comment -->\n<!DOCTYPE x>\n  <pomdpx version='1.0'>")
    assert sniff(pomdpx) == "pomdpx"
    bif = tmp_path / "b.dat"
    bif.write_text("// a BIF file\n\nnetwork unknown {\n}\n")
    assert sniff(bif) == "bif"
    xmlbif = tmp_path / "c.xml"
    xmlbif.write_text("<?xml version='1.0'?>\n<BIF VERSION='0.3'><NETWORK></NETWORK></BIF>")
    assert sniff(xmlbif) == "bif"
    cassandra = tmp_path / "d.pomdpx"  # a Cassandra file with a misleading suffix
    cassandra.write_text(POMDP_TEXT)
    assert sniff(cassandra) == "pomdp"
    assert qbrl.load(cassandra).n_states == 2
    with pytest.raises(ValueError, match="Bayesian network"):
        qbrl.load(bif)


def test_a_bundled_name_wins_over_a_file_of_that_name_and_a_path_reads_the_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "hallway").write_text(POMDP_TEXT)
    assert qbrl.load("hallway").n_states == 60  # the bundled one
    assert qbrl.load("./hallway").n_states == 2  # the file


@pytest.mark.parametrize("missing", ["nope.pomdp", "nope.POMDPX", "dir/nope.bif"])
def test_a_missing_problem_file_is_file_not_found(missing, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match="qbrl problems"):
        qbrl.load(missing)


def test_an_unknown_name_lists_the_bundled_ones():
    with pytest.raises(ValueError, match=r"unknown problem 'zzz'.*4x3\.95.*hallway"):
        qbrl.load("zzz")


def test_cli_lists_every_bundled_problem(capsys):
    assert main(["problems", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == list(BUNDLED) + list(bundled_files())
    assert {"name", "kind", "file", "origin", "terms"} <= set(rows[0])
    assert main(["problems"]) == 0
    table = capsys.readouterr().out
    for name in bundled_files():
        assert f"\n{name} " in table


def test_cli_shows_one_problem_and_refuses_an_unknown_one(capsys):
    assert main(["problems", "asia"]) == 0
    out = capsys.readouterr().out
    assert "kind: bif" in out and "Lauritzen" in out and "terms:" in out
    assert main(["problems", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no bundled problem 'nope'" in err


def test_cli_sizes_of_the_cassandra_files(capsys):
    assert main(["problems", "--sizes", "--json"]) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert (rows["4x3.95"]["states"], rows["4x3.95"]["actions"], rows["4x3.95"]["observations"]) == (11, 4, 6)
    assert (rows["hallway"]["states"], rows["hallway2"]["states"], rows["shuttle.95"]["states"]) == (60, 92, 8)
    assert "states" not in rows["asia"]
