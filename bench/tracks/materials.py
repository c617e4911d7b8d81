"""Materials track (the thesis's Table 1): SSIM of recovered maps per training loss, under equal wall-clock budgets.

Two models, each trained with four losses and ``len(seeds)`` seeds, every run with the same budget of
training seconds (:class:`method.train.loop.LoopConfig` ``budget_s``; evaluation time is excluded):

- **flat** — :class:`method.nets.FlatMultiViewNet` (thesis §4.6.1) on the ``flat`` swatches of the train split,
  inputs rendered on the fly (1–5 views); losses L1, L_R, L_DR, L_IR (DESIGN.md). Scored on the held-out
  swatches with 10 input renders each (thesis §4.5.1), SSIM (``bench.ssim``) per map: normal as (n+1)/2,
  diffuse, roughness, specular, and their mean.
- **scan2material** — :class:`method.nets.Scan2Material` (thesis §5.3) on the room sequences of the train
  split; losses L1 on points and the reflection loss with its disentangled / integrated variants (the
  point versions of L_R / L_DR / L_IR). Scored on held-out rooms: per-point predictions splatted into each
  camera (``bench.metrics.splat.splat_points``) and compared with that frame's passes (diffuse, specular,
  roughness; normals are not predicted); ``coverage`` is the fraction of depth pixels that got a point.

Held-out scenes: the manifest's scene-level "test" split, else "val" (said in the report). Each run is
evaluated every ``eval_every_s`` training seconds, giving SSIM against wall time.

Files (in ctx.out_dir): ``curves.csv`` (every evaluation: model, loss, seed, step, wall_s = training
seconds, eval_s, the SSIMs), ``final.csv`` (the last evaluation of each run, with steps and the run's
total wall seconds), ``summary.csv`` (mean/std over seeds), ``thesis_table1.csv``, ``notes.json``
(splits used, parts skipped and why, settings), ``ssim_vs_time.png``; runs/ holds each run's config,
checkpoint and loss curve (a rerun resumes them).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import pandas as pd

from bench.tracks.base import TrackContext

MAPS = ("normal", "diffuse", "roughness", "specular")
LOSSES = {  # display name -> (flat task loss, Scan2Material task loss)
    "L1": ("l1", "l1"),
    "L_R": ("rendering", "reflection"),
    "L_DR": ("disentangled", "disentangled"),
    "L_IR": ("integrated", "integrated"),
}

THESIS_TABLE1 = {
    # Thesis §4.5.1, "Table 1: Average SSIM on test set map predictions. Higher is better." (p. 45 in the list of
    # tables): flat multi-image network, 300K iterations on Deschaintre et al. 2019's 1,850 maps, 200 test map
    # sets with 10 input renders each. The thesis has no L1 row.
    "L_R": {"normal": 0.948, "diffuse": 0.861, "roughness": 0.780, "specular": 0.873, "mean": 0.866},
    "L_DR": {"normal": 0.95, "diffuse": 0.839, "roughness": 0.836, "specular": 0.887, "mean": 0.878},
    "L_IR": {"normal": 0.917, "diffuse": 0.811, "roughness": 0.836, "specular": 0.908, "mean": 0.868},
}


@dataclasses.dataclass(frozen=True)
class MaterialsProfile:
    """Sizes of one profile."""

    budget_s: float
    """Training seconds per run (equal for every loss)."""
    eval_every_s: float
    """Evaluate every this many training seconds."""
    seeds: tuple[int, ...] = (0, 1, 2)
    losses: tuple[str, ...] = tuple(LOSSES)
    lr: float = 1e-3
    flat_widths: tuple[int, ...] = (8, 16, 32)
    flat_features: int = 16
    flat_crop: int = 32
    flat_eval_views: int = 10
    flat_eval_max: int | None = None
    """Score at most this many held-out swatches (None: all)."""
    flat_eval_size: int | None = None
    """Score the central size×size window of each held-out swatch (None: the whole swatch)."""
    s2m_stride: int = 2
    s2m_frames: int = 4
    s2m_unet: tuple[int, ...] = (8, 16)
    s2m_embedding: int = 8
    s2m_pv: tuple[int, ...] = (16, 16)
    s2m_resolutions: tuple[int, ...] = (8, 4)
    max_train_scenes: int = 16
    """At most this many training rooms are held in memory."""
    threads: int | None = 1
    """torch CPU threads during the runs (None: leave torch's default). One thread: these small convolutions
    gain little from two, and OpenMP's spin-waiting on a shared 2-core machine made a step ~30x slower."""


PROFILES = {
    "quick": MaterialsProfile(budget_s=2.5, eval_every_s=1.25),
    "default": MaterialsProfile(budget_s=30.0, eval_every_s=10.0, flat_widths=(16, 32, 64), flat_features=32,
                                flat_crop=64, flat_eval_max=4, flat_eval_size=64,
                                s2m_unet=(8, 16, 32), s2m_embedding=16, s2m_pv=(32, 32), s2m_resolutions=(16, 8)),
    "full": MaterialsProfile(budget_s=900.0, eval_every_s=60.0, flat_widths=(32, 64, 128, 256), flat_features=64,
                             flat_crop=128, s2m_stride=1, s2m_unet=(16, 32, 64), s2m_embedding=32, s2m_pv=(64, 64),
                             s2m_resolutions=(32, 16), max_train_scenes=512, threads=None),
}


def usable_scenes(root: Path) -> dict[str, dict[str, list[str]]]:
    """{family: {split: scene ids}} of the scenes this track can use: flat swatches holding all four maps,
    rooms holding depth and at least one of diffuse/specular/roughness (from the manifest's pass lists)."""
    from method.io.dataset import read_records

    need = {"flat": lambda p: set(MAPS) <= p,
            "room": lambda p: "depth" in p and bool(p & {"diffuse", "specular", "roughness"})}
    passes: dict[tuple[str, str, str], set[str]] = {}
    for rec in read_records(root):
        fam = rec.get("family", rec["scene_id"].split("_")[0])
        key = (fam, str(rec.get("split")), rec["scene_id"])
        passes[key] = passes.get(key, set(rec["passes"])) & set(rec["passes"])  # a pass every frame has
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


class MaterialsTrack:
    name = "materials"

    def skip_reason(self, ctx: TrackContext) -> str | None:
        usable = usable_scenes(ctx.dataset_dir)
        for fam in ("flat", "room"):
            train, held, _ = _split_scenes(usable[fam])
            if train and held:
                return None
        return ("needs, in the train and in the test (or val) split, flat swatches with the maps "
                f"{list(MAPS)} or rooms with depth and material passes; usable scenes: {usable}")

    # ------------------------------------------------------------------------------------------ run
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
        import torch

        from method.nets import FlatNetConfig, Scan2MaterialConfig
        from method.train import (
            FlatTask,
            FlatTaskConfig,
            LoopConfig,
            Scan2MaterialTask,
            Scan2MaterialTaskConfig,
            evaluate_flat,
            evaluate_scan2material,
            load_sequences,
            load_swatches,
            train,
        )

        out = Path(ctx.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        notes: dict[str, Any] = {"profile": dataclasses.asdict(prof), "skipped": {}, "held_out_split": {},
                                 "device": ctx.device, "torch_threads": torch.get_num_threads()}
        parts = []  # (model, make_task(loss), evaluate)

        usable = usable_scenes(ctx.dataset_dir)
        train_ids, held_ids, split = _split_scenes(usable["flat"])
        if not train_ids or not held_ids:
            notes["skipped"]["flat"] = (f"flat swatches: {len(train_ids)} in train, {len(held_ids)} held out "
                                        "(need at least one of each)")
        else:
            notes["held_out_split"]["flat"] = {"split": split, "train": train_ids, "held_out": held_ids}
            train_sw = load_swatches(ctx.dataset_dir, train_ids)
            test_sw = load_swatches(ctx.dataset_dir, held_ids[: prof.flat_eval_max])
            if prof.flat_eval_size is not None and prof.flat_eval_size < min(test_sw["diffuse"].shape[-2:]):
                H, W = test_sw["diffuse"].shape[-2:]
                r0, c0, e = (H - prof.flat_eval_size) // 2, (W - prof.flat_eval_size) // 2, prof.flat_eval_size
                test_sw = {k: v[..., r0:r0 + e, c0:c0 + e].contiguous() for k, v in test_sw.items()}
            notes["held_out_split"]["flat_scored"] = {"swatches": int(test_sw["diffuse"].shape[0]),
                                                      "size": list(test_sw["diffuse"].shape[-2:])}
            side = min(train_sw["diffuse"].shape[-2:])
            net = FlatNetConfig(widths=prof.flat_widths, global_width=prof.flat_features,
                                features=prof.flat_features, head_width=prof.flat_features)

            def flat_task(loss, _sw=train_sw, _net=net, _side=side, _ids=train_ids):
                cfg = FlatTaskConfig(loss=loss, crop=min(prof.flat_crop, _side), net=_net)
                return FlatTask(cfg, _sw, source={"dataset": str(ctx.dataset_dir), "scenes": _ids})

            parts.append(("flat", flat_task, lambda m, _t=test_sw: evaluate_flat(
                m, _t, views=prof.flat_eval_views, seed=ctx.seed)))

        train_ids, held_ids, split = _split_scenes(usable["room"])
        try:
            if not train_ids or not held_ids:
                raise ValueError(f"room sequences: {len(train_ids)} in train, {len(held_ids)} held out "
                                 "(need at least one of each)")
            train_seq = load_sequences(ctx.dataset_dir, train_ids[: prof.max_train_scenes], prof.s2m_stride)
            test_seq = load_sequences(ctx.dataset_dir, held_ids, prof.s2m_stride)
        except ValueError as e:
            notes["skipped"]["scan2material"] = str(e)
        else:
            frames = min(prof.s2m_frames, min(s.num_frames for s in train_seq + test_seq))
            notes["held_out_split"]["scan2material"] = {"split": split, "train": [s.scene_id for s in train_seq],
                                                        "held_out": held_ids, "frames": frames,
                                                        "image_hw": list(train_seq[0].rgb.shape[2:4])}
            net = Scan2MaterialConfig(unet_widths=prof.s2m_unet, embedding=prof.s2m_embedding, pv_widths=prof.s2m_pv,
                                      pv_resolutions=prof.s2m_resolutions, head_width=2 * prof.s2m_pv[-1])

            def s2m_task(loss, _seq=train_seq, _net=net, _frames=frames):
                cfg = Scan2MaterialTaskConfig(loss=loss, frames=_frames, stride=prof.s2m_stride, net=_net)
                return Scan2MaterialTask(cfg, _seq, source={"dataset": str(ctx.dataset_dir)})

            parts.append(("scan2material", s2m_task, lambda m, _t=test_seq, _f=frames: evaluate_scan2material(
                m, _t, frames=_f)))

        _write_json(out / "notes.json", notes)
        curves, finals = [], []
        for model_name, make_task, evaluate in parts:
            for loss in prof.losses:
                task_loss = LOSSES[loss][0 if model_name == "flat" else 1]
                for seed in prof.seeds:
                    t0 = time.perf_counter()
                    loop = LoopConfig(seed=ctx.seed * 1000 + seed, steps=10**9, budget_s=prof.budget_s, lr=prof.lr,
                                      checkpoint_every=100, eval_every_s=prof.eval_every_s, device=ctx.device)
                    res = train(make_task(task_loss), loop, out / "runs" / model_name / loss / f"seed{seed}",
                                evaluate=evaluate)
                    ev = res.evals.assign(model=model_name, loss=loss, seed=seed)
                    curves.append(ev)
                    last = ev.iloc[-1].to_dict()
                    last.update(steps=res.steps, train_s=res.train_s, run_wall_s=time.perf_counter() - t0)
                    finals.append(last)
                    print(f"materials: {model_name} {loss} seed {seed}: {res.steps} steps, "
                          f"mean SSIM {last['mean']:.3f}", flush=True)
        if not parts:
            return
        curves_df = pd.concat(curves, ignore_index=True)
        final_df = pd.DataFrame(finals)
        final_df["wall_s"] = final_df["run_wall_s"]  # what the row cost: training + evaluations (+ resume)
        _write_csv(out / "curves.csv", curves_df)
        _write_csv(out / "final.csv", final_df)
        from bench.tables import summarize

        values = [c for c in [*MAPS, "mean", "coverage", "steps", "train_s", "wall_s"] if c in final_df]
        summary = summarize(final_df, ["model", "loss"], values)
        cost = final_df.groupby(["model", "loss"], sort=False)["wall_s"].sum().rename("wall_s").reset_index()
        summary = summary.merge(cost, on=["model", "loss"])  # wall_s: what the row's runs cost together
        _write_csv(out / "summary.csv", summary)
        thesis = pd.DataFrame([{"loss": k, **v, "wall_s": float("nan")} for k, v in THESIS_TABLE1.items()])
        _write_csv(out / "thesis_table1.csv", thesis)
        _plot(curves_df, out / "ssim_vs_time.png", prof.budget_s)

    # ------------------------------------------------------------------------------------------ report
    def report(self, out_dir: Path) -> str:
        from bench.tables import frame_markdown, markdown_table

        out_dir = Path(out_dir)
        notes = json.loads((out_dir / "notes.json").read_text()) if (out_dir / "notes.json").exists() else {}
        lines = ["## Materials (thesis Table 1)", ""]
        if not (out_dir / "final.csv").exists():
            lines.append("No runs: " + "; ".join(f"{k}: {v}" for k, v in notes.get("skipped", {}).items()))
            return "\n".join(lines) + "\n"
        final = pd.read_csv(out_dir / "final.csv")
        thesis = pd.read_csv(out_dir / "thesis_table1.csv")
        prof = notes.get("profile", {})
        lines += [
            f"Each run trains for the same budget of {prof.get('budget_s')} s of training steps (evaluation excluded) "
            f"with Adam (lr {prof.get('lr')}), seeds {prof.get('seeds')}; SSIM = `bench.ssim` (DESIGN.md), normals "
            "as (n+1)/2, mean ± sample std over seeds. Device: " + str(notes.get("device")) + ".",
            "",
        ]
        for model in final["model"].unique():
            df = final[final["model"] == model]
            held = notes.get("held_out_split", {}).get(model, {})
            values = [m for m in [*MAPS, "mean"] if m in df and df[m].notna().any()]
            extra = ["coverage"] if "coverage" in df and df["coverage"].notna().any() else []
            lines += [f"### {model}", "",
                      f"Held-out split: {held.get('split')} ({len(held.get('held_out', []))} scenes); "
                      f"trained on {len(held.get('train', []))} scenes." + _scored(notes, model), "",
                      markdown_table(df, ["loss"], values + extra + ["steps"]), ""]
            if model == "flat":
                lines += ["Thesis Table 1 (§4.5.1, p. 45; 300K iterations on 1,850 maps, GTX 1080 Ti):", "",
                          frame_markdown(thesis, ["loss", *MAPS, "mean"]), "", *_claims(df, thesis), ""]
        for k, v in notes.get("skipped", {}).items():
            lines.append(f"- {k} skipped: {v}")
        lines += ["", "![SSIM against training time](materials/ssim_vs_time.png)", ""]
        return "\n".join(lines) + "\n"


def _scored(notes: dict, model: str) -> str:
    if model == "flat" and "flat_scored" in notes.get("held_out_split", {}):
        sc = notes["held_out_split"]["flat_scored"]
        return (f" Scored: {sc['swatches']} held-out swatches, {sc['size'][0]}×{sc['size'][1]} px, "
                "10 input renders each.")
    if model == "scan2material":
        h = notes.get("held_out_split", {}).get(model, {})
        return f" {h.get('frames')} frames of {h.get('image_hw')} px per sample; scored by splatting into each frame."
    return ""


def _claims(ours: pd.DataFrame, thesis: pd.DataFrame) -> list[str]:
    """One sentence per Table 1 claim, saying whether our mean-over-seeds numbers agree."""
    m = ours.groupby("loss")[[*MAPS, "mean"]].mean()
    out = []

    def best(col: str, among: list[str]) -> str | None:
        have = [l for l in among if l in m.index]
        return max(have, key=lambda l: m.loc[l, col]) if len(have) >= 2 else None

    b = best("specular", ["L_R", "L_DR", "L_IR"])
    if b:
        out.append(f"- Thesis: L_IR recovers the best specular maps (0.908). Ours: best specular is {b} "
                   f"({m.loc[b, 'specular']:.3f}) — {'supports' if b == 'L_IR' else 'does not support'} the claim.")
    if {"L_DR", "L_R"} <= set(m.index):
        agrees = m.loc["L_DR", "mean"] > m.loc["L_R", "mean"]
        out.append(f"- Thesis: L_DR beats L_R on average (0.878 vs 0.866). Ours: {m.loc['L_DR', 'mean']:.3f} vs "
                   f"{m.loc['L_R', 'mean']:.3f} — {'supports' if agrees else 'does not support'} the claim.")
    if {"L_DR", "L_IR", "L_R"} <= set(m.index):
        agrees = min(m.loc["L_DR", "roughness"], m.loc["L_IR", "roughness"]) > m.loc["L_R", "roughness"]
        out.append(f"- Thesis: both new losses recover roughness better than L_R (0.836 vs 0.780). Ours: L_DR "
                   f"{m.loc['L_DR', 'roughness']:.3f}, L_IR {m.loc['L_IR', 'roughness']:.3f}, L_R "
                   f"{m.loc['L_R', 'roughness']:.3f} — {'supports' if agrees else 'does not support'} the claim.")
    out.append("- Budgets here are seconds on a CPU against the thesis's 3 GPU-days, so only orderings are compared.")
    return out


def _plot(curves: pd.DataFrame, path: Path, budget_s: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    models = list(curves["model"].unique())
    fig, axes = plt.subplots(1, len(models), figsize=(5 * len(models), 3.6), squeeze=False)
    colours = dict(zip(LOSSES, ["tab:gray", "tab:blue", "tab:orange", "tab:green"]))
    for ax, model in zip(axes[0], models):
        df = curves[curves["model"] == model]
        for (loss, seed), run in df.groupby(["loss", "seed"], sort=False):
            ax.plot(run["wall_s"], run["mean"], color=colours.get(loss), alpha=0.8, marker=".",
                    label=loss if seed == df[df["loss"] == loss]["seed"].min() else None)
        ax.set_title(f"{model}: mean SSIM of the maps")
        ax.set_xlabel("training time (s)")
        ax.set_ylabel("SSIM (held out)")
        ax.set_xlim(0, budget_s * 1.1)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def _write_csv(path: Path, df: pd.DataFrame) -> None:
    tmp = path.with_name(path.name + ".tmp")
    df.to_csv(tmp, index=False)
    tmp.replace(path)


def _write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, sort_keys=True, default=str))
    tmp.replace(path)
