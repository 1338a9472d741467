"""Atomic writes and output checks (issue 12, item 4)."""

from __future__ import annotations

import os

import pytest

from qbrl.errors import OutputError
from qbrl.io import atomic_write, check_output_dir, check_output_file, write_text


def test_atomic_write_replaces_whole(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("old\n")
    write_text(f, "new\n")
    assert f.read_text() == "new\n"
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]  # no temporary file left


def test_atomic_write_keeps_old_file_on_error(tmp_path):
    f = tmp_path / "a.csv"
    f.write_text("old\n")
    for exc in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(exc):
            with atomic_write(f) as fh:
                fh.write("half of the new")
                raise exc()
        assert f.read_text() == "old\n"
        assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


def test_atomic_write_new_file_gets_umask_permissions(tmp_path):
    f = tmp_path / "n.txt"
    write_text(f, "x")
    mask = os.umask(0)
    os.umask(mask)
    assert f.stat().st_mode & 0o777 == 0o666 & ~mask


def test_check_output_file(tmp_path):
    assert check_output_file(tmp_path / "new.csv") == tmp_path / "new.csv"
    with pytest.raises(OutputError, match="is a folder"):
        check_output_file(tmp_path)
    with pytest.raises(OutputError, match="does not exist"):
        check_output_file(tmp_path / "missing" / "x.csv")
    (tmp_path / "old.csv").write_text("x")
    with pytest.raises(OutputError, match="exists; pass --force"):
        check_output_file(tmp_path / "old.csv")
    check_output_file(tmp_path / "old.csv", force=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is not a folder"):
        check_output_file(tmp_path / "file" / "x.csv")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root may write anywhere")
def test_check_output_no_permission(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="no permission"):
            check_output_file(ro / "x.csv")
        with pytest.raises(OutputError, match="no permission"):
            check_output_dir(ro / "sub")
    finally:
        ro.chmod(0o700)


def test_check_output_dir(tmp_path):
    d = check_output_dir(tmp_path / "a" / "b")
    assert d.is_dir()
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputError, match="is a file"):
        check_output_dir(tmp_path / "f")
    with pytest.raises(OutputError, match="is a file"):
        check_output_dir(tmp_path / "f" / "sub")
