"""Files written whole are replaced in one step: the old file or the new one, never a part."""

import errno
import os

import pytest

from eval.files import write_text_atomically


def test_the_file_is_replaced_whole(tmp_path):
    path = tmp_path / "summary.json"
    write_text_atomically(path, "old\n")
    write_text_atomically(path, "new\n")
    assert path.read_text() == "new\n"
    assert [entry.name for entry in tmp_path.iterdir()] == ["summary.json"]


def test_a_full_disk_keeps_the_old_file_and_names_the_new_one(tmp_path, monkeypatch):
    path = tmp_path / "summary.json"
    path.write_text("old\n")

    def disk_full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", disk_full)
    with pytest.raises(OSError) as caught:
        write_text_atomically(path, "new\n")
    assert caught.value.errno == errno.ENOSPC and caught.value.filename == str(path)
    assert caught.value.strerror == "No space left on device"
    assert path.read_text() == "old\n"
    assert [entry.name for entry in tmp_path.iterdir()] == ["summary.json"]


def test_an_interrupt_while_writing_leaves_no_temporary_file(tmp_path, monkeypatch):
    path = tmp_path / "trajectory.txt"

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomically(path, "new\n")
    assert list(tmp_path.iterdir()) == []
