"""dataformat.manifest: one rule for a torn last line, strict readers name the line, frames.csv via pandas."""

import json

import pandas as pd
import pytest

from dataformat import FrameRecord
from dataformat.manifest import (
    append_manifest,
    latest_records,
    read_manifest,
    repair_manifest,
    write_frames_csv,
)


def _record(frame, **kw):
    r = {"scene_id": "room_0000", "family": "room", "split": "train", "frame": frame,
         "file": f"scenes/room_0000/frames/{abs(frame):06d}.exr", "sha256": "0" * 64, "passes": ["rgb", "depth"],
         "implied": {"ior": 1.5}, "seconds": {"beauty": 1.0, "labels": 0.25}, "seed": 7}
    r.update(kw)
    return r


def test_torn_last_line_is_ignored_by_every_reader(tmp_path):
    m = tmp_path / "manifest.jsonl"
    for f in (0, 1):
        append_manifest(m, _record(f))
    whole = m.read_bytes()
    m.write_bytes(whole + b'{"scene_id": "room_00')  # a write cut off by kill -9
    assert [r.frame for r in read_manifest(m)] == [0, 1]
    assert [r.frame for r in read_manifest(m, strict=True)] == [0, 1]
    assert repair_manifest(m) and m.read_bytes() == whole and not repair_manifest(m)


def test_strict_reader_names_file_line_and_problem(tmp_path):
    m = tmp_path / "bad.jsonl"
    m.write_text(json.dumps(_record(0)) + "\n" + json.dumps(_record(-1)) + "\n" + "{\n")
    with pytest.raises(ValueError, match=r"bad\.jsonl:2: manifest line frame = -1"):
        read_manifest(m, strict=True)
    assert [r.frame for r in read_manifest(m)] == [0]  # the build skips what it cannot trust


def test_append_refuses_an_incomplete_record(tmp_path):
    with pytest.raises(ValueError, match="lacks 'sha256'"):
        append_manifest(tmp_path / "m.jsonl", {k: v for k, v in _record(0).items() if k != "sha256"})
    assert not (tmp_path / "m.jsonl").exists()


def test_latest_wins():
    recs = [FrameRecord.from_json(r) for r in (_record(0, seed=1), _record(1), _record(0, seed=2))]
    assert latest_records(recs)[("room_0000", 0)].seed == 2 and len(latest_records(recs)) == 2


def test_frames_csv_reads_back_with_pandas(tmp_path):
    recs = [FrameRecord.from_json(r) for r in (_record(0), _record(1, seconds={"labels": 0.5}, passes=["normal"]))]
    write_frames_csv(tmp_path / "frames.csv", recs)
    df = pd.read_csv(tmp_path / "frames.csv")
    assert list(df.columns) == ["scene_id", "family", "split", "frame", "file", "sha256", "bytes", "seed", "passes",
                                "implied", "seconds_beauty", "seconds_labels", "wall_s"]
    assert df["wall_s"].tolist() == [1.25, 0.5] and df["passes"].tolist() == ["rgb;depth", "normal"]
    assert pd.isna(df.loc[1, "seconds_beauty"]) and json.loads(df.loc[0, "implied"]) == {"ior": 1.5}


def test_reader_yields_records_and_a_dict_access_names_the_field(tmp_path):
    m = tmp_path / "manifest.jsonl"
    for f in (0, 1):
        append_manifest(m, _record(f))
    recs = read_manifest(m, strict=True)
    assert all(isinstance(r, FrameRecord) for r in recs) and [r.to_json() for r in recs] == [
        {**_record(f), "cpu_seconds": {}} for f in (0, 1)]  # the manifest line, as written
    with pytest.raises(TypeError, match=r"FrameRecord\['split'\]: a record is not a dict; read the field as \.split"):
        recs[0]["split"]
    with pytest.raises(AttributeError, match="scene"):
        recs[0].scene  # noqa: B018
