"""bench.tracks.materials_direct on small synthetic swatches: direct.csv recomputed from the per-swatch scores with
independent formulas, the start row by hand, the schema of DESIGN.md and the figures."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from scipy import stats

import bench.tracks.materials_direct as md
from method.metrics.maps import map_ssim
from method.train.flat import synthetic_swatches, train_mean_maps

PROF = md.DirectProfile(size=None, seeds=(0, 1), lr=0.05, window=10, max_steps=60, eval_renders=2, workers=1)


@pytest.fixture(scope="module")
def direct(tmp_path_factory):
    out = tmp_path_factory.mktemp("direct")
    sw = synthetic_swatches(7, 16, torch.Generator().manual_seed(1))
    train = {k: v[:4] for k, v in sw.items()}
    held = {k: v[4:] for k, v in sw.items()}
    ids = ["flat_a", "flat_b", "flat_c"]
    summary = md.run_direct(train, held, ids, PROF, convention="deschaintre", seed=0, out_dir=out)
    return out, summary, train, held, ids


def test_schema_and_rows(direct):
    out, summary, *_ = direct
    assert list(summary.columns) == md.DIRECT_COLUMNS  # DESIGN.md's direct.csv
    pd.testing.assert_frame_equal(pd.read_csv(out / "direct.csv"), summary, check_dtype=False)
    assert list(dict.fromkeys(summary["loss"])) == [md.START, *md.DIRECT_ROWS]
    assert set(summary["map"]) == {"normal", "diffuse", "roughness", "specular", "mean"}
    assert (summary["n_swatches"] == 3).all()
    assert (out / "direct_maps.png").stat().st_size > 1000 and (out / "direct_ssim.png").stat().st_size > 1000


def test_summary_from_the_scores(direct):
    out, summary, *_ = direct
    scores = pd.read_csv(out / "direct_scores.csv")
    for (loss, m), g in scores.groupby(["loss", "map"]):
        row = summary[(summary["loss"] == loss) & (summary["map"] == m)].iloc[0]
        assert row["ssim_mean"] == pytest.approx(g["ssim"].mean())
        assert row["render_rmse"] == pytest.approx(g["render_rmse"].mean())
        seeds = g["seed"].nunique()
        assert seeds == (len(PROF.seeds) if md.DIRECT_ROWS.get(loss, ("", 0))[1] else 1)
        if seeds == 1:  # deterministic rows: the t interval over the swatches
            x = g["ssim"].to_numpy()
            if np.ptp(x) > 0:
                lo, hi = stats.t.interval(0.95, df=len(x) - 1, loc=x.mean(), scale=stats.sem(x))
                assert (row["ci95_low"], row["ci95_high"]) == (pytest.approx(lo), pytest.approx(hi))
        assert row["ci95_low"] <= row["ssim_mean"] <= row["ci95_high"]
    # the per-row costs: each row's wall seconds are the sum of its runs' (the score rows' shares)
    for loss, g in scores.groupby("loss"):
        assert summary[summary["loss"] == loss]["wall_s"].iloc[0] == pytest.approx(g["wall_s"].sum())


def test_start_row_is_train_mean_by_hand(direct):
    out, summary, train, held, _ = direct
    want = map_ssim(train_mean_maps(train, held), held)
    got = summary[summary["loss"] == md.START].set_index("map")
    for m, v in want.items():
        assert got.loc[m, "ssim_mean"] == pytest.approx(float(v.double().mean()), abs=1e-6)
    assert (got["steps"] == 0).all()


def test_the_map_l1_improves_on_its_start(direct):
    _, summary, *_ = direct
    mean = summary[summary["map"] == "mean"].set_index("loss")["ssim_mean"]
    assert mean["L1"] > mean[md.START] + 0.1 and mean["L_IR"] > mean[md.START] + 0.1


def test_rows_with_the_same_count_share_their_configurations():
    # L_R(9) and L_DR draw from one key: the same generator state
    a = torch.rand(4, generator=md._generator("direct", 0, 9, 1))
    b = torch.rand(4, generator=md._generator("direct", 0, 9, 1))
    c = torch.rand(4, generator=md._generator("direct", 0, 1, 1))
    assert torch.equal(a, b) and not torch.equal(a, c)


def test_profiles_are_as_stated():
    # default: every held-out swatch (no cap), 1 and 9 renders, the plateau rule with two decays; full: whole swatches
    d, f = md.DIRECT_PROFILES["default"], md.DIRECT_PROFILES["full"]
    assert d.max_swatches is None and d.size == 32 and len(d.seeds) >= 2 and d.decays == 2
    assert f.size is None and f.max_swatches is None and len(f.seeds) >= 5
    assert {n for _, n in md.DIRECT_ROWS.values()} == {0, 1, 9}
    assert md.DIRECT_ROWS["L_R(1)"] == ("L_R", 1) and md.DIRECT_ROWS["L_DR"] == ("L_DR", 9)


def test_targets_by_hand():
    # a: every interval above 0.95 -> yes; b: roughness's interval below -> no; c: one interval across -> inconclusive;
    # d: no interval (NaN bounds) decides nothing -> inconclusive
    rows = []
    for loss, rough in (("a", (0.97, 0.96, 0.98)), ("b", (0.90, 0.85, 0.94)), ("c", (0.95, 0.93, 0.97)),
                        ("d", (0.99, float("nan"), float("nan")))):
        for m in ("normal", "diffuse", "specular"):
            rows.append({"loss": loss, "map": m, "ssim_mean": 0.99, "ci95_low": 0.985, "ci95_high": 0.995,
                         "wall_s": 1.0})
        rows.append({"loss": loss, "map": "roughness", "ssim_mean": rough[0], "ci95_low": rough[1],
                     "ci95_high": rough[2], "wall_s": 1.0})
        rows.append({"loss": loss, "map": "mean", "ssim_mean": 0.0, "ci95_low": 0.0, "ci95_high": 0.0, "wall_s": 1.0})
    t = md.direct_targets(pd.DataFrame(rows)).set_index("loss")
    assert list(t.columns) == md.TARGET_COLUMNS[1:]
    assert t["lands_near_truth"].to_dict() == {"a": "yes", "b": "no", "c": "inconclusive", "d": "inconclusive"}
    assert t.loc["b", "maps_outside"] == "roughness" and t.loc["b", "maps_within"] == "normal diffuse specular"
    assert t.loc["b", "worst_map"] == "roughness" and t.loc["b", "worst_ci95_high"] == 0.94  # "mean" is not a map


def test_targets_file_is_written(direct):
    out, summary, *_ = direct
    pd.testing.assert_frame_equal(pd.read_csv(out / "direct_targets.csv"), md.direct_targets(summary),
                                  check_dtype=False)
