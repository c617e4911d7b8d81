"""Scan2Material track (thesis ch. 5): per-point materials of rooms never seen in training, with the fusion ablation.

Data: the dataset's rooms (depth and material passes), split by room through the manifest's ``split``: trained on
the "train" rooms, the checkpoint chosen on the "val" rooms (mean SSIM, evaluated every ``eval_every`` steps), scored
once on the "test" rooms. Without test rooms (the ``tiny`` set) the val rooms are scored and nothing is chosen (the
last step is kept): a smoke run, said in notes.json and the report.

Scoring (:mod:`method.train.scan2material`, "Held-out evaluation"): every frame of a held-out room is fused once
(ground-truth poses, FusionConfig defaults: the models' own fusion); each pixel gets the map point the fusion's own
association picks for it; a row's per-point prediction is written back through that index into every frame and
scored per map (normal, diffuse, roughness, specular) with :func:`method.metrics.map_ssim` against the frame's
label passes, plus the per-point MAE against the fused truth. Emitter pixels and pixels no point covers are
excluded from every row alike and counted (coverage.csv). Normals are geometry (fused for fused rows, the frame's
own vertex normals otherwise), not a network output.

Rows (``model, fusion, loss``):

- ``constant`` (0.5 everywhere), ``train_mean`` (each value's mean over the train rooms' depth pixels): fusion none;
- ``unet_pixel, none, L_R``: the per-frame network — the same U-Net, then a per-pixel decoder (PointMLP with at
  least PVConv's parameters) on each frame alone;
- ``unet_pvconv, max, {L1, L_R, L_DR, L_IR}``: the thesis's model (U-Net → ∇PointFusion max → PVConv) under the four
  losses of :data:`method.train.scan2material.S2M_LOSSES` (L1 on the values, the reflection loss of §5.3, its
  disentangled and integrated variants);
- ``unet_pvconv, mean, L_R``: mean fusion of the embeddings; ``unet_mlp, max, L_R``: PVConv replaced by the per-point
  MLP (how much the 3-D context adds).

Statistics: a summary cell is the mean over seeds × test rooms with the crossed two-factor 95 % interval
(:func:`method.metrics.intervals.crossed_interval`; baselines are deterministic: one-way over rooms). A claim
"A > B on map m" is the paired difference over seeds × test rooms, the same interval, its two-sided p-value
(:func:`method.metrics.intervals.p_value`) Holm-corrected (:func:`method.metrics.intervals.holm`) over the
claims of :data:`CLAIMS`; its verdict is ``supports`` / ``contradicts`` only where p_holm < 0.05 (so the interval
excludes 0) and both rows are past train_mean on that map (their own paired interval against train_mean lies
above 0), else ``inconclusive``.

Files (ctx.out_dir, written atomically): ``scores.csv`` (model, fusion, loss, seed, room, metric, map, value,
wall_s), ``summary.csv`` (model, fusion, loss, map, ssim_mean, ci95_low, ci95_high, n_seeds, n_rooms, wall_s;
DESIGN.md), ``errors.csv`` (the same for the per-point MAE), ``claims.csv`` (claim, better, other, map, verdict, diff,
ci95_low, ci95_high, p_holm, better_past_train_mean, other_past_train_mean, wall_s), ``runs.csv`` (model, fusion,
loss, seed, steps, chosen_step, val_ssim, train_s, params, peak_mem_mb, mem_per_frame_mb, wall_s), ``coverage.csv``,
``target.csv`` (the best fused row against train_mean and the per-frame network), ``notes.json``,
``test_frame.png``; runs/ holds each run's checkpoint, chosen weights and scores (a rerun resumes).
"""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.io import read_csv, save_figure, write_csv, write_json
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext

MAPS = ("normal", "diffuse", "roughness", "specular")
"""The SSIM maps (method.metrics.MAP_NAMES order)."""
LOSSES = {"L1": "l1", "L_R": "reflection", "L_DR": "disentangled", "L_IR": "integrated"}
"""Row loss name -> Scan2Material task loss."""
BASELINES = (("constant", "none", "none"), ("train_mean", "none", "none"))
TRAINED = (  # (model, fusion, loss)
    ("unet_pixel", "none", "L_R"),
    ("unet_pvconv", "max", "L1"),
    ("unet_pvconv", "max", "L_R"),
    ("unet_pvconv", "max", "L_DR"),
    ("unet_pvconv", "max", "L_IR"),
    ("unet_pvconv", "mean", "L_R"),
    ("unet_mlp", "max", "L_R"),
)
HEAD = {"unet_pixel": "mlp", "unet_pvconv": "pvconv", "unet_mlp": "mlp"}
THESIS = ("unet_pvconv", "max", "L_R")
NO_FUSION = ("unet_pixel", "none", "L_R")
CLAIMS = (  # (claim, better row, other row, map)
    ("max fusion > no fusion (specular)", THESIS, NO_FUSION, "specular"),
    ("max fusion > no fusion (roughness)", THESIS, NO_FUSION, "roughness"),
    ("PVConv > per-point MLP (mean)", THESIS, ("unet_mlp", "max", "L_R"), "mean"),
    ("reflection loss > L1 (mean)", THESIS, ("unet_pvconv", "max", "L1"), "mean"),
)
ALPHA = target("claims.significance").bound
"""A verdict other than inconclusive needs p_holm below this (bench/targets.toml)."""
SUMMARY_COLUMNS = ["model", "fusion", "loss", "map", "ssim_mean", "ci95_low", "ci95_high", "n_seeds", "n_rooms",
                   "wall_s"]
ERROR_COLUMNS = ["model", "fusion", "loss", "map", "mae_mean", "ci95_low", "ci95_high", "n_seeds", "n_rooms",
                 "wall_s"]
CLAIM_COLUMNS = ["claim", "better", "other", "map", "verdict", "diff", "ci95_low", "ci95_high", "p_holm",
                 "better_past_train_mean", "other_past_train_mean", "wall_s"]
RUN_COLUMNS = ["model", "fusion", "loss", "seed", "steps", "chosen_step", "val_ssim", "train_s", "params",
               "peak_mem_mb", "mem_per_frame_mb", "wall_s"]


def row_label(row: tuple[str, str, str]) -> str:
    """"model/fusion/loss" (claims.csv's better/other)."""
    return "/".join(row)


@dataclasses.dataclass(frozen=True)
class S2MProfile:
    """Sizes of one profile."""

    seeds: tuple[int, ...]
    steps: int
    """Optimiser steps per run (equal for every row)."""
    eval_every: int
    """Score the val rooms every this many steps (and at the end); the best is kept."""
    stride: int = 2
    """Pixel subsampling of the frames (1: the dataset's resolution)."""
    frames: int = 4
    """Frames per training window (thesis §5.5: 4)."""
    eval_frames: int | None = None
    """Frames fused per held-out room (None: all of them)."""
    unet: tuple[int, ...] = (8, 16)
    embedding: int = 8
    pv: tuple[int, ...] = (16, 16)
    resolutions: tuple[int, ...] = (8, 4)
    lr: float = 1e-3
    rows: tuple[tuple[str, str, str], ...] = TRAINED
    max_train_rooms: int | None = None
    max_val_rooms: int | None = None
    max_test_rooms: int | None = None
    workers: int = 1
    """Runs trained at once (one process each, ``threads`` torch threads per process)."""
    threads: int | None = 1
    """torch CPU threads per run (None: torch's default)."""


PROFILES = {
    "quick": S2MProfile(seeds=(0, 1), steps=4, eval_every=2, frames=2, eval_frames=2, unet=(4, 8), embedding=4,
                        pv=(8, 8), resolutions=(4, 4), max_val_rooms=1, max_test_rooms=2),
    # Budgets from `python -m bench.tracks.scan2material --hw 60 80 --profile default` (and --hw 120 160 --profile
    # paper) on a shared 2-core machine at load 5–6: a training step takes 0.04–0.13 s at 80×60 (mean 0.084 s over
    # the 7 rows) and 0.13–0.40 s at 160×120 (mean 0.27 s), a held-out room of 8 frames 0.2 s / 0.7–1.4 s to fuse,
    # predict and score. default: 14 runs × 300 steps ≈ 350 CPU-s + evaluation, ~3–4 min with 2 workers.
    "default": S2MProfile(seeds=(0, 1), steps=300, eval_every=100, max_val_rooms=4, workers=2),
    # the `scan` set (40 rooms × 8 frames at 160×120) at half resolution (80×60), 3 seeds: 21 runs × 1000 steps ≈
    # 1,800 CPU-s at that load + evaluation, ~25 min with 2 workers on a quiet machine (≤ 100 min; steps from
    # `python -m bench.tracks.scan2material --hw 60 80 --profile paper`). At full resolution a step of the per-pixel
    # row took 2.4 s on the machine shared by 8 jobs (`... --hw 120 160 --profile paper`; 1200 steps × 21 runs would
    # be hours): the full resolution is the `full` profile's.
    "paper": S2MProfile(seeds=(0, 1, 2), steps=1000, eval_every=250, max_val_rooms=4, workers=2),
    # a GPU: the thesis's sequence length (4), the dataset's full resolution, wider networks
    "full": S2MProfile(seeds=(0, 1, 2), steps=30_000, eval_every=2_000, stride=1, unet=(16, 32, 64), embedding=32,
                       pv=(64, 64), resolutions=(32, 16), lr=2e-4, threads=None),
}


def room_splits(root: Path) -> dict[str, list[str]]:
    """{split: room ids} of the rooms with depth and a material pass in every frame (the manifest's passes)."""
    from method.io.dataset import read_records

    passes: dict[tuple[str, str], set[str]] = {}
    for rec in read_records(root):
        if rec.family != "room":
            continue
        key = (rec.split, rec.scene_id)
        passes[key] = passes.get(key, set(rec.passes)) & set(rec.passes)
    out: dict[str, list[str]] = {}
    for (split, sid), p in sorted(passes.items()):
        if "depth" in p and p & {"diffuse", "specular", "roughness"}:
            out.setdefault(split, []).append(sid)
    return out


def choose_splits(splits: dict[str, list[str]], prof: S2MProfile) -> tuple[list[str], list[str], list[str], str]:
    """(train, val, test ids, mode): mode "held_out" (train → val → test), "no_val" (test rooms but no val: the
    last step is kept), or "smoke" (no test rooms: the val rooms are scored, nothing is chosen)."""
    train = splits.get("train", [])[: prof.max_train_rooms]
    val = splits.get("val", [])[: prof.max_val_rooms]
    test = splits.get("test", [])[: prof.max_test_rooms]
    if test:
        return train, val, test, "held_out" if val else "no_val"
    return train, [], splits.get("val", [])[: prof.max_test_rooms], "smoke"


# ---------------------------------------------------------------------------------------------- runs
_CACHE: dict[tuple, Any] = {}
"""Per process: loaded sequences and fused rooms (workers load them once)."""


def _data(dataset: str, ids: tuple[str, ...], stride: int, eval_frames: int | None, fuse: bool):
    key = (dataset, ids, stride, eval_frames, fuse)
    if key not in _CACHE:
        from method.train.scan2material import fuse_room, load_sequences

        seqs = load_sequences(dataset, list(ids), stride)
        _CACHE[key] = [fuse_room(s, eval_frames) for s in seqs] if fuse else seqs
    return _CACHE[key]


def _task_config(prof: S2MProfile, row: tuple[str, str, str], frames: int):
    from method.nets import Scan2MaterialConfig
    from method.train.scan2material import Scan2MaterialTaskConfig

    model, fusion, loss = row
    net = Scan2MaterialConfig(unet_widths=prof.unet, embedding=prof.embedding, pv_widths=prof.pv,
                              pv_resolutions=prof.resolutions, head_width=2 * prof.pv[-1])
    return Scan2MaterialTaskConfig(loss=LOSSES[loss], frames=frames, stride=prof.stride, net=net, fusion=fusion,
                                   head=HEAD[model])


def _tidy(scores: list[dict[str, float]], rooms: list[str], row, seed: int, wall_s: float) -> pd.DataFrame:
    out = []
    for room, s in zip(rooms, scores):
        for key, v in s.items():
            metric, m = key.split("_", 1)
            out.append({"model": row[0], "fusion": row[1], "loss": row[2], "seed": seed, "room": room,
                        "metric": metric, "map": m, "value": v})
    df = pd.DataFrame(out)
    df["wall_s"] = wall_s / max(len(df), 1)  # each row's share of the scoring time
    return df


def _mean_ssim(model, rooms) -> float:
    from method.train.scan2material import network_pixels, score_room

    return sum(score_room(r, network_pixels(model, r))["ssim_mean"] for r in rooms) / len(rooms)


def _save(path: Path, obj) -> None:
    """torch.save, atomically (a temporary name, then a rename)."""
    import torch

    from dataformat.atomic import atomic_path

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def _training_memory(task, model, device, frames: int) -> tuple[float, float]:
    """(peak MiB, MiB per frame) of one training step — forward and backward of one window of ``frames`` frames:
    the tensor bytes held at the peak beyond what was allocated before the step (weights, optimiser state;
    :func:`method.train.memory.peak_bytes`: the allocator's count on CUDA, profiler events on the CPU), and that
    divided by the frames."""
    from method.train.loop import step_generator
    from method.train.memory import peak_bytes

    model.train()
    model.zero_grad(set_to_none=True)
    peak = peak_bytes(lambda: task.loss(model, step_generator(0, 0), device).backward(), device)
    model.zero_grad(set_to_none=True)
    model.eval()
    return peak / 2**20, peak / 2**20 / frames


def run_job(job: dict) -> dict:
    """Train one (row, seed), choose on val, score the test rooms; resumable. Returns its runs.csv row."""
    import torch

    from method.train.loop import LoopConfig, train
    from method.train.scan2material import Scan2MaterialTask, network_pixels, score_room

    prof = S2MProfile(**job["profile"])
    if prof.threads is not None:
        torch.set_num_threads(prof.threads)
    out = Path(job["out_dir"])
    done = out / "final.json"
    if done.is_file() and (out / "scores.csv").is_file():
        return json.loads(done.read_text())
    t0 = time.perf_counter()
    row, seed = tuple(job["row"]), job["seed"]
    train_seq = _data(job["dataset"], tuple(job["train"]), prof.stride, None, False)
    val_rooms = _data(job["dataset"], tuple(job["val"]), prof.stride, prof.eval_frames, True) if job["val"] else []
    test_rooms = _data(job["dataset"], tuple(job["test"]), prof.stride, prof.eval_frames, True)
    task = Scan2MaterialTask(_task_config(prof, row, job["frames"]), train_seq, source={"dataset": job["dataset"]})
    device = torch.device(job["device"])
    best = {"score": -float("inf")}
    best_path = out / "chosen.pt"
    out.mkdir(parents=True, exist_ok=True)

    def evaluate(model):
        if not val_rooms:
            return {}
        s = _mean_ssim(model, val_rooms)
        if s > best["score"]:  # the best weights so far, on disk
            best["score"] = s
            _save(best_path, {"model": model.state_dict(), "score": s})
        return {"val_ssim": s}

    loop = LoopConfig(seed=job["loop_seed"], steps=prof.steps, lr=prof.lr, checkpoint_every=max(prof.eval_every, 1),
                      eval_every=prof.eval_every, device=job["device"])
    res = train(task, loop, out, evaluate=evaluate)
    model = res.model
    peak, per_frame = _training_memory(task, model, device, job["frames"])
    chosen_step, val_ssim = res.steps, float("nan")
    if val_rooms and len(res.evals) and "val_ssim" in res.evals:
        i = int(res.evals["val_ssim"].to_numpy().argmax())
        chosen_step, val_ssim = int(res.evals["step"].iloc[i]), float(res.evals["val_ssim"].iloc[i])
        if best_path.is_file():
            saved = torch.load(best_path, map_location=device, weights_only=False)
            if abs(saved["score"] - val_ssim) < 1e-12:  # the file holds exactly the chosen evaluation
                model.load_state_dict(saved["model"])
            else:  # an older file (a resumed run overwrote it with a later, lower score): keep the last weights
                chosen_step, val_ssim = res.steps, float(res.evals["val_ssim"].iloc[-1])
    t1 = time.perf_counter()
    scores = []
    for i, room in enumerate(test_rooms):
        pix = network_pixels(model, room)
        scores.append(score_room(room, pix))
        if i == 0 and seed == min(prof.seeds):  # the figure's frame: frame 0 of the first test room
            _save(out / "test_frame.pt", {k: v[0].cpu() for k, v in pix.items()})
    tidy = _tidy(scores, [r.scene_id for r in test_rooms], row, seed, time.perf_counter() - t1)
    write_csv(out / "scores.csv", tidy)
    result = {"model": row[0], "fusion": row[1], "loss": row[2], "seed": seed, "steps": res.steps,
              "chosen_step": chosen_step, "val_ssim": val_ssim, "train_s": res.train_s,
              "params": sum(p.numel() for p in model.parameters()), "peak_mem_mb": peak,
              "mem_per_frame_mb": per_frame, "wall_s": time.perf_counter() - t0}
    write_json(done, {k: (None if isinstance(v, float) and v != v else v) for k, v in result.items()})
    print(f"scan2material: {row_label(row)} seed {seed}: {res.steps} steps (chosen {chosen_step}), test mean SSIM "
          f"{tidy[(tidy['metric'] == 'ssim') & (tidy['map'] == 'mean')]['value'].mean():.3f}", flush=True)
    return result


# ---------------------------------------------------------------------------------------------- statistics
def _rows_of(df: pd.DataFrame):
    return list(dict.fromkeys(zip(df["model"], df["fusion"], df["loss"])))


def _pivot(scores: pd.DataFrame, row, metric: str, m: str) -> pd.DataFrame:
    s = scores[(scores["model"] == row[0]) & (scores["fusion"] == row[1]) & (scores["loss"] == row[2])
               & (scores["metric"] == metric) & (scores["map"] == m)]
    return s.pivot_table(index="seed", columns="room", values="value")


def summarize(scores: pd.DataFrame, wall: dict, metric: str = "ssim") -> pd.DataFrame:
    """summary.csv (metric "ssim") or errors.csv ("mae"): per row and map the mean over seeds × rooms with the
    crossed 95 % interval; ``wall`` {(model, fusion, loss): seconds}."""
    from method.metrics.intervals import crossed_interval

    value = "ssim_mean" if metric == "ssim" else "mae_mean"
    rows = []
    for row in _rows_of(scores):
        for m in dict.fromkeys(scores[scores["metric"] == metric]["map"]):
            p = _pivot(scores, row, metric, m)
            if p.empty:
                continue
            iv = crossed_interval(p.to_numpy())
            rows.append({"model": row[0], "fusion": row[1], "loss": row[2], "map": m, value: iv.mean,
                         "ci95_low": iv.low, "ci95_high": iv.high, "n_seeds": p.shape[0], "n_rooms": p.shape[1],
                         "wall_s": float(wall.get(row, float("nan")))})
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS if metric == "ssim" else ERROR_COLUMNS)


def paired(scores: pd.DataFrame, better, other, m: str, metric: str = "ssim"):
    """Crossed interval of better − other on map ``m`` over seeds × rooms (None where a side is missing); a
    deterministic row (one seed) is paired with every seed of the other."""
    from method.metrics.intervals import crossed_interval

    a, b = _pivot(scores, better, metric, m), _pivot(scores, other, metric, m)
    if a.empty or b.empty:
        return None
    rooms = sorted(set(a.columns) & set(b.columns))
    a, b = a[rooms], b[rooms]
    if len(a) > 1 and len(b) > 1:
        seeds = sorted(set(a.index) & set(b.index))
        a, b = a.loc[seeds], b.loc[seeds]
    return crossed_interval(a.to_numpy() - b.to_numpy())


def wide_table(summary: pd.DataFrame) -> pd.DataFrame:
    """table.csv: one row per (model, fusion, loss) with the mean SSIM per map, n_seeds, n_rooms and wall_s."""
    rows = []
    for row in _rows_of(summary):
        g = summary[(summary["model"] == row[0]) & (summary["fusion"] == row[1]) & (summary["loss"] == row[2])]
        g = g.set_index("map")
        rows.append({"model": row[0], "fusion": row[1], "loss": row[2],
                     **{m: float(g.loc[m, "ssim_mean"]) for m in (*MAPS, "mean") if m in g.index},
                     "n_seeds": int(g["n_seeds"].iloc[0]), "n_rooms": int(g["n_rooms"].iloc[0]),
                     "wall_s": float(g["wall_s"].iloc[0])})
    return pd.DataFrame(rows)


def claims_table(scores: pd.DataFrame, wall: dict) -> pd.DataFrame:
    """claims.csv for :data:`CLAIMS` (module docstring: Holm over the family, gated on train_mean)."""
    import math

    from method.metrics.intervals import holm, p_value

    base = ("train_mean", "none", "none")
    specs, ivs = [], []
    for claim, better, other, m in CLAIMS:
        iv = paired(scores, better, other, m)
        if iv is not None:
            specs.append((claim, better, other, m))
            ivs.append(iv)
    p_holm = holm([p_value(iv) for iv in ivs]) if ivs else []
    rows = []
    for (claim, better, other, m), iv, p in zip(specs, ivs, p_holm):
        past = []
        for r in (better, other):
            gate = paired(scores, r, base, m)
            past.append(bool(gate is not None and gate.low > 0))
        verdict = "inconclusive"
        if all(past) and p < ALPHA and not math.isnan(p):
            verdict = "supports" if iv.low > 0 else "contradicts" if iv.high < 0 else "inconclusive"
        rows.append({"claim": claim, "better": row_label(better), "other": row_label(other), "map": m,
                     "verdict": verdict, "diff": iv.mean, "ci95_low": iv.low, "ci95_high": iv.high, "p_holm": p,
                     "better_past_train_mean": past[0], "other_past_train_mean": past[1],
                     "wall_s": float(wall.get(better, 0.0) + wall.get(other, 0.0))})
    return pd.DataFrame(rows, columns=CLAIM_COLUMNS)


def target_table(scores: pd.DataFrame, summary: pd.DataFrame, wall: dict) -> pd.DataFrame:
    """target.csv: the best fused row (highest mean SSIM) against train_mean and against the per-frame network on
    the mean SSIM, each with its paired seed × room interval and :func:`method.metrics.intervals.verdict` (chosen
    after the fact, so not part of the Holm family; the interval does not account for the choice)."""
    from method.metrics.intervals import verdict

    mean = summary[(summary["map"] == "mean") & (summary["fusion"] != "none")]
    if mean.empty:
        return pd.DataFrame(columns=["target", "better", "other", "map", "verdict", "diff", "ci95_low", "ci95_high",
                                     "wall_s"])
    b = mean.loc[mean["ssim_mean"].idxmax()]
    best = (b["model"], b["fusion"], b["loss"])
    rows = []
    for name, other in (("best fused row > train_mean", ("train_mean", "none", "none")),
                        ("best fused row > no fusion", NO_FUSION)):
        iv = paired(scores, best, other, "mean")
        if iv is None:
            continue
        rows.append({"target": name, "better": row_label(best), "other": row_label(other), "map": "mean",
                     "verdict": verdict(iv), "diff": iv.mean, "ci95_low": iv.low, "ci95_high": iv.high,
                     "wall_s": float(wall.get(best, 0.0) + wall.get(other, 0.0))})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------- the track
class Scan2MaterialTrack(ReportFromItems):
    name = "scan2material"
    sources = ("method.train.scan2material", "method.nets", "method.metrics", "method.fusion", "method.material")

    def skip_reason(self, ctx: TrackContext) -> str | None:
        splits = room_splits(ctx.dataset_dir)
        if splits.get("train") and (splits.get("test") or splits.get("val")):
            return None
        return ("needs rooms with depth and material passes in the train split and in the test (or val) split; "
                f"rooms by split: {splits}")

    def run(self, ctx: TrackContext) -> None:
        import torch

        prof = PROFILES[ctx.profile]
        before = torch.get_num_threads()
        if prof.threads is not None:
            torch.set_num_threads(prof.threads)
        try:
            self._run(ctx, prof)
        finally:
            torch.set_num_threads(before)

    def _run(self, ctx: TrackContext, prof: S2MProfile) -> None:
        import torch

        from method.train.scan2material import baseline_pixels, coverage_counts, score_room, train_mean_values

        t_start = time.perf_counter()
        out = Path(ctx.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        dataset = str(ctx.dataset_dir)
        train_ids, val_ids, test_ids, mode = choose_splits(room_splits(ctx.dataset_dir), prof)
        train_seq = _data(dataset, tuple(train_ids), prof.stride, None, False)
        test_rooms = _data(dataset, tuple(test_ids), prof.stride, prof.eval_frames, True)
        frames = min(prof.frames, min(s.num_frames for s in train_seq))
        H, W = train_seq[0].rgb.shape[2:4]
        notes: dict[str, Any] = {"profile": dataclasses.asdict(prof), "mode": mode, "train": train_ids, "val": val_ids,
                                 "test": test_ids, "frames": frames, "image_hw": [H, W], "device": ctx.device,
                                 "eval_frames": [r.index.shape[0] for r in test_rooms]}
        write_json(out / "notes.json", notes)

        # coverage and the two baselines (deterministic: one "seed")
        t0 = time.perf_counter()
        cov = pd.DataFrame([{"room": r.scene_id, **c} for r in test_rooms for c in coverage_counts(r)])
        cov["wall_s"] = (time.perf_counter() - t0) / max(len(cov), 1)
        write_csv(out / "coverage.csv", cov)
        frames_out, wall = [], {}
        means = {k: v.float() for k, v in train_mean_values(train_seq).items()}
        consts = {"constant": {k: torch.full_like(v, 0.5) for k, v in means.items()}, "train_mean": means}
        for row in BASELINES:
            t = time.perf_counter()
            scores = [score_room(r, baseline_pixels(r, consts[row[0]])) for r in test_rooms]
            wall[row] = time.perf_counter() - t
            frames_out.append(_tidy(scores, test_ids, row, 0, wall[row]))

        base = {"profile": dataclasses.asdict(prof), "dataset": dataset, "device": ctx.device, "train": train_ids,
                "val": val_ids, "test": test_ids, "frames": frames}
        jobs = [{**base, "row": list(row), "seed": seed, "loop_seed": ctx.seed * 1000 + seed,
                 "out_dir": str(out / "runs" / "_".join(row) / f"seed{seed}")}
                for row in prof.rows for seed in prof.seeds]
        if prof.workers > 1 and len(jobs) > 1:
            import multiprocessing as mp

            with ProcessPoolExecutor(max_workers=prof.workers, mp_context=mp.get_context("spawn")) as pool:
                runs = list(pool.map(run_job, jobs))
        else:
            runs = [run_job(j) for j in jobs]
        runs_df = pd.DataFrame(runs, columns=RUN_COLUMNS)
        for row, g in runs_df.groupby(["model", "fusion", "loss"], sort=False):
            wall[tuple(row)] = float(g["wall_s"].sum())
        scores = pd.concat([*frames_out, *[read_csv(Path(j["out_dir"]) / "scores.csv") for j in jobs]],
                           ignore_index=True)
        write_csv(out / "scores.csv", scores)
        write_csv(out / "runs.csv", runs_df)
        summary = summarize(scores, wall, "ssim")
        write_csv(out / "summary.csv", summary)
        write_csv(out / "errors.csv", summarize(scores, wall, "mae"))
        write_csv(out / "claims.csv", claims_table(scores, wall))
        write_csv(out / "table.csv", wide_table(summary))
        write_csv(out / "target.csv", target_table(scores, summary, wall))
        preds = {}
        for j in jobs:
            f = Path(j["out_dir"]) / "test_frame.pt"
            if f.is_file() and tuple(j["row"]) in (THESIS, NO_FUSION):
                preds[tuple(j["row"])] = torch.load(f, weights_only=False)
        if test_rooms:
            r = test_rooms[0]
            preds_all = {("train_mean", "none", "none"): {k: v[0] for k, v in baseline_pixels(r, means).items()},
                         **preds}
            _plot_frame(r, preds_all, out / "test_frame.png")
        notes["wall_s"] = time.perf_counter() - t_start
        write_json(out / "notes.json", notes)

    # ------------------------------------------------------------------------------------------ report
    def report_items(self, out_dir: Path) -> list:
        out_dir = Path(out_dir)
        if not (out_dir / "summary.csv").exists():
            return ["No results (the run did not finish)."]
        notes = json.loads((out_dir / "notes.json").read_text())
        wide, claims = read_csv(out_dir / "table.csv"), read_csv(out_dir / "claims.csv")
        target = read_csv(out_dir / "target.csv")
        runs, cov = read_csv(out_dir / "runs.csv"), read_csv(out_dir / "coverage.csv")
        prof = notes["profile"]
        mode = {"held_out": "trained on the train rooms, chosen on the val rooms, scored on the test rooms",
                "no_val": "no val rooms: the last step is kept; scored on the test rooms",
                "smoke": "**smoke run**: no test rooms, the val rooms are scored and nothing is chosen"}[notes["mode"]]
        c = cov[["pixels", "no_depth", "emitter", "uncovered", "scored"]].sum()
        items: list = [
            f"Rooms: {len(notes['train'])} train, {len(notes['val'])} val, {len(notes['test'])} test ({mode}). "
            f"Frames {notes['image_hw'][1]}×{notes['image_hw'][0]} (stride {prof['stride']}), training windows of "
            f"{notes['frames']} frames, {prof['steps']} Adam steps (lr {prof['lr']}) per run, val every "
            f"{prof['eval_every']} steps, seeds {prof['seeds']}, device {notes['device']}. Each held-out room fuses "
            f"{sorted(set(notes['eval_frames']))} frames; SSIM = method.metrics.map_ssim per frame through the "
            "fusion's point↔pixel index, excluded pixels 0 in both images. Normals come from the geometry (fused "
            "for fused rows), so fused rows share their normal score.",
            f"Pixels of the test frames: {int(c['pixels'])}; scored {int(c['scored'])}, excluded "
            f"{int(c['uncovered'])} with no point ({int(c['no_depth'])} of them without depth) and "
            f"{int(c['emitter'])} emitters (coverage.csv).",
            Table(wide, title="Mean SSIM on the test rooms",
                  caption="Mean over seeds × test rooms; intervals in summary.csv."),
            Table(claims, title="Claims (paired over seeds × test rooms, Holm)",
                  columns=("claim", "map", "verdict", "diff", "ci95_low", "ci95_high", "p_holm",
                           "better_past_train_mean", "other_past_train_mean"),
                  caption="diff = better − other (SSIM); a verdict only where p_holm < 0.05 and both rows are past "
                          "train_mean on that map (paired interval above 0)."),
            Table(target, title="Target: the best fused row",
                  columns=("target", "better", "other", "verdict", "diff", "ci95_low", "ci95_high"),
                  caption="Mean SSIM; the best fused row is chosen after the fact (not in the Holm family), so its "
                          "interval is optimistic."),
            Table(runs, title="Runs", columns=("model", "fusion", "loss", "seed", "steps", "chosen_step", "params",
                                                 "mem_per_frame_mb", "wall_s"),
                  caption="chosen_step: the step whose val mean SSIM was best (the weights scored); memory: peak CUDA "
                          "memory of training divided by the frames of a window (NaN on CPU)."),
            Figure("test_frame.png", "One test frame: input, truth and predictions per map",
                   "Frame 0 of the first test room: rgb input, then per map the truth and the predictions of "
                   "train_mean, the per-frame network and the thesis's model (seed 0); black: excluded pixels."),
        ]
        return items


def _plot_frame(room, preds: dict, path: Path) -> None:
    """Input, truth and each row's prediction per map for frame 0 of ``room`` (excluded pixels black)."""
    from bench.plots import new_figure

    maps = [m for m in MAPS if m in room.pixels]
    rows = [("truth", {k: v[0] for k, v in room.pixels.items()}),
            *[(row_label(r), p) for r, p in preds.items()]]
    fig, axes = new_figure(len(maps) + 1, len(rows), panel_size=(2.4, 2.0))
    m = room.scored[0][..., None].float()  # (H, W, 1)
    rgb = room.frames.rgb[0, 0].clamp_min(0)
    show = lambda k, x: ((x + 1) / 2 if k == "normal" else x).clamp(0, 1).expand(*x.shape[:2], 3)  # noqa: E731
    for i, (name, pix) in enumerate(rows):
        ax = axes[i, 0]
        if i == 0:
            ax.imshow((rgb / (1 + rgb)).clamp(0, 1) ** (1 / 2.2))  # Reinhard + gamma, for display only
            ax.set_title("input rgb", fontsize=7)
        elif i == 1:
            ax.imshow(m[..., 0].numpy(), cmap="gray", vmin=0, vmax=1)
            ax.set_title("scored pixels", fontsize=7)
        else:
            ax.axis("off")
        axes[i, 1].set_ylabel(name, fontsize=6)
        for j, k in enumerate(maps):
            ax = axes[i, j + 1]
            if k in pix:
                ax.imshow((show(k, pix[k].float()) * m).numpy())
            ax.set_title(k if i == 0 else "", fontsize=7)
        for ax in axes[i]:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    save_figure(fig, path)


# ---------------------------------------------------------------------------------------------- timing
def time_rows(H: int, W: int, frames: int, steps: int, prof: S2MProfile, eval_frames: int = 8) -> pd.DataFrame:
    """Seconds per training step of every trained row, and per held-out room scored (fuse + predict + score), on
    analytic rooms of H×W (:func:`method.train.scan2material.synthetic_room_sequence`): what a profile's budget is
    sized from, and the peak memory of one step (:func:`_training_memory`: what limits a GPU's sequence length).
    Returns rows (model, fusion, loss, step_s, step_peak_mib, mib_per_frame, room_eval_s, wall_s)."""
    import torch

    from method.train.loop import step_generator
    from method.train.scan2material import (
        Scan2MaterialTask,
        fuse_room,
        network_pixels,
        score_room,
        synthetic_room_sequence,
    )

    if prof.threads is not None:
        torch.set_num_threads(prof.threads)
    seqs = [synthetic_room_sequence(H, W, max(frames, eval_frames), index=i) for i in range(2)]
    t = time.perf_counter()
    room = fuse_room(seqs[1], eval_frames)
    fuse_s = time.perf_counter() - t
    out = []
    for row in prof.rows:
        t0 = time.perf_counter()
        task = Scan2MaterialTask(_task_config(prof, row, frames), seqs[:1])
        torch.manual_seed(0)
        model = task.build_model()
        opt = torch.optim.Adam(model.parameters(), lr=prof.lr)
        times = []
        for s in range(steps + 1):
            t = time.perf_counter()
            loss = task.loss(model, step_generator(0, s), torch.device("cpu"))
            opt.zero_grad()
            loss.backward()
            opt.step()
            times.append(time.perf_counter() - t)
        peak, per_frame = _training_memory(task, model, torch.device("cpu"), frames)
        t = time.perf_counter()
        score_room(room, network_pixels(model, room))
        out.append({"model": row[0], "fusion": row[1], "loss": row[2], "step_s": float(np.median(times[1:] or times)),
                    "step_peak_mib": peak, "mib_per_frame": per_frame,
                    "room_eval_s": time.perf_counter() - t + fuse_s, "wall_s": time.perf_counter() - t0})
    return pd.DataFrame(out)


def main(argv: list[str] | None = None) -> None:
    """``python -m bench.tracks.scan2material --hw 60 80 --frames 4 --steps 5 --profile default``: time_rows
    (``--steps 0``: one step, for its memory at sizes too large to time; ``--rows`` a subset of the profile's)."""
    import argparse
    import os

    p = argparse.ArgumentParser(description=time_rows.__doc__)
    p.add_argument("--hw", type=int, nargs=2, default=(60, 80))
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--eval-frames", type=int, default=8)
    p.add_argument("--steps", type=int, default=5)
    p.add_argument("--profile", default="default", choices=sorted(PROFILES))
    p.add_argument("--rows", nargs="*", default=None, help="rows as model/fusion/loss (default: the profile's)")
    a = p.parse_args(argv)
    prof = PROFILES[a.profile]
    if a.rows:
        known = {row_label(r): r for r in prof.rows}
        bad = [r for r in a.rows if r not in known]
        if bad:
            p.error(f"--rows: {bad} are not rows of profile {a.profile!r} (rows: {sorted(known)})")
        prof = dataclasses.replace(prof, rows=tuple(known[r] for r in a.rows))
    df = time_rows(a.hw[0], a.hw[1], a.frames, a.steps, prof, a.eval_frames)
    print(df.to_string(index=False))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
