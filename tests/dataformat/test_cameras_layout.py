"""dataformat.cameras and dataformat.layout: validated cameras.json, paths that stay inside the dataset."""

import json

import numpy as np
import pytest

from dataformat.cameras import CONVENTION, read_cameras, write_cameras
from dataformat.layout import check_scene_id, resolve

K = [[50.0, 0.0, 31.5], [0.0, 50.0, 23.5], [0.0, 0.0, 1.0]]


def test_round_trip(tmp_path):
    T = np.eye(4)[None].repeat(3, 0)
    T[:, 0, 3] = [0.0, 0.1, 0.2]
    write_cameras(tmp_path / "cameras.json", 64, 48, K, T)
    c = read_cameras(tmp_path / "cameras.json")
    assert (c.width, c.height, c.num_frames) == (64, 48, 3)
    assert np.array_equal(c.K, np.asarray(K)) and np.array_equal(c.T_world_cam, T)
    assert json.loads((tmp_path / "cameras.json").read_text())["convention"] == CONVENTION


@pytest.mark.parametrize("field, value, message", [
    ("K", [[1, 0], [0, 1]], "K: expected a finite 3x3"),
    ("K", [[1, 0, 0], [0, 1, 0], [0, 1, 1]], "K: expected"),
    ("T_world_cam", [[[1, 0, 0, 0]]], "T_world_cam: expected a non-empty list of finite 4x4"),
    ("T_world_cam", [], "T_world_cam: expected"),
    ("width", 0, "width, height = 0, 48"),
])
def test_errors_name_file_and_field(tmp_path, field, value, message):
    obj = {"width": 64, "height": 48, "K": K, "T_world_cam": [np.eye(4).tolist()]}
    obj[field] = value
    (tmp_path / "cameras.json").write_text(json.dumps(obj))
    with pytest.raises(ValueError, match="cameras.json: " + message.replace("[", r"\[")):
        read_cameras(tmp_path / "cameras.json")


def test_missing_field_and_file(tmp_path):
    (tmp_path / "cameras.json").write_text(json.dumps({"width": 1, "height": 1, "K": K}))
    with pytest.raises(ValueError, match="'T_world_cam' is missing"):
        read_cameras(tmp_path / "cameras.json")
    with pytest.raises(FileNotFoundError, match="nope.json"):
        read_cameras(tmp_path / "nope.json")


def test_resolve_stays_inside(tmp_path):
    assert resolve(tmp_path, "scenes/a/frames/000000.exr") == tmp_path / "scenes" / "a" / "frames" / "000000.exr"
    for bad in ("/etc/passwd", "scenes/../../x", "", "C:/x", "scenes\\..\\x", ".ssh/id", "a//b", "./a", 7):
        with pytest.raises(ValueError, match="expected a relative path that stays inside the dataset"):
            resolve(tmp_path, bad)


def test_resolve_refuses_a_symbolic_link_out_of_the_dataset(tmp_path):
    root, outside = tmp_path / "data", tmp_path / "elsewhere"
    (root / "scenes").mkdir(parents=True)
    outside.mkdir()
    (root / "scenes" / "room_0000").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ValueError, match="leads outside the dataset"):
        resolve(root, "scenes/room_0000/frames/000000.exr")


@pytest.mark.parametrize("sid", ["../scenes/room_0000", "room/0", "", ".hidden", "a b", "x" * 129, None, "room\n"])
def test_scene_id_is_one_plain_name(sid):
    with pytest.raises(ValueError, match="expected one plain name"):
        check_scene_id(sid)
    assert check_scene_id("room_0000-b") == "room_0000-b"
