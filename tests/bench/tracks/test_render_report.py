"""RenderTrack.report_items on hand-made runs.csv / planning_summary.csv (no Blender).

The CSVs are written here with the track's columns; the report's frames are checked against them: each
table's titles, every numeric cell a CSV row's value (the report may compute nothing of its own), and
the target verdicts recomputed from the shares, including a share exactly at the target (≤ meets).
The real-run version of these checks is in test_render_track.py (Blender, slow).
"""

from __future__ import annotations

import math

import pandas as pd
import pytest

from bench.io import write_csv
from bench.tables import Figure, Table
from bench.tracks.render import LABELS_COLUMN, LABELS_TARGET, OVERHEAD_COLUMN, OVERHEAD_TARGET, RenderTrack

SHARD = 12


def _run_row(w, h, s, dn, beauty, labels, process, build, write, rmse):
    """One runs.csv row of a 2-frame run, its derived columns by the track docstring's definitions."""
    frames = 2
    wall = process + build + write + frames * (beauty + labels)
    over = (process + build) / SHARD + write / frames
    return {"width": w, "height": h, "samples": s, "denoise": dn, "frames": frames, "wall_s": wall,
            "process_s": process, "build_s": build, "beauty_s": beauty, "labels_s": labels, "write_s": write,
            "frame_s": beauty + labels, "labels_share": labels / (beauty + labels),
            "overhead_share": (process + build + write) / wall, "frame_bytes": 1000 * w,
            "rmse": rmse, "reference_samples": 512, "shard_frames": SHARD,
            "overhead_share_shard": over / (over + beauty + labels)}


@pytest.fixture
def out_dir(tmp_path):
    out = tmp_path / "render"
    out.mkdir()
    runs = pd.DataFrame([
        _run_row(160, 120, 1, False, 0.3, 0.2, 2.0, 20.0, 0.1, 0.05),
        # 64 spp, labels exactly 5 % of beauty + labels (0.05 / (0.95 + 0.05)): on the target, so it meets it;
        # overhead: (2 + 20) / 12 + 0.1 / 2 = 1.8833 s against 1 s of render → 0.653, misses 10 %
        _run_row(160, 120, 64, False, 0.95, 0.05, 2.0, 20.0, 0.1, 0.004),
        _run_row(160, 120, 64, True, 0.9, 0.2, 2.0, 20.0, 0.1, 0.005),  # denoise on: not a target row
        # 64 spp at 320×240: labels 0.5/10.5 = 0.0476 meets; overhead (1.2 + 0)/12 + 0/2 = 0.1 s against
        # 10.5 s → 0.00943, meets
        _run_row(320, 240, 64, False, 10.0, 0.5, 1.2, 0.0, 0.0, float("nan")),
    ])
    write_csv(out / "runs.csv", runs)
    plan = pd.DataFrame({
        "arm": ["planned", "all"], "room": [3, 3], "passes": ["rgb depth", "rgb depth ior"], "channels": [4, 5],
        "labels_s": [0.2, 0.25], "beauty_s": [4.0, 4.0], "write_s": [0.07, 0.08], "frame_bytes": [780.0, 800.0],
        "n": [4, 4], "wall_s": [40.0, 50.0], "frame_s": [4.27, 4.33], "saved_s": [0.06, 0.0],
        "labels_s_saved_share": [0.2, 0.0], "frame_s_saved_share": [0.06 / 4.33, 0.0],
        "frame_bytes_saved_share": [0.025, 0.0]})
    write_csv(out / "planning_summary.csv", plan)
    return out


def _csv_row_of(table: Table, csvs: dict[str, pd.DataFrame]) -> str:
    """The CSV holding every numeric column of ``table`` with each of its rows as one of its own rows."""
    numeric = [c for c in table.frame.columns if pd.api.types.is_numeric_dtype(table.frame[c])]
    for name, df in csvs.items():
        if not set(numeric) <= set(df.columns):
            continue
        if all(any(all(pd.isna(r[c]) and pd.isna(v) or r[c] == v for c, v in zip(numeric, row))
                   for _, r in df.iterrows())
               for row in table.frame[numeric].itertuples(index=False)):
            return name
    raise AssertionError(f"table {table.title!r}: rows {table.frame[numeric].values.tolist()} are no CSV's rows")


def test_report_items_are_csv_rows_with_verdicts(out_dir):
    items = RenderTrack().report_items(out_dir)
    tables = [i for i in items if isinstance(i, Table)]
    assert [t.title for t in tables] == ["Cost per frame", "Targets at 64 spp", "Pass planning", "What planning saved"]
    assert [i.path for i in items if isinstance(i, Figure)] == ["render.png"]
    csvs = {n: pd.read_csv(out_dir / n) for n in ("runs.csv", "planning_summary.csv")}
    assert [_csv_row_of(t, csvs) for t in tables] == ["runs.csv", "runs.csv", "planning_summary.csv",
                                                      "planning_summary.csv"]
    runs_t, targets, plan_t, saved = (t.frame for t in tables)
    assert len(runs_t) == 4 and len(plan_t) == 2 and "wall_s" in targets.columns
    assert list(saved["arm"]) == ["planned"] and saved["labels_s_saved_share"].iloc[0] == 0.2
    # the 64-spp, denoise-off rows only, with their verdicts (see the fixture for the arithmetic)
    assert list(zip(targets["width"], targets["samples"])) == [(160, 64), (320, 64)]
    assert math.isclose(targets["labels_share"].iloc[0], LABELS_TARGET)
    assert list(targets[LABELS_COLUMN]) == ["meets", "meets"]
    assert targets["overhead_share_shard"].iloc[0] == pytest.approx((22 / 12 + 0.05) / (22 / 12 + 0.05 + 1.0))
    assert targets["overhead_share_shard"].iloc[1] == pytest.approx(0.1 / 10.6)
    assert list(targets[OVERHEAD_COLUMN]) == ["misses", "meets"]
    assert OVERHEAD_TARGET == 0.10 and LABELS_TARGET == 0.05  # the thresholds the fixture's arithmetic assumes


def test_report_markdown_and_missing_csv(out_dir):
    md = RenderTrack().report(out_dir)
    for title in ("### Cost per frame", "### Targets at 64 spp", "### Pass planning", "### What planning saved"):
        assert title in md
    assert "Measured on room 3" in md and "![render](render/render.png)" in md
    (out_dir / "planning_summary.csv").unlink()
    with pytest.raises(FileNotFoundError, match="planning_summary.csv: missing"):
        RenderTrack().report_items(out_dir)
