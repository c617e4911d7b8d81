"""The loss landscape over specular × roughness (thesis §4.3, Fig. 27), part of the materials track.

Truths: the first ``truths`` held-out flat swatches, each reduced to one homogeneous material (its mean diffuse,
its mean specular made grey — the mean over channels —, its mean roughness, the flat normal). For each truth, each
loss of :data:`method.material.landscape.LANDSCAPE_LOSSES` is evaluated on a ``grid`` × ``grid`` grid of grey
specular S ∈ [SPECULAR_MIN, 1] × roughness R ∈ [IR_ROUGHNESS_MIN, 1] (linear; L_IR's floors) with the truth's
normal and diffuse (:func:`method.material.landscape.specular_roughness_landscape`), on a swatch of ``size``×``size``
px (default one pixel, at the swatch's centre) under n ∈ ``samples`` fixed light/view configurations of the
published scheme, ``seeds`` draws each. L_IR has no configurations: one case per truth, ``n_samples`` = 0.

Files (in the materials track's out_dir): ``landscape.csv`` (one row per case: loss, n_samples, swatch, seed,
n_minima — the regional minima of :func:`method.material.landscape.regional_minima` —, global_specular,
global_roughness, truth_specular, truth_roughness, distance — from the global minimum's grid point to the truth in
(S, R) —, wall_s), ``landscape_summary.csv`` (per loss and n: cases, the mean and largest number of minima, the
share of cases with a single minimum, the mean and largest distance, wall_s), ``landscape_<loss>.png`` (contours
of the first truth, seed 0, one panel per n; star: truth, dots: regional minima, cross: global minimum).
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
from pathlib import Path

import pandas as pd
import torch

from bench.io import save_figure, write_csv

LANDSCAPE_COLUMNS = ["loss", "n_samples", "swatch", "seed", "n_minima", "global_specular", "global_roughness",
                     "truth_specular", "truth_roughness", "distance", "wall_s"]
SUMMARY_COLUMNS = ["loss", "n_samples", "cases", "minima_mean", "minima_max", "single_share", "distance_mean",
                   "distance_max", "wall_s"]


@dataclasses.dataclass(frozen=True)
class LandscapeProfile:
    """Sizes of the landscape study in one materials profile."""

    grid: int = 41
    """Grid points per axis."""
    samples: tuple[int, ...] = (1, 3, 9)
    """Light/view configurations per case (thesis Fig. 27: one, then more)."""
    seeds: tuple[int, ...] = tuple(range(8))
    """Configuration draws per (truth, n)."""
    truths: int = 4
    """Held-out swatches whose mean material is a truth."""
    size: int = 1
    """Swatch side in px (1: one pixel at the centre, the setting of one light and view sample)."""


LANDSCAPE_PROFILES = {
    "quick": LandscapeProfile(grid=11, seeds=(0, 1), truths=1),
    "default": LandscapeProfile(),
    "full": LandscapeProfile(grid=101, seeds=tuple(range(32)), truths=16),
}


def _generator(*key) -> torch.Generator:
    digest = hashlib.sha256(":".join(map(str, key)).encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") & (2**63 - 1))


def homogeneous_truth(held_sw: dict[str, torch.Tensor], index: int) -> dict[str, torch.Tensor]:
    """Swatch ``index``'s mean material {map: (C,)} float64: mean diffuse, grey specular (mean over pixels and
    channels), mean roughness, the flat normal."""
    mean = {k: v[index].double().mean(dim=(1, 2)) for k, v in held_sw.items()}
    spec = mean["specular"].mean().expand(3).clone()
    return {"normal": torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64), "diffuse": mean["diffuse"],
            "roughness": mean["roughness"], "specular": spec}


def grid_axes(n: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(specular (n,), roughness (n,)) float64, linear from L_IR's floors to 1."""
    from method.material import numerics as nm

    return (torch.linspace(nm.SPECULAR_MIN, 1.0, n, dtype=torch.float64),
            torch.linspace(nm.IR_ROUGHNESS_MIN, 1.0, n, dtype=torch.float64))


def run_landscape(held_sw: dict[str, torch.Tensor], held_ids: list[str], prof: LandscapeProfile, *,
                  convention: str, seed: int, out_dir: Path) -> pd.DataFrame:
    """Every case of the module docstring; writes its files into ``out_dir`` and returns landscape.csv's frame.

    Args:
        held_sw: the held-out maps {map: (S, C, H, W)}; held_ids: their scene ids (S,).
        prof: sizes; convention: of L_R and L_DR; seed: the track seed (keys the configurations).
    """
    from method.material.landscape import LANDSCAPE_LOSSES, landscape_minima, specular_roughness_landscape
    from method.material.lightview import sample_flat_lightview

    S, R = grid_axes(prof.grid)
    rows, first = [], {}
    for t in range(min(prof.truths, len(held_ids))):
        truth = homogeneous_truth(held_sw, t)
        ts, tr = float(truth["specular"][0]), float(truth["roughness"][0])
        for loss in LANDSCAPE_LOSSES:
            cases = [(0, 0)] if loss == "L_IR" else [(n, s) for n in prof.samples for s in prof.seeds]
            for n, s in cases:
                t0 = time.perf_counter()
                lv = None if n == 0 else sample_flat_lightview(
                    1, prof.size, prof.size, n, _generator("landscape", seed, held_ids[t], n, s), dtype=torch.float64)
                values = specular_roughness_landscape(loss, truth, S, R, lv, size=prof.size, convention=convention)
                m = landscape_minima(values, S, R, ts, tr)
                rows.append({"loss": loss, "n_samples": n, "swatch": held_ids[t], "seed": s, "n_minima": m.n_minima,
                             "global_specular": m.global_specular, "global_roughness": m.global_roughness,
                             "truth_specular": ts, "truth_roughness": tr, "distance": m.distance,
                             "wall_s": time.perf_counter() - t0})
                if t == 0 and (n == 0 or s == min(prof.seeds)):
                    first[(loss, n)] = values
    df = pd.DataFrame(rows, columns=LANDSCAPE_COLUMNS)
    write_csv(out_dir / "landscape.csv", df)
    write_csv(out_dir / "landscape_summary.csv", summarize_landscape(df))
    if len(held_ids):
        truth = homogeneous_truth(held_sw, 0)
        for loss in LANDSCAPE_LOSSES:
            panels = {n: v for (l_, n), v in first.items() if l_ == loss}
            plot_landscape(loss, panels, S, R, (float(truth["specular"][0]), float(truth["roughness"][0])),
                           out_dir / f"landscape_{loss}.png", title=f"truth: mean material of {held_ids[0]}")
    return df


def summarize_landscape(df: pd.DataFrame) -> pd.DataFrame:
    """landscape_summary.csv: per (loss, n_samples) the number of cases, mean and largest count of regional minima,
    the share of cases with exactly one, the mean and largest distance of the global minimum, the summed wall_s."""
    out = []
    for (loss, n), g in df.groupby(["loss", "n_samples"], sort=False):
        out.append({"loss": loss, "n_samples": int(n), "cases": len(g), "minima_mean": float(g["n_minima"].mean()),
                    "minima_max": int(g["n_minima"].max()), "single_share": float((g["n_minima"] == 1).mean()),
                    "distance_mean": float(g["distance"].mean()), "distance_max": float(g["distance"].max()),
                    "wall_s": float(g["wall_s"].sum())})
    return pd.DataFrame(out, columns=SUMMARY_COLUMNS)


def plot_landscape(loss: str, panels: dict[int, torch.Tensor], specular: torch.Tensor, roughness: torch.Tensor,
                   truth: tuple[float, float], path: Path, *, title: str = "") -> None:
    """Contours of log10(loss) per n (panels: n -> (G_s, G_r) values), with the truth (star), the regional minima
    (dots) and the global minimum (cross)."""
    import numpy as np

    from bench.plots import new_figure
    from method.material.landscape import regional_minima

    fig, axes = new_figure(max(len(panels), 1), panel_size=(3.6, 3.2))
    for ax, (n, v) in zip(axes[0], sorted(panels.items())):
        z = v.double().numpy()
        logz = np.log10(np.maximum(z, 1e-6))  # 1e-6: the floor of the log scale only (the truth's loss is 0)
        ax.contourf(roughness.numpy(), specular.numpy(), logz, levels=20, cmap="viridis")
        mins = regional_minima(z)
        ax.scatter([roughness[j] for _, j in mins], [specular[i] for i, _ in mins], s=10, c="white",
                   edgecolors="black", linewidths=0.5, label=f"{len(mins)} local minima")
        i, j = mins[0]
        ax.scatter([roughness[j]], [specular[i]], marker="x", c="red", s=40, label="global minimum")
        ax.scatter([truth[1]], [truth[0]], marker="*", c="orange", s=80, edgecolors="black", linewidths=0.5,
                   label="truth")
        ax.set_xlabel("roughness R")
        ax.set_ylabel("specular S (grey)")
        ax.set_title(f"{loss}, " + ("closed form" if n == 0 else f"{n} light/view sample{'s' if n > 1 else ''}"),
                     fontsize=9)
        ax.legend(fontsize=6, loc="upper right")
    fig.suptitle(f"log10 {loss} over specular × roughness ({title})", fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)
