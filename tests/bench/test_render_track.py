"""Render track: the quick profile on the tiny dataset, its numbers recomputed from its CSVs and files.

Independent references: OpenImageIO (not dataformat.exr) reads the EXRs the runs left behind for the RMSE
column and the channel counts; file sizes come from the file system; the channel table is DESIGN.md's,
typed in here; each derived column is recomputed from its definition in the track's docstring; the
report's tables and sentences are parsed back and compared with the CSVs at the digits shown.
Physical checks (can fail on a wrong column): Monte-Carlo error falls with samples per pixel, beauty
time grows with them.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.tracks.base import TrackContext
from bench.tracks.render import LABELS_TARGET, OVERHEAD_TARGET, PROFILES, RenderTrack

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
    assert (runs["frames"] == PROFILE.frames).all() and (runs["wall_s"] > 0).all()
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


def _tables(md: str) -> list[list[list[str]]]:
    """Every Markdown table of ``md`` as [header, row, ...] lists of cell strings (separator dropped)."""
    tables, cur = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            if not re.fullmatch(r"\|(-+\|)+", line.strip()):  # not the |---|---| separator
                cur.append([c.strip() for c in line.strip().strip("|").split(" | ")])
        elif cur:
            tables.append(cur)
            cur = []
    return tables


def _shown(cell: str, value) -> bool:
    """Does a Markdown cell show ``value`` (to the digits it prints)?"""
    if isinstance(value, (bool, np.bool_)):
        return cell == str(bool(value))
    if isinstance(value, str):
        return cell == value
    v = float(value)
    if math.isnan(v):
        return cell == "–"
    mantissa, _, exp = cell.partition("e")
    half_unit = 0.5 * 10.0 ** ((int(exp) if exp else 0) - len(mantissa.partition(".")[2]))  # of the last digit
    return abs(float(cell) - v) <= half_unit * (1 + 1e-9)


def test_report_shows_the_csv_numbers(quick):
    track, _, out = quick
    md = track.report(out)
    runs = pd.read_csv(out / "runs.csv")
    plan = pd.read_csv(out / "planning_summary.csv")
    t_runs, t_plan = _tables(md)
    for table, df in ((t_runs, runs), (t_plan, plan)):
        header, rows = table[0], table[1:]
        assert len(rows) == len(df)
        for cells, (_, row) in zip(rows, df.iterrows()):
            for col, cell in zip(header, cells):
                assert _shown(cell, row[col]), f"{col}: report shows {cell}, CSV has {row[col]}"
    for _, r in runs[(runs["samples"] == 64) & ~runs["denoise"]].iterrows():
        line = next(s for s in md.splitlines() if s.startswith(f"- {r['width']}×{r['height']} at 64 spp"))
        labels_pct, over_pct = map(float, re.findall(r"([\d.]+) %", line))
        assert labels_pct == pytest.approx(100 * r["labels_share"], rel=5e-3)
        assert over_pct == pytest.approx(100 * r["overhead_share_shard"], rel=5e-3)
        verdicts = re.findall(r"(meets|misses) the", line)
        assert verdicts == ["meets" if r["labels_share"] <= LABELS_TARGET else "misses",
                            "meets" if r["overhead_share_shard"] <= OVERHEAD_TARGET else "misses"]
    p = plan.set_index("arm").loc["planned"]
    saved = re.search(r"Planning saved ([-\d.]+) % of the label render, ([-\d.]+) % of the frame time.*? and "
                      r"([-\d.]+) % of the frame's bytes", md)
    for got, col in zip(saved.groups(), ("labels_s_saved_share", "frame_s_saved_share", "frame_bytes_saved_share")):
        assert float(got) == pytest.approx(100 * p[col], rel=5e-3, abs=1e-9)
    assert "![render](render/render.png)" in md and (out / "render.png").stat().st_size > 0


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
