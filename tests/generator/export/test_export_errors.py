"""Exports on bad input and after a kill: a clear error naming the file or id, no partial OUT; resume.

On hand-made dataset folders (no Blender). "Nothing written" is checked as: the parent folder of OUT lists
exactly what it did before.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from export_fixtures import make_dataset

from dataformat.seal import seal
from generator.export import ExportError, export_hf, export_tum, export_webdataset
from generator.export.source import DatasetSource

REPO = Path(__file__).resolve().parents[3]
EXPORTS = {"hf": export_hf, "tum": export_tum, "webdataset": export_webdataset}


@pytest.fixture
def hand(tmp_path):
    return make_dataset(tmp_path / "hand")


def _listing(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


@pytest.mark.parametrize("fmt", sorted(EXPORTS))
def test_missing_frame_file(hand, tmp_path, fmt):
    victim = hand / "scenes" / "room_0000" / "frames" / "000001.exr"
    victim.unlink()
    before = _listing(tmp_path)
    with pytest.raises(ExportError, match=f"{victim}: missing \\(manifest: room_0000 frame 1\\)"):
        EXPORTS[fmt](hand, tmp_path / "out", progress=False)
    assert _listing(tmp_path) == before  # nothing written, not even a temporary folder


@pytest.mark.parametrize("missing, message", [
    ("dataset.json", r"hand: not a complete dataset \(dataset.json missing\); build or resume it with"),
    ("manifest.jsonl", r"hand: not a complete dataset \(manifest.jsonl missing\)"),
    ("scenes/room_0001/cameras.json", r"room_0001/cameras.json: missing \(the sealed dataset has it\)"),
    ("scenes/flat_0000/scene.json", r"flat_0000/scene.json: missing \(the sealed dataset has it\)"),
])
def test_missing_dataset_files(hand, tmp_path, missing, message):
    (hand / missing).unlink()
    before = _listing(tmp_path)
    with pytest.raises(ExportError, match=message):
        export_webdataset(hand, tmp_path / "out", progress=False)
    assert _listing(tmp_path) == before


def test_unknown_scene_and_bad_manifest(hand, tmp_path):
    with pytest.raises(ExportError, match=r"unknown scene id\(s\) \['room_9999'\]; the dataset has \['flat_0000', "
                                          r"'room_0000', 'room_0001'\]"):
        export_tum(hand, tmp_path / "out", scenes=["room_9999"], progress=False)
    with open(hand / "manifest.jsonl", "a") as f:
        f.write('{"scene_id": "room_0000"}\n')
    with pytest.raises(ExportError, match=r"manifest.jsonl: changed since the dataset was sealed"):
        export_hf(hand, tmp_path / "out", progress=False)
    seal(hand, json.loads((hand / "dataset.json").read_text()))  # a malformed line, sealed: named by its line
    with pytest.raises(ExportError, match=r"manifest.jsonl:7: manifest line lacks 'family'"):
        export_hf(hand, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists() and not (tmp_path / ".s2m-partial-out").exists()


def test_existing_output_needs_overwrite(hand, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    with pytest.raises(ExportError, match=f"{out}: exists and is not empty; pass --overwrite"):
        export_webdataset(hand, out, progress=False)
    assert _listing(out) == ["mine.txt"] and not (tmp_path / ".s2m-partial-out").exists()
    res = subprocess.run([sys.executable, "-m", "generator", "export", "webdataset", str(hand), "--out", str(out),
                          "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 1 and f"{out}: exists and is not empty" in res.stderr
    # --overwrite replaces only an earlier export: a folder of the user's is refused and kept as it was
    with pytest.raises(ExportError, match=f"{out}: is not an export \\(no export.json\\); --overwrite replaces only"):
        export_webdataset(hand, out, overwrite=True, progress=False)
    assert _listing(out) == ["mine.txt"] and _listing(tmp_path) == ["hand", "out"]
    (out / "mine.txt").unlink()
    export_webdataset(hand, out, progress=False)
    first = _listing(out)
    export_webdataset(hand, out, overwrite=True, progress=False)  # an export replaces an export
    assert _listing(out) == first and "export.json" in first
    assert _listing(tmp_path) == ["hand", "out"]  # no staging folder, no old folder beside OUT
    (tmp_path / "empty").mkdir()
    export_tum(hand, tmp_path / "empty", progress=False)  # an empty OUT is fine


def test_changed_frame_is_named_and_out_not_published(hand, tmp_path):
    victim = hand / "scenes" / "room_0001" / "frames" / "000000.exr"
    victim.write_bytes(victim.read_bytes()[:-10] + b"0" * 10)
    with pytest.raises(ExportError, match=f"{victim}: sha256 differs from the manifest"):
        export_hf(hand, tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()  # the finished shards wait in .s2m-partial-out for a resume
    assert (tmp_path / ".s2m-partial-out").is_dir()


class Killed(Exception):
    """Stands in for kill -9 in the middle of an export."""


def _kill_after(monkeypatch, n: int) -> None:
    real = DatasetSource.load
    calls = {"n": 0}

    def load(self, ref):
        calls["n"] += 1
        if calls["n"] > n:
            raise Killed
        return real(self, ref)

    monkeypatch.setattr(DatasetSource, "load", load)


def _files(d: Path) -> dict[str, bytes]:
    return {p.relative_to(d).as_posix(): p.read_bytes() for p in sorted(d.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("fmt, kwargs, done_after_kill", [
    # 2 room frames per shard: room-train-00000 (2 frames) and -00001 (1) finished, room-test-00000 not
    ("webdataset", {"shard_mb": 0.007, "min_shards": 1}, 3),
    ("hf", {"shard_mb": 0.007}, 3),
    ("tum", {}, 3),  # room_0000 (3 frames) finished, room_0001 not
])
def test_resume_after_a_kill(hand, tmp_path, monkeypatch, fmt, kwargs, done_after_kill):
    export = EXPORTS[fmt]
    export(hand, tmp_path / "ref", progress=False, **kwargs)  # an uninterrupted export, for comparison
    with monkeypatch.context() as m:
        _kill_after(m, done_after_kill + 1)  # dies inside the next unit, one frame into it
        with pytest.raises(Killed):
            export(hand, tmp_path / "out", progress=False, **kwargs)
    assert not (tmp_path / "out").exists()
    res = export(hand, tmp_path / "out", progress=False, **kwargs)
    assert (res.frames_skipped, res.frames) == (done_after_kill, 6 - (fmt == "tum") - done_after_kill)
    assert _files(tmp_path / "out") == _files(tmp_path / "ref")  # byte for byte what a clean run writes
    assert not (tmp_path / ".s2m-partial-out").exists()


def test_other_options_start_afresh(hand, tmp_path, monkeypatch):
    with monkeypatch.context() as m:
        _kill_after(m, 3)
        with pytest.raises(Killed):
            export_webdataset(hand, tmp_path / "out", shard_mb=0.007, progress=False)
    res = export_webdataset(hand, tmp_path / "out", shard_mb=1.0, progress=False)
    assert res.frames_skipped == 0 and res.frames == 6
    assert json.loads((tmp_path / "out" / "export.json").read_text())["shard_mb"] == 1.0


def test_cli_errors(hand, tmp_path):
    res = subprocess.run([sys.executable, "-m", "generator", "export", "tum", str(hand), "--out", str(tmp_path / "o"),
                          "--scene", "nope"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 1 and "generator export tum:" in res.stderr
    assert "unknown scene id(s) ['nope']" in res.stderr
    res = subprocess.run([sys.executable, "-m", "generator", "export", "hf", str(hand)], capture_output=True,
                         text=True, cwd=REPO)
    assert res.returncode == 2 and "one of the arguments --out --beside is required" in res.stderr
    res = subprocess.run([sys.executable, "-m", "generator", "export", "webdataset", str(hand), "--out",
                          str(tmp_path / "o"), "--shard-mb", "0"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 2 and "shard size: expected MiB > 0" in res.stderr
    assert not (tmp_path / "o").exists()
