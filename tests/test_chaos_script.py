"""The pure helpers of scripts/chaos.py (the long fault run): the torn-line scanner, the row
comparison that ignores timing columns, the lost-row count. The run itself is too slow for the
suite (``python scripts/chaos.py --quick --json F`` is its smoke test)."""

from __future__ import annotations

import importlib.util
import pickle
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "chaos.py"


@pytest.fixture(scope="module")
def chaos():
    spec = importlib.util.spec_from_file_location("chaos", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["chaos"] = mod  # its dataclasses look their module up
    try:
        spec.loader.exec_module(mod)
        yield mod
    finally:
        sys.modules.pop("chaos", None)


HEADER = "config_hash,run,t,steps,reward,simulation_s,wall_s\n"


def test_a_whole_csv_has_no_torn_lines(chaos, tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(HEADER + "h1,0,0,2,1.5,0.01,0.2\nh1,0,1,2,-1,0.02,0.3\n")
    s = chaos.scan_csv(p)
    assert s["torn_lines"] == 0 and len(s["rows"]) == 2 and s["rows"][1]["reward"] == "-1"


def test_a_last_line_without_newline_is_torn(chaos, tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(HEADER + "h1,0,0,2,1.5,0.01,0.2\nh1,0,1,2,-1,0.0")  # cut mid-row
    s = chaos.scan_csv(p)
    assert s["torn_lines"] == 1 and s["torn"] == [3] and len(s["rows"]) == 1


def test_a_cut_at_a_field_boundary_is_still_torn(chaos, tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(HEADER + "h1,0,0,2,1.5,0.01,0.2\nh1,0,1,2,-1,0.02,0.3")  # right field count, no newline
    assert chaos.scan_csv(p)["torn_lines"] == 1


def test_rows_with_another_field_count_are_torn(chaos, tmp_path):
    p = tmp_path / "a.csv"
    p.write_text(HEADER + "h1,0,0\nh1,0,1,2,-1,0.02,0.3\nh1,0,1,2,-1,0.02,0.3,extra\n")
    s = chaos.scan_csv(p)
    assert s["torn"] == [2, 4] and len(s["rows"]) == 1


def test_a_quoted_newline_is_one_record(chaos, tmp_path):
    p = tmp_path / "a.csv"
    p.write_text('a,b\n"x\ny",2\n3,4\n')
    s = chaos.scan_csv(p)
    assert s["torn_lines"] == 0 and [r["b"] for r in s["rows"]] == ["2", "4"]


def test_an_empty_file_and_a_cut_header(chaos, tmp_path):
    (tmp_path / "e.csv").write_text("")
    assert chaos.scan_csv(tmp_path / "e.csv") == {"rows": [], "header": [], "torn": [], "torn_lines": 0,
                                                   "empty": True}
    (tmp_path / "h.csv").write_text("config_hash,ru")
    assert chaos.scan_csv(tmp_path / "h.csv")["torn_lines"] == 1


def test_jsonl_json_png_and_episode_checks(chaos, tmp_path):
    (tmp_path / "a.jsonl").write_text('{"a": 1}\n{"a": 2}\n')
    (tmp_path / "b.jsonl").write_text('{"a": 1}\n{"a": ')
    (tmp_path / "c.jsonl").write_text('{"a": 1}\nnot json\n')
    assert [chaos.scan_jsonl(tmp_path / f"{n}.jsonl") for n in "abc"] == [0, 1, 1]
    (tmp_path / "ok.json").write_text('{"x": [1, 2]}')
    (tmp_path / "cut.json").write_text('{"x": [1, ')
    assert chaos.json_ok(tmp_path / "ok.json") and not chaos.json_ok(tmp_path / "cut.json")
    (tmp_path / "ok.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20 + b"IEND\xaeB`\x82")
    (tmp_path / "cut.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 20)
    assert chaos.png_ok(tmp_path / "ok.png") and not chaos.png_ok(tmp_path / "cut.png")
    (tmp_path / "ok.episode").write_bytes(pickle.dumps({"run": 1}))
    (tmp_path / "cut.episode").write_bytes(pickle.dumps({"run": 1})[:-3])
    assert chaos.episode_ok(tmp_path / "ok.episode") and not chaos.episode_ok(tmp_path / "cut.episode")


def test_scan_outputs_walks_a_folder(chaos, tmp_path):
    (tmp_path / "DIR").mkdir()
    (tmp_path / "DIR" / "sweep.csv").write_text(HEADER + "h1,0,0,2,1.5,0.01,0.2\nh1,0,1")
    (tmp_path / "DIR" / "log.jsonl").write_text('{"a": 1}\n')
    (tmp_path / "DIR" / "t.json").write_text("{")
    (tmp_path / "DIR" / ".sweep.csv.123.abc.tmp").write_text("x")
    (tmp_path / ".F.csv.lock").write_text("123\n")
    s = chaos.scan_outputs(tmp_path)
    assert s["torn_lines"] == 1 and s["torn_files"] == {"DIR/sweep.csv": [3]}
    assert s["csv_rows"] == {"DIR/sweep.csv": 1} and s["bad_json"] == ["DIR/t.json"]
    assert s["stale"] == [".F.csv.lock", "DIR/.sweep.csv.123.abc.tmp"]


def test_timing_columns(chaos):
    assert [c for c in ("plan_wall_s", "simulation_s", "wall_s", "wall", "walltime", "reward", "steps", "samples")
            if chaos.is_timing(c)] == ["plan_wall_s", "simulation_s", "wall_s", "wall", "walltime"]


def test_rows_compare_equal_timing_columns_aside(chaos):
    ref = [{"run": "0", "t": "0", "reward": "1", "simulation_s": "0.1", "wall_s": "2"},
           {"run": "0", "t": "1", "reward": "-1", "simulation_s": "0.2", "wall_s": "3"}]
    same = [{**r, "simulation_s": "9", "wall_s": "9"} for r in ref]
    assert chaos.compare_rows(ref, same)["equal"]
    other = [ref[0], {**ref[1], "reward": "5"}]
    c = chaos.compare_rows(ref, other)
    assert not c["equal"] and c["rows_differing"] == 1 and c["first_difference"] == {"row": 1, "columns": ["reward"]}
    short = chaos.compare_rows(ref, ref[1:])
    assert not short["equal"] and short["missing_rows"] == 1 and short["extra_rows"] == 0
    assert short["missing_examples"] == [{"run": "0", "t": "0", "reward": "1"}]
    assert not chaos.compare_rows(ref, ref[::-1])["equal"]  # order matters: the files are canonical


def test_lost_rows_is_a_multiset_difference_timing_aside(chaos):
    a = {"run": "0", "t": "0", "wall_s": "1"}
    b = {"run": "0", "t": "1", "wall_s": "1"}
    final = [{**a, "wall_s": "7"}, b]
    assert chaos.lost_rows([a, b], final) == 0
    assert chaos.lost_rows([a, a, b], final) == 1  # a row twice on disk must be there twice
    assert chaos.lost_rows([{"run": "1", "t": "0", "wall_s": "1"}], final) == 1


def test_finished_runs_counts_whole_runs_only(chaos):
    rows = [{"config_hash": "h", "seed": "0", "run": "0", "t": str(t), "steps": "3"} for t in range(3)]
    rows += [{"config_hash": "h", "seed": "0", "run": "1", "t": str(t), "steps": "3"} for t in range(2)]
    assert chaos.finished_runs(rows) == 1


def test_kills_spread_evenly(chaos):
    assert chaos.spread(20, ["run", "compare", "reproduce", "advantage"]) == {
        "run": 5, "compare": 5, "reproduce": 5, "advantage": 5}
    assert list(chaos.spread(6, "abcd").values()) == [2, 2, 1, 1]


def test_the_markdown_tables_come_from_the_records(chaos):
    kill = {"command": "compare", "killed": True, "phase": "mid-run", "torn_lines": 0, "bad_json": [],
            "bad_episodes": [], "bad_png": [], "lost_rows": 0, "lost_sidecar_rows": None, "equal": True,
            "resume_rc": 0, "resume_outcome": "ok", "stale_files": [], "group_survivors": 0,
            "reference_wall_s": 4.5, "finished_before_resume": {"episodes": 3, "rows": 24, "out_exists": False}}
    text = chaos.markdown({"references": {"compare": {"wall_s": 4.5}}, "kills": [kill, {**kill, "equal": False}],
                           "memory": {"skipped": "scripts/bench_memory.py not present"}})
    row = next(line for line in text.splitlines() if line.startswith("| compare"))
    assert "| 4.5 | 2/2 | 2 mid-run | 0 | 3 ep, 3 ep | 0 | 2/2 | **no** | 0 |" in row
    assert "scripts/bench_memory.py not present" in text
