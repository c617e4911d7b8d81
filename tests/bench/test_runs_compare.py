"""bench.compare: two runs agree on every table, timings aside; a changed number is found and measured."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from bench.__main__ import main as cli
from bench.compare import TIMING_COLUMN, compare_runs, compare_tables


def _frame(**over) -> pd.DataFrame:
    base = {"method": ["a", "b"], "ate_m": [0.001, 0.002], "wall_s": [1.0, 2.0], "s_per_frame": [0.1, 0.2],
            "peak_rss_mb": [100.0, 200.0], "tol": [math.inf, 1.0], "err": [math.nan, 0.5]}
    return pd.DataFrame(base | over)


def test_timing_columns():
    timing = ["wall_s", "seconds", "s_per_frame", "odometry_s_per_frame", "median_s", "peak_growth_mb", "rss_mb",
              "code_version", "started", "frame_s", "step_ms", "fps", "calibration_matmul_s", "threads",
              "labels_share", "overhead_share_shard", "ratio_to_lr9", "meets_target"]
    kept = ["ate_m", "ssim_mean", "steps", "map_points", "recall", "ratio", "seed", "samples", "reps_note",
            "single_share", "target_ratio"]
    assert all(TIMING_COLUMN.search(c) for c in timing), [c for c in timing if not TIMING_COLUMN.search(c)]
    assert not any(TIMING_COLUMN.search(c) for c in kept), [c for c in kept if TIMING_COLUMN.search(c)]


def test_equal_tables_agree_whatever_their_timings():
    d = compare_tables(_frame(), _frame(wall_s=[9.0, 9.0], s_per_frame=[5.0, 5.0], peak_rss_mb=[1.0, 1.0]))
    assert d.status == "same" and {"wall_s", "s_per_frame", "peak_rss_mb"} <= set(d.ignored)


def test_a_changed_number_is_found_with_its_size():
    d = compare_tables(_frame(), _frame(ate_m=[0.001, 0.0021]))
    assert d.status == "differs" and list(d.columns) == ["ate_m"]
    n, dabs, drel = d.columns["ate_m"]
    assert n == 1 and dabs == pytest.approx(1e-4) and drel == pytest.approx(0.05)
    assert compare_tables(_frame(), _frame(ate_m=[0.001, 0.0021]), rtol=0.06).status == "same"


def test_nan_against_a_number_and_text_differ():
    assert list(compare_tables(_frame(), _frame(err=[0.0, 0.5])).columns) == ["err"]
    assert list(compare_tables(_frame(), _frame(method=["a", "c"])).columns) == ["method"]


def test_rows_read_from_timings_compare_their_text_only():
    a = pd.DataFrame({"target": ["fusion ≥ 5× gradslam's speed", "map ≤ 0.5× gradslam's points"],
                      "measured": [0.1, 10.0], "met": [True, True]})
    b = a.assign(measured=[0.2, 10.0], met=[False, True])
    assert compare_tables(a, b).status == "same"
    assert compare_tables(a, b.assign(measured=[0.2, 11.0])).columns["measured"][0] == 1
    assert compare_tables(a, b.assign(target=["fusion ≥ 6× gradslam's speed", a["target"][1]])).status == "differs"


def test_runs_match_tables_by_path(tmp_path, capsys):
    for run in ("A", "B"):
        (tmp_path / run / "geometry").mkdir(parents=True)
        _frame().to_csv(tmp_path / run / "geometry" / "measurements.csv", index=False)
    _frame().to_csv(tmp_path / "A" / "extra.csv", index=False)
    diffs = {d.path: d.status for d in compare_runs(tmp_path / "A", tmp_path / "B")}
    assert diffs == {"extra.csv": "only in A", "geometry/measurements.csv": "same"}
    assert cli(["compare", str(tmp_path / "A"), str(tmp_path / "B")]) == 1
    assert "1 of 2 tables agree" in capsys.readouterr().out
    (tmp_path / "A" / "extra.csv").unlink()
    assert cli(["compare", str(tmp_path / "A"), str(tmp_path / "B")]) == 0
    assert cli(["compare", str(tmp_path / "A"), str(tmp_path / "C")]) == 2  # a typo is not "every table agrees"
