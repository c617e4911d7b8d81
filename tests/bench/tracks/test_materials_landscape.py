"""bench.tracks.materials_landscape on synthetic swatches: the schema, the truths by hand, the summary recomputed
from the per-case rows, the cases of the profile and the contour figures."""

from __future__ import annotations

import pandas as pd
import pytest
import torch

import bench.tracks.materials_landscape as ml
from method.train.flat import synthetic_swatches

PROF = ml.LandscapeProfile(grid=9, samples=(1, 3), seeds=(0, 1, 2), truths=2, size=1)


@pytest.fixture(scope="module")
def landscape(tmp_path_factory):
    out = tmp_path_factory.mktemp("landscape")
    held = synthetic_swatches(3, 8, torch.Generator().manual_seed(2))
    ids = ["flat_x", "flat_y", "flat_z"]
    df = ml.run_landscape(held, ids, PROF, convention="deschaintre", seed=0, out_dir=out)
    return out, df, held, ids


def test_cases_and_schema(landscape):
    out, df, _, ids = landscape
    assert list(df.columns) == ml.LANDSCAPE_COLUMNS
    pd.testing.assert_frame_equal(pd.read_csv(out / "landscape.csv"), df, check_dtype=False)
    # 2 truths × (L_R, L_DR: 2 counts × 3 seeds; L_IR: one closed-form case)
    assert len(df) == 2 * (2 * 2 * 3 + 1)
    assert set(df["swatch"]) == set(ids[:2])
    assert set(df[df["loss"] == "L_IR"]["n_samples"]) == {0}
    assert (df["n_minima"] >= 1).all()
    for loss in ("L_R", "L_DR", "L_IR"):
        assert (out / f"landscape_{loss}.png").stat().st_size > 1000


def test_truths_are_the_swatch_means(landscape):
    _, df, held, ids = landscape
    for i, sid in enumerate(ids[:2]):
        row = df[df["swatch"] == sid].iloc[0]
        assert row["truth_specular"] == pytest.approx(float(held["specular"][i].double().mean()))
        assert row["truth_roughness"] == pytest.approx(float(held["roughness"][i].double().mean()))
    # the distance is the one from the global minimum's grid point to the truth
    d = ((df["global_specular"] - df["truth_specular"]) ** 2 + (df["global_roughness"] - df["truth_roughness"]) ** 2)
    assert df["distance"].to_numpy() == pytest.approx(d.pow(0.5).to_numpy())
    S, R = ml.grid_axes(PROF.grid)
    for col, axis in (("global_specular", S), ("global_roughness", R)):  # a grid point
        assert all(min(abs(x - float(a)) for a in axis) < 1e-12 for x in df[col])


def test_summary_from_the_cases(landscape):
    out, df, _, _ = landscape
    summary = pd.read_csv(out / "landscape_summary.csv")
    assert list(summary.columns) == ml.SUMMARY_COLUMNS
    for _, r in summary.iterrows():
        g = df[(df["loss"] == r["loss"]) & (df["n_samples"] == r["n_samples"])]
        assert r["cases"] == len(g)
        assert r["minima_mean"] == pytest.approx(sum(g["n_minima"]) / len(g))
        assert r["minima_max"] == max(g["n_minima"])
        assert r["single_share"] == pytest.approx(sum(1 for x in g["n_minima"] if x == 1) / len(g))
        assert r["distance_max"] == pytest.approx(max(g["distance"]))
        assert r["wall_s"] == pytest.approx(sum(g["wall_s"]))
    # L_IR is separable, |log S − log S*| + (a function of R monotone on each side of R*): one regional minimum,
    # in a grid cell next to the truth (within one step on each axis, steps ≤ 1/(grid − 1))
    ir = df[df["loss"] == "L_IR"]
    assert (ir["n_minima"] == 1).all()
    assert (ir["distance"] <= 2**0.5 / (PROF.grid - 1)).all()


def test_profiles_are_as_stated():
    for name in ("quick", "default", "full"):
        assert ml.LANDSCAPE_PROFILES[name].samples == (1, 3, 9)  # thesis Fig. 27: one sample, then more
    assert ml.LANDSCAPE_PROFILES["default"].size == 1 and len(ml.LANDSCAPE_PROFILES["default"].seeds) >= 8
