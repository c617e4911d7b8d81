"""Direct optimisation of the held-out swatches' maps (thesis Figs. 26 and 28), part of the materials track.

For every held-out flat swatch, the four maps themselves (no network) are optimised from ``train_mean`` (the
training swatches' mean maps, flat normal) by :func:`method.material.direct.optimise_maps` under each row of
:data:`DIRECT_ROWS` until its convergence rule stops (window mean loss falling by no more than ``rtol`` relative, the
learning rate divided by 10 at each plateau before the last, or ``max_steps``): the map L1, L_R with 1 and with 9
fixed light/view configurations (renders of the ground truth), L_DR on the same 9 configurations as L_R (9) (the
generator is keyed by (track seed, count, seed)), and L_IR. Rows with configurations run once per seed (each seed
draws its own configurations); L1 and L_IR are deterministic (one "seed"). All swatches of a (row, seed) run are
optimised in one batch, area-averaged to ``size``×``size`` first (the profile's cost; the ground truth scored is
the averaged one). The row ``train_mean`` is the start (0 steps).

Scores: map SSIM by :func:`method.metrics.map_ssim` (the one rule, normals as (n+1)/2), and the render error
(:func:`method.material.direct.render_error`: RMSE of renders clipped to [0, 1]) on ``eval_renders`` fresh
configurations drawn by the published scheme from a generator of their own, the same for every row and seed.

Files (in the materials track's out_dir): ``direct_scores.csv`` (loss, seed, swatch, map, ssim, render_rmse, steps,
converged, wall_s: every score), ``direct.csv`` (DESIGN.md: loss, map, ssim_mean, ci95_low, ci95_high,
render_rmse, n_swatches, steps, wall_s — the mean over seeds × swatches with the crossed 95 % interval of
:func:`method.metrics.crossed_interval`; render_rmse the mean over the same; steps the mean over seeds; wall_s the
row's runs together), ``direct_targets.csv`` (:func:`direct_targets`: does the row land near the truth on every
map, the target ``materials.direct_near_truth`` of bench/targets.toml, decided by the intervals),
``direct_maps.png`` (Fig. 28's layout: the first held-out swatch, seed 0) and ``direct_ssim.png`` (SSIM per map and
row with its interval).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import pandas as pd
import torch

from bench.io import save_figure, write_csv
from bench.targets import target
from dataformat.channels import MAP_NAMES

DIRECT_ROWS = {  # row name -> (method.material.direct loss, fixed configurations)
    "L1": ("L1", 0),
    "L_R(1)": ("L_R", 1),
    "L_R(9)": ("L_R", 9),
    "L_DR": ("L_DR", 9),
    "L_IR": ("L_IR", 0),
}
START = "train_mean"
DIRECT_COLUMNS = ["loss", "map", "ssim_mean", "ci95_low", "ci95_high", "render_rmse", "n_swatches", "steps", "wall_s"]
SCORE_COLUMNS = ["loss", "seed", "swatch", "map", "ssim", "render_rmse", "steps", "converged", "wall_s"]
NEAR_TRUTH = target("materials.direct_near_truth")
"""Fig. 28's question: does a loss land near the truth (SSIM 1) on every map, its interval above the target's line
(bench/targets.toml)?"""
TARGET_COLUMNS = ["loss", "lands_near_truth", "maps_within", "maps_outside", "worst_map", "worst_ci95_low",
                  "worst_ci95_high", "wall_s"]


@dataclasses.dataclass(frozen=True)
class DirectProfile:
    """Sizes of the direct optimisation in one materials profile."""

    size: int | None = 32
    """Swatches are area-averaged to size×size before optimising (None: full resolution)."""
    seeds: tuple[int, ...] = (0, 1)
    """Configuration draws of the rows with configurations."""
    lr: float = 0.02
    window: int = 50
    rtol: float = 1e-3
    decays: int = 2
    max_steps: int = 3000
    eval_renders: int = 16
    """Fresh light/view configurations of the render error."""
    max_swatches: int | None = None
    """Optimise at most this many held-out swatches (None: all)."""
    workers: int = 2
    """(row, seed) runs at once, one process each, one torch thread each."""


DIRECT_PROFILES = {
    "quick": DirectProfile(size=16, seeds=(0,), window=10, max_steps=40, eval_renders=3, max_swatches=2, workers=1),
    # default: 32 held-out swatches at 32², 2 seeds. L_R (9) is the cost: the slowest step, and the most steps to
    # its stop (direct.csv's steps and wall_s: `python -m bench run data/default --tracks materials`)
    "default": DirectProfile(),
    "full": DirectProfile(size=None, seeds=(0, 1, 2, 3, 4), max_steps=20_000),
}


def _generator(*key: Any) -> torch.Generator:
    """A CPU generator seeded by a stable hash of ``key``."""
    digest = hashlib.sha256(":".join(map(str, key)).encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") & (2**63 - 1))


def fresh_lightview(like: dict[str, torch.Tensor], n: int, seed: int):
    """The ``n`` evaluation configurations (B, n, H, W, 3) of the render error (published scheme), drawn from a
    generator of their own (track seed ``seed``): the same for every row and seed."""
    from method.material.lightview import sample_flat_lightview

    B, _, H, W = like["normal"].shape
    return sample_flat_lightview(B, H, W, n, _generator("direct-eval", seed), dtype=like["normal"].dtype)


def run_direct_job(job: dict) -> dict:
    """One (row, seed) run over every swatch: optimise, score; returns scores and the first swatch's maps."""
    from method.material.direct import DirectConfig, optimise_maps, render_error
    from method.metrics.maps import map_ssim

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    loss, n = DIRECT_ROWS[job["row"]] if job["row"] != START else (None, 0)
    start, target = job["start"], job["target"]
    if loss is None:
        maps, steps, converged = start, 0, True
    else:
        cfg = DirectConfig(loss=loss, n_renders=max(n, 1), convention=job["convention"], lr=job["lr"],
                           window=job["window"], rtol=job["rtol"], decays=job["decays"], max_steps=job["max_steps"])
        res = optimise_maps(start, target, cfg, _generator("direct", job["track_seed"], n, job["seed"]))
        maps, steps, converged = res.maps, res.steps, res.converged
    ssim = map_ssim(maps, target)
    rmse = render_error(maps, target, fresh_lightview(target, job["eval_renders"], job["track_seed"]))
    wall = time.perf_counter() - t0
    rows = [{"loss": job["row"], "seed": job["seed"], "swatch": sw, "map": m, "ssim": float(ssim[m][i]),
             "render_rmse": float(rmse[i]), "steps": steps, "converged": converged}
            for i, sw in enumerate(job["swatches"]) for m in (*MAP_NAMES, "mean")]
    print(f"materials direct: {job['row']} seed {job['seed']}: {steps} steps ({'converged' if converged else 'max'}), "
          f"mean SSIM {float(ssim['mean'].mean()):.3f}, render RMSE {float(rmse.mean()):.4f}", flush=True)
    return {"rows": rows, "wall_s": wall, "first": {k: v[:1].clone() for k, v in maps.items()}}


def summarize_direct(scores: pd.DataFrame, wall: dict[str, float]) -> pd.DataFrame:
    """direct.csv from direct_scores.csv: per (row, map) the mean over seeds × swatches with the crossed 95 %
    interval (one seed: the t interval over swatches), the mean render RMSE over the same, the swatch count, the
    mean steps over seeds and the row's wall seconds (``wall``: row -> seconds)."""
    from method.metrics.intervals import crossed_interval

    out = []
    for (loss, m), g in scores.groupby(["loss", "map"], sort=False):
        mat = g.pivot_table(index="seed", columns="swatch", values="ssim")  # (seeds, swatches)
        iv = crossed_interval(mat.to_numpy())
        out.append({"loss": loss, "map": m, "ssim_mean": iv.mean, "ci95_low": iv.low, "ci95_high": iv.high,
                    "render_rmse": float(g["render_rmse"].mean()), "n_swatches": int(g["swatch"].nunique()),
                    "steps": float(g.groupby("seed")["steps"].first().mean()), "wall_s": float(wall.get(loss, 0.0))})
    return pd.DataFrame(out, columns=DIRECT_COLUMNS)


def direct_targets(summary: pd.DataFrame, line: float = NEAR_TRUTH.bound) -> pd.DataFrame:
    """direct_targets.csv: per row of direct.csv, whether it lands near the truth on every map (SSIM ≥ ``line``),
    with its intervals: ``yes`` when every map's ci95_low ≥ line, ``no`` when some map's ci95_high is below the
    line, else ``inconclusive``; the maps whose interval lies above / below the line, the map of the
    lowest SSIM with its interval, and the row's wall seconds. A bound that is NaN (no interval) decides nothing."""
    out = []
    for loss, g in summary[summary["map"].isin(MAP_NAMES)].groupby("loss", sort=False):
        within = [m for m, lo in zip(g["map"], g["ci95_low"]) if lo >= line]
        outside = [m for m, hi in zip(g["map"], g["ci95_high"]) if hi < line]
        verdict = "yes" if len(within) == len(g) else "no" if outside else "inconclusive"
        worst = g.loc[g["ssim_mean"].idxmin()]
        out.append({"loss": loss, "lands_near_truth": verdict, "maps_within": " ".join(within) or "-",
                    "maps_outside": " ".join(outside) or "-", "worst_map": worst["map"],
                    "worst_ci95_low": float(worst["ci95_low"]), "worst_ci95_high": float(worst["ci95_high"]),
                    "wall_s": float(g["wall_s"].iloc[0])})
    return pd.DataFrame(out, columns=TARGET_COLUMNS)


def run_direct(train_sw: dict[str, torch.Tensor], held_sw: dict[str, torch.Tensor], held_ids: list[str],
               prof: DirectProfile, *, convention: str, seed: int, out_dir: Path) -> pd.DataFrame:
    """Run every row of :data:`DIRECT_ROWS` (and the start) on the held-out swatches and write the files of the
    module docstring into ``out_dir``; returns direct.csv's frame.

    Args:
        train_sw, held_sw: maps {map: (S, C, H, W)} of the training and the held-out swatches.
        held_ids: the held-out scene ids (S,), in ``held_sw``'s order.
        prof: sizes; convention: the loss convention of L1, L_R, L_DR; seed: the track seed.
    """
    from method.material.direct import downsample_maps
    from method.train.flat import train_mean_maps

    ids = list(held_ids)[: prof.max_swatches]
    held = {k: v[: len(ids)] for k, v in held_sw.items()}
    start = train_mean_maps(train_sw, held)
    if prof.size is not None:
        held, start = downsample_maps(held, prof.size), downsample_maps(start, prof.size)
    base = {"start": start, "target": held, "swatches": ids, "convention": convention, "lr": prof.lr,
            "window": prof.window, "rtol": prof.rtol, "decays": prof.decays, "max_steps": prof.max_steps,
            "eval_renders": prof.eval_renders,
            "track_seed": seed}
    jobs = [{**base, "row": START, "seed": 0}]
    for row, (_, n) in DIRECT_ROWS.items():
        for s in (prof.seeds if n else (0,)):
            jobs.append({**base, "row": row, "seed": s})
    if prof.workers > 1:
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=prof.workers, mp_context=mp.get_context("spawn")) as pool:
            results = list(pool.map(run_direct_job, jobs))
    else:
        results = [run_direct_job(j) for j in jobs]
    frames, wall, first = [], {}, {}
    for j, r in zip(jobs, results):
        df = pd.DataFrame(r["rows"])
        df["wall_s"] = r["wall_s"] / len(df)  # each row's share: the rows sum to the run's seconds
        frames.append(df)
        wall[j["row"]] = wall.get(j["row"], 0.0) + r["wall_s"]
        if j["seed"] == min(prof.seeds) or j["row"] in (START, "L1", "L_IR"):
            first.setdefault(j["row"], r["first"])
    scores = pd.concat(frames, ignore_index=True)[SCORE_COLUMNS]
    summary = summarize_direct(scores, wall)
    write_csv(out_dir / "direct_scores.csv", scores)
    write_csv(out_dir / "direct.csv", summary)
    write_csv(out_dir / "direct_targets.csv", direct_targets(summary))
    gt0 = {k: v[:1] for k, v in held.items()}
    plot_direct_maps(gt0, first, fresh_lightview(gt0, 1, seed), out_dir / "direct_maps.png",
                     title=f"held-out swatch {ids[0]}, seed {min(prof.seeds)}")
    plot_direct_ssim(summary, out_dir / "direct_ssim.png")
    return summary


def _srgb(x: torch.Tensor) -> torch.Tensor:
    """Linear [0, 1] -> sRGB-encoded (IEC 61966-2-1), for display."""
    x = x.clamp(0, 1)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.clamp_min(0.0031308) ** (1 / 2.4) - 0.055)


def plot_direct_maps(gt: dict[str, torch.Tensor], rows: dict[str, dict[str, torch.Tensor]], lightview, path: Path,
                     *, title: str = "") -> None:
    """Fig. 28's layout: one row per optimised result (ground truth first), columns normal ((n+1)/2), diffuse,
    roughness, specular (albedos shown sRGB-encoded) and a render under one fresh configuration (clipped, sRGB).

    Args:
        gt: the ground truth {map: (1, C, H, W)}; rows: row name -> maps of the same shapes.
        lightview: one configuration (1, 1, H, W, 3).
    """
    from bench.plots import new_figure
    from method.material.render_flat import render_flat

    names = ["ground truth", *rows]
    all_maps = [gt, *rows.values()]
    fig, axes = new_figure(5, len(names), panel_size=(1.6, 1.6))
    for r, (name, m) in enumerate(zip(names, all_maps)):
        with torch.no_grad():
            render = render_flat(m, lightview)[0, 0]  # (3, H, W)
        panels = [(m["normal"][0] + 1) / 2, _srgb(m["diffuse"][0]), m["roughness"][0].expand(3, -1, -1),
                  _srgb(m["specular"][0]), _srgb(render)]
        for c, img in enumerate(panels):
            ax = axes[r, c]
            ax.imshow(img.clamp(0, 1).permute(1, 2, 0).numpy(), interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(("normal", "diffuse", "roughness", "specular", "render")[c], fontsize=8)
            if c == 0:
                ax.set_ylabel(name, fontsize=8)
    fig.suptitle(f"Direct optimisation from train_mean ({title})", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_direct_ssim(summary: pd.DataFrame, path: Path) -> None:
    """Grouped bars: SSIM per map (and mean) for each row of direct.csv, with its 95 % interval."""
    import numpy as np

    from bench.plots import new_figure

    maps = [*MAP_NAMES, "mean"]
    losses = list(dict.fromkeys(summary["loss"]))
    fig, axes = new_figure(1, panel_size=(8.0, 3.6))
    ax = axes[0, 0]
    width = 0.8 / max(len(losses), 1)
    for i, loss in enumerate(losses):
        s = summary[summary["loss"] == loss].set_index("map").reindex(maps)
        x = np.arange(len(maps)) + (i - (len(losses) - 1) / 2) * width
        lo = (s["ssim_mean"] - s["ci95_low"]).fillna(0).clip(lower=0)
        hi = (s["ci95_high"] - s["ssim_mean"]).fillna(0).clip(lower=0)
        ax.bar(x, s["ssim_mean"], width, yerr=[lo, hi], capsize=2, label=loss)
    ax.set_xticks(np.arange(len(maps)), maps)
    ax.set_ylabel("SSIM to the ground truth")
    ax.set_ylim(0, 1.05)
    ax.set_title("Maps optimised directly (no network), 95 % intervals over seeds × swatches", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    save_figure(fig, path)
