"""Geometry track: the per-process measurement (memory method, metrics, statuses) and the report."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.tracks.geometry import COLUMNS, GeometryTrack, Job, _gt_points, _synthetic_sequence, append_row

REPO = Path(__file__).resolve().parents[2]


def test_peak_rss_growth_sees_an_allocation():
    # The memory method itself: touching 200 MiB must raise the high-water mark by about that much.
    code = ("from bench.baselines.measure import _rss_bytes, _peak_bytes; import numpy as np; r0 = _rss_bytes(); "
            "a = np.ones(200 * 2**20 // 8); del a; print((_peak_bytes() - r0) / 2**20)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    growth = float(out.stdout)
    assert 190 < growth < 260, growth


def test_gt_points_lie_on_the_room_surfaces():
    seq = _synthetic_sequence(24, 32, 2)
    seq["gt_scale"] = np.array(2)
    pts = _gt_points(seq, 2)
    # every point of the box room's walls/floor/objects: the room interior bounds hold (4 × 3 × 2.5 m)
    assert len(pts) > 100
    assert (np.abs(pts[:, 0]) <= 2.0 + 1e-4).all() and (np.abs(pts[:, 1]) <= 1.5 + 1e-4).all()
    assert (pts[:, 2] >= -1e-4).all() and (pts[:, 2] <= 2.5 + 1e-4).all()
    # one point per 5 mm voxel
    keys = np.floor(pts / 0.005).astype(np.int64)
    assert len(np.unique(keys, axis=0)) == len(pts)


@pytest.mark.slow
def test_measure_rows(tmp_path):
    seq = _synthetic_sequence(48, 64, 4)
    (tmp_path / "inputs").mkdir()
    (tmp_path / "runs").mkdir()
    np.savez(tmp_path / "inputs" / "s.npz", **seq)
    track = GeometryTrack()
    rows = {m: track._measure(Job("s", m, 4), seq, tmp_path, None, "absent") for m in
            ("ours_fusion", "ours_icp", "open3d_icp", "gradslam_fusion")}
    fusion, icp, o3d_icp, gs = rows["ours_fusion"], rows["ours_icp"], rows["open3d_icp"], rows["gradslam_fusion"]
    assert fusion["status"] == "ok" and icp["status"] == "ok" and o3d_icp["status"] == "ok", rows
    # exact depth at true poses: the fused map lies on the surface; at 48×64 the ground-truth samples are
    # ~3 cm apart (one per pixel), which alone puts the mean nearest-sample distance near 5 mm
    assert fusion["accuracy_mean_m"] < 8e-3 and fusion["precision"] > 0.9
    # Open3D at 48×64 estimates normals from ~3 cm-spaced points: 2.3 cm ATE measured; ours pairs by pixel
    assert icp["ate_m"] < 1e-3 and o3d_icp["ate_m"] < 0.05
    assert fusion["map_points"] > 1000 and fusion["s_per_frame"] > 0 and fusion["peak_growth_mb"] >= 0
    assert gs["status"].startswith("skipped: gradslam absent") and "wall_s" in gs
    for r in rows.values():
        assert r["wall_s"] > 0

    df = pd.DataFrame(list(rows.values()))
    df.to_csv(tmp_path / "measurements.csv", index=False)
    (tmp_path / "env.json").write_text(json.dumps({"gradslam": "absent", "dataset_rooms": [], "memory": "VmHWM"}))
    md = track.report(tmp_path)
    assert "| s | ours_fusion | 4 | forward |" in md and f"{fusion['map_points']}" in md


def test_measure_reports_a_failure_status(tmp_path):
    # A method crashing in its process becomes a row with status "error: ..." (the track continues).
    seq = _synthetic_sequence(8, 8, 2)
    (tmp_path / "inputs").mkdir()
    (tmp_path / "runs").mkdir()
    np.savez(tmp_path / "inputs" / "s.npz", depth=seq["depth"][:, :0], K=seq["K"], poses=seq["poses"])  # empty images
    row = GeometryTrack()._measure(Job("s", "open3d_icp", 2), seq, tmp_path, None, "")
    assert row["status"].startswith("error:") and row["wall_s"] > 0


def test_append_row_keeps_columns_aligned(tmp_path):
    # Rows with different field sets (a map-less ICP row after a fusion row) must not shift columns.
    csv = tmp_path / "m.csv"
    append_row(csv, {"method": "ours_fusion", "map_points": 10, "accuracy_mean_m": 0.002, "wall_s": 1.5})
    append_row(csv, {"method": "open3d_icp", "ate_m": 0.001, "wall_s": 2.5})
    df = pd.read_csv(csv)
    assert list(df.columns) == COLUMNS
    assert df["wall_s"].tolist() == [1.5, 2.5] and np.isnan(df["accuracy_mean_m"][1]) and df["ate_m"][1] == 0.001
    with pytest.raises(ValueError, match="row: unknown fields"):
        append_row(csv, {"sconds": 1})


