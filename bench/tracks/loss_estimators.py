"""Loss-estimators track: cost of each material loss, and how well L_R and L_IR estimate E[L].

Material: flat swatches of the dataset (``method.io.dataset.load_swatch``, the first swatches of the
``flat`` family, centre-cropped to the profile's resolution); where the dataset has none (or the
loader is not available) seeded synthetic maps (smooth random fields) — the ``source`` column says
which. The prediction is a fixed, deterministic corruption of the ground truth (:func:`corrupt`: a blend
with the complement of its mirror image; normals mirrored and tilted), so every loss is far from 0
even on spatially constant swatches.

Three tables (CSV in ctx.out_dir, every row with ``wall_s``, the wall seconds that row cost):

- ``step_time.csv`` — time per training step of each loss, **directly on the maps** (the predicted
  maps are leaf tensors; one step = forward + backward, no network), median over ``reps`` repetitions
  run interleaved with L_R(9) so drift hits all alike; ``ratio_to_lr9`` = median / median of L_R with
  9 renders (targets: L_IR ≤ 0.2×, L_DR ≤ 1×). Flat losses on the swatch (L_DR also at
  fewer renders) and the point reflection losses on the same pixels taken as a point cloud
  (N = H·W points). L_DR and its point variant are timed twice: as used (closed-form per-pixel
  gradients in a planar layout, method.material.disentangled) and on their autograd path
  (``closed_form=False``, channels-last, the same implementation style as L_R). L_R itself is
  autograd through the renderer, as the published L_R code is: the ``L_DR autograd`` row is the
  like-for-like comparison, the ``L_DR`` row the cost a user pays. Timer (``timer`` column): on CPU
  the thread's CPU seconds (``time.thread_time``)
  with ``threads`` intra-op threads (1 in quick/default: these tensors are small, and on a shared
  2-core machine wall time mostly measures the neighbours), ``wall_median_s`` alongside; on CUDA
  wall seconds after ``torch.cuda.synchronize``.
- ``estimator_error.csv`` — L_R's (and L_DR's) n-render value is a Monte-Carlo estimate of its
  expectation over the published light/view distribution (thesis §4.3). Reference: a large-n
  Monte-Carlo estimate under the **same** distribution (``n_ref`` renders, its standard error
  reported); for n = 1 … 81, ``repeats`` independent draws give the RMS error against the reference,
  next to the time of one training step at that n. The published scheme draws ``n // 3`` directional
  pairs and ``n − n // 3`` mirrored point configurations (column ``n_directional``), so only for n a
  multiple of 3 is the n-render value an unbiased estimate of the reference's 1/3 mixture; n = 1, 2
  (no directional pair) and 5 carry a bias as well as variance in ``rms_error``.
- ``lir.csv`` — L_IR's approximation error: its value per map term and in total against a
  Monte-Carlo estimate of E[L_DR] over light and view uniform on the hemisphere (thesis eq. 16), for
  corruption strengths α; plus the time of one L_IR step and of the MC estimate. L_IR is an upper
  bound under simplifications (thesis §4.6.3), so the gap is reported, not a pass/fail.

``estimator_error.png`` plots error against time. quick is short on 2 cores (its wall time:
``python -m bench run data/default --profile quick --tracks loss_estimators``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import torch

from bench.io import read_csv, save_figure, write_csv
from bench.tables import Figure, Table
from bench.targets import target
from bench.tracks.base import ReportFromItems, TrackContext
from dataformat.atomic import atomic_write_text
from dataformat.channels import MAP_NAMES
from method.material.conventions import DEFAULT_CONVENTION

N_GRID = (1, 2, 3, 5, 9, 15, 27, 45, 81)
TARGETS = {name: target(f"loss_estimators.{name}").bound for name in ("L_IR", "L_DR")}
"""Loss → its step time's largest ratio to L_R(9)'s (bench/targets.toml)."""


@dataclasses.dataclass(frozen=True)
class LossEstimatorProfile:
    resolution: int
    """Side of the (square) maps, pixels."""
    batch: int
    """Swatches per step."""
    reps: int
    """Timed repetitions per loss (median reported)."""
    n_ref: int
    """Renders of the large-n reference estimates."""
    repeats: int
    """Independent draws per n for the RMS error."""
    n_mc_lir: int = 1024
    """Renders of each Monte-Carlo E[L_DR] of the L_IR gap."""
    alphas: tuple[float, ...] = (0.1, 0.3, 0.6)
    """Corruption strengths for the L_IR gap."""
    n_grid: tuple[int, ...] = N_GRID
    threads: int | None = 1
    """torch intra-op threads while measuring on CPU (None: leave torch's setting)."""


PROFILES = {
    "quick": LossEstimatorProfile(resolution=32, batch=1, reps=5, n_ref=256, repeats=6, n_mc_lir=256, alphas=(0.3,)),
    "default": LossEstimatorProfile(resolution=96, batch=2, reps=9, n_ref=2048, repeats=12, n_mc_lir=512),
    "full": LossEstimatorProfile(resolution=256, batch=4, reps=15, n_ref=8192, repeats=24, n_mc_lir=4096,
                                 threads=None),
}


# --------------------------------------------------------------------------------------- material
def _synthetic_maps(batch: int, res: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """Smooth seeded random maps (B, C, res, res): low-resolution noise upsampled bilinearly."""
    def field(c, lo, hi):
        x = torch.rand(batch, c, 5, 5, generator=generator)
        x = torch.nn.functional.interpolate(x, size=(res, res), mode="bilinear", align_corners=False)
        return lo + (hi - lo) * x

    tilt = field(2, -0.5, 0.5)
    normal = torch.nn.functional.normalize(torch.cat([tilt, torch.ones(batch, 1, res, res)], 1), dim=1)
    return {"normal": normal, "diffuse": field(3, 0.05, 0.9), "roughness": field(1, 0.1, 0.9),
            "specular": field(3, 0.02, 0.6)}


def load_material(ctx: TrackContext, batch: int, res: int) -> tuple[dict[str, torch.Tensor], str]:
    """Ground-truth maps (B, C, res, res) from the dataset's flat swatches, else synthetic; and the source."""
    try:
        from method.io.dataset import list_scenes, load_swatch

        ids = list_scenes(ctx.dataset_dir, family="flat")
    except (ImportError, FileNotFoundError, ValueError, KeyError) as e:
        ids, why = [], f"{type(e).__name__}: {e}"
    else:
        why = "no flat swatches in the dataset"
    sw, used = [], []
    for sid in ids:  # swatches holding all four maps (a rendering loss needs every map; none is invented)
        maps = load_swatch(ctx.dataset_dir, sid)
        if all(k in maps for k in MAP_NAMES):
            sw.append(maps)
            used.append(sid)
        if len(sw) == batch:
            break
    if ids and not sw:
        why = "no flat swatch holds all four maps"
    if sw:
        sw = [sw[i % len(sw)] for i in range(batch)]
        out = {}
        for k in MAP_NAMES:
            x = torch.stack([s[k] for s in sw]).float()  # (B, C, H, W)
            H, W = x.shape[-2:]
            r = min(res, H, W)
            top, left = (H - r) // 2, (W - r) // 2
            out[k] = x[..., top:top + r, left:left + r].contiguous()
        out["normal"] = torch.nn.functional.normalize(out["normal"], dim=1)
        return out, f"dataset flat swatches {', '.join(used)}"
    gen = torch.Generator().manual_seed(ctx.seed)
    return _synthetic_maps(batch, res, gen), f"synthetic maps ({why})"


def corrupt(target: dict[str, torch.Tensor], alpha: float) -> dict[str, torch.Tensor]:
    """A fixed wrong prediction: (1 − α)·target + α·other, with other = 1 − (target mirrored left-right)
    for the albedos and roughness, and for the normal its mirror image with x, y negated and tilted by
    (0.4, 0.3, 0) (then renormalised), so that spatially constant maps differ too."""
    out = {k: (1 - alpha) * v + alpha * (1 - v.flip(-1)) for k, v in target.items() if k != "normal"}
    n = target["normal"]
    sign = torch.tensor([-1.0, -1.0, 1.0], dtype=n.dtype, device=n.device).view(1, 3, 1, 1)
    tilt = torch.tensor([0.4, 0.3, 0.0], dtype=n.dtype, device=n.device).view(1, 3, 1, 1)
    other = torch.nn.functional.normalize(n.flip(-1) * sign + tilt, dim=1)
    out["normal"] = torch.nn.functional.normalize((1 - alpha) * n + alpha * other, dim=1)
    return out


def _as_points(maps: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Pixels as a point cloud: normals (B, N, 3) and per-point values (B, N, C), N = H·W."""
    pts = {k: v.flatten(2).transpose(1, 2).contiguous() for k, v in maps.items()}
    return pts.pop("normal"), pts


# --------------------------------------------------------------------------------------- timing
def _step(fn: Callable[[dict], torch.Tensor], pred: dict[str, torch.Tensor]) -> tuple[float, float]:
    """(timer seconds, wall seconds) of one training step on the maps: forward + backward into leaf
    copies of ``pred``. Timer: thread CPU time on CPU, synchronised wall time on CUDA."""
    leaves = {k: v.detach().clone().requires_grad_() for k, v in pred.items()}
    cuda = next(iter(pred.values())).is_cuda
    if cuda:
        torch.cuda.synchronize()
    c0, w0 = time.thread_time(), time.perf_counter()
    fn(leaves).backward()
    if cuda:
        torch.cuda.synchronize()
    wall = time.perf_counter() - w0
    return (wall if cuda else time.thread_time() - c0), wall


def _losses(target, normals, pts_target, device):
    from method.material import losses as L

    def gen():
        return torch.Generator(device=device).manual_seed(0)

    flat = {
        "L1": (None, lambda p: L.map_l1_loss(p, target)),
        "L_R": (9, lambda p: L.rendering_loss(p, target, 9, gen())),
        "L_DR": (9, lambda p: L.disentangled_rendering_loss(p, target, 9, gen())),
        "L_DR(5)": (5, lambda p: L.disentangled_rendering_loss(p, target, 5, gen())),
        "L_DR(3)": (3, lambda p: L.disentangled_rendering_loss(p, target, 3, gen())),
        "L_DR autograd": (9, lambda p: L.disentangled_rendering_loss(p, target, 9, gen(), closed_form=False)),
        "L_IR": (None, lambda p: L.integrated_rendering_loss(p, target)),
    }
    points = {
        "reflection": (9, lambda p: L.reflection_loss(p, pts_target, normals, 9, gen())),
        "disentangled_reflection": (9, lambda p: L.disentangled_reflection_loss(p, pts_target, normals, 9, gen())),
        "disentangled_reflection autograd": (9, lambda p: L.disentangled_reflection_loss(
            p, pts_target, normals, 9, gen(), closed_form=False)),
        "integrated_reflection": (None, lambda p: L.integrated_reflection_loss(p, pts_target)),
    }
    return flat, points


def measure_step_times(target, pred, prof: LossEstimatorProfile, device) -> pd.DataFrame:
    normals, pts_target = _as_points(target)
    _, pts_pred = _as_points(pred)
    flat, points = _losses(target, normals, pts_target, device)
    jobs = {**{k: ("flat", n, fn, pred) for k, (n, fn) in flat.items()},
            **{k: ("points", n, fn, pts_pred) for k, (n, fn) in points.items()}}
    times: dict[str, list[float]] = {k: [] for k in jobs}
    step_walls: dict[str, list[float]] = {k: [] for k in jobs}
    walls = {k: 0.0 for k in jobs}
    for _, _, fn, p in jobs.values():  # warm-up (allocator, first-call overheads)
        _step(fn, p)
    for _ in range(prof.reps):
        for name, (_, _, fn, p) in jobs.items():  # interleaved: drift hits every loss alike
            t0 = time.perf_counter()
            timer, wall = _step(fn, p)
            times[name].append(timer)
            step_walls[name].append(wall)
            walls[name] += time.perf_counter() - t0
    base = statistics.median(times["L_R"])
    timer = "cuda wall" if device.type == "cuda" else "thread cpu"
    rows = []
    for name, (kind, n, _, _) in jobs.items():
        med = statistics.median(times[name])
        rows.append({"loss": name, "domain": kind, "n_renders": n, "median_s": med,
                     "min_s": min(times[name]), "ratio_to_lr9": med / base,
                     "target_ratio": TARGETS.get(name), "wall_median_s": statistics.median(step_walls[name]),
                     "timer": timer, "threads": torch.get_num_threads(), "reps": prof.reps, "wall_s": walls[name]})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------- estimators
def measure_estimator_error(target, pred, prof: LossEstimatorProfile, seed: int, device) -> pd.DataFrame:
    from method.material import losses as L
    from method.material.estimators import monte_carlo_expectation

    rows = []
    for name, fn in (("L_R", L.rendering_loss), ("L_DR", L.disentangled_rendering_loss)):
        t0 = time.perf_counter()
        g = torch.Generator(device=device).manual_seed(seed)
        # chunks of 63 = 21 directional + 42 point configurations: exactly the published 1/3 mixture
        ref = monte_carlo_expectation(fn, pred, target, prof.n_ref, g, chunk=63, scheme="published")
        rows.append({"loss": name, "n_renders": ref.n, "n_directional": 21 * ref.chunks, "reference": True,
                     "estimate_mean": ref.mean, "reference_mean": ref.mean, "reference_stderr": ref.stderr,
                     "rms_error": float("nan"),
                     "rel_rms_error": float("nan"), "step_s": float("nan"), "repeats": ref.chunks,
                     "wall_s": time.perf_counter() - t0})
        for n in prof.n_grid:
            t0 = time.perf_counter()
            g = torch.Generator(device=device).manual_seed(seed + 1000 + n)
            values, steps = [], []
            for _ in range(prof.repeats):
                leaves = {k: v.detach().clone().requires_grad_() for k, v in pred.items()}
                ts = time.thread_time()
                loss = fn(leaves, target, n, g)
                loss.backward()
                values.append(loss.item())  # .item() synchronises on CUDA
                steps.append(time.thread_time() - ts)
            err = math.sqrt(sum((v - ref.mean) ** 2 for v in values) / len(values))
            rows.append({"loss": name, "n_renders": n, "n_directional": n // 3, "reference": False,
                         "estimate_mean": statistics.fmean(values),
                         "reference_mean": ref.mean, "reference_stderr": ref.stderr, "rms_error": err,
                         "rel_rms_error": err / ref.mean, "step_s": statistics.median(steps),
                         "repeats": prof.repeats, "wall_s": time.perf_counter() - t0})
    return pd.DataFrame(rows)


def measure_lir_gap(target, prof: LossEstimatorProfile, seed: int, device) -> pd.DataFrame:
    """L_IR per map term and in total against what it approximates, stage by stage (method.material.lir_exact):
    eq. 18 exact (l = v, log of the specular term, 1-D quadrature), eq. 20 linearised (factor 2 restored, and as
    printed), and Monte-Carlo E[L_DR] (the default loss convention) with l = v ("coincident") and with l, v
    independent on the hemisphere. ``gap_formula`` = L_IR − eq. 18 (linearisation and bound), ``gap_transform`` =
    eq. 18 − E_{l=v}[L_DR] (log of the specular term vs the loss's quantity: cosine, ε, diffuse part),
    ``gap_sampling`` = E_{l=v}[L_DR] − E_hemisphere[L_DR] (l = v vs independent l, v); for the roughness term
    ``gap_formula`` = ``gap_linearisation`` (eq. 20 − eq. 18) + ``gap_bound`` (eq. 21 − eq. 20)."""
    from method.material import losses as L
    from method.material.estimators import monte_carlo_expectation
    from method.material.lir_exact import lir_reference

    rows = []
    for alpha in prof.alphas:
        full = corrupt(target, alpha)
        ref = lir_reference(full, target)
        t = {k: v.double() for k, v in target.items()}
        fd = {k: v.double() for k, v in full.items()}
        exact = {"normal": float((fd["normal"] - t["normal"]).abs().mean()),  # eq. 17: L1 stands in for the normal
                 "diffuse": float((fd["diffuse"] - t["diffuse"]).abs().mean() / math.pi),  # eq. 17: exact
                 "roughness": ref.roughness_exact, "specular": ref.specular_exact}
        exact["total"] = sum(exact.values())
        for term in (*MAP_NAMES, "total"):
            pred = full if term == "total" else {**target, term: full[term]}  # only that map wrong
            t0 = time.perf_counter()
            lir_s = _step(lambda p: L.integrated_rendering_loss(p, target), pred)[0]
            lir = L.integrated_rendering_loss(pred, target).item()
            t1 = time.perf_counter()
            mc = {}
            for scheme in ("coincident", "hemisphere"):
                g = torch.Generator(device=device).manual_seed(seed + int(alpha * 1000))
                mc[scheme] = monte_carlo_expectation(L.disentangled_rendering_loss, pred, target, prof.n_mc_lir, g,
                                                     chunk=64, scheme=scheme)
            mc_s = time.perf_counter() - t1
            hemi, coin = mc["hemisphere"], mc["coincident"]
            lin = ref.roughness_linearised if term == "roughness" else float("nan")
            printed = ref.roughness_linearised_printed if term == "roughness" else float("nan")
            rows.append({"alpha": alpha, "term": term, "L_IR": lir, "eq18_exact": exact[term],
                         "eq20_linearised": lin, "eq20_printed": printed,
                         "E_LDR_coincident": coin.mean, "E_LDR_coincident_stderr": coin.stderr,
                         "E_LDR_mc": hemi.mean, "E_LDR_stderr": hemi.stderr,
                         "gap": lir - hemi.mean, "ratio": lir / hemi.mean if hemi.mean > 0 else float("nan"),
                         "gap_formula": lir - exact[term], "gap_linearisation": lin - exact[term],
                         "gap_bound": lir - lin, "gap_transform": exact[term] - coin.mean,
                         "gap_sampling": coin.mean - hemi.mean,
                         "mc_n": hemi.n, "lir_step_s": lir_s, "mc_s": mc_s, "wall_s": time.perf_counter() - t0})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------- track
def _plot(err: pd.DataFrame, step: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, g in err[~err["reference"]].groupby("loss", sort=False):
        ax.loglog(g["step_s"], g["rel_rms_error"], "o-", label=f"{name} (n = 1 … 81)")
        for _, r in g.iterrows():
            ax.annotate(str(int(r["n_renders"])), (r["step_s"], r["rel_rms_error"]), fontsize=7,
                        textcoords="offset points", xytext=(3, 3))
    lir = step[step["loss"] == "L_IR"]
    if len(lir):
        ax.axvline(float(lir["median_s"].iloc[0]), color="gray", ls="--", label="L_IR step time")
    ax.set_xlabel("seconds per training step (forward + backward on the maps)")
    ax.set_ylabel("relative RMS error vs large-n expectation")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


class LossEstimatorTrack(ReportFromItems):
    """Per-loss step time (ratio to L_R with 9 renders), L_R's n-sample error vs time, L_IR's gap to E[L_DR]."""

    name = "loss_estimators"
    sources = ("method.material.losses", "method.material.disentangled", "method.material.brdf",
               "method.material.lir_exact", "method.material.conventions",
               "method.material.numerics",
               "method.material.lightview", "method.material.render_flat", "method.material.render_points",
               "method.material.estimators", "method.io.dataset")

    def skip_reason(self, ctx: TrackContext) -> str | None:
        if ctx.profile not in PROFILES:
            return f"unknown profile {ctx.profile!r}"
        return None  # synthetic maps stand in where the dataset has no flat swatches (said in notes.json)

    def run(self, ctx: TrackContext) -> None:
        prof = PROFILES[ctx.profile]
        device = torch.device(ctx.device if ctx.device != "cuda" or torch.cuda.is_available() else "cpu")
        threads = torch.get_num_threads()
        if prof.threads is not None and device.type == "cpu":
            torch.set_num_threads(prof.threads)
        try:
            self._run(ctx, prof, device)
        finally:
            torch.set_num_threads(threads)

    def _run(self, ctx: TrackContext, prof: LossEstimatorProfile, device: torch.device) -> None:
        target, source = load_material(ctx, prof.batch, prof.resolution)
        target = {k: v.to(device) for k, v in target.items()}
        pred = corrupt(target, 0.5)
        t0 = time.perf_counter()
        step = measure_step_times(target, pred, prof, device)
        write_csv(ctx.out_dir / "step_time.csv", step)
        err = measure_estimator_error(target, pred, prof, ctx.seed, device)
        write_csv(ctx.out_dir / "estimator_error.csv", err)
        gap = measure_lir_gap(target, prof, ctx.seed, device)
        write_csv(ctx.out_dir / "lir.csv", gap)
        _plot(err, step, ctx.out_dir / "estimator_error.png")
        notes = {"source": source, "profile": dataclasses.asdict(prof), "device": str(device),
                 "threads": torch.get_num_threads(), "shape": list(target["diffuse"].shape),
                 "step": "forward + backward directly on the maps (leaf tensors), no network",
                 "prediction": "corrupt(target, 0.5): blend with the complement of the mirror image; "
                               "normals mirrored, tilted",
                 "estimator_reference": "large-n Monte Carlo under the same (published) light/view distribution",
                 "lir_reference": "eq. 18 by quadrature (l = v) and Monte Carlo E[L_DR] (convention "
                                  f"{DEFAULT_CONVENTION}) with l = v and with l, v independent on the hemisphere",
                 "wall_s": time.perf_counter() - t0}
        atomic_write_text(ctx.out_dir / "notes.json", json.dumps(notes, indent=2) + "\n")

    def report_items(self, out_dir: Path) -> list[Table | Figure | str]:
        """Step times with their verdicts against the targets (text), the reference expectations and the
        n-render errors, the error-vs-time plot and the L_IR gap rows; every number a row of a CSV."""
        out_dir = Path(out_dir)
        notes = json.loads((out_dir / "notes.json").read_text())
        step = read_csv(out_dir / "step_time.csv")
        err = read_csv(out_dir / "estimator_error.csv")
        gap = read_csv(out_dir / "lir.csv")
        step["meets_target"] = [meets_target(r, t) for r, t in zip(step["ratio_to_lr9"], step["target_ratio"])]
        refs = err[err["reference"]].reset_index(drop=True)
        draws = err[~err["reference"]].reset_index(drop=True)
        return [
            f"Material: {notes['source']}, maps {notes['shape']} on {notes['device']} ({notes['threads']} threads). "
            f"One step = {notes['step']}; median of {notes['profile']['reps']} interleaved repetitions, timer "
            f"`{step['timer'].iloc[0]}` (`median_s`; wall per step in `wall_median_s`).",
            Table(step[list(STEP_COLUMNS)], title=STEP_TITLE),
            Table(refs[["loss", "n_renders", "n_directional", "reference_mean", "reference_stderr", "wall_s"]],
                  title="Reference expectations",
                  caption="L_R / L_DR with n renders as estimates of their expectation; the reference: "
                          f"{notes['estimator_reference']} (`reference_stderr`: its standard error)."),
            Table(draws[["loss", "n_renders", "n_directional", "step_s", "estimate_mean", "rms_error",
                         "rel_rms_error", "wall_s"]], title="Estimator error against renders",
                  caption=f"RMS error against the reference over {notes['profile']['repeats']} draws per n; "
                          "`step_s`: one training step at that n. Only for n a multiple of 3 (`n_directional` = "
                          "n // 3 directional pairs) is the n-render value an unbiased estimate of the "
                          "reference's mixture."),
            Figure("estimator_error.png", "estimator error vs time"),
            Table(gap[list(LIR_COLUMNS)], title="L_IR against E[L_DR]",
                  caption="L_IR (closed form, eq. 22) against what it approximates; `term` = only that map wrong "
                          "(`total`: all four), α = corruption strength. Stages: `eq18_exact` (l = v, log of the "
                          "specular term, 1-D quadrature; normal: eq. 17's L1), `eq20_linearised` (log(1+x) → x; "
                          "the thesis's eq. 20 drops a factor 2 on the t-term, `eq20_printed`, which its eq. 21 "
                          "restores), Monte-Carlo E[L_DR] with l = v (`E_LDR_coincident`) and with l, v "
                          "independent on the hemisphere (`E_LDR_mc`). The gap L_IR − E_LDR_mc splits into "
                          "`gap_formula` (linearisation and bound), `gap_transform` (log of the specular term vs "
                          "the loss's radiance, cosine and ε) and `gap_sampling` (l = v vs independent l, v)."),
        ]


STEP_TITLE = "Cost per training step"
"""Title of the step-time table (README.md's headline reads its published CSV: docs/splice_results.py)."""
STEP_COLUMNS = ("loss", "domain", "n_renders", "median_s", "ratio_to_lr9", "target_ratio", "meets_target",
                "wall_median_s", "wall_s")
"""Columns of the step-time table: step_time.csv's, and the textual verdict ``meets_target``."""
LIR_COLUMNS = ("alpha", "term", "L_IR", "eq18_exact", "eq20_linearised", "eq20_printed", "E_LDR_coincident",
               "E_LDR_mc", "E_LDR_stderr", "gap", "gap_formula", "gap_transform", "gap_sampling", "wall_s")
"""Columns of lir.csv in the L_IR table."""


def meets_target(ratio: float, target: float) -> str:
    """"yes" if a step's ``ratio`` to L_R(9) is ≤ its ``target``, "no" if not, "" where there is no target (NaN)."""
    if pd.isna(target):
        return ""
    return "yes" if ratio <= target else "no"
