"""Geometry track: the per-process measurement (memory method, metrics, statuses) and the report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from bench.io import read_csv, write_csv
from bench.protocol import measure_all
from bench.tables import Table
from bench.tracks.geometry import (
    COLUMNS,
    MAP_TARGET_FRAMES,
    GeometryTrack,
    Job,
    _jerky_sequence,
    _synthetic_sequence,
    append_row,
    jerky_name,
)


@pytest.mark.slow
def test_measure_rows(tmp_path):
    seq = _synthetic_sequence(48, 64, 4)
    (tmp_path / "inputs").mkdir()
    (tmp_path / "runs").mkdir()
    np.savez(tmp_path / "inputs" / "s.npz", **seq)
    track = GeometryTrack()
    methods = ("ours_fusion", "ours_fusion_compact", "ours_fusion_plain", "ours_icp", "ours_icp_color_prev_pose",
               "open3d_icp", "gradslam_fusion")
    # two processes at once, as the track runs them; each row is the one its job would give alone
    rows = {job.method: row for job, row in measure_all(
        [Job("s", m, 4) for m in methods], lambda job: track._measure(job, seq, tmp_path, None, "absent"), slots=2)}
    alone = track._measure(Job("s", "ours_fusion", 4), seq, tmp_path, None, "absent")
    assert alone["map_points"] == rows["ours_fusion"]["map_points"]
    assert alone["accuracy_mean_m"] == rows["ours_fusion"]["accuracy_mean_m"]
    fusion, icp, o3d_icp, gs = rows["ours_fusion"], rows["ours_icp"], rows["open3d_icp"], rows["gradslam_fusion"]
    assert fusion["status"] == "ok" and icp["status"] == "ok" and o3d_icp["status"] == "ok", rows
    # the merging variant and the colour tracker without motion model run through the same measurement
    compact, color = rows["ours_fusion_compact"], rows["ours_icp_color_prev_pose"]
    assert compact["status"] == "ok" and compact["accuracy_mean_m"] < 8e-3, compact
    # at 48×64 a pixel spans ~3 cm, more than the 1.35 cm merge radius: the merging map keeps more points
    # than the plain preset's absorb-the-neighbourhood rule, and covers more of the surface
    plain = rows["ours_fusion_plain"]
    assert compact["map_points"] > plain["map_points"] and compact["recall"] > plain["recall"], (compact, plain)
    assert color["status"] == "ok" and color["ate_m"] < 1e-3, color
    # exact depth at true poses: the fused map lies on the surface; at 48×64 the ground-truth samples are
    # ~3 cm apart (one per pixel), which alone puts the mean nearest-sample distance near 5 mm
    assert fusion["accuracy_mean_m"] < 8e-3 and fusion["precision"] > 0.9
    # the exact distance to the surface is not limited by the samples' spacing: only the creases, where the
    # normals' and merged points' averages leave the faces, put points off it
    assert fusion["surface_error_mean_m"] < 0.25 * fusion["accuracy_mean_m"], fusion
    assert plain["surface_error_mean_m"] < 0.25 * plain["accuracy_mean_m"], plain
    assert compact["surface_error_mean_m"] < 0.25 * compact["accuracy_mean_m"], compact
    # the defaults (formerly the row ours_fusion_scaled): at 48×64 the radius is 0.82 footprints at 2 m = 3.6 cm,
    # above compact's
    assert fusion["map_points"] < compact["map_points"], (fusion, compact)
    print(f"surface error / accuracy (mm): fusion {fusion['surface_error_mean_m'] * 1e3:.3f} / "
          f"{fusion['accuracy_mean_m'] * 1e3:.3f}, compact {compact['surface_error_mean_m'] * 1e3:.3f} / "
          f"{compact['accuracy_mean_m'] * 1e3:.3f}")
    # Open3D at 48×64 estimates normals from ~3 cm-spaced points: 2.3 cm ATE measured; ours pairs by pixel
    assert icp["ate_m"] < 1e-3 and o3d_icp["ate_m"] < 0.05
    assert fusion["map_points"] > 1000 and fusion["s_per_frame"] > 0 and fusion["peak_growth_mb"] >= 0
    assert gs["status"].startswith("skipped: gradslam absent") and "wall_s" in gs
    for r in rows.values():
        assert r["wall_s"] > 0

    df = pd.DataFrame(list(rows.values()))
    df.to_csv(tmp_path / "measurements.csv", index=False)
    (tmp_path / "env.json").write_text(json.dumps({"gradslam": "absent", "dataset_rooms": [], "memory": "VmHWM"}))
    items = track.report_items(tmp_path)
    table = next(i for i in items if getattr(i, "title", "") == "Measurements").frame
    row = table[table["method"] == "ours_fusion"].iloc[0]
    assert row["sequence"] == "s" and row["frames"] == 4 and row["map_points"] == fusion["map_points"]
    assert "### Measurements" in track.report(tmp_path)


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




def _row(seq, method, **kw):
    return {"sequence": seq, "method": method, "frames": 8, "mode": "forward", "status": "ok", "wall_s": 1.5, **kw}


def test_ate_by_step_and_targets_are_tidy_frames():
    # hand-made rows: two jerky step sizes, a synthetic fusion comparison and a room
    rows = [_row(jerky_name(2.0, 0.04), "ours_icp", ate_m=0.0001), _row(jerky_name(2.0, 0.04), "open3d_icp_multiscale",
                                                                          ate_m=0.002),
            _row(jerky_name(10.0, 0.2), "ours_icp", ate_m=0.004), _row(jerky_name(10.0, 0.2), "open3d_icp_multiscale",
                                                                         ate_m=0.002),
            _row("synthetic_24x32", "ours_fusion", map_points=40, recall=0.9, s_per_frame=0.1,
                 accuracy_mean_m=0.003, surface_error_mean_m=0.0001) | {"frames": 32},
            _row("synthetic_24x32", "gradslam_fusion", map_points=100, recall=0.8, s_per_frame=1.0,
                 accuracy_mean_m=0.002, surface_error_mean_m=0.0004) | {"frames": 32},
            _row("synthetic_24x32", "ours_icp", odometry_s_per_frame=0.05) | {"frames": 32},
            _row("synthetic_24x32", "ours_fusion_plain", map_points=150, recall=0.6, s_per_frame=0.08) | {"frames": 32},
            _row("synthetic_24x32", "ours_fusion", map_points=90, recall=0.5, s_per_frame=0.1),  # 8 frames: no map
            _row("synthetic_24x32", "gradslam_fusion", map_points=100, recall=0.8, s_per_frame=1.0),  # target rows
            _row("room_0000", "ours_icp", ate_m=0.003), _row("room_0000", "open3d_icp_multiscale", ate_m=0.002),
            _row(jerky_name(4.0, 0.08), "ours_icp", ate_m=0.1) | {"status": "error: x"}]
    df = pd.DataFrame(rows).reindex(columns=COLUMNS)
    t = GeometryTrack.ate_by_step(df)
    assert t["step_deg"].tolist() == [2.0, 10.0] and t["step_cm"].tolist() == [4.0, 20.0]  # the error row is left out
    assert t["ours_icp"].tolist() == pytest.approx([0.1, 4.0]) and t["ours_icp/open3d_multiscale"].tolist() == \
        pytest.approx([0.05, 2.0])
    # the side-by-side timing of the plain and the default fusion (fusion_presets.csv): frame 0 is left out
    presets = pd.DataFrame([dict(size="24x32", preset=p, frame=i, cpu_s=c, points=n, wall_s=0.25)
                            for i, (c_plain, c_def) in enumerate([(9.0, 0.0), (0.08, 0.1), (0.08, 0.1), (0.1, 0.1)])
                            for p, c, n in (("plain", c_plain, 150), ("default", c_def, 40))])
    g = GeometryTrack.targets(df, presets)
    ratios = GeometryTrack.preset_ratios(presets).iloc[0]
    assert ratios["ratio"] == pytest.approx(1.25) and ratios["default_points"] == 40 and ratios["wall_s"] == 2.0
    assert not (GeometryTrack.targets(df)["target"] == "fusion ≤ 1.5× the plain fusion's time").any()
    pts = g[(g["target"] == "map ≤ 0.5× gradslam's points") & (g["method"] == "ours_fusion")].iloc[0]
    assert pts["ratio"] == pytest.approx(0.4) and bool(pts["met"]) and pts["frames"] == MAP_TARGET_FRAMES
    assert not ((g["target"] == "map ≤ 0.5× gradslam's points") & (g["frames"] == 8)).any()
    acc = g[(g["target"] == "mean accuracy ≤ gradslam's (m)") & (g["method"] == "ours_fusion")].iloc[0]
    assert acc["ratio"] == pytest.approx(1.5) and not bool(acc["met"])
    err = g[(g["target"] == "mean surface error ≤ gradslam's (m)") & (g["method"] == "ours_fusion")].iloc[0]
    assert err["ratio"] == pytest.approx(0.25) and bool(err["met"]) and err["reference"] == pytest.approx(4e-4)
    assert ((g["target"] == "fusion ≥ 5× gradslam's speed") & (g["frames"] == 8)).any()  # speed at every length
    assert not ((g["target"] == "ICP ≤ 0.1 s/frame") & (g["frames"] == 8)).any()  # no ICP row at 8 frames here
    plain = g[g["target"] == "fusion ≤ 1.5× the plain fusion's time"]
    assert len(plain) == 1 and plain["ratio"].iloc[0] == pytest.approx(1.25) and bool(plain["met"].iloc[0])
    assert plain["sequence"].iloc[0] == "synthetic_24x32" and plain["wall_s"].iloc[0] == 2.0
    speed = g[g["target"] == "fusion ≥ 5× gradslam's speed"].iloc[0]
    assert speed["ratio"] == pytest.approx(10.0) and bool(speed["met"])
    room = g[(g["sequence"] == "room_0000") & (g["target"] == "ATE ≤ 1.25× Open3D multi-scale")].iloc[0]
    assert room["ratio"] == pytest.approx(1.5) and not bool(room["met"])
    big = g[(g["sequence"] == jerky_name(10.0, 0.2)) & (g["target"] == "ATE ≤ 5 mm")].iloc[0]
    assert bool(big["met"]) and not (g[g["sequence"] == "room_0000"]["target"] == "ATE ≤ 5 mm").any()
    assert t["wall_s"].tolist() == [3.0, 3.0]  # the track's wall_s contract: the sequence's rows summed
    assert (g["wall_s"].dropna()[g["target"] != plain["target"].iloc[0]] == 1.5).all()  # the measured row's
    assert g["wall_s"].notna().sum() >= 8


def test_report_tables_are_the_derived_csvs(tmp_path):
    """The report's step and target tables are read from ate_by_step.csv / targets.csv, written by _derive from
    measurements.csv (every number in the report is a CSV row)."""
    rows = [_row(jerky_name(2.0, 0.04), "ours_icp", ate_m=0.0001),
            _row(jerky_name(2.0, 0.04), "open3d_icp_multiscale", ate_m=0.002)]
    write_csv(tmp_path / "measurements.csv", pd.DataFrame(rows).reindex(columns=COLUMNS))
    GeometryTrack._derive(tmp_path)
    t = read_csv(tmp_path / "ate_by_step.csv")
    assert t["ours_icp"].tolist() == pytest.approx([0.1]) and (tmp_path / "targets.csv").exists()
    titles = [i.title for i in GeometryTrack().report_items(tmp_path) if isinstance(i, Table)]
    assert "Targets" in titles and any(x.startswith("ATE (mm) against step size") for x in titles)


@pytest.mark.slow
def test_jerky_rows_ours_and_open3d_multiscale(tmp_path):
    # a 6° / 12 cm jerky path at 120×160: both methods track it (ours measured 0.1 mm, Open3D's ~1–2 mm)
    seq = _jerky_sequence(6.0, 0.12, 5, seed=0)
    (tmp_path / "inputs").mkdir()
    (tmp_path / "runs").mkdir()
    name = jerky_name(6.0, 0.12)
    np.savez(tmp_path / "inputs" / f"{name}.npz", **seq)
    track = GeometryTrack()
    rows = {m: track._measure(Job(name, m, 5), seq, tmp_path, None, "absent")
            for m in ("ours_icp", "open3d_icp_multiscale")}
    assert all(r["status"] == "ok" for r in rows.values()), rows
    assert rows["ours_icp"]["ate_m"] < 1e-3 and rows["open3d_icp_multiscale"]["ate_m"] < 1e-2, rows


def test_presets_side_by_side_in_a_fresh_process(tmp_path):
    # the real timing CLI at a small size: both presets on every frame, the same frames, a ratio per size
    GeometryTrack._presets([(24, 32)], tmp_path)
    df = read_csv(tmp_path / "fusion_presets.csv")
    assert set(df["preset"]) == {"plain", "default"} and df["frame"].nunique() == MAP_TARGET_FRAMES
    assert (df.groupby("preset").size() == MAP_TARGET_FRAMES).all() and (df["cpu_s"] > 0).all()
    from dataformat.atomic import OWN_PREFIX

    assert not list(tmp_path.glob(f"{OWN_PREFIX}*"))  # the CLI wrote a temporary of ours, removed after reading
    r = GeometryTrack.preset_ratios(df).iloc[0]
    assert r["size"] == "24x32" and r["ratio"] > 0 and r["default_points"] > 0
    # the report's table is the summary CSV _derive writes (every number of a report is a CSV row)
    write_csv(tmp_path / "measurements.csv", pd.DataFrame([_row("synthetic_24x32", "ours_fusion",
                                                                 s_per_frame=0.1)]).reindex(columns=COLUMNS))
    GeometryTrack._derive(tmp_path)
    summary = read_csv(tmp_path / "fusion_presets_summary.csv")
    table = next(i for i in GeometryTrack().report_items(tmp_path) if isinstance(i, Table)
                 and i.title.startswith("The default fusion against the plain one"))
    pd.testing.assert_frame_equal(table.frame, summary)
    assert summary["ratio"].iloc[0] == pytest.approx(r["ratio"])
