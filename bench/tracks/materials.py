"""Materials track (the thesis's Table 1): SSIM of recovered maps per training loss, against trivial baselines,
with 95 % intervals over seeds and paired verdicts on the thesis's claims.

Two models (each part is skipped, with the reason in notes.json, where the data lacks it):

- **flat** — :class:`method.nets.FlatMultiViewNet` (thesis §4.6.1) on the ``flat`` swatches of the train split.
  Inputs: capture-like images (:mod:`method.material.capture`: view 0 a flash shot beside a near-frontal camera, the
  others on the hemisphere with their own lights, 1/d², exposure, white balance, sensor noise, clip, gamma 2.2, 8
  bits), 1–5 views per training sample; the profile's frozen :class:`CaptureConfig` is shared by training and scoring
  and recorded in notes.json. Training crops are rendered at their place in the full swatch (the per-pixel light/view
  geometry of scoring), inputs are linearised before the network (as published) and the normal's L1 term is weighted
  (``MaterialsProfile.flat_crop_geometry``, ``flat_input``, ``normal_weight``; the val experiments behind them:
  docs/benchmark.md, materials). Rows: ``constant`` (0.5 maps, flat normal), ``train_mean`` (each map's train-set
  mean, flat normal), then trained with ``L1``, ``L_R+L1`` (L_R + 0.1·L1), ``L_R``, ``L_DR``, ``L_IR`` in the
  profile's loss convention (:mod:`method.material.conventions`, said in the report). Scored on **every** held-out
  swatch at full resolution with 10 capture-like inputs each, the same inputs for every model (seeded by (track seed,
  swatch)), SSIM per map by :func:`method.metrics.map_ssim` (normals as (n+1)/2).
- **scan2material** — :class:`method.nets.Scan2Material` (thesis §5.3) on the room sequences; rows ``constant``,
  ``train_mean`` (per value, over the train frames' depth pixels), then ``L1``, ``L_R``, ``L_DR``, ``L_IR`` (the point
  reflection losses); scored per held-out room by splatting into its first frames.

Every trained row: ``len(seeds)`` seeds, each run with the same budget of training seconds (``budget_s``; evaluation
excluded) or steps. Held-out scenes: the manifest's "test" split, else "val".

Statistics (:mod:`method.metrics.intervals`, written once): a cell is the mean over seeds of the per-seed mean over
swatches with Student's t 95 % interval over seeds (baselines are deterministic: one "seed", no interval); a claim
"A > B on map m" is the paired difference A − B over seeds × swatches with the crossed two-factor 95 % interval and
the verdict ``supports`` / ``contradicts`` only where the interval excludes 0, Holm's adjusted p-value across the
table's claims is below 0.05, and each trained side beats ``train_mean`` on that map outside its own interval, else
``inconclusive`` (:func:`claims_table`). Baselines: ``constant``, ``train_mean`` and ``oracle_constant`` (each held-out
swatch's — or room's — own mean maps: an oracle, it reads what it predicts).

Files (in ctx.out_dir, tidy, written atomically by :mod:`bench.io`):
``scores.csv`` (model, loss, seed, swatch, map, ssim, wall_s: every score of every run), ``summary.csv`` (model,
loss, map, ssim_mean, ci95_low, ci95_high, n_seeds, n_swatches, wall_s; DESIGN.md), ``claims.csv`` (claim, better,
other, map, verdict, diff, ci95_low, ci95_high, p_holm, wall_s), ``errors.csv`` (model, loss, map, metric, value,
ci95_low, ci95_high, wall_s: RMSE per map, the normal's angle in degrees, SSIM of linear and of sRGB-encoded albedos;
flat model), ``table1.csv`` (the Table 1 layout: mean SSIM per map, one row per model and loss),
``runs.csv`` (model, loss, seed, steps, train_s, stopped: which rule ended it, wall_s), ``curves.csv`` (SSIM on the
first ``curve_swatches`` swatches of the val split — of the held-out split where it is val itself — and the first
held-out rooms, against training seconds), ``thesis_table1.csv``, ``notes.json``,
``plateau.csv`` (per run: where its curve reached a plateau, :func:`plateau_table`),
``ssim_vs_time.png``; runs/ holds each run's config, checkpoint, loss curve and scores (a rerun resumes them).
"""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pandas as pd

from bench.io import read_csv, save_figure, write_csv, write_json
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext
from dataformat.channels import MAP_NAMES

MAPS = MAP_NAMES
BASELINES = ("constant", "train_mean", "oracle_constant")
TRAINED = {  # row name -> (flat task loss, Scan2Material task loss or None)
    "L1": ("l1", "l1"),
    "L_R+L1": ("mixed", None),
    "L_R": ("rendering", "reflection"),
    "L_DR": ("disentangled", "disentangled"),
    "L_IR": ("integrated", "integrated"),
}
ROWS = (*BASELINES, *TRAINED)
THESIS_CLAIMS = (  # (claim, better, other, map): thesis §4.5.1, Table 1
    ("L_IR > L_R (specular)", "L_IR", "L_R", "specular"),  # "L_IR can recover better specular maps"
    ("L_IR > L_DR (specular)", "L_IR", "L_DR", "specular"),
    ("L_DR > L_R (mean)", "L_DR", "L_R", "mean"),  # "L_DR also produces more accurate property maps on average"
    ("L_DR > L_R (roughness)", "L_DR", "L_R", "roughness"),  # 0.836 vs 0.780
    ("L_IR > L_R (roughness)", "L_IR", "L_R", "roughness"),
)
THESIS_TABLE1 = {
    # Thesis §4.5.1, "Table 1: Average SSIM on test set map predictions. Higher is better." (p. 45 in the list of
    # tables): flat multi-image network, 300K iterations on Deschaintre et al. 2019's 1,850 maps, 200 test map
    # sets with 10 input renders each. The thesis has no L1, L_R+L1 or baseline rows.
    "L_R": {"normal": 0.948, "diffuse": 0.861, "roughness": 0.780, "specular": 0.873, "mean": 0.866},
    "L_DR": {"normal": 0.95, "diffuse": 0.839, "roughness": 0.836, "specular": 0.887, "mean": 0.878},
    "L_IR": {"normal": 0.917, "diffuse": 0.811, "roughness": 0.836, "specular": 0.908, "mean": 0.868},
}
ERROR_COLUMNS = ["model", "loss", "map", "metric", "value", "ci95_low", "ci95_high", "wall_s"]
"""DESIGN.md's errors.csv, then ``wall_s`` (the scoring seconds of the row)."""
SUMMARY_COLUMNS = ["model", "loss", "map", "ssim_mean", "ci95_low", "ci95_high", "n_seeds", "n_swatches", "wall_s"]
SIGNIFICANCE = target("claims.significance")
"""A claim's verdict needs p_holm below this (bench/targets.toml)."""
CLAIM_COLUMNS = ["claim", "better", "other", "map", "verdict", "diff", "ci95_low", "ci95_high", "p_holm", "wall_s"]
"""DESIGN.md's nine columns, then ``wall_s`` (bench/tracks/base.py: what the row cost, here the runs of both sides)."""


@dataclasses.dataclass(frozen=True)
class MaterialsProfile:
    """Sizes of one profile (the network, the budget, the evaluation)."""

    budget_s: float | None
    """Training seconds per run, equal for every loss (None: ``steps`` only)."""
    eval_every_s: float | None
    """Evaluate the curve subset every this many training seconds (None: by ``eval_every`` steps only)."""
    eval_every: int | None = None
    """Evaluate the curve subset every this many steps (None: by seconds only)."""
    steps: int = 10**9
    """Stop after this many optimiser steps (the ``full`` profile: the thesis's 300K)."""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    losses: tuple[str, ...] = tuple(TRAINED)
    lr: float = 1e-3
    convention: str = "deschaintre"
    """Loss convention of every trained row (method.material.conventions.CONVENTIONS)."""
    workers: int = 1
    """Runs trained at once, one process each (``threads`` torch threads per process)."""
    flat_widths: tuple[int, ...] = (8, 16, 32)
    flat_features: int = 16
    flat_backbone: str = "unet"
    """"unet" (``flat_widths``) or "deschaintre" (the published 8-level network, ``flat_ngf``)."""
    flat_ngf: int = 64
    flat_crop: int = 64
    flat_batch: int = 2
    flat_crop_geometry: str = "window"
    """How a training crop is rendered (FlatTaskConfig.crop_geometry): "window", at its place in the full swatch's
    [−1, 1]², the per-pixel light/view geometry the scored 256² swatches have; "whole" (before 2026-12): the crop
    spanning [−1, 1]² itself, a 64² crop then saw that geometry 4× faster than scoring."""
    flat_input: str = "linear"
    """FlatNetConfig.input_transform: "linear" (x^2.2 then [−1, 1], as the published code feeds its inputs) or
    "unit" (the gamma-encoded values; before 2026-12)."""
    normal_weight: float = 10.0
    """FlatTaskConfig.normal_weight of the losses that hold a map L1 term on the normal (L1, L_R+L1, L_IR; L_R and
    L_DR have none and train as published): × 10 learns every map of one swatch, × 1 stalls its normals
    (tests/method/train/test_flat_overfit.py)."""
    plateau_metric: str | None = None
    """Stop a flat run at a plateau of this curve metric (LoopConfig.plateau_metric, e.g. "mean": mean val SSIM of
    the curve swatches); None: ``steps`` only."""
    plateau_patience: int = 3
    """Evaluations without improvement that make a plateau (LoopConfig.plateau_patience)."""
    plateau_min_delta: float = 0.002
    """Improvement that counts, in SSIM (LoopConfig.plateau_min_delta)."""
    eval_views: int = 10
    """Capture-like inputs per held-out swatch (thesis §4.5.1: 10)."""
    curve_swatches: int = 4
    """Held-out swatches scored at every curve point (all of them are scored at the end)."""
    max_eval_swatches: int | None = None
    """Score at most this many held-out swatches (None: all; only the quick profile limits it)."""
    s2m_losses: tuple[str, ...] = ("L1", "L_R", "L_DR", "L_IR")
    s2m_budget_s: float | None = None
    """Training seconds per Scan2Material run (None: ``budget_s``)."""
    s2m_steps: int | None = None
    """Optimiser steps per Scan2Material run (None: ``steps``)."""
    s2m_stride: int = 2
    s2m_frames: int = 4
    s2m_unet: tuple[int, ...] = (8, 16)
    s2m_embedding: int = 8
    s2m_pv: tuple[int, ...] = (16, 16)
    s2m_resolutions: tuple[int, ...] = (8, 4)
    max_train_scenes: int = 16
    """At most this many training rooms are held in memory."""
    threads: int | None = 1
    """torch CPU threads per run (None: leave torch's default). One thread: these small convolutions gain little
    from two, and OpenMP's spin-waiting on a shared 2-core machine made a step many times slower."""


PROFILES = {
    "quick": MaterialsProfile(budget_s=2.0, eval_every_s=1.0, seeds=(0, 1), flat_widths=(4, 8), flat_features=8,
                              flat_crop=32, curve_swatches=1, max_eval_swatches=2, eval_views=3),
    # default: equal *steps* for every loss (the thesis compares losses at equal iterations); seconds on a shared
    # 2-core machine measure the neighbours as much as the loss
    # Sizes: a (4, 8, 16) U-Net with 8 pooled features scores a 256² swatch from 10 inputs in seconds on a loaded
    # 2-core machine, the (8, 16, 32)/16 one slower still: 25 runs × ≥ 32 swatches make evaluation the cost.
    # 2026-12: three seeds (were five) so that the track's default fits ~10 min of a shared 2-core machine; crops
    # rendered as windows of the full swatch, linearised inputs, the normal's L1 term × 10 (MaterialsProfile
    # fields; the val experiments behind them: docs/benchmark.md, materials). Its normals are not learned at this
    # budget (val: 3000 steps on 128 swatches leave them at the flat normal's SSIM), and the report says so.
    "default": MaterialsProfile(budget_s=None, steps=400, eval_every_s=None, eval_every=100, workers=2,
                                seeds=(0, 1, 2), flat_widths=(4, 8, 16), flat_features=8, flat_crop=64,
                                curve_swatches=2, s2m_steps=60, s2m_budget_s=None),
    # paper: the budget of `make benchmark --profile paper` (≤ 100 min on 2 cores; defined, not yet run): a wider
    # U-Net, up to 8,000 steps per run, stopped at a plateau of the mean val SSIM (3 evaluations 500 steps apart
    # without a gain above 0.002)
    "paper": MaterialsProfile(budget_s=None, steps=8_000, eval_every_s=None, eval_every=500, workers=2,
                              seeds=(0, 1, 2), flat_widths=(8, 16, 32), flat_features=16, flat_crop=64,
                              curve_swatches=4, s2m_steps=300, s2m_budget_s=None, plateau_metric="mean",
                              plateau_patience=3, plateau_min_delta=0.002),
    "full": MaterialsProfile(budget_s=None, eval_every_s=None, eval_every=10_000, steps=300_000, lr=2e-5,
                             flat_backbone="deschaintre", flat_features=64, flat_crop=256, curve_swatches=16,
                             plateau_metric="mean", plateau_patience=5, plateau_min_delta=0.001,
                             s2m_steps=30_000, s2m_stride=1,
                             s2m_unet=(16, 32, 64), s2m_embedding=32, s2m_pv=(64, 64), s2m_resolutions=(32, 16),
                             max_train_scenes=512, threads=None),
}


def usable_scenes(root: Path) -> dict[str, dict[str, list[str]]]:
    """{family: {split: scene ids}} of the scenes this track can use: flat swatches holding all four maps,
    rooms holding depth and at least one of diffuse/specular/roughness (from the manifest's pass lists)."""
    from method.io.dataset import read_records

    need = {"flat": lambda p: set(MAPS) <= p,
            "room": lambda p: "depth" in p and bool(p & {"diffuse", "specular", "roughness"})}
    passes: dict[tuple[str, str, str], set[str]] = {}
    for rec in read_records(root):
        key = (rec.family, rec.split, rec.scene_id)
        passes[key] = passes.get(key, set(rec.passes)) & set(rec.passes)  # a pass every frame has
    out: dict[str, dict[str, list[str]]] = {"flat": {}, "room": {}}
    for (fam, split, sid), p in sorted(passes.items()):
        if fam in need and need[fam](p):
            out[fam].setdefault(split, []).append(sid)
    return out


def _split_scenes(usable: dict[str, list[str]]) -> tuple[list[str], list[str], str | None]:
    """(train ids, held-out ids, held-out split name): the "test" split, else "val"."""
    for split in ("test", "val"):
        if usable.get(split):
            return usable.get("train", []), usable[split], split
    return usable.get("train", []), [], None


# ---------------------------------------------------------------------------------------------- data and tasks
_CACHE: dict[tuple, Any] = {}
"""Per process: the loaded swatches / sequences of a (dataset, ids, …) key (workers load them once)."""


def _flat_data(dataset: str, train_ids: tuple[str, ...], held_ids: tuple[str, ...]):
    key = ("flat", dataset, train_ids, held_ids)
    if key not in _CACHE:
        from method.train import load_swatches

        _CACHE[key] = (load_swatches(dataset, list(train_ids)), load_swatches(dataset, list(held_ids)))
    return _CACHE[key]


def _curve_data(dataset: str, ids: tuple[str, ...]):
    """The swatches ``ids`` {map: (S, C, H, W)} (cached per process): those the SSIM-against-time curves score."""
    key = ("curve", dataset, ids)
    if key not in _CACHE:
        from method.train import load_swatches

        _CACHE[key] = load_swatches(dataset, list(ids))
    return _CACHE[key]


def _s2m_data(dataset: str, train_ids: tuple[str, ...], held_ids: tuple[str, ...], stride: int):
    key = ("room", dataset, train_ids, held_ids, stride)
    if key not in _CACHE:
        from method.train import load_sequences

        _CACHE[key] = (load_sequences(dataset, list(train_ids), stride),
                       load_sequences(dataset, list(held_ids), stride))
    return _CACHE[key]


def _flat_task_config(prof: MaterialsProfile, loss: str, side: int):
    from method.material.capture import CaptureConfig
    from method.nets import FlatNetConfig
    from method.train import FlatTaskConfig
    from method.train.flat import NORMAL_WEIGHTED

    net = FlatNetConfig(widths=prof.flat_widths, global_width=prof.flat_features, features=prof.flat_features,
                        head_width=prof.flat_features, backbone=prof.flat_backbone, ngf=prof.flat_ngf,
                        input_transform=prof.flat_input)
    return FlatTaskConfig(loss=loss, convention=prof.convention, batch=prof.flat_batch, crop=min(prof.flat_crop, side),
                          crop_geometry=prof.flat_crop_geometry,
                          normal_weight=prof.normal_weight if loss in NORMAL_WEIGHTED else 1.0,
                          capture=CaptureConfig(), net=net)


def _eval_inputs(dataset: str, ids: tuple[str, ...], swatches: dict, views: int, seed: int, capture_cfg) -> list:
    """The uint8 evaluation inputs of the swatches ``ids`` (method.train.flat.evaluation_inputs_u8), made once per
    process and (dataset, ids, views, seed, capture config): every run a worker trains is scored on them."""
    key = ("inputs", dataset, ids, views, seed, capture_cfg)
    if key not in _CACHE:
        from method.train.flat import evaluation_inputs_u8

        _CACHE[key] = evaluation_inputs_u8(swatches, views=views, seed=seed, config=capture_cfg)
    return _CACHE[key]


def _s2m_task_config(prof: MaterialsProfile, loss: str, frames: int):
    from method.nets import Scan2MaterialConfig
    from method.train import Scan2MaterialTaskConfig

    net = Scan2MaterialConfig(unet_widths=prof.s2m_unet, embedding=prof.s2m_embedding, pv_widths=prof.s2m_pv,
                              pv_resolutions=prof.s2m_resolutions, head_width=2 * prof.s2m_pv[-1])
    return Scan2MaterialTaskConfig(loss=loss, frames=frames, stride=prof.s2m_stride, net=net)


def _tidy_scores(per: dict, model: str, loss: str, seed: int, swatches: list[str], wall_s: float) -> pd.DataFrame:
    rows = [{"model": model, "loss": loss, "seed": seed, "swatch": sw, "map": k, "ssim": float(v[i])}
            for k, v in per.items() if k in (*MAPS, "mean", "coverage") for i, sw in enumerate(swatches)]
    df = pd.DataFrame(rows)
    df["wall_s"] = wall_s / max(len(df), 1)  # each row's share of the scoring time: the rows sum to it
    return df


def _tidy_errors(errs: dict, model: str, loss: str, seed: int, swatches: list[str], wall_s: float) -> pd.DataFrame:
    """{(map, metric): (S,)} of :func:`method.metrics.map_errors` -> rows (model, loss, seed, swatch, map, metric,
    value, wall_s), the rows' wall_s summing to ``wall_s``."""
    rows = [{"model": model, "loss": loss, "seed": seed, "swatch": sw, "map": m, "metric": metric,
             "value": float(v[i])} for (m, metric), v in errs.items() for i, sw in enumerate(swatches)]
    df = pd.DataFrame(rows, columns=["model", "loss", "seed", "swatch", "map", "metric", "value"])
    df["wall_s"] = wall_s / max(len(df), 1)
    return df


def summarize_errors(errors: pd.DataFrame) -> pd.DataFrame:
    """errors.csv from the per-swatch error rows: per (model, loss, map, metric) the mean over seeds of the per-seed
    swatch means with the t 95 % interval over seeds (:func:`method.metrics.seed_interval`; one seed: no interval),
    and the rows' scoring seconds."""
    from method.metrics.intervals import seed_interval

    out = []
    for (model, loss, m, metric), g in errors.groupby(["model", "loss", "map", "metric"], sort=False):
        iv = seed_interval(g.groupby("seed")["value"].mean().to_numpy())
        out.append({"model": model, "loss": loss, "map": m, "metric": metric, "value": iv.mean, "ci95_low": iv.low,
                    "ci95_high": iv.high, "wall_s": float(g["wall_s"].sum())})
    return pd.DataFrame(out, columns=ERROR_COLUMNS)


def run_job(job: dict) -> dict:
    """Train and score one (model, loss, seed) run; resumable. Returns its runs.csv row. Top level: picklable."""
    import torch

    from method.train import (
        FlatTask,
        LoopConfig,
        Scan2MaterialTask,
        evaluate_flat,
        evaluate_scan2material,
        evaluate_scan2material_sequences,
        train,
    )

    prof = MaterialsProfile(**{**job["profile"], **{k: tuple(v) for k, v in job["profile"].items()
                                                   if isinstance(v, list)}})
    if prof.threads is not None:
        torch.set_num_threads(prof.threads)
    out = Path(job["out_dir"])
    done = out / "final.json"
    need = ["scores.csv", *(["errors.csv"] if job["model"] == "flat" else [])]
    if done.is_file() and all((out / n).is_file() for n in need):
        return json.loads(done.read_text())
    t0 = time.perf_counter()
    model, loss, seed = job["model"], job["loss"], job["seed"]
    if model == "flat":
        train_sw, held_sw = _flat_data(job["dataset"], tuple(job["train_ids"]), tuple(job["held_ids"]))
        side = min(train_sw["diffuse"].shape[-2:])
        task = FlatTask(_flat_task_config(prof, TRAINED[loss][0], side), train_sw,
                        source={"dataset": job["dataset"], "scenes": job["train_ids"]})
        curve_sw = _curve_data(job["dataset"], tuple(job["curve_ids"]))
        capture_cfg = task.config.capture
        curve_in = _eval_inputs(job["dataset"], tuple(job["curve_ids"]), curve_sw, prof.eval_views, job["eval_seed"],
                                capture_cfg)

        def evaluate(m):
            return evaluate_flat(m, curve_sw, views=prof.eval_views, seed=job["eval_seed"], config=capture_cfg,
                                 inputs=curve_in)
    else:
        train_seq, held_seq = _s2m_data(job["dataset"], tuple(job["train_ids"]), tuple(job["held_ids"]),
                                        prof.s2m_stride)
        task = Scan2MaterialTask(_s2m_task_config(prof, TRAINED[loss][1], job["frames"]), train_seq,
                                 source={"dataset": job["dataset"]})

        def evaluate(m):
            return evaluate_scan2material(m, held_seq[: prof.curve_swatches], frames=job["frames"])
    budget = prof.budget_s if model == "flat" or prof.s2m_budget_s is None else prof.s2m_budget_s
    steps = prof.steps if model == "flat" or prof.s2m_steps is None else prof.s2m_steps
    plateau = dict(plateau_metric=prof.plateau_metric, plateau_patience=prof.plateau_patience,
                   plateau_min_delta=prof.plateau_min_delta) if model == "flat" and prof.plateau_metric else {}
    loop = LoopConfig(seed=job["loop_seed"], steps=steps, budget_s=budget, lr=prof.lr, checkpoint_every=100,
                      eval_every_s=prof.eval_every_s, eval_every=prof.eval_every, device=job["device"], **plateau)
    res = train(task, loop, out, evaluate=evaluate)
    t1 = time.perf_counter()
    if model == "flat":
        from method.metrics.maps import map_errors
        from method.train.flat import predict_flat_swatches, score_maps

        held_in = _eval_inputs(job["dataset"], tuple(job["held_ids"]), held_sw, prof.eval_views, job["eval_seed"],
                               capture_cfg)
        preds = predict_flat_swatches(res.model, held_sw, views=prof.eval_views, seed=job["eval_seed"],
                                      config=capture_cfg, inputs=held_in)
        per = score_maps(preds, held_sw)
        t2 = time.perf_counter()
        errs = map_errors(preds, held_sw, ssim_linear=per)  # per: map_ssim's values, not computed twice
        write_csv(out / "errors.csv", _tidy_errors(errs, model, loss, seed, job["held_ids"], time.perf_counter() - t2))
    else:
        per = evaluate_scan2material_sequences(res.model, held_seq, frames=job["frames"])
    scores = _tidy_scores(per, model, loss, seed, job["held_ids"], time.perf_counter() - t1)
    write_csv(out / "scores.csv", scores)
    curves = res.evals.assign(model=model, loss=loss, seed=seed)
    write_csv(out / "curve.csv", curves)
    row = {"model": model, "loss": loss, "seed": seed, "steps": res.steps, "train_s": res.train_s,
           "stopped": res.stopped, "wall_s": time.perf_counter() - t0}
    write_json(done, row)
    print(f"materials: {model} {loss} seed {seed}: {res.steps} steps, mean SSIM "
          f"{scores[scores['map'] == 'mean']['ssim'].mean():.3f}", flush=True)
    return row


# ---------------------------------------------------------------------------------------------- statistics
def summarize_scores(scores: pd.DataFrame, wall: pd.DataFrame) -> pd.DataFrame:
    """summary.csv from scores.csv: per (model, loss, map) the mean over seeds of the per-seed swatch means with
    the t 95 % interval over seeds; ``wall_s`` = the row's runs (or scoring) together, from ``wall`` (model, loss,
    wall_s)."""
    from method.metrics.intervals import seed_interval

    rows = []
    for (model, loss, m), g in scores[scores["map"].isin([*MAPS, "mean"])].groupby(["model", "loss", "map"],
                                                                                   sort=False):
        per_seed = g.groupby("seed")["ssim"].mean()
        iv = seed_interval(per_seed.to_numpy())
        w = wall[(wall["model"] == model) & (wall["loss"] == loss)]["wall_s"].sum()
        rows.append({"model": model, "loss": loss, "map": m, "ssim_mean": iv.mean, "ci95_low": iv.low,
                     "ci95_high": iv.high, "n_seeds": len(per_seed), "n_swatches": g["swatch"].nunique(),
                     "wall_s": float(w)})
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


def paired_claim(scores: pd.DataFrame, model: str, better: str, other: str, m: str):
    """The crossed interval of score(better) − score(other) on map ``m`` over seeds × swatches (None if a side
    is missing). A deterministic baseline (one "seed") is paired with every seed of the other side."""
    from method.metrics.intervals import crossed_interval

    sub = scores[(scores["model"] == model) & (scores["map"] == m)]
    a = sub[sub["loss"] == better].pivot_table(index="seed", columns="swatch", values="ssim")
    b = sub[sub["loss"] == other].pivot_table(index="seed", columns="swatch", values="ssim")
    if a.empty or b.empty:
        return None
    cols = sorted(set(a.columns) & set(b.columns))
    a, b = a[cols], b[cols]
    if len(b) == 1:
        diff = a.to_numpy() - b.to_numpy()
    elif len(a) == 1:
        diff = a.to_numpy() - b.to_numpy()
    else:
        seeds = sorted(set(a.index) & set(b.index))
        diff = a.loc[seeds].to_numpy() - b.loc[seeds].to_numpy()
    return crossed_interval(diff)


def claims_table(scores: pd.DataFrame, wall: pd.DataFrame | None = None,
                 summary: pd.DataFrame | None = None) -> pd.DataFrame:
    """claims.csv: the thesis's claims (flat) and "trained beats each trivial baseline" (every model, mean SSIM).

    Per claim "better > other on map m": the paired difference over seeds × swatches with its crossed 95 % interval
    (:func:`paired_claim`), its two-sided p-value (:func:`method.metrics.intervals.p_value`) and Holm's adjustment
    across every claim of the table (:func:`method.metrics.intervals.holm`). The verdict is ``supports`` /
    ``contradicts`` only where (1) the interval excludes 0, (2) p_holm < 0.05, and (3) each side that is a trained
    row beats ``train_mean`` on m outside its own interval (summary.csv: its ci95_low above train_mean's value; a
    row without an interval, one seed, does not pass); otherwise ``inconclusive``. The baselines are the references
    of (3) and are not themselves held to it. ``wall_s`` = the wall seconds of both sides' runs (from ``wall``:
    model, loss, wall_s; NaN without it); ``summary`` defaults to :func:`summarize_scores` of ``scores``.
    """
    from method.metrics.intervals import holm, p_value, verdict

    if summary is None:
        summary = summarize_scores(scores, wall if wall is not None else pd.DataFrame(columns=["model", "loss",
                                                                                                "wall_s"]))
    specs = [("flat", *c) for c in THESIS_CLAIMS]
    for model in scores["model"].unique():
        have = set(scores[scores["model"] == model]["loss"])
        for loss in TRAINED:
            for base in BASELINES:
                if loss in have and base in have:
                    specs.append((model, f"{loss} > {base} (mean)", loss, base, "mean"))

    def past_train_mean(model: str, row: str, m: str) -> bool:
        if row not in TRAINED:
            return True
        s = summary[(summary["model"] == model) & (summary["map"] == m)].set_index("loss")
        if row not in s.index or "train_mean" not in s.index:
            return False
        return bool(s.loc[row, "ci95_low"] > s.loc["train_mean", "ssim_mean"])  # NaN bounds compare False

    rows = []
    for model, claim, better, other, m in specs:
        iv = paired_claim(scores, model, better, other, m)
        if iv is None:
            continue
        cost = float("nan") if wall is None else float(
            wall[(wall["model"] == model) & wall["loss"].isin([better, other])]["wall_s"].sum())
        rows.append({"claim": f"{model}: {claim}", "better": better, "other": other, "map": m, "iv": iv,
                     "p": p_value(iv), "gate": past_train_mean(model, better, m) and past_train_mean(model, other, m),
                     "wall_s": cost})
    adjusted = holm([r["p"] for r in rows])
    out = []
    for r, p_holm in zip(rows, adjusted):
        iv = r["iv"]
        v = verdict(iv) if (r["gate"] and SIGNIFICANCE.met(p_holm)) else "inconclusive"  # NaN p_holm: not met
        out.append({"claim": r["claim"], "better": r["better"], "other": r["other"], "map": r["map"], "verdict": v,
                    "diff": iv.mean, "ci95_low": iv.low, "ci95_high": iv.high, "p_holm": float(p_holm),
                    "wall_s": r["wall_s"]})
    return pd.DataFrame(out, columns=CLAIM_COLUMNS)


PLATEAU_TOL = 0.005
"""Mean SSIM gain below which an evaluation does not count as progress (the plateau rule of :func:`plateau_table`)."""
PLATEAU_PATIENCE = 2
"""Evaluations without progress that make a plateau."""
PLATEAU_COLUMNS = ["model", "loss", "seed", "plateau_step", "last_step", "best_mean", "final_mean", "reached",
                   "wall_s"]


def plateau_step(steps, values, tol: float = PLATEAU_TOL, patience: int = PLATEAU_PATIENCE) -> int | None:
    """The plateau rule on one curve: the first evaluation step s_i such that none of the next ``patience``
    evaluations raises the best value so far by more than ``tol``; None when the curve ends before that is known
    (the run stopped before its plateau).

    Args:
        steps, values: (E,) evaluation steps (ascending) and the curve's values (higher is better).

    Example:
        >>> plateau_step([0, 100, 200, 300, 400], [0.50, 0.60, 0.603, 0.604, 0.70])  # 0.603, 0.604: < 0.6 + tol
        100
        >>> plateau_step([0, 100, 200], [0.5, 0.6, 0.7]) is None
        True
    """
    steps, values = list(steps), [float(v) for v in values]
    for i in range(len(values) - patience):
        best = max(values[: i + 1])
        if all(v <= best + tol for v in values[i + 1: i + 1 + patience]):
            return int(steps[i])
    return None


def plateau_table(curves: pd.DataFrame) -> pd.DataFrame:
    """plateau.csv: per run (model, loss, seed) of curves.csv, :func:`plateau_step` of its mean SSIM on the curve
    scenes (val where there is one), the last evaluated step, the best and the final mean, ``reached`` (a plateau
    was found) and ``wall_s`` (the run's evaluation seconds, from the curve's ``eval_s`` where it has one)."""
    rows = []
    for (model, loss, seed), g in curves.groupby(["model", "loss", "seed"], sort=False):
        g = g.sort_values("step")
        p = plateau_step(g["step"], g["mean"])
        rows.append({"model": model, "loss": loss, "seed": int(seed), "plateau_step": p,
                     "last_step": int(g["step"].iloc[-1]), "best_mean": float(g["mean"].max()),
                     "final_mean": float(g["mean"].iloc[-1]), "reached": p is not None,
                     "wall_s": float(g["eval_s"].sum()) if "eval_s" in g else float("nan")})
    return pd.DataFrame(rows, columns=PLATEAU_COLUMNS)


NORMAL_LEARNED_MARGIN = 0.005
"""A trained row "learns normals" when its normal SSIM exceeds the flat normal's (train_mean's) by more than this."""


def budget_limits(table1: pd.DataFrame, prof: dict) -> str | None:
    """The report's statement of what the profile's budget leaves unlearned (flat model; None if nothing): the
    trained rows whose normal SSIM is within :data:`NORMAL_LEARNED_MARGIN` of the flat normal's (train_mean), and
    those whose mean SSIM is below oracle_constant's, from table1.csv."""
    t = table1[table1["model"] == "flat"].set_index("loss")
    if "train_mean" not in t.index or "normal" not in t.columns:
        return None
    trained = [r for r in TRAINED if r in t.index]
    flat_n = float(t.loc["train_mean", "normal"])
    no_normal = [r for r in trained if not float(t.loc[r, "normal"]) > flat_n + NORMAL_LEARNED_MARGIN]
    below = [r for r in trained if "oracle_constant" in t.index
             and float(t.loc[r, "mean"]) < float(t.loc["oracle_constant", "mean"])]
    if not no_normal and not below:
        return None
    steps = prof.get("steps") if prof.get("budget_s") is None else f"{prof.get('budget_s')} s of"
    parts = []
    if no_normal:
        parts.append(f"{', '.join(no_normal)} do not learn normals (normal SSIM within {NORMAL_LEARNED_MARGIN} of "
                     f"the flat normal's {flat_n:.3f})")
    if below:
        parts.append(f"{', '.join(below)} score below oracle_constant's mean SSIM")
    return (f"**This table is limited by its budget** ({steps} steps per run, a {prof.get('flat_widths')} U-Net): "
            + "; ".join(parts) + ". The thesis trained 300K steps on 1,850 maps; read the rows as a short-budget "
            "comparison, not as Table 1.")


def wide_table(summary: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """table1.csv: one row per (model, loss) in ROWS order with the mean SSIM per map (the Table 1 layout), the
    mean steps per run, n_seeds, n_swatches and the row's wall seconds (from summary.csv and runs.csv)."""
    rows = []
    for model in dict.fromkeys(summary["model"]):
        s = summary[summary["model"] == model]
        for loss in [r for r in ROWS if r in set(s["loss"])]:
            g = s[s["loss"] == loss].set_index("map")
            r = runs[(runs["model"] == model) & (runs["loss"] == loss)]
            rows.append({"model": model, "loss": loss, **{m: g.loc[m, "ssim_mean"] for m in (*MAPS, "mean")
                                                           if m in g.index},
                         "steps": float(r["steps"].mean()) if len(r) else float("nan"),
                         "n_seeds": int(g["n_seeds"].iloc[0]), "n_swatches": int(g["n_swatches"].iloc[0]),
                         "wall_s": float(g["wall_s"].iloc[0])})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------------------------------------- the track
class MaterialsTrack(ReportFromItems):
    name = "materials"
    sources = ("method.material", "method.metrics", "method.nets", "method.train")

    def skip_reason(self, ctx: TrackContext) -> str | None:
        if ctx.profile not in PROFILES:
            return f"no materials sizes for profile {ctx.profile!r} (profiles: {sorted(PROFILES)})"
        usable = usable_scenes(ctx.dataset_dir)
        for fam in ("flat", "room"):
            train, held, _ = _split_scenes(usable[fam])
            if train and held:
                return None
        return ("needs, in the train and in the test (or val) split, flat swatches with the maps "
                f"{list(MAPS)} or rooms with depth and material passes; usable scenes: {usable}")

    def run(self, ctx: TrackContext) -> None:
        import torch

        prof = PROFILES[ctx.profile]
        threads_before = torch.get_num_threads()
        if prof.threads is not None:
            torch.set_num_threads(prof.threads)
        try:
            self._run(ctx, prof)
        finally:
            torch.set_num_threads(threads_before)

    def _run(self, ctx: TrackContext, prof: MaterialsProfile) -> None:
        from method.material.capture import CaptureConfig

        t_start = time.perf_counter()
        out = Path(ctx.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        notes: dict[str, Any] = {"profile": dataclasses.asdict(prof), "skipped": {}, "held_out_split": {},
                                 "device": ctx.device, "convention": prof.convention,
                                 "capture": dataclasses.asdict(CaptureConfig())}
        usable = usable_scenes(ctx.dataset_dir)
        jobs, baseline_frames, error_frames = [], [], []
        base = {"profile": dataclasses.asdict(prof), "dataset": str(ctx.dataset_dir), "device": ctx.device,
                "eval_seed": ctx.seed}

        train_ids, held_ids, split = _split_scenes(usable["flat"])
        held_ids = held_ids[: prof.max_eval_swatches]
        if not train_ids or not held_ids:
            notes["skipped"]["flat"] = (f"flat swatches: {len(train_ids)} in train, {len(held_ids)} held out "
                                        "(need at least one of each)")
        else:
            # the curves (choices made while training) read the val split where the held-out one is test
            val_ids = usable["flat"].get("val", []) if split == "test" else []
            curve_ids = (val_ids or held_ids)[: prof.curve_swatches]
            notes["held_out_split"]["flat"] = {"split": split, "train": train_ids, "held_out": held_ids,
                                               "curve": {"split": "val" if val_ids else split, "scenes": curve_ids}}
            t0 = time.perf_counter()
            frames, errors = self._flat_baselines(ctx, train_ids, held_ids, t0)
            baseline_frames += frames
            error_frames += errors
            self._flat_direct(ctx, prof, train_ids, held_ids, notes)
            self._flat_landscape(ctx, prof, train_ids, held_ids, notes)
            for loss in prof.losses:
                for seed in prof.seeds:
                    jobs.append({**base, "model": "flat", "loss": loss, "seed": seed, "train_ids": train_ids,
                                 "held_ids": held_ids, "curve_ids": curve_ids, "loop_seed": ctx.seed * 1000 + seed,
                                 "out_dir": str(out / "runs" / "flat" / loss / f"seed{seed}")})

        train_ids, held_ids, split = _split_scenes(usable["room"])
        try:
            if not train_ids or not held_ids:
                raise ValueError(f"room sequences: {len(train_ids)} in train, {len(held_ids)} held out "
                                 "(need at least one of each)")
            train_ids = train_ids[: prof.max_train_scenes]
            train_seq, held_seq = _s2m_data(str(ctx.dataset_dir), tuple(train_ids), tuple(held_ids), prof.s2m_stride)
        except ValueError as e:
            notes["skipped"]["scan2material"] = str(e)
        else:
            frames = min(prof.s2m_frames, min(s.num_frames for s in train_seq + held_seq))
            notes["held_out_split"]["scan2material"] = {"split": split, "train": train_ids, "held_out": held_ids,
                                                        "frames": frames,
                                                        "image_hw": list(train_seq[0].rgb.shape[2:4])}
            baseline_frames += self._s2m_baselines(ctx, prof, train_seq, held_seq, held_ids, frames)
            for loss in prof.s2m_losses:
                for seed in prof.seeds:
                    jobs.append({**base, "model": "scan2material", "loss": loss, "seed": seed, "train_ids": train_ids,
                                 "held_ids": held_ids, "frames": frames, "loop_seed": ctx.seed * 1000 + seed,
                                 "out_dir": str(out / "runs" / "scan2material" / loss / f"seed{seed}")})
        write_json(out / "notes.json", notes)
        if not jobs and not baseline_frames:
            return
        if prof.workers > 1 and len(jobs) > 1:
            import multiprocessing as mp

            with ProcessPoolExecutor(max_workers=prof.workers, mp_context=mp.get_context("spawn")) as pool:
                runs = list(pool.map(run_job, jobs))
        else:
            runs = [run_job(j) for j in jobs]
        runs_df = pd.DataFrame(runs, columns=["model", "loss", "seed", "steps", "train_s", "stopped", "wall_s"])
        scores = pd.concat([*baseline_frames, *[read_csv(Path(j["out_dir"]) / "scores.csv") for j in jobs]],
                           ignore_index=True)
        curves = pd.concat([read_csv(Path(j["out_dir"]) / "curve.csv") for j in jobs], ignore_index=True) \
            if jobs else pd.DataFrame(columns=["model", "loss", "seed", "step", "wall_s", "mean"])
        wall = pd.concat([runs_df[["model", "loss", "wall_s"]],
                          scores.groupby(["model", "loss"], as_index=False)["wall_s"].sum()
                          .query("loss in @BASELINES")], ignore_index=True)
        write_csv(out / "scores.csv", scores)
        write_csv(out / "runs.csv", runs_df)
        write_csv(out / "curves.csv", curves)
        if len(curves):
            write_csv(out / "plateau.csv", plateau_table(curves))
        summary = summarize_scores(scores, wall)
        write_csv(out / "summary.csv", summary)
        write_csv(out / "table1.csv", wide_table(summary, runs_df))
        write_csv(out / "claims.csv", claims_table(scores, wall, summary))
        error_frames += [read_csv(Path(j["out_dir"]) / "errors.csv") for j in jobs if j["model"] == "flat"]
        if error_frames:
            errors = pd.concat(error_frames, ignore_index=True)
            write_csv(out / "error_scores.csv", errors)
            write_csv(out / "errors.csv", summarize_errors(errors))
        write_csv(out / "thesis_table1.csv", pd.DataFrame([{"loss": k, **v, "wall_s": float("nan")}  # not ours to time
                                                           for k, v in THESIS_TABLE1.items()]))
        # the baselines drawn on the curves' own scenes: flat from its curve swatches (val where there is one),
        # Scan2Material from the first curve_swatches held-out rooms' scores
        curve_ids = {m: v["held_out"][: prof.curve_swatches] for m, v in notes["held_out_split"].items()
                     if isinstance(v, dict) and "held_out" in v and m != "flat"}
        levels = scores[(scores["loss"].isin(BASELINES)) & (scores["map"] == "mean")]
        levels = levels[[sw in curve_ids.get(m, []) for m, sw in zip(levels["model"], levels["swatch"])]]
        levels = levels.groupby(["model", "loss"], as_index=False)["ssim"].mean()
        if "flat" in notes["held_out_split"]:
            flat = notes["held_out_split"]["flat"]
            levels = pd.concat([self._flat_curve_levels(ctx, flat["train"], flat["curve"]["scenes"]), levels],
                               ignore_index=True)
        _plot(curves, levels, out / "ssim_vs_time.png")
        notes["wall_s"] = time.perf_counter() - t_start
        write_json(out / "notes.json", notes)

    @staticmethod
    def _flat_baselines(ctx, train_ids, held_ids, t0) -> tuple[list[pd.DataFrame], list[pd.DataFrame]]:
        """(score frames, error frames) of the three flat baselines on the held-out swatches."""
        from method.metrics.maps import map_errors
        from method.train import constant_maps, score_maps, train_mean_maps
        from method.train.flat import oracle_constant_maps

        train_sw, held_sw = _flat_data(str(ctx.dataset_dir), tuple(train_ids), tuple(held_ids))
        out, errors = [], []
        for name, pred in (("constant", constant_maps(held_sw)), ("train_mean", train_mean_maps(train_sw, held_sw)),
                           ("oracle_constant", oracle_constant_maps(held_sw))):
            t = time.perf_counter()
            out.append(_tidy_scores(score_maps(pred, held_sw), "flat", name, 0, held_ids, time.perf_counter() - t))
            t = time.perf_counter()
            errors.append(_tidy_errors(map_errors(pred, held_sw), "flat", name, 0, held_ids, time.perf_counter() - t))
        return out, errors

    @staticmethod
    def _flat_curve_levels(ctx, train_ids, curve_ids) -> pd.DataFrame:
        """Mean SSIM (model, loss, ssim) of the baselines on the flat curve swatches."""
        from method.train import constant_maps, score_maps, train_mean_maps
        from method.train.flat import oracle_constant_maps

        train_sw = _curve_data(str(ctx.dataset_dir), tuple(train_ids))  # the same cache: the training swatches
        curve_sw = _curve_data(str(ctx.dataset_dir), tuple(curve_ids))
        preds = {"constant": constant_maps(curve_sw), "train_mean": train_mean_maps(train_sw, curve_sw),
                 "oracle_constant": oracle_constant_maps(curve_sw)}
        rows = [{"model": "flat", "loss": k, "ssim": float(score_maps(p, curve_sw)["mean"].double().mean())}
                for k, p in preds.items()]
        return pd.DataFrame(rows)

    @staticmethod
    def _flat_direct(ctx, prof, train_ids, held_ids, notes) -> None:
        """The maps optimised directly (bench.tracks.materials_direct: direct.csv, direct_scores.csv, figures)."""
        from bench.tracks.materials_direct import DIRECT_PROFILES, run_direct

        dprof = DIRECT_PROFILES.get(ctx.profile)
        if dprof is None:
            notes["skipped"]["direct"] = f"no direct-optimisation sizes for profile {ctx.profile!r}"
            return
        if all((Path(ctx.out_dir) / f).is_file() for f in ("direct.csv", "direct_scores.csv", "direct_ssim.png")):
            # written last by run_direct: a resumed track (same key: same data, sources, profile) keeps them
            notes["direct"] = {**dataclasses.asdict(dprof), "resumed": True}
            return
        train_sw, held_sw = _flat_data(str(ctx.dataset_dir), tuple(train_ids), tuple(held_ids))
        t = time.perf_counter()
        run_direct(train_sw, held_sw, held_ids, dprof, convention=prof.convention, seed=ctx.seed,
                   out_dir=Path(ctx.out_dir))
        notes["direct"] = {**dataclasses.asdict(dprof), "wall_s": time.perf_counter() - t}

    @staticmethod
    def _flat_landscape(ctx, prof, train_ids, held_ids, notes) -> None:
        """The loss landscape over specular × roughness (bench.tracks.materials_landscape: landscape*.csv, PNGs)."""
        from bench.tracks.materials_landscape import LANDSCAPE_PROFILES, run_landscape

        lprof = LANDSCAPE_PROFILES.get(ctx.profile)
        if lprof is None:
            notes["skipped"]["landscape"] = f"no landscape sizes for profile {ctx.profile!r}"
            return
        if all((Path(ctx.out_dir) / f"landscape_{loss}.png").is_file() for loss in ("L_R", "L_DR", "L_IR")):
            notes["landscape"] = {**dataclasses.asdict(lprof), "resumed": True}  # written last: kept on a resume
            return
        _, held_sw = _flat_data(str(ctx.dataset_dir), tuple(train_ids), tuple(held_ids))
        t = time.perf_counter()
        run_landscape(held_sw, held_ids, lprof, convention=prof.convention, seed=ctx.seed, out_dir=Path(ctx.out_dir))
        notes["landscape"] = {**dataclasses.asdict(lprof), "wall_s": time.perf_counter() - t}

    @staticmethod
    def _s2m_baselines(ctx, prof, train_seq, held_seq, held_ids, frames) -> list[pd.DataFrame]:
        import torch

        from method.nets import Scan2Material
        from method.train import evaluate_scan2material_sequences, train_mean_values

        torch.manual_seed(ctx.seed)
        model = Scan2Material(_s2m_task_config(prof, "l1", frames).net)  # its fusion only: the points
        consts = {"constant": {k: torch.full((v.shape[-1],), 0.5) for k, v in held_seq[0].material.items()},
                  "train_mean": train_mean_values(train_seq)}
        out = []
        for name, c in consts.items():
            t = time.perf_counter()
            per = evaluate_scan2material_sequences(model, held_seq, frames=frames, constant=c)
            out.append(_tidy_scores(per, "scan2material", name, 0, held_ids, time.perf_counter() - t))
        # oracle_constant: each held-out room's own mean values (over its depth pixels), one room at a time
        t = time.perf_counter()
        per_room = [evaluate_scan2material_sequences(model, [seq], frames=frames, constant=train_mean_values([seq]))
                    for seq in held_seq]
        per = {k: torch.cat([torch.as_tensor(p[k]).reshape(-1) for p in per_room]) for k in per_room[0]}
        out.append(_tidy_scores(per, "scan2material", "oracle_constant", 0, held_ids, time.perf_counter() - t))
        return out

    # ------------------------------------------------------------------------------------------ report
    def report_items(self, out_dir: Path) -> list:
        out_dir = Path(out_dir)
        notes = json.loads((out_dir / "notes.json").read_text()) if (out_dir / "notes.json").exists() else {}
        if not (out_dir / "summary.csv").exists():
            return ["No runs: " + "; ".join(f"{k}: {v}" for k, v in notes.get("skipped", {}).items())]
        summary = read_csv(out_dir / "summary.csv")
        table1 = read_csv(out_dir / "table1.csv")
        claims = read_csv(out_dir / "claims.csv")
        prof = notes.get("profile", {})
        budget = (f"{prof.get('budget_s')} s of training steps per run (evaluation excluded)"
                  if prof.get("budget_s") is not None else
                  f"{prof.get('steps')} steps per flat run, {prof.get('s2m_steps') or prof.get('steps')} per "
                  "Scan2Material run (equal for every loss)")
        items: list = [
            f"Loss convention: **{notes.get('convention')}** (method.material.conventions). Inputs: capture-like "
            f"images (flash shot + hemisphere views, 1/d², exposure, white balance, noise, clip, gamma, 8 bits; "
            f"config in notes.json), {prof.get('eval_views')} per held-out swatch, the same for every model. "
            f"Budget: {budget}, Adam lr {prof.get('lr')}, seeds {prof.get('seeds')}, device {notes.get('device')}. "
            "SSIM = method.metrics.map_ssim (normals as (n+1)/2; predictions clipped to [0, 1]). A cell is the mean "
            "over seeds of the per-seed mean over the held-out swatches; baselines are deterministic (one value). "
            f"Training crops ({prof.get('flat_crop')}²) rendered as {prof.get('flat_crop_geometry', 'whole')!r} "
            f"(window: at their place in the full swatch, the geometry of scoring), inputs fed "
            f"{prof.get('flat_input', 'unit')!r} (linear: x^2.2, as published), the normal's L1 term × "
            f"{prof.get('normal_weight', 1.0)} in L1, L_R+L1 and L_IR."]
        limits = budget_limits(table1, prof)
        if limits:
            items.append(limits)
        for model in dict.fromkeys(table1["model"]):
            held = notes.get("held_out_split", {}).get(model, {})
            t = table1[table1["model"] == model].drop(columns="model").dropna(axis=1, how="all")
            items.append(Table(t.reset_index(drop=True), title=model,
                               caption=f"Held-out split: {held.get('split')} ({len(held.get('held_out', []))} "
                                       f"scenes); trained on {len(held.get('train', []))} scenes. `steps`: mean "
                                       "over seeds; `wall_s`: the row's runs together."))
        items.append(Table(claims, title="Claims (paired over seeds × swatches)",
                           caption="diff = claimed-better minus other (mean SSIM); 95 % interval from the crossed "
                                   "seed × swatch variance (method.metrics.intervals); p_holm: two-sided t p-value, "
                                   "Holm-adjusted across every claim of the table; a verdict only where the interval "
                                   "excludes 0, p_holm < 0.05 and each trained side beats train_mean on that map "
                                   "outside its own interval."))
        for model in dict.fromkeys(summary["model"]):
            s = summary[summary["model"] == model]
            items.append(Table(s.reset_index(drop=True), title=f"{model}: 95 % intervals over seeds",
                               columns=("loss", "map", "ssim_mean", "ci95_low", "ci95_high", "n_seeds", "n_swatches")))
        thesis = read_csv(out_dir / "thesis_table1.csv")
        items.append(Table(thesis, title="Thesis Table 1 (§4.5.1)", columns=("loss", *MAPS, "mean"),
                           caption="300K iterations on 1,850 maps, 200 test sets, GTX 1080 Ti; CPU seconds here."))
        if (out_dir / "plateau.csv").exists():
            items.append(Table(read_csv(out_dir / "plateau.csv"), title="Did training reach a plateau?",
                               caption=f"Per run, on the SSIM-against-time curve (mean SSIM on the curve scenes): "
                                       f"plateau_step = the first evaluation after which {PLATEAU_PATIENCE} "
                                       f"evaluations raise the best mean by at most {PLATEAU_TOL}; reached = False: "
                                       "the budget ended before that, the table is a snapshot of a run still "
                                       "improving."))
        if (out_dir / "errors.csv").exists():
            items.append(Table(read_csv(out_dir / "errors.csv"), title="Map errors (flat)",
                               caption="rmse: per map, as stored (normals as unit vectors); angle_deg: mean angle "
                                       "between predicted and true normals; ssim_linear / ssim_srgb: SSIM of the "
                                       "albedos linear (as summary.csv) and sRGB-encoded (as an SSIM of 8-bit sRGB "
                                       "map files would be). value: mean over seeds of the per-seed swatch means, "
                                       "t 95 % interval over seeds (baselines: one value)."))
        if (out_dir / "direct.csv").exists():
            d = notes.get("direct", {})
            items.append(Table(read_csv(out_dir / "direct.csv"), title="Maps optimised directly (thesis Figs. 26, 28)",
                               caption=f"No network: the held-out swatches' maps themselves, from train_mean, at "
                                       f"{d.get('size') or 'full'} px, Adam lr {d.get('lr')} until the window mean "
                                       f"loss ({d.get('window')} steps) falls by at most {d.get('rtol')} relative "
                                       f"after {d.get('decays')} learning-rate decays (÷10), or {d.get('max_steps')} "
                                       f"steps; L_R(n), L_DR on n fixed configurations, seeds {d.get('seeds')}. "
                                       f"SSIM: mean over seeds × swatches with the crossed 95 % interval; "
                                       f"render_rmse: renders clipped to [0, 1] under {d.get('eval_renders')} fresh "
                                       "configurations; steps: mean over seeds; wall_s: the row's runs together."))
            if (out_dir / "direct_targets.csv").exists():
                items.append(Table(read_csv(out_dir / "direct_targets.csv"),
                                   title="Direct optimisation: which losses land near the truth?",
                                   caption="yes: every map's 95 % interval lies above SSIM 0.95; no: some map's "
                                           "lies below it; else inconclusive (direct.csv's intervals)."))
            items.append(Figure("direct_maps.png", "Maps optimised directly (Fig. 28's layout)",
                                "The first held-out swatch, seed 0: ground truth, the start, then each loss; the "
                                "last column renders each row under one fresh configuration."))
            items.append(Figure("direct_ssim.png", "Direct optimisation: SSIM per map",
                                "direct.csv's rows with their 95 % intervals over seeds × swatches."))
        if (out_dir / "landscape_summary.csv").exists():
            d = notes.get("landscape", {})
            items.append(Table(read_csv(out_dir / "landscape_summary.csv"),
                               title="Loss landscape over specular × roughness (thesis Fig. 27)",
                               caption=f"Homogeneous truths (the mean material of the first {d.get('truths')} held-out "
                                       f"swatches, grey specular), a {d.get('grid')}² grid of grey S × R with the "
                                       f"truth's normal and diffuse, on {d.get('size')}² px under n fixed light/view "
                                       f"configurations, seeds {d.get('seeds')}; n_samples 0: L_IR's closed form. "
                                       "minima: regional minima of the sampled grid (plateaus once, borders "
                                       "included); distance: global minimum to the truth in (S, R); per-case rows "
                                       "in landscape.csv."))
            for loss in ("L_R", "L_DR", "L_IR"):
                items.append(Figure(f"landscape_{loss}.png", f"Landscape of {loss}",
                                    "log10 of the loss, first truth, seed 0; star: truth, dots: regional minima, "
                                    "cross: global minimum."))
        for k, v in notes.get("skipped", {}).items():
            items.append(f"- {k} skipped: {v}")
        items.append(Figure("ssim_vs_time.png", "SSIM against training time",
                            "Mean SSIM on the curve scenes (flat: the val split where the held-out split is test; "
                            "notes.json names them) against training seconds; black lines: the baselines on the "
                            "same scenes."))
        return items


def _plot(curves: pd.DataFrame, baselines: pd.DataFrame, path: Path) -> None:
    """Mean SSIM against training seconds per run; ``baselines`` (model, loss, ssim) on the same scenes as lines."""
    from bench.plots import new_figure

    models = list(dict.fromkeys([*curves.get("model", []), *baselines["model"]]))
    fig, axes = new_figure(max(len(models), 1))
    colours = dict(zip(TRAINED, ["tab:gray", "tab:purple", "tab:blue", "tab:orange", "tab:green"]))
    for ax, model in zip(axes[0], models):
        df = curves[curves["model"] == model] if len(curves) else curves
        for (loss, seed), run in (df.groupby(["loss", "seed"], sort=False) if len(df) else []):
            first = seed == df[df["loss"] == loss]["seed"].min()
            ax.plot(run["wall_s"], run["mean"], color=colours.get(loss), alpha=0.7, marker=".",
                    label=loss if first else None)
        for base, style in zip(BASELINES, ("--", ":", "-.")):
            row = baselines[(baselines["model"] == model) & (baselines["loss"] == base)]
            if len(row):
                ax.axhline(float(row["ssim"].iloc[0]), color="black", ls=style, lw=1, label=base)
        ax.set_title(f"{model}: mean SSIM of the maps", fontsize=9)
        ax.set_xlabel("training time (s)")
        ax.set_ylabel("SSIM (held out)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)
