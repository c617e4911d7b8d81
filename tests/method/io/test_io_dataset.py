"""method.io.dataset: a hand-built two-scene dataset folder (written here with dataformat) and the tiny one."""

import json

import numpy as np
import pytest
import torch

from dataformat import PASS_CHANNELS, DatasetReader, FrameRecord, UnsealedError
from dataformat.exr import write_exr
from dataformat.seal import seal
from method.geometry.projection import project_points, unproject_depth
from method.io.dataset import list_scenes, load_scene, load_swatch

H, W = 4, 5
K = [[6.0, 0.0, 2.0], [0.0, 6.0, 1.5], [0.0, 0.0, 1.0]]


def _write_scene(root, scene_id, split, passes, implied, family="room", frames=2):
    sdir = root / "scenes" / scene_id
    poses = []
    for f in range(frames):
        T = np.eye(4)
        T[0, 3] = 0.1 * f
        poses.append(T.tolist())
        chans = {}
        for p in passes:
            for c, name in enumerate(PASS_CHANNELS[p]):
                chans[name] = np.full((H, W), 0.1 * (c + 1) + f + (2.0 if p == "depth" else 0.0), dtype=np.float32)
        write_exr(sdir / "frames" / f"{f:06d}.exr", chans)
        rec = {"scene_id": scene_id, "family": family, "split": split, "frame": f, "index": 0,
               "file": f"scenes/{scene_id}/frames/{f:06d}.exr", "sha256": "-", "passes": passes, "implied": implied,
               "seconds": {}, "seed": 1}
        with open(root / "manifest.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")
    (sdir / "scene.json").write_text(json.dumps({"family": family, "passes": passes, "implied": implied}))
    if family == "room":
        (sdir / "cameras.json").write_text(json.dumps({"width": W, "height": H, "K": K, "T_world_cam": poses}))


@pytest.fixture()
def dataset(tmp_path):
    full = ["rgb", "depth", "normal", "diffuse", "specular", "roughness", "ior", "emitter", "instance"]
    _write_scene(tmp_path, "room_0000", "train", full, {})
    _write_scene(tmp_path, "room_0001", "test", ["rgb", "depth", "diffuse", "roughness"], {"ior": 1.5, "emitter": 0.0})
    _write_scene(tmp_path, "flat_0000", "train", ["normal", "diffuse", "roughness", "specular"], {"depth": None},
                 family="flat", frames=1)
    with open(tmp_path / "manifest.jsonl", "a") as fh:
        fh.write('{"scene_id": "room_00')  # a torn last line (readers skip it)
    seal(tmp_path, {"name": "hand"})  # dataset.json with the seal, SHA256SUMS
    return tmp_path


def test_unsealed_or_changed_dataset_is_refused_with_a_resume_hint(dataset):
    (dataset / ".s2m-unsealed").write_text(json.dumps({"name": "hand", "definition": "/d/hand.toml",
                                                         "started": "2026-12-24T10:00:00+00:00"}))
    for read in (lambda: list_scenes(dataset), lambda: load_scene(dataset, "room_0000"),
                 lambda: load_swatch(dataset, "flat_0000")):
        with pytest.raises(UnsealedError, match=r"unsealed — a build started 2026-12-24T10:00:00\+00:00 .* resume "
                                                r"it with `python -m generator build /d/hand.toml --out "):
            read()
    (dataset / ".s2m-unsealed").unlink()
    assert list_scenes(dataset) == ["room_0000", "room_0001"]
    with open(dataset / "manifest.jsonl", "a") as fh:  # a line added after the seal
        fh.write("\n")
    with pytest.raises(UnsealedError, match="manifest.jsonl: changed since the dataset was sealed"):
        load_scene(dataset, "room_0000")


def test_list_scenes_by_family_and_split(dataset):
    assert list_scenes(dataset) == ["room_0000", "room_0001"]
    assert list_scenes(dataset, split="test") == ["room_0001"]
    assert list_scenes(dataset, family="flat") == ["flat_0000"]
    with pytest.raises(ValueError, match="split: expected one of"):
        list_scenes(dataset, split="validation")


def test_load_scene_passes_present_and_implied(dataset):
    s = load_scene(dataset, "room_0001", features=("diffuse", "roughness", "ior"), dtype=torch.float64)
    assert sorted(s.passes) == ["depth", "diffuse", "rgb", "roughness"] and s.implied == {"ior": 1.5, "emitter": 0.0}
    assert s.split == "test" and s.frames == (0, 1) and s.rgbd.shape == (1, 2, H, W)
    assert sorted(s.rgbd.features) == ["diffuse", "roughness"]  # "ior" is absent: not fabricated
    # channel order R, G, B → 0.1, 0.2, 0.3 (+ frame index); depth.Z = 2.1 + frame
    assert torch.allclose(s.passes["rgb"][0, 1, 0, 0], torch.tensor([1.1, 1.2, 1.3], dtype=torch.float64))
    assert torch.allclose(s.rgbd.depth[0, :, 2, 3, 0], torch.tensor([2.1, 3.1], dtype=torch.float64))
    assert torch.equal(s.K, torch.tensor(K, dtype=torch.float64)) and s.T_world_cam[1, 0, 3] == 0.1
    full = load_scene(dataset, "room_0000", frames=[1])
    assert len(full.passes) == 9 and full.passes["normal"].shape == (1, 1, H, W, 3) and full.implied == {}


def test_load_swatch_and_errors(dataset):
    sw = load_swatch(dataset, "flat_0000")
    assert sorted(sw) == ["diffuse", "normal", "roughness", "specular"] and sw["roughness"].shape == (1, H, W)
    with pytest.raises(ValueError, match=r"frames: \[7\] of room_0000"):
        load_scene(dataset, "room_0000", frames=[7])
    with pytest.raises(ValueError, match="scene_id: 'room_0009'"):
        load_scene(dataset, "room_0009")
    with pytest.raises(ValueError, match="lack rgb/depth"):
        load_scene(dataset, "flat_0000")
    (dataset / "scenes" / "room_0000" / "frames" / "000001.exr").write_bytes(b"not an exr")
    with pytest.raises(ValueError, match="000001.exr: not a readable EXR"):
        load_scene(dataset, "room_0000")


@pytest.mark.blender
def test_tiny_dataset_views_agree(tiny_dataset):
    # frame 1's depth, moved into frame 0's camera with the stored poses, lands on frame 0's depth
    scene = list_scenes(tiny_dataset)[0]
    s = load_scene(tiny_dataset, scene, frames=[0, 1], dtype=torch.float64)
    d0, d1 = s.rgbd.depth[0, 0], s.rgbd.depth[0, 1]
    p1 = unproject_depth(d1[None], s.K[None])[0].reshape(-1, 3)
    T01 = torch.linalg.inv(s.T_world_cam[0]) @ s.T_world_cam[1]
    p0 = p1 @ T01[:3, :3].T + T01[:3, 3]
    uv = project_points(p0, s.K).round().long()
    ok = (d1.reshape(-1) > 0) & (uv[:, 0] >= 0) & (uv[:, 0] < d0.shape[1]) & (uv[:, 1] >= 0) & (uv[:, 1] < d0.shape[0])
    dz = (d0[uv[ok, 1], uv[ok, 0], 0] - p0[ok, 2]).abs()
    assert ok.sum() > 0.3 * ok.numel() and dz.median() < 0.01 * d0[d0 > 0].median()


def test_reader_hands_out_frame_records(dataset):
    reader = DatasetReader(dataset)
    assert all(isinstance(r, FrameRecord) for r in reader.records)
    assert [r.key for r in reader.records] == [("flat_0000", 0), ("room_0000", 0), ("room_0000", 1),
                                              ("room_0001", 0), ("room_0001", 1)]
    assert reader.scene_records("room_0001")[1].implied == {"ior": 1.5, "emitter": 0.0}
    with pytest.raises(TypeError, match=r"FrameRecord\['family'\]: a record is not a dict; read the field as \.family"):
        reader.records[0]["family"]
