"""dataformat.record: one manifest line, checked once where it is built, the same JSON in and out."""

import json

import pytest

from dataformat.record import FrameRecord, validate_record


def _line(frame=3, **kw):
    r = {"scene_id": "room_0000", "family": "room", "split": "train", "frame": frame,
         "file": f"scenes/room_0000/frames/{frame:06d}.exr", "sha256": "0" * 64, "passes": ["rgb", "depth"],
         "implied": {"ior": 1.5}, "seconds": {"beauty": 1.0, "labels": 0.25}, "seed": 7}
    r.update(kw)
    return r


def test_a_full_line_round_trips_byte_for_byte():
    line = _line(index=0, bytes=10, preview="scenes/room_0000/preview/000003.png", preview_sha256="1" * 64,
                 cpu_seconds={"beauty": 2.0}, ranges={"depth": [1.0, 2.0]}, spec_sha256="2" * 64, width=4, height=3)
    rec = FrameRecord.from_json(json.loads(json.dumps(line)))
    assert rec.key == ("room_0000", 3) and rec.passes == ("rgb", "depth")
    assert json.dumps(rec.to_json(), sort_keys=True) == json.dumps(line, sort_keys=True)


def test_optional_fields_that_are_none_are_left_out():
    assert "preview" not in FrameRecord.from_json(_line()).to_json()
    assert FrameRecord.from_json(_line()).to_json()["cpu_seconds"] == {}


def test_validate_record_names_each_problem():
    assert validate_record(_line()) == []
    assert validate_record(_line(passes=["rgb", "albedo"]))[0].startswith("passes = ")
    assert "lacks 'seed'" in validate_record({k: v for k, v in _line().items() if k != "seed"})
    assert validate_record([1]) == ["expected a JSON object, got list"]
    assert validate_record(_line(colour="red")) == ["unknown key 'colour' (expected those of dataformat.FrameRecord)"]
    assert validate_record(_line(file="../x.exr"))[0].startswith("file = '../x.exr': expected a relative path")
    assert validate_record(_line(seconds={"beauty": float("nan")}))[0].startswith("seconds = ")


def test_the_constructor_checks_as_from_json_does():
    with pytest.raises(ValueError, match=r"manifest record room_0000/-1: frame = -1: expected an integer >= 0"):
        FrameRecord(**{**_line(), "frame": -1})
    with pytest.raises(ValueError, match=r"manifest record x/0: lacks 'sha256'"):
        FrameRecord.from_json({k: v for k, v in _line(scene_id="x", frame=0).items() if k != "sha256"})
