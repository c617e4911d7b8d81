"""Render track: what a frame costs, where the time goes, what pass planning saves.

On one room scene made from the dataset's own definition (``make_scene_spec`` with the render settings
overridden per run through ``dataclasses.replace`` on the definition, so every spec is validated), the
track runs the real worker, one fresh process per run, exactly as ``generator build`` does:

- ``runs.csv`` — one row per (width, height, samples, denoise): wall seconds of the process, the
  worker's own seconds per stage (``build`` = scene realisation, ``beauty``, ``labels``, ``write`` = EXR +
  PNG), ``process_s`` = wall − Σ stages (interpreter start, ``import bpy``, teardown), and
  - ``labels_share`` = labels / (beauty + labels): target ≤ 5 % at 64 spp;
  - ``overhead_share`` = (process + build + write) / wall for a shard of ``frames`` frames, and
    ``overhead_share_shard`` for a shard as long as the dataset's scenes (process and build amortised over
    ``rooms.frames`` frames, write per frame): target ≤ 10 %;
  - ``rmse`` of the beauty (linear RGB) against a ``reference_samples``-spp, denoise-off render of the
    same frame (at the reference size only), so error can be read against seconds per frame.
- ``planning.csv`` — the same scene rendered twice by the worker, each time in a fresh process: once with
  the planned passes, once with every pass of DESIGN.md forced on (``python -m generator.pipeline.worker DIR
  --force-passes ...``, the process that runs ``generator.pipeline.worker.render_scene``); labels seconds, frame
  bytes and channels of each, and what planning saved.
- ``render.png`` — seconds per frame vs spp (beauty, labels) and RMSE vs seconds per frame.

Profiles: "quick" (64×48 and 128×96), "default" (160×120 with denoise on/off and 320×240 with it off, 1–64
spp, a 512-spp reference), "full" (adds 640×480 and 256 spp; for a GPU); run.json records each run's seconds
and ``python -m bench run data/default --profile PROFILE --tracks render`` prints the track's.
Resumable: each finished run is a JSON file under ``runs/`` and is not redone.
Every file is written to a temporary name and moved into place.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.io import read_csv, save_figure, write_csv
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext
from dataformat import layout
from dataformat.atomic import atomic_write_text

LABELS_TARGET = target("render.labels_share").bound
"""Target: label passes' share of a frame's cost at 64 spp at most this (bench/targets.toml)."""
OVERHEAD_TARGET = target("render.overhead_share").bound
"""Target: process start + scene build + EXR write at most this share of frame time (bench/targets.toml)."""


@dataclasses.dataclass(frozen=True)
class RenderProfile:
    grid: tuple[tuple[int, int, int, bool], ...]
    """(width, height, samples, denoise) of each timed run."""
    reference: tuple[int, int, int]
    """(width, height, samples) of the beauty reference (denoise off) for the RMSE column."""
    planning: tuple[int, int, int]
    """(width, height, samples) of the pass-planning comparison."""
    frames: int = 2
    """Camera poses of every spec (the camera path depends on their number, so every run has the same)."""
    timed_frames: int = 1
    """Frames each timed run renders (frame 0 first: the RMSE reads frame 0). The worker times its stages per frame
    (scene build, beauty, labels, write), so one frame separates them already; a second frame at the same settings
    repeated the measurement and doubled the beauty seconds, the track's largest cost."""
    planning_repeats: int = 2
    """Worker processes per arm of the pass-planning comparison (each renders every frame of the spec)."""


def _grid(sizes, samples, denoise=(False, True)):
    return tuple((w, h, s, d) for (w, h) in sizes for s in samples for d in denoise)


PROFILES = {
    "quick": RenderProfile(
        grid=_grid([(64, 48)], (1, 4, 16, 64), (False,)) + _grid([(64, 48)], (4, 16), (True,))
        + _grid([(128, 96)], (4, 16), (False,)),
        reference=(64, 48, 256), planning=(64, 48, 4), frames=2, planning_repeats=1,
    ),
    "default": RenderProfile(
        grid=_grid([(160, 120)], (1, 4, 16, 64)) + _grid([(320, 240)], (4, 16, 64), (False,)),
        reference=(160, 120, 512), planning=(160, 120, 16), frames=2,
    ),
    "full": RenderProfile(
        grid=_grid([(160, 120), (320, 240)], (1, 4, 16, 64, 256)) + _grid([(640, 480)], (16, 64, 256)),
        reference=(320, 240, 4096), planning=(320, 240, 64), frames=3, timed_frames=3,
    ),
}

def _definition(ctx: TrackContext):
    from generator.definition import definition_from_dict

    return definition_from_dict(ctx.dataset_info()["definition"], source=str(ctx.dataset_dir / layout.DATASET_JSON))


def _spec_json(defn, index: int, width: int, height: int, samples: int, denoise: bool, frames: int) -> str:
    """scene.json of room ``index`` of ``defn`` with these render settings and ``frames`` camera poses
    (validated by make_scene_spec; the camera path depends on ``frames``, so every run that is compared
    with another uses the same ``frames``)."""
    from generator import make_scene_spec

    d = dataclasses.replace(
        defn,
        render=dataclasses.replace(defn.render, width=width, height=height, samples=samples, denoise=denoise),
        rooms=dataclasses.replace(defn.rooms, frames=frames),
    )
    return make_scene_spec(d, "room", index).to_json()


def _planning_room(defn, frames: int) -> int:
    """The room (among the first 8) whose planned passes leave the most out, for the planning comparison."""
    from generator import make_scene_spec

    d = dataclasses.replace(defn, rooms=dataclasses.replace(defn.rooms, frames=frames))
    n = min(defn.rooms.count, 8)
    return min(range(n), key=lambda i: (len(make_scene_spec(d, "room", i).passes), i))


def _run(cmd: list[str]) -> tuple[float, list[dict[str, Any]]]:
    """Run a worker command; (wall seconds, FRAME records). Raises RuntimeError with stderr on failure."""
    from generator.pipeline.executors import parse_frame_line, run_worker

    frames: list[dict[str, Any]] = []

    def on_line(line: str) -> None:
        rec = parse_frame_line(line)
        if rec is not None:
            frames.append(rec)

    t = time.perf_counter()
    rc, stderr = run_worker(cmd, on_line)
    wall = time.perf_counter() - t
    if rc != 0:
        raise RuntimeError(f"{' '.join(cmd[:5])}: exit code {rc}\n{stderr}")
    return wall, frames


def _worker_device(ctx: TrackContext) -> str:
    return "gpu" if ctx.device.startswith("cuda") else "cpu"


def _rgb(path: Path) -> np.ndarray:
    from dataformat.exr import read_exr

    ch = read_exr(path)
    return np.stack([ch[c] for c in "RGB"], axis=-1).astype(np.float64)


class RenderTrack(ReportFromItems):
    name = "render"

    def skip_reason(self, ctx: TrackContext) -> str | None:
        if not (ctx.dataset_dir / layout.DATASET_JSON).is_file():
            return f"{ctx.dataset_dir / layout.DATASET_JSON} missing (build the dataset first)"
        if "rooms" not in ctx.dataset_info()["definition"]:
            return "the dataset has no room family (the track renders a room scene)"
        try:
            import bpy  # noqa: F401  (the worker needs it; import here only to check)
        except ImportError as e:
            return f"bpy not importable: {e}"
        return None

    # ------------------------------------------------------------------------------------------- run

    def run(self, ctx: TrackContext) -> None:
        prof = PROFILES[ctx.profile]
        defn = _definition(ctx)
        out = Path(ctx.out_dir)
        (out / "runs").mkdir(parents=True, exist_ok=True)
        device = _worker_device(ctx)

        ref_w, ref_h, ref_s = prof.reference
        ref = self._timed(out, defn, ref_w, ref_h, ref_s, False, prof.frames, 1, device)
        ref_rgb = _rgb(Path(ref["scene_dir"]) / "frames" / "000000.exr")
        rows = []
        for w, h, s, dn in prof.grid:
            r = self._timed(out, defn, w, h, s, dn, prof.frames, prof.timed_frames, device)
            if (w, h) == (ref_w, ref_h):
                diff = _rgb(Path(r["scene_dir"]) / "frames" / "000000.exr") - ref_rgb
                r["rmse"] = float(np.sqrt(np.mean(diff**2)))
            else:
                r["rmse"] = float("nan")
            r["reference_samples"] = ref_s
            rows.append(r)
        runs = pd.DataFrame(rows)
        shard = int(defn.rooms.frames)
        per_frame = runs["frame_s"]
        runs["shard_frames"] = shard
        # Per frame of a ``shard``-frame shard: overhead = (process + build) / shard + write per frame; the
        # frame's whole cost adds beauty + labels (the same split as ``overhead_share``: overhead / everything).
        overhead = (runs["process_s"] + runs["build_s"]) / shard + runs["write_s"] / runs["frames"]
        runs["overhead_share_shard"] = overhead / (overhead + per_frame)
        write_csv(out / "runs.csv", runs.drop(columns=["scene_dir"]))
        planning, summary = self._planning(out, defn, prof, device)
        write_csv(out / "planning.csv", planning)
        write_csv(out / "planning_summary.csv", summary)
        self._plot(out, runs)

    def _timed(
        self, out: Path, defn, w: int, h: int, s: int, dn: bool, spec_frames: int, frames: int, device: str
    ) -> dict:
        """One worker process rendering frames 0..frames−1 of room 0 (a spec of ``spec_frames`` poses)."""
        run_id = f"{w}x{h}_{s}spp_{'dn' if dn else 'raw'}_{frames}of{spec_frames}f"
        done = out / "runs" / f"{run_id}.json"
        if done.is_file():
            return json.loads(done.read_text())
        sdir = out / layout.scene_dir(run_id)
        sdir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(sdir / layout.SCENE_JSON, _spec_json(defn, 0, w, h, s, dn, spec_frames))
        cmd = [sys.executable, "-m", "generator.pipeline.worker", str(sdir), "--frames", *map(str, range(frames)),
               "--device", device]
        wall, recs = _run(cmd)
        st = {k: sum(float(r["seconds"].get(k, 0.0)) for r in recs) for k in ("build", "beauty", "labels", "write")}
        n = len(recs)
        row = {
            "width": w, "height": h, "samples": s, "denoise": dn, "frames": n, "wall_s": wall,
            "process_s": wall - sum(st.values()), "build_s": st["build"], "beauty_s": st["beauty"] / n,
            "labels_s": st["labels"] / n, "write_s": st["write"], "frame_s": (st["beauty"] + st["labels"]) / n,
            "labels_share": st["labels"] / max(st["beauty"] + st["labels"], 1e-12),
            "overhead_share": (wall - st["beauty"] - st["labels"]) / wall,
            "frame_bytes": int(np.mean([(sdir / r["file"]).stat().st_size for r in recs])),
            "scene_dir": str(sdir),
        }
        atomic_write_text(done, json.dumps(row))  # the run counts as done only once whole
        return row

    def _planning(self, out: Path, defn, prof: RenderProfile, device: str) -> tuple[pd.DataFrame, pd.DataFrame]:
        """(one row per repeat × arm × frame, one summary row per arm with medians and what planning saved)."""
        from dataformat import ALL_PASSES, read_exr

        w, h, s = prof.planning
        index = _planning_room(defn, prof.frames)
        spec_json = _spec_json(defn, index, w, h, s, False, prof.frames)
        planned = json.loads(spec_json)["passes"]
        rows = []
        # Interleaved repeats (planned, all, planned, all, …): the machine's load drifts; medians compare.
        for rep in range(prof.planning_repeats):
            for arm, passes in (("planned", planned), ("all", list(ALL_PASSES))):
                done = out / "runs" / f"planning_{arm}_{rep}.json"
                if done.is_file():
                    rows += json.loads(done.read_text())
                    continue
                sdir = out / layout.scene_dir(f"planning_{arm}_{rep}")
                sdir.mkdir(parents=True, exist_ok=True)
                atomic_write_text(sdir / layout.SCENE_JSON, spec_json)
                force = [] if arm == "planned" else ["--force-passes", *passes]
                wall, recs = _run([sys.executable, "-m", "generator.pipeline.worker", str(sdir), *force,
                                   "--device", device])
                new = [{
                    "arm": arm, "repeat": rep, "room": index, "frame": int(r["frame"]), "width": w, "height": h,
                    "samples": s, "passes": " ".join(r["passes"]), "channels": len(read_exr(sdir / r["file"])),
                    "labels_s": float(r["seconds"]["labels"]), "beauty_s": float(r["seconds"].get("beauty", 0.0)),
                    "write_s": float(r["seconds"]["write"]), "frame_bytes": (sdir / r["file"]).stat().st_size,
                    "wall_s": wall / len(recs),
                } for r in recs]
                atomic_write_text(done, json.dumps(new))
                rows += new
        df = pd.DataFrame(rows)
        summ = df.groupby("arm", sort=False).agg(
            room=("room", "first"), passes=("passes", "first"), channels=("channels", "first"),
            labels_s=("labels_s", "median"), beauty_s=("beauty_s", "median"), write_s=("write_s", "median"),
            frame_bytes=("frame_bytes", "mean"), n=("labels_s", "size"), wall_s=("wall_s", "sum"),
        ).reset_index()
        summ["frame_s"] = summ["labels_s"] + summ["beauty_s"] + summ["write_s"]
        a = summ.set_index("arm").loc["all"]
        # Planning changes the labels and the write, not the beauty render: the time saved is Δlabels + Δwrite
        # (the beauty medians of the two arms differ only by noise), as a share of the all-passes frame.
        summ["saved_s"] = (a["labels_s"] - summ["labels_s"]) + (a["write_s"] - summ["write_s"])
        summ["labels_s_saved_share"] = (a["labels_s"] - summ["labels_s"]) / a["labels_s"]
        summ["frame_s_saved_share"] = summ["saved_s"] / a["frame_s"]
        summ["frame_bytes_saved_share"] = (a["frame_bytes"] - summ["frame_bytes"]) / a["frame_bytes"]
        return df, summ

    def _plot(self, out: Path, runs: pd.DataFrame) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
        raw = runs[~runs["denoise"]]
        for (w, h), g in raw.groupby(["width", "height"]):
            ax1.plot(g["samples"], g["beauty_s"], "o-", label=f"beauty {w}×{h}")
            ax1.plot(g["samples"], g["labels_s"], "s--", label=f"labels {w}×{h}")
        ax1.set(xscale="log", yscale="log", xlabel="samples per pixel", ylabel="seconds per frame",
                title="cost per frame (denoise off)")
        ax1.legend(fontsize=7)
        rm = runs[np.isfinite(runs["rmse"])]
        for dn, g in rm.groupby("denoise"):
            ax2.plot(g["frame_s"], g["rmse"], "o-", label=f"denoise {'on' if dn else 'off'}")
            for _, r in g.iterrows():
                ax2.annotate(f"{int(r['samples'])}", (r["frame_s"], r["rmse"]), fontsize=7)
        ax2.set(xscale="log", yscale="log", xlabel="seconds per frame (beauty + labels)",
                ylabel="RMSE vs reference (linear RGB)", title="error vs time")
        ax2.legend(fontsize=7)
        from matplotlib.ticker import NullFormatter

        for ax in (ax1, ax2):
            ax.xaxis.set_minor_formatter(NullFormatter())
        fig.tight_layout()
        save_figure(fig, out / "render.png", dpi=110)

    # ------------------------------------------------------------------------------------------- report

    def report_items(self, out_dir: Path) -> list[Table | Figure | str]:
        """The runs table, the 64-spp rows against the targets (verdicts as text), the pass-planning table and
        what planning saved, and the plot; every number a row of runs.csv or planning_summary.csv."""
        out_dir = Path(out_dir)
        runs = read_csv(out_dir / "runs.csv")
        plan = read_csv(out_dir / "planning_summary.csv")
        at64 = runs[(runs["samples"] == 64) & (~runs["denoise"])].reset_index(drop=True)
        targets = at64[["width", "height", "samples", "labels_share"]].copy()
        targets[LABELS_COLUMN] = [verdict(x, LABELS_TARGET) for x in at64["labels_share"]]
        targets[["shard_frames", "overhead_share_shard"]] = at64[["shard_frames", "overhead_share_shard"]]
        targets[OVERHEAD_COLUMN] = [verdict(x, OVERHEAD_TARGET) for x in at64["overhead_share_shard"]]
        targets["wall_s"] = at64["wall_s"]
        planned = plan[plan["arm"] == "planned"].reset_index(drop=True)
        p = planned.iloc[0]
        return [
            "One room of the dataset's definition rendered by the real worker (one fresh process per run). "
            "Seconds per frame are the worker's own stage timings; process = wall − stages. Labels share = "
            "labels / (beauty + labels); overhead share = (process + scene build + write) / wall, for the run's "
            f"{int(runs['frames'].iloc[0])} frames and amortised over a shard of {int(runs['shard_frames'].iloc[0])} "
            f"frames (the dataset's scenes). Targets: labels ≤ {LABELS_TARGET:.0%} at 64 spp, overhead ≤ "
            f"{OVERHEAD_TARGET:.0%}. RMSE of linear RGB against a {int(runs['reference_samples'].iloc[0])}-spp "
            "render (denoise off) at the reference size.",
            Table(runs[list(RUNS_COLUMNS)].reset_index(drop=True), title="Cost per frame"),
            Table(targets, title="Targets at 64 spp",
                  caption=f"The runs at 64 spp with denoise off: labels share against the {LABELS_TARGET:.0%} "
                          f"target, overhead per frame of a shard as long as the dataset's scenes against the "
                          f"{OVERHEAD_TARGET:.0%} target."),
            Table(plan[list(PLANNING_COLUMNS)].reset_index(drop=True), title="Pass planning",
                  caption=f"Measured on room {int(p['room'])} (the one of the first rooms whose plan leaves out the "
                          "most): the same frames rendered with its planned passes and with every pass forced on; "
                          f"medians over {int(p['n'])} frames per arm."),
            Table(planned[["arm", "room", "n", "labels_s_saved_share", "frame_s_saved_share",
                           "frame_bytes_saved_share", "wall_s"]], title="What planning saved",
                  caption="Shares of the all-passes arm saved by planning on this room: of the label render, of the "
                          "frame time (labels + write; the beauty is the same) and of the frame's bytes (flat "
                          "swatches, which skip beauty and depth altogether, are estimated in dataset.json's "
                          "pass_planning)."),
            Figure("render.png", "render"),
        ]


RUNS_COLUMNS = ("width", "height", "samples", "denoise", "beauty_s", "labels_s", "labels_share", "process_s",
                "build_s", "write_s", "overhead_share", "overhead_share_shard", "rmse", "frame_bytes", "wall_s")
"""Columns of runs.csv in the report's "Cost per frame" table."""
PLANNING_COLUMNS = ("arm", "passes", "channels", "labels_s", "beauty_s", "write_s", "frame_s", "frame_bytes",
                    "saved_s", "labels_s_saved_share", "frame_s_saved_share", "frame_bytes_saved_share", "wall_s")
"""Columns of planning_summary.csv in the report's "Pass planning" table."""
LABELS_COLUMN = target("render.labels_share").text
OVERHEAD_COLUMN = target("render.overhead_share").text
"""Verdict columns of the "Targets at 64 spp" table ("meets" / "misses")."""


def verdict(share: float, target: float) -> str:
    """"meets" if ``share`` ≤ ``target``, else "misses" (a NaN share misses)."""
    return "meets" if share <= target else "misses"
