"""Atomic writes: the target is the new file or the old one, never a partial file or a leftover."""

from __future__ import annotations

import os

import pytest

from fleetform._atomic import atomic_path, file_mode, write_bytes, write_text


def test_write_replaces_and_sets_the_usual_mode(tmp_path):
    p = write_text(tmp_path / "sub" / "a.txt", "new")
    assert p.read_text(encoding="utf-8") == "new"
    assert (os.stat(p).st_mode & 0o777) == file_mode()
    write_bytes(p, b"\x00\x01")
    assert p.read_bytes() == b"\x00\x01"
    assert sorted(x.name for x in p.parent.iterdir()) == ["a.txt"]


def test_failure_inside_keeps_the_old_file_and_leaves_nothing(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError), atomic_path(p) as tmp:
        tmp.write_text("half", encoding="utf-8")
        raise RuntimeError("crash while writing")
    assert p.read_text(encoding="utf-8") == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.txt"]


def test_interrupt_keeps_the_old_file(tmp_path):
    p = tmp_path / "a.txt"
    p.write_text("old", encoding="utf-8")
    with pytest.raises(KeyboardInterrupt), atomic_path(p) as tmp:
        tmp.write_text("half", encoding="utf-8")
        raise KeyboardInterrupt
    assert p.read_text(encoding="utf-8") == "old" and len(list(tmp_path.iterdir())) == 1


def test_suffix_is_kept_for_writers_that_look_at_it(tmp_path):
    with atomic_path(tmp_path / "x.gif", ".gif") as tmp:
        assert tmp.suffix == ".gif" and tmp.parent == tmp_path
        tmp.write_bytes(b"GIF89a")
    assert (tmp_path / "x.gif").read_bytes() == b"GIF89a"
