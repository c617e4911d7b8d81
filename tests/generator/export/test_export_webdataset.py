"""export webdataset: tar shards streamed back by the real ``webdataset`` package, equal to the EXRs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_fixtures import expected_pass, exr_channels_oiio, make_dataset

from dataformat import PASS_CHANNELS, latest_records, read_cameras, read_manifest
from generator.export import export_webdataset

wds = pytest.importorskip("webdataset")
REPO = Path(__file__).resolve().parents[3]


def stream_all(out: Path) -> dict[str, dict]:
    """Every sample of every shard, streamed with the brace patterns export.json gives."""
    summary = json.loads((out / "export.json").read_text())
    samples = {}
    for family, splits in summary["shards"].items():
        for split, g in splits.items():
            n = 0
            for s in wds.WebDataset(str(out / g["url"]), shardshuffle=False).decode():
                assert s["json"]["family"] == family and s["json"]["split"] == split
                samples[s["__key__"]] = s
                n += 1
            assert n == sum(g["samples"])
    return samples


def check_samples(root: Path, out: Path) -> int:
    records = latest_records(read_manifest(root / "manifest.jsonl", strict=True))
    samples = stream_all(out)
    assert sorted(samples) == sorted(f"{sid}_{f:06d}" for sid, f in records)
    for (sid, f), rec in records.items():
        s = samples[f"{sid}_{f:06d}"]
        meta = s["json"]
        assert (meta["scene_id"], meta["frame"], meta["passes"], meta["implied"]) == (sid, f, list(rec.passes),
                                                                                      rec.implied)
        ch = exr_channels_oiio(root / rec.file)
        for p in PASS_CHANNELS:
            if p in rec.passes:
                assert s[f"{p}.npy"].dtype == np.float32 and np.array_equal(s[f"{p}.npy"], expected_pass(ch, p))
            else:
                assert f"{p}.npy" not in s
        if rec.family == "room":
            cams = read_cameras(root / "scenes" / sid / "cameras.json")
            assert np.array_equal(s["k.npy"], cams.K) and np.array_equal(s["t_world_cam.npy"], cams.T_world_cam[f])
        else:
            assert "k.npy" not in s
    return len(records)


def test_stream_back_equal_and_deterministic(tmp_path):
    root = make_dataset(tmp_path / "hand")
    # 0.007 MiB = 7340 B of arrays per shard, room frames 3264 B: two per shard, room train (3 frames) → 2 shards
    res = export_webdataset(root, tmp_path / "a", shard_mb=0.007, min_shards=1, progress=False)
    assert res.summary["shards"]["room"]["train"] == {"shards": ["room-train-000000.tar", "room-train-000001.tar"],
                                                      "samples": [2, 1], "url": "room-train-{000000..000001}.tar"}
    assert check_samples(root, tmp_path / "a") == 6
    export_webdataset(root, tmp_path / "b", shard_mb=0.007, min_shards=1, progress=False)
    for tar in (tmp_path / "a").glob("*.tar"):
        assert tar.read_bytes() == (tmp_path / "b" / tar.name).read_bytes()  # same frames, same bytes


@pytest.mark.blender
@pytest.mark.slow
def test_tiny_dataset_through_the_cli(tiny_dataset, tmp_path):
    res = subprocess.run([sys.executable, "-m", "generator", "export", "webdataset", str(tiny_dataset), "--out",
                          str(tmp_path / "wds"), "--no-progress"], capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert check_samples(tiny_dataset, tmp_path / "wds") == len(
        latest_records(read_manifest(tiny_dataset / "manifest.jsonl", strict=True)))
    summary = json.loads((tmp_path / "wds" / "export.json").read_text())
    for splits in summary["shards"].values():
        for g in splits.values():
            assert len(g["shards"]) == min(8, sum(g["samples"]))  # the default --min-shards


def test_every_split_has_min_shards(tmp_path):
    """At least min(min_shards, frames) tars per split, sizes differing by at most one frame, frames in order."""
    root = make_dataset(tmp_path / "hand")
    res = export_webdataset(root, tmp_path / "a", progress=False)  # default: 8, more than any split's frames here
    got = {(fam, split): g["samples"] for fam, splits in res.summary["shards"].items() for split, g in splits.items()}
    assert got == {("room", "train"): [1, 1, 1], ("room", "test"): [1, 1], ("flat", "val"): [1]}
    res = export_webdataset(root, tmp_path / "b", min_shards=2, progress=False)
    assert res.summary["shards"]["room"]["train"]["samples"] == [2, 1] and res.summary["min_shards"] == 2
    assert check_samples(root, tmp_path / "b") == 6
    with pytest.raises(ValueError, match="min_shards: expected an integer >= 1, got 0"):
        export_webdataset(root, tmp_path / "c", min_shards=0, progress=False)


def _loader_keys(url: str, num_workers: int) -> list[str]:
    import torch.utils.data

    ds = wds.WebDataset(url, shardshuffle=False).decode()
    loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=num_workers)
    return [s["__key__"] for s in loader]


def test_dataloader_with_two_workers_reads_one_split(tmp_path):
    """torch's DataLoader at num_workers=2 over one split streams every sample once: each worker gets shards of its
    own (webdataset.split_by_worker). With one shard per split the second worker has none and webdataset raises,
    which is what the default min_shards prevents."""
    root = make_dataset(tmp_path / "hand")
    export_webdataset(root, tmp_path / "wds", progress=False)
    url = json.loads((tmp_path / "wds" / "export.json").read_text())["shards"]["room"]["train"]["url"]
    keys = _loader_keys(str(tmp_path / "wds" / url), num_workers=2)
    assert sorted(keys) == [f"room_0000_{f:06d}" for f in range(3)]
    export_webdataset(root, tmp_path / "one", min_shards=1, progress=False)  # one tar per split
    url = json.loads((tmp_path / "one" / "export.json").read_text())["shards"]["room"]["train"]["url"]
    with pytest.raises(ValueError, match="No samples found"):
        _loader_keys(str(tmp_path / "one" / url), num_workers=2)
