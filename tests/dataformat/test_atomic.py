"""dataformat.atomic: a write is all or nothing; temporaries are hidden, marked and cleaned."""

import json
import math

import pytest

from dataformat.atomic import (
    atomic_path,
    atomic_write_json,
    atomic_write_text,
    is_temp_name,
    remove_temp_files,
)


def test_write_json_format(tmp_path):
    atomic_write_json(tmp_path / "a.json", {"b": 1, "a": [1.5]}, indent=1)
    assert (tmp_path / "a.json").read_text() == '{\n "a": [\n  1.5\n ],\n "b": 1\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_nan_is_refused_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"bad\.json: .*NaN"):
        atomic_write_json(tmp_path / "bad.json", {"x": math.nan})
    assert not list(tmp_path.iterdir())


def test_failed_writer_keeps_the_previous_version(tmp_path):
    path = tmp_path / "sub" / "t.txt"
    atomic_write_text(path, "old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half of the new")
        raise RuntimeError("killed mid-write")
    assert path.read_text() == "old"
    assert [p.name for p in path.parent.iterdir()] == ["t.txt"]


def test_temporary_keeps_the_suffix_and_is_hidden(tmp_path):
    with atomic_path(tmp_path / "plot.png") as tmp:
        assert tmp.suffix == ".png" and is_temp_name(tmp.name) and tmp.parent == tmp_path
        tmp.write_bytes(b"x")
    assert (tmp_path / "plot.png").read_bytes() == b"x"


def test_writer_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="produced no file"), atomic_path(tmp_path / "x.csv"):
        pass
    assert not (tmp_path / "x.csv").exists()


def test_remove_temp_files_removes_only_our_temporaries(tmp_path):
    """Only ``.s2m-tmp`` names go: a user's hidden files (.git, .ssh, .config) and others' temporaries stay."""
    (tmp_path / "keep.json").write_text(json.dumps(1))
    (tmp_path / ".s2m-tmp123-keep.json").write_text("torn")
    (tmp_path / "scenes").mkdir()
    (tmp_path / "scenes" / ".s2m-tmp9-000000.exr").write_bytes(b"")
    for hidden in (".git", ".ssh", ".config"):
        (tmp_path / hidden).mkdir()
        (tmp_path / hidden / "config").write_text("user's")
    (tmp_path / ".keep.json.tmp123").write_text("another program's temporary")
    (tmp_path / "notes.txt").write_text("user's")
    removed = {p.relative_to(tmp_path).as_posix() for p in remove_temp_files(tmp_path)}
    assert removed == {".s2m-tmp123-keep.json", "scenes/.s2m-tmp9-000000.exr"}
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        ".config", ".git", ".keep.json.tmp123", ".ssh", "keep.json", "notes.txt", "scenes"]
    assert all((tmp_path / h / "config").read_text() == "user's" for h in (".git", ".ssh", ".config"))
