"""export hf: Parquet + card read back by the real ``datasets`` library, compared bit for bit with the EXRs.

The reference is the EXR as OpenImageIO reads it (channel by name), not the exporter's own reader; the
splits and cameras are compared with the manifest and cameras.json.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from export_fixtures import expected_pass, exr_channels_oiio, make_dataset

from dataformat import PASS_CHANNELS, latest_records, read_cameras, read_manifest
from generator.export import export_hf
from generator.pipeline.card import write_card

datasets = pytest.importorskip("datasets")
REPO = Path(__file__).resolve().parents[3]


def load(out: Path, config: str, cache: Path):
    return datasets.load_dataset(str(out), config, cache_dir=str(cache))


def check_against_dataset(root: Path, out: Path, cache: Path) -> int:
    """Every frame of the manifest is one row of its family's config, in its split, with equal values."""
    records = latest_records(read_manifest(root / "manifest.jsonl", strict=True))
    seen = 0
    for family in sorted({r.family for r in records.values()}):
        dd = load(out, family, cache)
        want_splits = {r.split for r in records.values() if r.family == family}
        assert set(dd) == want_splits
        for split, ds in dd.items():
            keys = [(s, int(f)) for s, f in zip(ds["scene_id"], ds["frame"])]
            assert sorted(keys) == sorted(k for k, r in records.items() if r.family == family and
                                          r.split == split)
            as_np, as_py = ds.with_format("numpy"), ds
            for i, key in enumerate(keys):
                rec = records[key]
                row, py = as_np[i], as_py[i]
                assert py["split"] == split and list(py["passes"]) == list(rec.passes)
                assert json.loads(py["implied"]) == rec.implied
                ch = exr_channels_oiio(root / rec.file)
                for p in PASS_CHANNELS:
                    if p not in ds.features:
                        assert not any(p in r.passes for r in records.values() if r.family == family)
                    elif p in rec.passes:
                        got = row[p]
                        assert got.dtype == np.float32
                        assert np.array_equal(got, expected_pass(ch, p)), (key, p)  # bit for bit
                    else:
                        assert py[p] is None, (key, p)  # a pass the frame lacks is null, not fabricated
                if family == "room":
                    cams = read_cameras(root / "scenes" / key[0] / "cameras.json")
                    assert np.array_equal(np.asarray(py["K"], dtype=np.float64), cams.K)  # float64, exact
                    assert np.array_equal(np.asarray(py["T_world_cam"], dtype=np.float64), cams.T_world_cam[key[1]])
                seen += 1
    assert seen == len(records)
    return seen


def test_rows_equal_the_exr_channels(tmp_path):
    root = make_dataset(tmp_path / "hand")
    res = export_hf(root, tmp_path / "out", progress=False)
    assert (res.frames, res.frames_skipped) == (6, 0)
    assert check_against_dataset(root, tmp_path / "out", tmp_path / "cache") == 6
    head = (tmp_path / "out" / "README.md").read_text().split("---")[1]
    assert "config_name: room" in head and "config_name: flat" in head
    assert "exr" not in head  # the configs name Parquet files only


def test_reexport_of_other_frames_is_not_read_from_the_cache(tmp_path):
    """datasets caches a folder by its name and card header: a second export of other frames (another seed) to a
    folder of the same name, read with the same cache, gives the new values, not the cached first export."""
    cache = tmp_path / "cache"
    for seed in (0, 1):
        root = make_dataset(tmp_path / f"hand{seed}", seed=seed)
        out = tmp_path / f"run{seed}" / "same_name"
        export_hf(root, out, progress=False)
        assert check_against_dataset(root, out, cache) == 6
    heads = [(tmp_path / f"run{s}" / "same_name" / "README.md").read_text().split("---")[1] for s in (0, 1)]
    assert heads[0] != heads[1] and "frames digest sha256:" in heads[0]


def test_shards_split_by_size(tmp_path):
    root = make_dataset(tmp_path / "hand")
    # room frames: 8·6 px · 4 B · (3+1+3+3+3+1+1+1+1 = 17 channels) = 3264 B; 0.007 MiB = 7340 B → 2 per shard
    res = export_hf(root, tmp_path / "out", shard_mb=0.007, progress=False)
    files = sorted(p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*.parquet"))
    assert files == ["data/flat/val-00000-of-00001.parquet", "data/room/test-00000-of-00001.parquet",
                     "data/room/train-00000-of-00002.parquet", "data/room/train-00001-of-00002.parquet"]
    assert res.summary["files"]["room-train-00001"]["frames"] == 1
    check_against_dataset(root, tmp_path / "out", tmp_path / "cache")


def test_beside_points_the_dataset_card_at_the_parquet(tmp_path):
    root = make_dataset(tmp_path / "hand")
    write_card(root)
    assert "configs" not in (root / "README.md").read_text().split("---")[1]  # EXRs: nothing datasets reads
    export_hf(root, beside=True, progress=False)
    head = (root / "README.md").read_text().split("---")[1]
    assert "parquet/data/room/train-*.parquet" in head
    check_against_dataset(root, root, tmp_path / "cache")  # load_dataset on the dataset folder itself
    sums = (root / "SHA256SUMS").read_text()
    assert "parquet/data/room/train-00000-of-00001.parquet" in sums and "README.md" in sums
    # a frame re-rendered since: the Parquet is stale, so the card stops advertising it
    lines = [json.loads(s) for s in (root / "manifest.jsonl").read_text().splitlines()]
    lines[0]["sha256"] = "0" * 64
    (root / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    write_card(root)
    assert "configs" not in (root / "README.md").read_text().split("---")[1]


@pytest.mark.blender
@pytest.mark.slow
def test_tiny_dataset_through_the_cli(tiny_dataset, tmp_path):
    out = tmp_path / "hf"
    res = subprocess.run([sys.executable, "-m", "generator", "export", "hf", str(tiny_dataset), "--out", str(out)],
                         capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    assert "export hf tiny" in res.stderr  # the progress bar
    n = len(latest_records(read_manifest(tiny_dataset / "manifest.jsonl", strict=True)))
    assert check_against_dataset(tiny_dataset, out, tmp_path / "cache") == n
    # --beside on a copy: the dataset folder itself loads, and still verifies
    copy = tmp_path / "tiny"
    shutil.copytree(tiny_dataset, copy)
    res = subprocess.run([sys.executable, "-m", "generator", "export", "hf", str(copy), "--beside", "--no-progress"],
                         capture_output=True, text=True, cwd=REPO)
    assert res.returncode == 0, res.stderr
    check_against_dataset(copy, copy, tmp_path / "cache2")
    res = subprocess.run([sys.executable, "-m", "generator", "verify", str(copy)], capture_output=True, text=True,
                         cwd=REPO)
    assert res.returncode == 0, res.stdout
