"""Materials track on a small flat-swatch dataset written here through dataformat: the tidy frames (summary,
claims, report tables) recomputed from the per-swatch scores, baselines by hand, resume, skipping."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pandas as pd
import pytest
import torch
from scipy import stats

import bench.tracks.materials as mt
import bench.tracks.materials_direct as md
import bench.tracks.materials_landscape as ml
from bench.tables import Figure, Table
from bench.tracks.base import TrackContext
from dataformat.channels import PASS_CHANNELS
from dataformat.checksums import sha256_file
from dataformat.exr import write_exr
from dataformat.manifest import append_manifest
from dataformat.seal import seal
from method.metrics.intervals import crossed_interval
from method.metrics.maps import map_ssim
from method.train.flat import constant_maps, oracle_constant_maps, synthetic_swatches, train_mean_maps

TINY = mt.MaterialsProfile(budget_s=None, steps=3, eval_every_s=1e9, seeds=(0, 1, 2), losses=("L1", "L_R", "L_DR",
                           "L_IR"), flat_widths=(4, 8), flat_features=4, flat_crop=16, eval_views=2, curve_swatches=1)

TINY_DIRECT = md.DirectProfile(size=None, seeds=(0,), window=5, max_steps=10, eval_renders=2, workers=1)
TINY_LANDSCAPE = ml.LandscapeProfile(grid=7, samples=(1, 9), seeds=(0,), truths=1)


def write_flat_dataset(root, n_train=5, n_test=3, size=24, seed=0, n_val=2):
    """A dataset of flat swatches only (manifest + one EXR per swatch, channels of DESIGN.md)."""
    sw = synthetic_swatches(n_train + n_test + n_val, size, torch.Generator().manual_seed(seed))
    root.mkdir(parents=True, exist_ok=True)
    for i in range(n_train + n_test + n_val):
        sid = f"flat_{i:04d}"
        rel = f"scenes/{sid}/frames/000000.exr"
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        ch = {}
        for k, v in sw.items():
            for c, name in enumerate(PASS_CHANNELS[k]):
                ch[name] = v[i, c].numpy().astype(np.float32)
        write_exr(path, ch)
        (root / f"scenes/{sid}/scene.json").write_text(json.dumps({"scene_id": sid, "family": "flat"}))
        append_manifest(root / "manifest.jsonl", {
            "scene_id": sid, "family": "flat", "frame": 0,
            "split": "train" if i < n_train else "test" if i < n_train + n_test else "val",
            "file": rel, "sha256": sha256_file(path), "passes": list(sw), "implied": {}, "seconds": {}, "seed": i})
    seal(root, {"name": "flat-test", "totals": {"frames": n_train + n_test + n_val}})  # readers refuse it unsealed
    return sw


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("mat")
    sw = write_flat_dataset(root / "data")
    out = root / "results" / "materials"
    out.mkdir(parents=True)
    saved = dict(mt.PROFILES)
    mt.PROFILES["tiny"] = TINY
    md.DIRECT_PROFILES["tiny"] = TINY_DIRECT
    ml.LANDSCAPE_PROFILES["tiny"] = TINY_LANDSCAPE
    try:
        ctx = TrackContext(root / "data", out, "tiny", 0, "cpu")
        track = mt.MaterialsTrack()
        assert track.skip_reason(ctx) is None
        track.run(ctx)
        yield ctx, track, sw
    finally:
        mt.PROFILES.clear()
        mt.PROFILES.update(saved)
        md.DIRECT_PROFILES.pop("tiny")
        ml.LANDSCAPE_PROFILES.pop("tiny")


@pytest.mark.slow
def test_summary_is_recomputed_from_the_scores(run):
    ctx, _, _ = run
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    summary = pd.read_csv(ctx.out_dir / "summary.csv")
    assert list(summary.columns) == mt.SUMMARY_COLUMNS  # DESIGN.md's schema
    assert set(summary["map"]) == {*mt.MAPS, "mean"}
    assert list(dict.fromkeys(summary["loss"])) == ["constant", "train_mean", "oracle_constant", "L1", "L_R", "L_DR",
                                                    "L_IR"]
    for (loss, m), g in scores[scores["model"] == "flat"].groupby(["loss", "map"]):
        row = summary[(summary["loss"] == loss) & (summary["map"] == m)].iloc[0]
        per_seed = g.groupby("seed")["ssim"].mean()
        assert row["ssim_mean"] == pytest.approx(per_seed.mean(), abs=1e-12)
        assert row["n_swatches"] == 3 and row["n_seeds"] == len(per_seed)
        if loss in mt.BASELINES:  # deterministic: one value, no interval
            assert row["n_seeds"] == 1 and math.isnan(row["ci95_low"])
        else:
            lo, hi = stats.t.interval(0.95, df=2, loc=per_seed.mean(), scale=stats.sem(per_seed))
            assert (row["ci95_low"], row["ci95_high"]) == (pytest.approx(lo), pytest.approx(hi))
    # "mean" is the mean of the four maps, swatch by swatch
    wide = scores[scores["model"] == "flat"].pivot_table(index=["loss", "seed", "swatch"], columns="map", values="ssim")
    assert wide["mean"].to_numpy() == pytest.approx(wide[list(mt.MAPS)].mean(axis=1).to_numpy())
    # every cost is recorded: each trained row's wall seconds are its runs', summed
    runs = pd.read_csv(ctx.out_dir / "runs.csv")
    for loss, g in runs.groupby("loss"):
        assert (g["steps"] == TINY.steps).all()
        got = summary[(summary["loss"] == loss) & (summary["map"] == "mean")]["wall_s"].iloc[0]
        assert got == pytest.approx(g["wall_s"].sum())


@pytest.mark.slow
def test_baselines_by_hand(run):
    ctx, _, sw = run
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    train = {k: v[:5] for k, v in sw.items()}
    held = {k: v[5:8] for k, v in sw.items()}
    for name, pred in (("constant", constant_maps(held)), ("train_mean", train_mean_maps(train, held)),
                       ("oracle_constant", oracle_constant_maps(held))):
        want = map_ssim(pred, held)
        got = scores[(scores["loss"] == name)].pivot_table(index="swatch", columns="map", values="ssim")
        for m in (*mt.MAPS, "mean"):
            assert got[m].to_numpy() == pytest.approx(want[m].double().numpy(), abs=1e-6), (name, m)


def _holm_naive(p):
    """Holm by definition: the i-th smallest of m p-values times (m − i + 1), then a running maximum, capped at 1."""
    m = len(p)
    order = sorted(range(m), key=lambda i: p[i])
    out, running = [0.0] * m, 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        out[i] = running
    return out


@pytest.mark.slow
def test_claims_are_paired_intervals_with_the_stated_verdicts(run):
    ctx, _, _ = run
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    summary = pd.read_csv(ctx.out_dir / "summary.csv")
    claims = pd.read_csv(ctx.out_dir / "claims.csv").set_index("claim")
    assert list(claims.columns) == mt.CLAIM_COLUMNS[1:]
    assert mt.CLAIM_COLUMNS[:9] == ["claim", "better", "other", "map", "verdict", "diff", "ci95_low", "ci95_high",
                                    "p_holm"]  # DESIGN.md's schema
    for claim, better, other, m in mt.THESIS_CLAIMS:
        row = claims.loc[f"flat: {claim}"]
        assert (row["better"], row["other"], row["map"]) == (better, other, m)
        s = scores[(scores["model"] == "flat") & (scores["map"] == m)]
        a = s[s["loss"] == better].pivot_table(index="seed", columns="swatch", values="ssim")
        b = s[s["loss"] == other].pivot_table(index="seed", columns="swatch", values="ssim")
        iv = crossed_interval(a.to_numpy() - b.to_numpy())
        assert (row["diff"], row["ci95_low"], row["ci95_high"]) == pytest.approx((iv.mean, iv.low, iv.high))
    # baselines pair every seed of the trained row with the one deterministic baseline value per swatch
    assert {f"flat: L1 > {b} (mean)" for b in mt.BASELINES} <= set(claims.index)
    row = claims.loc["flat: L1 > train_mean (mean)"]
    runs = pd.read_csv(ctx.out_dir / "runs.csv")
    base_cost = scores[(scores["loss"] == "train_mean") & (scores["model"] == "flat")]["wall_s"].sum()
    assert row["wall_s"] == pytest.approx(runs[runs["loss"] == "L1"]["wall_s"].sum() + base_cost)
    s = scores[(scores["model"] == "flat") & (scores["map"] == "mean")]
    a = s[s["loss"] == "L1"].pivot_table(index="seed", columns="swatch", values="ssim").to_numpy()
    b = s[s["loss"] == "train_mean"].pivot_table(index="seed", columns="swatch", values="ssim").to_numpy()
    assert row["diff"] == pytest.approx((a - b).mean())
    # Holm across every claim of the table, from each claim's two-sided t p-value
    pvals = []
    for claim, r in claims.iterrows():
        model = claim.split(":")[0]
        s = scores[(scores["model"] == model) & (scores["map"] == r["map"])]
        a = s[s["loss"] == r["better"]].pivot_table(index="seed", columns="swatch", values="ssim")
        b = s[s["loss"] == r["other"]].pivot_table(index="seed", columns="swatch", values="ssim")
        iv = crossed_interval(a.to_numpy() - b.to_numpy())
        t_q = stats.t.ppf(0.975, iv.df)
        se = (iv.high - iv.low) / 2 / t_q
        pvals.append(float(2 * stats.t.sf(abs(iv.mean) / se, iv.df)) if se > 0 else (0.0 if iv.mean else 1.0))
    assert claims["p_holm"].to_numpy() == pytest.approx(_holm_naive(pvals))
    # the verdict rule, row by row: interval, p_holm, and every trained side past train_mean outside its interval
    for claim, r in claims.iterrows():
        model = claim.split(":")[0]
        sm = summary[(summary["model"] == model) & (summary["map"] == r["map"])].set_index("loss")
        gate = all(side not in mt.TRAINED or sm.loc[side, "ci95_low"] > sm.loc["train_mean", "ssim_mean"]
                   for side in (r["better"], r["other"]))
        ok = gate and r["p_holm"] < 0.05
        want = ("supports" if ok and r["ci95_low"] > 0 else "contradicts" if ok and r["ci95_high"] < 0
                else "inconclusive")
        assert r["verdict"] == want, claim


@pytest.mark.slow
def test_errors_by_hand(run):
    ctx, _, sw = run
    errors = pd.read_csv(ctx.out_dir / "errors.csv")
    assert list(errors.columns) == mt.ERROR_COLUMNS and mt.ERROR_COLUMNS[:7] == [
        "model", "loss", "map", "metric", "value", "ci95_low", "ci95_high"]  # DESIGN.md's schema
    held = {k: v[5:8].double().numpy() for k, v in sw.items()}
    e = errors.set_index(["loss", "map", "metric"])
    # train_mean and constant predict the flat normal: the angle is the mean of acos(n_z) over each swatch's pixels
    want = np.degrees(np.arccos(np.clip(held["normal"][:, 2], -1, 1))).mean(axis=(1, 2)).mean()
    for base in ("constant", "train_mean"):
        assert e.loc[(base, "normal", "angle_deg"), "value"] == pytest.approx(want, abs=1e-3)
    # constant 0.5 roughness: RMSE = sqrt(mean (R − 0.5)²) per swatch, averaged
    want = np.sqrt(((held["roughness"] - 0.5) ** 2).mean(axis=(1, 2, 3))).mean()
    assert e.loc[("constant", "roughness", "rmse"), "value"] == pytest.approx(want, abs=1e-5)
    # linear SSIM of the albedos is summary.csv's value; the sRGB one differs
    summary = pd.read_csv(ctx.out_dir / "summary.csv").set_index(["loss", "map"])
    for loss in ("train_mean", "L1"):
        for m in ("diffuse", "specular"):
            assert e.loc[(loss, m, "ssim_linear"), "value"] == pytest.approx(summary.loc[(loss, m), "ssim_mean"])
    assert e.loc[("L1", "diffuse", "ssim_srgb"), "value"] != pytest.approx(
        e.loc[("L1", "diffuse", "ssim_linear"), "value"], abs=1e-6)


@pytest.mark.slow
def test_report_items_are_the_csvs(run):
    ctx, track, _ = run
    items = track.report_items(ctx.out_dir)
    tables = {t.title: t for t in items if isinstance(t, Table)}
    flat = tables["flat"].frame.set_index("loss")
    summary = pd.read_csv(ctx.out_dir / "summary.csv")
    assert list(flat.index) == ["constant", "train_mean", "oracle_constant", "L1", "L_R", "L_DR", "L_IR"]
    for loss in flat.index:
        for m in (*mt.MAPS, "mean"):
            row = summary[(summary["loss"] == loss) & (summary["map"] == m)].iloc[0]
            assert flat.loc[loss, m] == pytest.approx(row["ssim_mean"])
    intervals = tables["flat: 95 % intervals over seeds"].frame
    pd.testing.assert_frame_equal(intervals, summary[summary["model"] == "flat"].reset_index(drop=True))
    claims = tables["Claims (paired over seeds × swatches)"].frame
    pd.testing.assert_frame_equal(claims, pd.read_csv(ctx.out_dir / "claims.csv"))
    assert any(isinstance(i, Figure) and i.path == "ssim_vs_time.png" for i in items)
    assert (ctx.out_dir / "ssim_vs_time.png").stat().st_size > 1000
    notes = json.loads((ctx.out_dir / "notes.json").read_text())
    assert notes["convention"] == "deschaintre" and notes["capture"]["gamma"] == 2.2
    assert "scan2material" in notes["skipped"]  # a flat-only dataset: the room part says why it did not run
    text = track.report(ctx.out_dir)
    assert "**deschaintre**" in text and "| constant |" in text and "materials/ssim_vs_time.png" in text
    # the maps optimised directly: direct.csv as a report table, both figures
    direct = tables["Maps optimised directly (thesis Figs. 26, 28)"].frame
    pd.testing.assert_frame_equal(direct, pd.read_csv(ctx.out_dir / "direct.csv"))
    assert set(direct["loss"]) == {md.START, *md.DIRECT_ROWS} and (direct["n_swatches"] == 3).all()
    targets = tables["Direct optimisation: which losses land near the truth?"].frame
    pd.testing.assert_frame_equal(targets, pd.read_csv(ctx.out_dir / "direct_targets.csv"))
    plateau = tables["Did training reach a plateau?"].frame
    pd.testing.assert_frame_equal(plateau, pd.read_csv(ctx.out_dir / "plateau.csv"))
    assert len(plateau) == len(TINY.losses) * len(TINY.seeds)
    errors = tables["Map errors (flat)"].frame
    pd.testing.assert_frame_equal(errors, pd.read_csv(ctx.out_dir / "errors.csv"))
    assert "materials/direct_maps.png" in text and (ctx.out_dir / "direct_maps.png").stat().st_size > 1000
    # the landscape: its summary as a report table, one contour figure per loss
    land = tables["Loss landscape over specular × roughness (thesis Fig. 27)"].frame
    pd.testing.assert_frame_equal(land, pd.read_csv(ctx.out_dir / "landscape_summary.csv"))
    assert set(zip(land["loss"], land["n_samples"])) == {("L_R", 1), ("L_R", 9), ("L_DR", 1), ("L_DR", 9), ("L_IR", 0)}
    assert all(f"materials/landscape_{loss}.png" in text for loss in ("L_R", "L_DR", "L_IR"))


@pytest.mark.slow
def test_curves_read_the_val_split(run):
    # the test split is read once, for the final scores; the curves (what training choices would be made on) score
    # the val swatches, so their values are not the test scores of the same runs
    ctx, _, sw = run
    notes = json.loads((ctx.out_dir / "notes.json").read_text())
    flat = notes["held_out_split"]["flat"]
    assert flat["split"] == "test" and flat["curve"] == {"split": "val", "scenes": ["flat_0008"]}  # curve_swatches 1
    curves = pd.read_csv(ctx.out_dir / "curves.csv")
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    assert set(scores["swatch"]) == {"flat_0005", "flat_0006", "flat_0007"}  # no val swatch in the final scores
    last = curves.sort_values("step").groupby(["loss", "seed"]).last()["mean"]
    assert len(last) == len(TINY.losses) * len(TINY.seeds) and last.between(0, 1).all()


@pytest.mark.slow
def test_rerun_resumes_without_training_again(run):
    ctx, track, _ = run
    before = pd.read_csv(ctx.out_dir / "runs.csv")
    stamps = {p: p.stat().st_mtime_ns for p in (ctx.out_dir / "runs").rglob("checkpoint.pt")}
    kept = ("direct_scores.csv", "direct.csv", "landscape.csv", "landscape_L_IR.png")
    stamps.update({ctx.out_dir / f: (ctx.out_dir / f).stat().st_mtime_ns for f in kept})
    track.run(ctx)
    pd.testing.assert_frame_equal(pd.read_csv(ctx.out_dir / "runs.csv"), before)
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps  # nothing trained or optimised again
    notes = json.loads((ctx.out_dir / "notes.json").read_text())
    assert notes["direct"]["resumed"] and notes["landscape"]["resumed"]
    assert "Maps optimised directly" in track.report(ctx.out_dir)


def test_skips_dataset_without_material(tmp_path):
    rest = {"sha256": "0" * 64, "implied": {}, "seconds": {}, "seed": 0}  # complete manifest records
    (tmp_path / "manifest.jsonl").write_text(
        json.dumps({"scene_id": "room_0000", "frame": 0, "file": "f.exr", "passes": ["rgb", "depth"],
                    "split": "train", "family": "room", **rest}) + "\n"
        + json.dumps({"scene_id": "room_0001", "frame": 0, "file": "f.exr", "passes": ["rgb", "depth", "diffuse"],
                      "split": "test", "family": "room", **rest}) + "\n")
    seal(tmp_path, {"name": "rooms-without-material"})
    ctx = TrackContext(dataset_dir=tmp_path, out_dir=tmp_path / "out", profile="quick", seed=0, device="cpu")
    reason = mt.MaterialsTrack().skip_reason(ctx)
    assert reason is not None and "material" in reason


def test_profiles_are_as_stated():
    d, f, p = mt.PROFILES["default"], mt.PROFILES["full"], mt.PROFILES["paper"]
    assert len(d.seeds) >= 3 and d.eval_views == 10 and d.max_eval_swatches is None and d.losses == tuple(mt.TRAINED)
    assert f.flat_backbone == "deschaintre" and f.lr == 2e-5 and f.steps == 300_000 and f.flat_crop == 256
    assert dataclasses.asdict(d)["convention"] in ("thesis", "deschaintre")
    for prof in (d, f, p):  # the choices of the val experiments (docs/benchmark.md, materials)
        assert prof.flat_crop_geometry == "window" and prof.flat_input == "linear" and prof.normal_weight == 10.0
    assert d.plateau_metric is None  # equal steps for every loss
    assert p.plateau_metric == "mean" and f.plateau_metric == "mean" and p.eval_every and f.eval_every


def test_flat_task_config_carries_the_profile_choices():
    # the normal weight goes to the losses with a map L1 term on the normal only (L_R, L_DR train as published)
    prof = mt.PROFILES["default"]
    for row, (loss, _) in mt.TRAINED.items():
        cfg = mt._flat_task_config(prof, loss, 256)
        assert cfg.crop_geometry == "window" and cfg.net.input_transform == "linear" and cfg.crop == 64
        assert cfg.normal_weight == (10.0 if row in ("L1", "L_R+L1", "L_IR") else 1.0), row
    assert mt._flat_task_config(prof, "l1", 48).crop == 48  # never beyond the swatch


def test_plateau_rule_on_hand_made_curves():
    # tol 0.005, patience 2: the first step whose next two evaluations stay within tol of the best so far
    assert mt.plateau_step([0, 10, 20, 30], [0.1, 0.2, 0.204, 0.2049]) == 10
    assert mt.plateau_step([0, 10, 20, 30], [0.1, 0.2, 0.206, 0.207]) is None  # +0.006: still progress at 20
    assert mt.plateau_step([0, 10, 20, 30, 40], [0.3, 0.2, 0.25, 0.29, 0.9]) == 0  # falls count as no progress
    assert mt.plateau_step([0, 10], [0.1, 0.1]) is None  # too short to tell
    curves = pd.DataFrame({"model": "flat", "loss": ["L1"] * 4 + ["L_R"] * 3, "seed": 0,
                           "step": [0, 10, 20, 30, 0, 10, 20], "mean": [0.1, 0.2, 0.204, 0.2049, 0.1, 0.2, 0.3],
                           "eval_s": 0.5})
    t = mt.plateau_table(curves).set_index("loss")
    assert t.loc["L1", "plateau_step"] == 10 and bool(t.loc["L1", "reached"]) and t.loc["L1", "wall_s"] == 2.0
    assert not bool(t.loc["L_R", "reached"]) and t.loc["L_R", "last_step"] == 20 and t.loc["L_R", "best_mean"] == 0.3


def test_budget_limits_names_the_rows_that_learn_no_normals():
    # flat normal (train_mean) 0.735: L1 at 0.7352 is within the 0.005 margin, L_DR at 0.75 learns them; L1's mean
    # 0.60 is below oracle_constant's 0.72, L_DR's 0.73 is not
    t = pd.DataFrame([{"model": "flat", "loss": "train_mean", "normal": 0.735, "mean": 0.56},
                      {"model": "flat", "loss": "oracle_constant", "normal": 0.735, "mean": 0.72},
                      {"model": "flat", "loss": "L1", "normal": 0.7352, "mean": 0.60},
                      {"model": "flat", "loss": "L_DR", "normal": 0.75, "mean": 0.73}])
    text = mt.budget_limits(t, {"steps": 400, "budget_s": None, "flat_widths": (4, 8, 16)})
    assert "limited by its budget" in text and "400 steps" in text
    assert "L1 do not learn normals" in text and "L1 score below oracle_constant" in text and "L_DR" not in text
    t.loc[t["loss"] == "L1", ["normal", "mean"]] = [0.76, 0.75]
    assert mt.budget_limits(t, {"steps": 400}) is None  # every row learns normals and beats the oracle
