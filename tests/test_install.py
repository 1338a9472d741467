"""A non-editable install (the wheel a user gets from ``pip install``) works outside the
repository: the shipped problem files are in it, and ``qbrl reproduce --quick`` and
``qbrl advantage --quick`` run from another folder with explicit ``--out`` folders."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """qbrl built as a wheel and installed (no dependencies: those of this environment serve)
    into a folder of its own."""
    wheels = tmp_path_factory.mktemp("wheel")
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
                           capture_output=True, text=True, timeout=600)
    if build.returncode:
        if "Could not find a version" in build.stderr or "NewConnectionError" in build.stderr:
            pytest.skip(f"cannot build the wheel without the build backend from PyPI: {build.stderr[-300:]}")
        raise AssertionError(build.stderr)
    [wheel] = wheels.glob("qbrl-*.whl")
    target = tmp_path_factory.mktemp("site")
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                           str(wheel)], capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stderr
    return target


def _qbrl(site: Path, cwd: Path, *argv: str, timeout: float = 600) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run([sys.executable, "-m", "qbrl.cli", *argv], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def test_the_wheel_ships_the_problem_files_and_imports_from_the_install(installed, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(installed))
    probe = subprocess.run([sys.executable, "-c", "import qbrl, json; d = qbrl.load('4x3.95'); "
                            "print(json.dumps([qbrl.__file__, d.n_states]))"],
                           cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert probe.returncode == 0, probe.stderr
    where, n = json.loads(probe.stdout)
    assert Path(where).is_relative_to(installed) and n == 11
    res = _qbrl(installed, tmp_path, "problems", "--json")
    assert res.returncode == 0, res.stderr
    files = [r["file"] for r in json.loads(res.stdout) if r["file"]]
    assert files and all(Path(f).is_relative_to(installed) and Path(f).is_file() for f in files)


def test_reproduce_and_advantage_quick_run_from_a_non_editable_install(installed, tmp_path):
    res = _qbrl(installed, tmp_path, "reproduce", "--quick", "--out", "rep", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert {"sweep.csv", "table.md", "table.json"} <= {p.name for p in (tmp_path / "rep").iterdir()}
    res = _qbrl(installed, tmp_path, "advantage", "--quick", "--out", "adv", "--no-figures")
    assert res.returncode == 0, res.stderr
    assert {"advantage.csv", "advantage.json", "advantage.md"} <= {p.name for p in (tmp_path / "adv").iterdir()}
    assert not (tmp_path / "advantage").exists()  # nothing lands in the working folder unasked
