"""method.io's torch Datasets (frames, sequences, swatches) against the EXRs read independently (OpenImageIO, by
channel name) and cameras.json; through torch's DataLoader with two worker processes."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import torch.utils.data

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "generator"))
from export_fixtures import exr_channels_oiio, make_dataset  # noqa: E402

from dataformat import PASS_CHANNELS, read_cameras  # noqa: E402
from method import RGBDImages  # noqa: E402
from method.io import FrameDataset, SequenceDataset, SwatchDataset, collate_rgbd  # noqa: E402

ROOM_COMMON = ("rgb", "depth", "normal", "diffuse", "specular", "roughness", "instance")
"""The passes both hand-made rooms have (room_0000 adds ior, room_0001 emitter)."""


@pytest.fixture(scope="module")
def hand(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("torch_ds") / "hand")


def exr_pass(root: Path, scene_id: str, frame: int, p: str) -> np.ndarray:
    """(H, W, C) of a pass as OpenImageIO reads the frame's EXR."""
    ch = exr_channels_oiio(root / "scenes" / scene_id / "frames" / f"{frame:06d}.exr")
    return np.stack([ch[c] for c in PASS_CHANNELS[p]], -1)


def check_frame_item(root: Path, item: dict, passes) -> None:
    for p in passes:
        want = exr_pass(root, item["scene_id"], int(item["frame"]), p)
        assert item[p].dtype == torch.float32 and np.array_equal(item[p].numpy(), want), (item["scene_id"], p)
    assert not set(item) & (set(PASS_CHANNELS) - set(passes))  # nothing asked for is fabricated, nothing else read
    if item["scene_id"].startswith("room"):
        cams = read_cameras(root / "scenes" / item["scene_id"] / "cameras.json")
        assert np.array_equal(item["K"].numpy(), cams.K)
        assert np.array_equal(item["T_world_cam"].numpy(), cams.T_world_cam[int(item["frame"])])


class TestFrameDataset:
    def test_items_equal_the_exrs(self, hand):
        ds = FrameDataset(hand)
        assert ds.passes == ROOM_COMMON  # those every selected frame has
        assert [r.key for r in ds.records] == [("room_0000", 0), ("room_0000", 1),
                                                                      ("room_0000", 2), ("room_0001", 0),
                                                                      ("room_0001", 1)]
        for i in range(len(ds)):
            check_frame_item(hand, ds[i], ROOM_COMMON)
        sub = FrameDataset(hand, split="train", passes=["depth", "ior", "rgb"])
        assert len(sub) == 3 and sub.passes == ("rgb", "depth", "ior")  # channel order
        check_frame_item(hand, sub[2], ("rgb", "depth", "ior"))
        flat = FrameDataset(hand, family="flat", split="val")
        assert flat.passes == ("normal", "diffuse", "specular", "roughness") and "K" not in flat[0]
        check_frame_item(hand, flat[0], flat.passes)

    def test_a_left_out_pass_is_refused_not_fabricated(self, hand):
        with pytest.raises(ValueError, match=r"pass 'ior' is left out of 2 frame\(s\) \(room_0001:0, room_0001:1; "
                                             r"implied value 1.5\)"):
            FrameDataset(hand, passes=("rgb", "ior"))
        with pytest.raises(ValueError, match=r"split: expected one of"):
            FrameDataset(hand, split="training")
        with pytest.raises(ValueError, match=r"no room frames in the splits \['val'\]"):
            FrameDataset(hand, split="val")

    def test_dataloader_with_two_workers(self, hand):
        ds = FrameDataset(hand, passes=("rgb", "depth"))
        serial = [ds[i] for i in range(len(ds))]
        loader = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=2)
        batches = list(loader)
        assert [len(b["scene_id"]) for b in batches] == [2, 2, 1]
        assert batches[0]["rgb"].shape == (2, 6, 8, 3) and batches[0]["depth"].shape == (2, 6, 8, 1)
        assert batches[0]["K"].shape == (2, 3, 3) and batches[0]["K"].dtype == torch.float64
        got = [(sid, int(f)) for b in batches for sid, f in zip(b["scene_id"], b["frame"])]
        assert got == [(s["scene_id"], s["frame"]) for s in serial]
        for k in ("rgb", "depth", "T_world_cam"):
            assert torch.equal(torch.cat([b[k] for b in batches]), torch.stack([s[k] for s in serial]))


class TestSequenceDataset:
    def test_windows_as_gradslam_cuts_them(self, hand):
        assert SequenceDataset(hand, 2).windows == [("room_0000", (0, 1)), ("room_0001", (0, 1))]
        assert SequenceDataset(hand, 2, stride=1).windows == [("room_0000", (0, 1)), ("room_0000", (1, 2)),
                                                              ("room_0001", (0, 1))]
        assert SequenceDataset(hand, 2, dilation=1).windows == [("room_0000", (0, 2))]
        assert SequenceDataset(hand, 3, split="train").windows == [("room_0000", (0, 1, 2))]
        with pytest.raises(ValueError, match="no room has 4 stored frames"):
            SequenceDataset(hand, 4)

    def test_collate_to_rgbdimages_equal_the_exrs(self, hand):
        features = ("normal", "diffuse", "roughness", "specular")
        ds = SequenceDataset(hand, 2, stride=1, features=features)
        item = ds[1]  # room_0000 frames 1, 2
        assert item["rgb"].shape == (2, 6, 8, 3) and item["depth"].shape == (2, 6, 8, 1)
        assert item["intrinsics"].shape == (1, 4, 4) and item["T_world_cam"].shape == (2, 4, 4)
        rgbd = collate_rgbd([ds[i] for i in range(len(ds))])
        assert isinstance(rgbd, RGBDImages) and rgbd.shape == (3, 2, 6, 8)
        assert sorted(rgbd.features) == sorted(features)
        for b, (sid, frames) in enumerate(ds.windows):
            cams = read_cameras(hand / "scenes" / sid / "cameras.json")
            assert torch.equal(rgbd.intrinsics[b, 0, :3, :3], torch.from_numpy(cams.K).float())
            assert torch.equal(rgbd.poses[b], torch.from_numpy(cams.T_world_cam[list(frames)]).float())
            for j, f in enumerate(frames):
                assert np.array_equal(rgbd.rgb[b, j].numpy(), exr_pass(hand, sid, f, "rgb"))
                assert np.array_equal(rgbd.depth[b, j].numpy(), exr_pass(hand, sid, f, "depth"))
                for p in features:
                    assert np.array_equal(rgbd.features[p][b, j].numpy(), exr_pass(hand, sid, f, p))

    def test_dataloader_with_two_workers(self, hand):
        ds = SequenceDataset(hand, 2, stride=1, features=("diffuse",))
        loader = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate_rgbd)
        batches = list(loader)
        assert [b.shape[0] for b in batches] == [2, 1]
        ref = collate_rgbd([ds[i] for i in range(len(ds))])
        assert torch.equal(torch.cat([b.rgb for b in batches]), ref.rgb)
        assert torch.equal(torch.cat([b.features["diffuse"] for b in batches]), ref.features["diffuse"])


class TestSwatchDataset:
    def test_maps_and_capture_inputs(self, hand):
        from method.material.capture import CaptureConfig, capture
        from method.train.flat import swatch_generator

        ds = SwatchDataset(hand, views=3, seed=5)
        assert len(ds) == 1
        item = ds[0]
        for p, C in (("normal", 3), ("diffuse", 3), ("roughness", 1), ("specular", 3)):
            want = exr_pass(hand, "flat_0000", 0, p)
            assert item[p].shape == (C, 8, 8) and np.array_equal(item[p].permute(1, 2, 0).numpy(), want)
        maps = {p: torch.from_numpy(exr_pass(hand, "flat_0000", 0, p)).permute(2, 0, 1)[None]
                for p in ("normal", "diffuse", "roughness", "specular")}
        want = capture(maps, 3, swatch_generator(5, 0), CaptureConfig())[0]
        assert item["inputs"].shape == (3, 3, 8, 8) and torch.equal(item["inputs"], want)
        assert torch.equal(ds[0]["inputs"], item["inputs"])  # the same every time it is read
        assert "inputs" not in SwatchDataset(hand, views=0)[0]
        loaded = next(iter(torch.utils.data.DataLoader(ds, batch_size=1, num_workers=2)))
        assert loaded["inputs"].shape == (1, 3, 3, 8, 8) and torch.equal(loaded["inputs"][0], want)
        assert loaded["diffuse"].shape == (1, 3, 8, 8)


def test_an_unsealed_dataset_is_refused(tmp_path):
    root = make_dataset(tmp_path / "hand")
    lines = (root / "manifest.jsonl").read_text().splitlines()
    rec = json.loads(lines[0])
    rec["seconds"] = {"labels": 9.0}
    (root / "manifest.jsonl").write_text("\n".join([json.dumps(rec), *lines[1:]]) + "\n")
    for make in (lambda: FrameDataset(root), lambda: SequenceDataset(root, 2), lambda: SwatchDataset(root)):
        with pytest.raises(ValueError, match="changed since the dataset was sealed"):
            make()
    other = make_dataset(tmp_path / "other")
    spec = other / "scenes" / "room_0001" / "scene.json"
    spec.write_text(spec.read_text().replace('"seed": 7', '"seed": 8'))  # not the scene its frames came from
    with pytest.raises(ValueError, match=r"room_0001/scene.json: changed since the dataset was sealed"):
        FrameDataset(other)
    FrameDataset(other, scenes=["room_0000"])  # the other scene is untouched


@pytest.mark.blender
def test_tiny_dataset_sequences_for_scan2material(tiny_dataset):
    """The rendered tiny rooms as Scan2Material reads them: windows with the material maps as features, through
    two DataLoader workers, equal to the EXRs."""
    features = ("normal", "diffuse", "roughness", "specular")
    ds = SequenceDataset(tiny_dataset, 2, features=features)
    loader = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=2, collate_fn=collate_rgbd)
    i = 0
    for rgbd in loader:
        for b in range(rgbd.shape[0]):
            sid, frames = ds.windows[i]
            for j, f in enumerate(frames):
                assert np.array_equal(rgbd.depth[b, j].numpy(), exr_pass(tiny_dataset, sid, f, "depth"))
                assert np.array_equal(rgbd.features["roughness"][b, j].numpy(),
                                      exr_pass(tiny_dataset, sid, f, "roughness"))
            i += 1
    assert i == len(ds) > 0
