"""Scan2Material track on analytic rooms written here through dataformat (train / val / test by room): the tidy
tables recomputed from the per-room scores, the claims' Holm correction and train_mean gate, the choice on val,
coverage, resume, and the report."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch

import bench.tracks.scan2material as st
from bench.tables import Figure, Table
from bench.tracks.base import TrackContext
from dataformat.cameras import write_cameras
from dataformat.channels import PASS_CHANNELS
from dataformat.checksums import sha256_file
from dataformat.exr import write_exr
from dataformat.manifest import append_manifest
from dataformat.seal import seal
from method.metrics.intervals import crossed_interval, holm, p_value
from method.train.scan2material import synthetic_room_sequence

SPLITS = ("train", "train", "train", "val", "test", "test")
TINY = st.S2MProfile(seeds=(0, 1), steps=3, eval_every=1, stride=1, frames=2, unet=(4, 8), embedding=4, pv=(8, 8),
                     resolutions=(4, 4))


def write_room_dataset(root, H=24, W=32, L=3):
    """Rooms of :func:`synthetic_room_sequence` (index = room number) as a sealed dataset: rgb, depth, normal,
    diffuse, specular, roughness and emitter passes, cameras.json, manifest with the splits of SPLITS."""
    root.mkdir(parents=True, exist_ok=True)
    for i, split in enumerate(SPLITS):
        seq = synthetic_room_sequence(H, W, L, index=i)
        sid = f"room_{i:04d}"
        passes = {"rgb": seq.rgb, "depth": seq.depth, **seq.material, **seq.labels}
        for f in range(L):
            rel = f"scenes/{sid}/frames/{f:06d}.exr"
            ch = {name: passes[p][0, f, ..., c].numpy().astype(np.float32)
                  for p in passes for c, name in enumerate(PASS_CHANNELS[p])}
            write_exr(root / rel, ch)
            append_manifest(root / "manifest.jsonl", {
                "scene_id": sid, "family": "room", "split": split, "frame": f, "index": i, "file": rel,
                "sha256": sha256_file(root / rel), "passes": list(passes), "implied": {}, "seconds": {}, "seed": i})
        write_cameras(root / "scenes" / sid / "cameras.json", W, H, seq.K.double().numpy(),
                      seq.T_world_cam.double().numpy())
        (root / "scenes" / sid / "scene.json").write_text(json.dumps({"scene_id": sid, "family": "room"}))
    seal(root, {"name": "rooms", "totals": {"frames": len(SPLITS) * L}})  # readers refuse an unsealed dataset


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("s2m")
    write_room_dataset(root / "data")
    out = root / "results" / "scan2material"
    out.mkdir(parents=True)
    saved = dict(st.PROFILES)
    st.PROFILES["tiny"] = TINY
    try:
        ctx = TrackContext(root / "data", out, "tiny", 0, "cpu")
        track = st.Scan2MaterialTrack()
        assert track.skip_reason(ctx) is None
        track.run(ctx)
        yield ctx, track
    finally:
        st.PROFILES.clear()
        st.PROFILES.update(saved)


def test_choose_splits_by_room():
    prof = st.S2MProfile(seeds=(0,), steps=1, eval_every=1)
    assert st.choose_splits({"train": ["a", "b"], "val": ["c"], "test": ["d"]}, prof) == (["a", "b"], ["c"], ["d"],
                                                                                          "held_out")
    assert st.choose_splits({"train": ["a"], "test": ["d"]}, prof) == (["a"], [], ["d"], "no_val")
    assert st.choose_splits({"train": ["a"], "val": ["c"]}, prof) == (["a"], [], ["c"], "smoke")  # the tiny set


@pytest.mark.slow
def test_summary_is_recomputed_from_the_scores(run):
    ctx, _ = run
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    summary = pd.read_csv(ctx.out_dir / "summary.csv")
    assert list(summary.columns) == st.SUMMARY_COLUMNS  # DESIGN.md's schema
    assert set(summary["fusion"]) == {"max", "mean", "none"}
    rows = list(dict.fromkeys(zip(summary["model"], summary["fusion"], summary["loss"])))
    assert rows == [*st.BASELINES, *st.TRAINED]
    assert set(summary["map"]) == {*st.MAPS, "mean"}
    assert set(scores["room"]) == {"room_0004", "room_0005"}  # the test rooms only: never train or val
    for row in rows:
        for m in (*st.MAPS, "mean"):
            g = scores[(scores["model"] == row[0]) & (scores["fusion"] == row[1]) & (scores["loss"] == row[2])
                       & (scores["metric"] == "ssim") & (scores["map"] == m)]
            s = summary[(summary["model"] == row[0]) & (summary["fusion"] == row[1]) & (summary["loss"] == row[2])
                        & (summary["map"] == m)].iloc[0]
            want = crossed_interval(g.pivot_table(index="seed", columns="room", values="value").to_numpy())
            assert s["ssim_mean"] == pytest.approx(g["value"].mean()) == pytest.approx(want.mean)
            assert s["n_rooms"] == 2 and s["n_seeds"] == (1 if row in st.BASELINES else 2)
            assert (s["ci95_low"], s["ci95_high"]) == pytest.approx((want.low, want.high), nan_ok=True)
            # the mean map is the mean over the four maps, per seed and room
        per = scores[(scores["model"] == row[0]) & (scores["loss"] == row[2]) & (scores["fusion"] == row[1])
                     & (scores["metric"] == "ssim")]
        wide = per.pivot_table(index=["seed", "room"], columns="map", values="value")
        np.testing.assert_allclose(wide["mean"], wide[list(st.MAPS)].mean(axis=1), rtol=1e-6)
    errors = pd.read_csv(ctx.out_dir / "errors.csv")
    assert list(errors.columns) == st.ERROR_COLUMNS and set(errors["map"]) == {"diffuse", "specular", "roughness",
                                                                               "mean"}


@pytest.mark.slow
def test_fused_rows_share_their_normals_and_baselines_match_by_hand(run):
    ctx, _ = run
    s = pd.read_csv(ctx.out_dir / "summary.csv")
    normal = s[s["map"] == "normal"].set_index(["model", "fusion", "loss"])["ssim_mean"]
    fused = [normal[r] for r in st.TRAINED if r[1] != "none"]
    assert max(fused) - min(fused) < 1e-6  # normals are geometry: every fused row writes back the same ones
    unfused = [normal[r] for r in (*st.BASELINES, st.NO_FUSION)]
    assert max(unfused) - min(unfused) < 1e-6
    # constant: 0.5 everywhere; its per-point MAE is the mean |0.5 − truth| over the points
    from method.train.scan2material import fuse_room, load_sequences

    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    room = fuse_room(load_sequences(ctx.dataset_dir, ["room_0004"])[0])
    seen = torch.zeros(room.points.shape[0], dtype=torch.bool)
    seen[room.index[room.scored]] = True
    want = float((room.truth["roughness"][seen] - 0.5).abs().mean())
    got = scores[(scores["model"] == "constant") & (scores["room"] == "room_0004") & (scores["metric"] == "mae")
                 & (scores["map"] == "roughness")]["value"].item()
    assert got == pytest.approx(want, rel=1e-6)


@pytest.mark.slow
def test_claims_follow_holm_and_the_train_mean_gate(run):
    ctx, _ = run
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    claims = pd.read_csv(ctx.out_dir / "claims.csv")
    assert list(claims.columns) == st.CLAIM_COLUMNS
    assert list(claims["claim"]) == [c[0] for c in st.CLAIMS]
    ivs = [st.paired(scores, b, o, m) for _, b, o, m in st.CLAIMS]
    np.testing.assert_allclose(claims["p_holm"], holm([p_value(iv) for iv in ivs]))
    for (_, b, o, m), iv, (_, c) in zip(st.CLAIMS, ivs, claims.iterrows()):
        assert c["better"] == st.row_label(b) and c["other"] == st.row_label(o) and c["map"] == m
        assert (c["diff"], c["ci95_low"], c["ci95_high"]) == pytest.approx((iv.mean, iv.low, iv.high))
        gate = c["better_past_train_mean"] and c["other_past_train_mean"] and c["p_holm"] < 0.05
        want = ("supports" if iv.low > 0 else "contradicts" if iv.high < 0 else "inconclusive") if gate \
            else "inconclusive"
        assert c["verdict"] == want


def test_claims_table_on_hand_made_scores():
    # two test rooms × three seeds; THESIS beats NO_FUSION by 0.1 on specular (± 0.001) and both beat train_mean;
    # on roughness the no-fusion row sits below train_mean: a larger gap, but no verdict (the gate)
    rows = []
    rng = np.random.default_rng(0)
    levels = {st.THESIS: {"specular": 0.8, "roughness": 0.8, "mean": 0.7},
              st.NO_FUSION: {"specular": 0.7, "roughness": 0.3, "mean": 0.6},
              ("unet_mlp", "max", "L_R"): {"specular": 0.8, "roughness": 0.8, "mean": 0.7},
              ("unet_pvconv", "max", "L1"): {"specular": 0.8, "roughness": 0.8, "mean": 0.5},
              ("train_mean", "none", "none"): {"specular": 0.5, "roughness": 0.5, "mean": 0.55}}
    for row, maps in levels.items():
        for seed in ([0] if row[0] == "train_mean" else [0, 1, 2]):
            for room in ("r0", "r1", "r2"):
                for m, v in maps.items():
                    rows.append({"model": row[0], "fusion": row[1], "loss": row[2], "seed": seed, "room": room,
                                 "metric": "ssim", "map": m, "value": v + 1e-3 * rng.standard_normal()})
    claims = st.claims_table(pd.DataFrame(rows), {}).set_index("claim")
    assert claims.loc["max fusion > no fusion (specular)", "verdict"] == "supports"
    assert claims.loc["max fusion > no fusion (roughness)", "verdict"] == "inconclusive"
    assert not claims.loc["max fusion > no fusion (roughness)", "other_past_train_mean"]
    assert claims.loc["PVConv > per-point MLP (mean)", "verdict"] == "inconclusive"  # equal levels
    assert claims.loc["reflection loss > L1 (mean)", "verdict"] == "inconclusive"  # L1 is below train_mean (0.5)
    assert (claims["p_holm"] >= 0).all() and (claims["p_holm"] <= 1).all()


@pytest.mark.slow
def test_target_compares_the_best_fused_row(run):
    ctx, _ = run
    summary = pd.read_csv(ctx.out_dir / "summary.csv")
    scores = pd.read_csv(ctx.out_dir / "scores.csv")
    target = pd.read_csv(ctx.out_dir / "target.csv")
    fused = summary[(summary["map"] == "mean") & (summary["fusion"] != "none")]
    best = fused.loc[fused["ssim_mean"].idxmax()]
    assert (target["better"] == f"{best['model']}/{best['fusion']}/{best['loss']}").all()
    assert list(target["other"]) == ["train_mean/none/none", st.row_label(st.NO_FUSION)]
    for _, t in target.iterrows():
        iv = st.paired(scores, tuple(t["better"].split("/")), tuple(t["other"].split("/")), "mean")
        assert (t["diff"], t["ci95_low"], t["ci95_high"]) == pytest.approx((iv.mean, iv.low, iv.high))


@pytest.mark.slow
def test_runs_choose_on_val_and_coverage_adds_up(run):
    ctx, _ = run
    runs = pd.read_csv(ctx.out_dir / "runs.csv")
    assert list(runs.columns) == st.RUN_COLUMNS and len(runs) == len(st.TRAINED) * 2
    notes = json.loads((ctx.out_dir / "notes.json").read_text())
    assert notes["mode"] == "held_out" and notes["val"] == ["room_0003"] and notes["test"] == ["room_0004",
                                                                                                "room_0005"]
    for _, r in runs.iterrows():
        evals = pd.read_csv(ctx.out_dir / "runs" / f"{r['model']}_{r['fusion']}_{r['loss']}" / f"seed{r['seed']}"
                            / "evals.csv")
        best = int(evals["val_ssim"].to_numpy().argmax())
        assert r["chosen_step"] == evals["step"].iloc[best] and r["val_ssim"] == pytest.approx(evals["val_ssim"].max())
        # a step's peak tensor memory, measured on the CPU too (method.train.memory), shared out over its frames
        assert 0 < r["mem_per_frame_mb"] < r["peak_mem_mb"] < 1024
        frames = json.loads((ctx.out_dir / "runs" / f"{r['model']}_{r['fusion']}_{r['loss']}" / f"seed{r['seed']}"
                             / "config.json").read_text())["task"]["frames"]
        assert r["mem_per_frame_mb"] * frames == pytest.approx(r["peak_mem_mb"])
    pv = runs[runs["model"] == "unet_pvconv"]["params"].iloc[0]
    assert (runs[runs["model"] != "unet_pvconv"]["params"] >= pv).all()  # the MLP heads match PVConv's capacity
    cov = pd.read_csv(ctx.out_dir / "coverage.csv")
    assert (cov["pixels"] == cov["scored"] + cov["uncovered"] + cov["emitter"]).all()
    assert (cov["pixels"] == 24 * 32).all() and (cov["scored"] > 0.5 * cov["pixels"]).all()


@pytest.mark.slow
def test_resume_rereads_the_runs(run):
    ctx, track = run
    before = pd.read_csv(ctx.out_dir / "summary.csv")
    track.run(ctx)  # every run has final.json: nothing retrains
    after = pd.read_csv(ctx.out_dir / "summary.csv")
    pd.testing.assert_frame_equal(before.drop(columns="wall_s"), after.drop(columns="wall_s"))


@pytest.mark.slow
def test_report_items(run):
    ctx, track = run
    items = track.report_items(ctx.out_dir)
    tables = [i for i in items if isinstance(i, Table)]
    assert {t.title for t in tables} >= {"Mean SSIM on the test rooms", "Claims (paired over seeds × test rooms, Holm)"}
    figs = [i for i in items if isinstance(i, Figure)]
    assert figs and all((ctx.out_dir / f.path).is_file() for f in figs)
    assert "scan2material" in track.report(ctx.out_dir) or tables


def test_skip_reason_names_the_splits(tmp_path):
    root = tmp_path / "data"
    write_room_dataset(root, H=12, W=16, L=1)
    recs = [json.loads(x) for x in (root / "manifest.jsonl").read_text().splitlines()]
    (root / "manifest.jsonl").write_text("".join(json.dumps({**r, "split": "train"}) + "\n" for r in recs))
    seal(root, {"name": "rooms"})
    reason = st.Scan2MaterialTrack().skip_reason(TrackContext(root, tmp_path / "out", "quick", 0, "cpu"))
    assert reason and "test (or val)" in reason
