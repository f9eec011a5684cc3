"""The output-format registry and the all-or-nothing writer."""

from __future__ import annotations

import os

import pytest

from mavplan.outputs import DEFAULT_FORMATS, FORMATS, parse_formats, write_files_atomic


def test_parse_formats_keeps_order_and_drops_repeats():
    assert parse_formats("waypoints, plan,plan") == ("waypoints", "plan")


@pytest.mark.parametrize("text", ["", " , ", "plan,nope"])
def test_parse_formats_refuses_empty_and_unknown_names(text):
    with pytest.raises(ValueError, match="choose from plan, waypoints"):
        parse_formats(text)


def test_default_formats_are_registered():
    assert all(name in FORMATS for name in DEFAULT_FORMATS)


def test_write_files_atomic_writes_every_file(tmp_path):
    paths = write_files_atomic(tmp_path / "new", {"a.plan": b"A", "a.waypoints": b"B"})
    assert [p.read_bytes() for p in paths] == [b"A", b"B"]
    assert sorted(os.listdir(tmp_path / "new")) == ["a.plan", "a.waypoints"]


def test_write_files_atomic_puts_old_files_back_when_a_rename_fails(tmp_path, monkeypatch):
    (tmp_path / "a.plan").write_bytes(b"old plan")
    (tmp_path / "a.waypoints").write_bytes(b"old waypoints")
    real_replace = os.replace
    calls = []

    def failing_second_commit(src, dst):
        calls.append(dst)
        if str(dst).endswith("a.waypoints") and str(src).endswith(".tmp"):
            raise OSError(28, "No space left on device")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_second_commit)
    with pytest.raises(OSError, match="No space"):
        write_files_atomic(tmp_path, {"a.plan": b"new plan", "a.waypoints": b"new waypoints"})
    assert (tmp_path / "a.plan").read_bytes() == b"old plan"
    assert (tmp_path / "a.waypoints").read_bytes() == b"old waypoints"
    assert sorted(os.listdir(tmp_path)) == ["a.plan", "a.waypoints"]


def test_write_files_atomic_refuses_a_path_as_a_name(tmp_path):
    with pytest.raises(ValueError, match="plain file name"):
        write_files_atomic(tmp_path, {"../escape.plan": b"x"})
    assert os.listdir(tmp_path) == []


def test_write_files_atomic_changes_nothing_when_the_first_rename_fails(tmp_path, monkeypatch):
    (tmp_path / "a.plan").write_bytes(b"old plan")
    real_replace = os.replace

    def failing_first_commit(src, dst):
        if str(dst).endswith("a.plan") and str(src).endswith(".tmp"):
            raise OSError(30, "Read-only file system")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_first_commit)
    with pytest.raises(OSError, match="Read-only"):
        write_files_atomic(tmp_path, {"a.plan": b"new plan", "a.waypoints": b"new waypoints"})
    assert sorted(os.listdir(tmp_path)) == ["a.plan"]  # no temporary or kept-aside file
    assert (tmp_path / "a.plan").read_bytes() == b"old plan"


def test_write_files_atomic_replaces_old_files_and_leaves_nothing_else(tmp_path):
    write_files_atomic(tmp_path, {"a.plan": b"1", "a.waypoints": b"2"})
    write_files_atomic(tmp_path, {"a.plan": b"3", "a.waypoints": b"4"})
    assert sorted(os.listdir(tmp_path)) == ["a.plan", "a.waypoints"]
    assert (tmp_path / "a.plan").read_bytes() + (tmp_path / "a.waypoints").read_bytes() == b"34"


def test_write_text_atomic_needs_the_directory_to_exist(tmp_path):
    from mavplan.mission.files import write_text_atomic

    with pytest.raises(FileNotFoundError):
        write_text_atomic(tmp_path / "absent" / "m.plan", "x")
    assert os.listdir(tmp_path) == []
