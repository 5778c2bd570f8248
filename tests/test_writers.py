"""The one atomic writer: a reader sees the old file or the new one, never a mix or a leftover."""

from __future__ import annotations

import pytest

from dfgrasp import writers
from dfgrasp.writers import write_atomic


def test_text_and_bytes_replace_the_file_whole(tmp_path):
    path = tmp_path / "run.json"
    path.write_text("old and longer than the new text\n")
    write_atomic(path, "new\n")
    assert path.read_text() == "new\n"
    write_atomic(path, b"\x00\x01", durable=True)
    assert path.read_bytes() == b"\x00\x01"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.json"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "expected.txt"
    path.write_text("a\nb\n")

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(writers.os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        write_atomic(path, "c\n")
    assert path.read_text() == "a\nb\n"
    assert [p.name for p in tmp_path.iterdir()] == ["expected.txt"]


def test_two_writers_of_one_path_use_their_own_temporaries(tmp_path, monkeypatch):
    names = []
    real = writers.tempfile.mkstemp

    def recording(**kwargs):
        fd, name = real(**kwargs)
        names.append(name)
        return fd, name

    monkeypatch.setattr(writers.tempfile, "mkstemp", recording)
    write_atomic(tmp_path / "x.json", "1")
    write_atomic(tmp_path / "x.json", "2")
    assert len(set(names)) == 2 and (tmp_path / "x.json").read_text() == "2"
