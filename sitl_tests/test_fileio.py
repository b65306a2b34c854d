"""Atomic writes: a failed build leaves the old directory exactly as it was."""

import os
import stat

import pytest

from convoy_mav.fileio import atomic_replace_dir, atomic_write_text


def test_failed_build_keeps_old_dir(tmp_path):
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "a.txt").write_text("old")

    def boom(d):
        (d / "a.txt").write_text("new")
        (d / "b.txt").write_text("half")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError):
        atomic_replace_dir(dest, boom)
    assert sorted(p.name for p in dest.iterdir()) == ["a.txt"]
    assert (dest / "a.txt").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]     # no leftovers beside it


def test_successful_build_replaces_whole_dir(tmp_path):
    dest = tmp_path / "out"
    dest.mkdir()
    (dest / "stale.txt").write_text("old")
    atomic_replace_dir(dest, lambda d: (d / "fresh.txt").write_text("new"))
    assert sorted(p.name for p in dest.iterdir()) == ["fresh.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(dest.stat().st_mode) == 0o777 & ~mask


def test_atomic_write_text_mode_and_content(tmp_path):
    f = tmp_path / "x" / "f.txt"
    atomic_write_text(f, "héllo")
    assert f.read_text(encoding="utf-8") == "héllo"
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(f.stat().st_mode) == 0o666 & ~mask
    assert [p.name for p in f.parent.iterdir()] == ["f.txt"]
