"""Materials track on the tiny dataset: every table and plot, numbers recomputed from the raw CSVs, skipping."""

from __future__ import annotations

import dataclasses
import json

import pandas as pd
import pytest

import bench.tracks.materials as mt
from bench.tracks.base import TrackContext


@pytest.mark.slow
def test_tiny_run_tables_and_report(tiny_dataset, tmp_path, monkeypatch):
    # a smaller "quick": 2 losses × 2 seeds × 2 models, 0.4 s budgets (the real quick profile: 4 × 3 × 2, 2.5 s)
    tiny = dataclasses.replace(mt.PROFILES["quick"], budget_s=0.4, eval_every_s=0.2, seeds=(0, 1),
                               losses=("L1", "L_IR"))
    monkeypatch.setitem(mt.PROFILES, "quick", tiny)
    ctx = TrackContext(dataset_dir=tiny_dataset, out_dir=tmp_path, profile="quick", seed=0, device="cpu")
    track = mt.MaterialsTrack()
    assert track.skip_reason(ctx) is None
    track.run(ctx)
    final = pd.read_csv(tmp_path / "final.csv")
    curves = pd.read_csv(tmp_path / "curves.csv")
    assert set(final["model"]) == {"flat", "scan2material"} and len(final) == 2 * 2 * 2
    for df in (final, curves, pd.read_csv(tmp_path / "summary.csv"), pd.read_csv(tmp_path / "thesis_table1.csv")):
        assert "wall_s" in df.columns
    # equal budgets: every run stopped at the first step that reached it
    assert (final["train_s"] >= 0.4).all()
    # every run's curve starts untrained at 0 s and ends at its final row
    for (model, loss, seed), run in curves.groupby(["model", "loss", "seed"]):
        assert run["wall_s"].iloc[0] == 0 and run["wall_s"].is_monotonic_increasing
        row = final[(final.model == model) & (final.loss == loss) & (final.seed == seed)].iloc[0]
        assert run["mean"].iloc[-1] == pytest.approx(row["mean"])
    # the summary is the mean/std over seeds of final.csv, recomputed here
    summary = pd.read_csv(tmp_path / "summary.csv")
    for (model, loss), g in final.groupby(["model", "loss"]):
        s = summary[(summary.model == model) & (summary.loss == loss)].iloc[0]
        assert s["mean_mean"] == pytest.approx(g["mean"].mean())
        assert s["mean_std"] == pytest.approx(g["mean"].std(ddof=1))
        assert s["n"] == 2
    # flat "mean" is the mean of the four maps; Scan2Material's of its three
    flat = final[final.model == "flat"]
    assert flat["mean"].to_numpy() == pytest.approx(flat[list(mt.MAPS)].mean(axis=1).to_numpy())
    s2m = final[final.model == "scan2material"]
    assert s2m["normal"].isna().all() and (s2m["coverage"] > 0).all()
    assert (tmp_path / "ssim_vs_time.png").stat().st_size > 1000
    notes = json.loads((tmp_path / "notes.json").read_text())
    assert notes["held_out_split"]["scan2material"]["split"] == "val"  # tiny has no test room
    # equal budgets, honestly: no run went on past the first step that reached the budget
    for (model, loss, seed), _ in final.groupby(["model", "loss", "seed"]):
        steps = pd.read_csv(tmp_path / "runs" / model / loss / f"seed{seed}" / "losses.csv")
        assert steps["wall_s"].iloc[-1] >= 0.4 > steps["wall_s"].iloc[-1] - steps["step_s"].iloc[-1]
        assert steps["wall_s"].to_numpy() == pytest.approx(steps["step_s"].cumsum().to_numpy())  # no eval inside
    md = track.report(tmp_path)
    assert "0.908" in md and "0.878" in md  # the thesis's Table 1 beside ours
    assert "| L_IR |" in md and "materials/ssim_vs_time.png" in md
    # the report's per-model tables are mean ± sample std over seeds of final.csv, recomputed here
    for model, g in final.groupby("model"):
        section = md.split(f"### {model}\n", 1)[1]
        lines = section.splitlines()
        first = next(i for i, r in enumerate(lines) if r.startswith("|"))
        rows = lines[first:first + next(i for i, r in enumerate(lines[first:]) if not r.startswith("|"))]
        header = [c.strip() for c in rows[0].strip("|").split("|")]
        shown = {c[0]: dict(zip(header, c)) for c in ([x.strip() for x in r.strip("|").split("|")] for r in rows[2:])}
        for loss, runs in g.groupby("loss"):
            for col in [m for m in [*mt.MAPS, "mean", "coverage", "steps"] if m in header]:
                mean, std = (float(x) for x in shown[loss][col].split(" ± "))
                assert mean == pytest.approx(runs[col].mean(), rel=5e-3, abs=5e-4), (model, loss, col)
                assert std == pytest.approx(runs[col].std(ddof=1), rel=5e-3, abs=5e-4), (model, loss, col)
    # a rerun resumes: the finished runs are not trained again
    track.run(ctx)
    again = pd.read_csv(tmp_path / "final.csv")
    assert again["steps"].tolist() == final["steps"].tolist()


def test_skips_dataset_without_material(tmp_path):
    rest = {"sha256": "0" * 64, "implied": {}, "seconds": {}, "seed": 0}  # complete manifest records
    (tmp_path / "manifest.jsonl").write_text(
        json.dumps({"scene_id": "room_0000", "frame": 0, "file": "f.exr", "passes": ["rgb", "depth"],
                    "split": "train", "family": "room", **rest}) + "\n"
        + json.dumps({"scene_id": "room_0001", "frame": 0, "file": "f.exr", "passes": ["rgb", "depth", "diffuse"],
                      "split": "test", "family": "room", **rest}) + "\n")
    ctx = TrackContext(dataset_dir=tmp_path, out_dir=tmp_path / "out", profile="quick", seed=0, device="cpu")
    reason = mt.MaterialsTrack().skip_reason(ctx)
    assert reason is not None and "material" in reason
