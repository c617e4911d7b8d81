"""Render track: the quick profile on the tiny dataset, its numbers recomputed from its CSVs and files.

Independent references: OpenImageIO (not dataformat.exr) reads the EXRs the runs left behind for the RMSE
column and the channel counts; file sizes come from the file system; the channel table is DESIGN.md's,
typed in here; each derived column is recomputed from its definition in the track's docstring; the
report's frames (report_items) are the CSVs' rows, its verdicts the shares against the targets (the
same on hand-made CSVs without Blender: test_render_report.py).
Physical checks (can fail on a wrong column): Monte-Carlo error falls with samples per pixel, beauty
time grows with them.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.tables import Figure, Table
from bench.tracks.base import TrackContext
from bench.tracks.render import (
    LABELS_COLUMN,
    LABELS_TARGET,
    OVERHEAD_COLUMN,
    OVERHEAD_TARGET,
    PLANNING_COLUMNS,
    PROFILES,
    RUNS_COLUMNS,
    RenderTrack,
)

pytestmark = [pytest.mark.blender, pytest.mark.slow]

CHANNELS = {"rgb": 3, "depth": 1, "normal": 3, "diffuse": 3, "specular": 3, "roughness": 1, "ior": 1, "emitter": 1,
            "instance": 1}  # DESIGN.md's pass table: channels per pass
PROFILE = PROFILES["quick"]


@pytest.fixture(scope="module")
def quick(tiny_dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("results") / "render"
    out.mkdir()
    ctx = TrackContext(dataset_dir=tiny_dataset, out_dir=out, profile="quick", seed=0, device="cpu")
    track = RenderTrack()
    assert track.skip_reason(ctx) is None
    track.run(ctx)
    return track, ctx, out


def _oiio_channels(path: Path) -> dict[str, np.ndarray]:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, path
    names = list(inp.spec().channelnames)
    px = inp.read_image(format="float")  # (H, W, C)
    inp.close()
    return {n: np.asarray(px[..., i], np.float64) for i, n in enumerate(names)}


def _scene_dirs(out: Path) -> dict[tuple[int, int, int, bool], Path]:
    """{(width, height, samples, denoise): scene folder} of the timed runs, read from each scene.json."""
    found = {}
    for sj in (out / "scenes").glob("*/scene.json"):
        if sj.parent.name.startswith("planning_"):
            continue
        r = json.loads(sj.read_text())["render"]
        key = (r["width"], r["height"], r["samples"], bool(r["denoise"]))
        assert key not in found, f"two runs with the render settings {key}"
        found[key] = sj.parent
    return found


def _rgb(path: Path) -> np.ndarray:
    ch = _oiio_channels(path)
    return np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)


def test_runs_table_recomputed(quick):
    _, ctx, out = quick
    runs = pd.read_csv(out / "runs.csv")
    assert sorted(map(tuple, runs[["width", "height", "samples", "denoise"]].itertuples(index=False))) == sorted(
        PROFILE.grid)
    assert (runs["frames"] == PROFILE.timed_frames).all() and (runs["wall_s"] > 0).all()
    shard = json.loads((ctx.dataset_dir / "dataset.json").read_text())["definition"]["rooms"]["frames"]
    assert (runs["shard_frames"] == shard).all()
    n, beauty, labels = runs["frames"], runs["beauty_s"], runs["labels_s"]  # beauty/labels: per frame
    close = dict(rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(runs["frame_s"], beauty + labels, **close)
    np.testing.assert_allclose(runs["labels_share"], labels / (beauty + labels), **close)
    # process = wall − all stages; overhead = everything but beauty and labels, as a share of the wall
    np.testing.assert_allclose(runs["process_s"],
                               runs["wall_s"] - runs["build_s"] - runs["write_s"] - n * (beauty + labels), **close)
    np.testing.assert_allclose(runs["overhead_share"],
                               (runs["process_s"] + runs["build_s"] + runs["write_s"]) / runs["wall_s"], **close)
    # one frame of a shard-long run: start + build amortised over the shard, write per frame, then the render
    over = (runs["process_s"] + runs["build_s"]) / shard + runs["write_s"] / n
    np.testing.assert_allclose(runs["overhead_share_shard"], over / (over + beauty + labels), **close)
    assert ((runs["labels_share"] > 0) & (runs["labels_share"] < 1)).all()

    dirs = _scene_dirs(out)
    ref_w, ref_h, ref_s = PROFILE.reference
    assert (runs["reference_samples"] == ref_s).all()
    ref = _rgb(dirs[(ref_w, ref_h, ref_s, False)] / "frames" / "000000.exr")
    for r in runs.itertuples(index=False):
        sdir = dirs[(r.width, r.height, r.samples, bool(r.denoise))]
        files = sorted((sdir / "frames").glob("*.exr"))
        assert len(files) == r.frames
        assert r.frame_bytes == int(np.mean([f.stat().st_size for f in files]))
        if (r.width, r.height) == (ref_w, ref_h):
            rgb = _rgb(files[0])
            assert rgb.shape == (r.height, r.width, 3)
            assert r.rmse == pytest.approx(math.sqrt(np.mean((rgb - ref) ** 2)), rel=1e-6)
        else:
            assert math.isnan(r.rmse)

    raw = runs[(runs["width"] == ref_w) & ~runs["denoise"]].set_index("samples")
    # Monte-Carlo error ~ 1/√spp: 64 spp should be ~8× closer to the reference than 1 spp (measured 17×);
    # 3× leaves room for the reference's own noise. Beauty time grows ~linearly (measured 27× from 1 to 64).
    assert raw.loc[64, "rmse"] < raw.loc[1, "rmse"] / 3
    assert raw.loc[64, "beauty_s"] > 4 * raw.loc[1, "beauty_s"]


def test_planning_tables_recomputed(quick, tiny_dataset):
    _, _, out = quick
    df = pd.read_csv(out / "planning.csv")
    summ = pd.read_csv(out / "planning_summary.csv").set_index("arm")
    assert set(df["arm"]) == {"planned", "all"} and (df["wall_s"] > 0).all()
    room = int(df["room"].iloc[0])
    # the planned arm renders what the dataset itself planned for that room (its manifest), the other arm all
    manifest = [json.loads(s) for s in (tiny_dataset / "manifest.jsonl").read_text().splitlines()]
    planned = next(r["passes"] for r in manifest if r["scene_id"] == f"room_{room:04d}")
    assert set(df[df["arm"] == "planned"]["passes"].iloc[0].split()) == set(planned)
    assert set(df[df["arm"] == "all"]["passes"].iloc[0].split()) == set(CHANNELS)
    assert set(planned) < set(CHANNELS)  # the room chosen leaves something out
    for r in df.itertuples(index=False):
        f = out / "scenes" / f"planning_{r.arm}_{r.repeat}" / "frames" / f"{r.frame:06d}.exr"
        assert r.frame_bytes == f.stat().st_size
        assert r.channels == len(_oiio_channels(f)) == sum(CHANNELS[p] for p in r.passes.split())
    for arm, g in df.groupby("arm"):
        s = summ.loc[arm]
        for col in ("labels_s", "beauty_s", "write_s"):
            assert s[col] == pytest.approx(float(np.median(g[col])), rel=1e-9)
        assert s["frame_bytes"] == pytest.approx(g["frame_bytes"].mean(), rel=1e-9)
        assert s["n"] == len(g) == PROFILE.planning_repeats * PROFILE.frames
        assert s["wall_s"] == pytest.approx(g["wall_s"].sum(), rel=1e-9)
        assert s["frame_s"] == pytest.approx(s["labels_s"] + s["beauty_s"] + s["write_s"], rel=1e-9)
    a, p = summ.loc["all"], summ.loc["planned"]
    saved = (a["labels_s"] - p["labels_s"]) + (a["write_s"] - p["write_s"])
    assert p["saved_s"] == pytest.approx(saved, rel=1e-9, abs=1e-12)
    assert p["labels_s_saved_share"] == pytest.approx((a["labels_s"] - p["labels_s"]) / a["labels_s"], rel=1e-9)
    assert p["frame_s_saved_share"] == pytest.approx(saved / a["frame_s"], rel=1e-9, abs=1e-12)
    assert p["frame_bytes_saved_share"] == pytest.approx((a["frame_bytes"] - p["frame_bytes"]) / a["frame_bytes"],
                                                         rel=1e-9)
    assert a["saved_s"] == 0 and p["frame_bytes"] < a["frame_bytes"]  # fewer channels, fewer bytes


def test_report_items_are_the_csv_rows(quick):
    track, _, out = quick
    items = track.report_items(out)
    tables = {t.title: t.frame for t in items if isinstance(t, Table)}
    assert list(tables) == ["Cost per frame", "Targets at 64 spp", "Pass planning", "What planning saved"]
    runs = pd.read_csv(out / "runs.csv")
    plan = pd.read_csv(out / "planning_summary.csv")
    pd.testing.assert_frame_equal(tables["Cost per frame"], runs[list(RUNS_COLUMNS)])
    pd.testing.assert_frame_equal(tables["Pass planning"], plan[list(PLANNING_COLUMNS)])
    saved = tables["What planning saved"]
    pd.testing.assert_frame_equal(saved, plan[plan["arm"] == "planned"][list(saved.columns)].reset_index(drop=True))
    at64 = runs[(runs["samples"] == 64) & ~runs["denoise"]].reset_index(drop=True)
    targets = tables["Targets at 64 spp"]
    assert len(at64) == len(targets) > 0
    numeric = ["width", "height", "samples", "labels_share", "shard_frames", "overhead_share_shard", "wall_s"]
    pd.testing.assert_frame_equal(targets[numeric], at64[numeric])
    assert list(targets[LABELS_COLUMN]) == ["meets" if x <= LABELS_TARGET else "misses" for x in at64["labels_share"]]
    assert list(targets[OVERHEAD_COLUMN]) == ["meets" if x <= OVERHEAD_TARGET else "misses"
                                              for x in at64["overhead_share_shard"]]
    assert [i.path for i in items if isinstance(i, Figure)] == ["render.png"] and (out / "render.png").stat().st_size


def test_rerun_resumes_without_rendering(quick, monkeypatch):
    track, ctx, out = quick
    before = {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("*.json")}
    assert len(before) == len(PROFILE.grid) + 1 + 2 * PROFILE.planning_repeats  # grid + reference + 2 arms
    csv = (out / "runs.csv").read_text()

    def no_worker(cmd):
        raise AssertionError(f"a finished run was rendered again: {cmd}")

    monkeypatch.setattr("bench.tracks.render._run", no_worker)
    track.run(ctx)
    assert {f.name: f.stat().st_mtime_ns for f in (out / "runs").glob("*.json")} == before
    assert (out / "runs.csv").read_text() == csv
