"""Training task of the flat multi-image network (thesis §4.6.1–4.6.2) on the dataset's flat swatches.

Each step (all randomness from the step's generator, see :mod:`method.train.loop`):
1. draws ``batch`` swatches (with replacement) and, when ``crop`` is set, one random ``crop``×``crop``
   window of each;
2. draws the number of views V uniformly in [min_views, max_views] (thesis: 1–5), one V for the batch;
3. renders the V input images on the fly with :func:`method.material.render_flat.render_flat` under
   V configurations of :func:`method.material.lightview.sample_flat_lightview` (scheme ``input_scheme``);
4. predicts the maps and returns the training loss (``loss``: "l1", "rendering" (L_R), "disentangled"
   (L_DR) or "integrated" (L_IR): DESIGN.md's public losses, and "l1" is
   ``method.material.losses.map_l1_loss``, the sum over the four maps of their mean absolute error).

Evaluation (:func:`evaluate_flat`): fixed input renders (a seeded generator) of held-out swatches, SSIM
(bench.ssim, DESIGN.md) per map with normals as (n + 1) / 2, and their mean.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import torch

from method.metrics.maps import map_ssim
from method.nets.flat_net import MAP_CHANNELS, FlatMultiViewNet, FlatNetConfig

FLAT_LOSSES = ("l1", "rendering", "disentangled", "integrated")


@dataclasses.dataclass(frozen=True)
class FlatTaskConfig:
    """What the flat network learns from."""

    loss: str = "l1"
    """One of FLAT_LOSSES."""
    batch: int = 2
    """Swatches per step (thesis: 2)."""
    min_views: int = 1
    max_views: int = 5
    """Input views per sample, drawn uniformly in [min_views, max_views] per step (thesis: 1–5)."""
    crop: int | None = 32
    """Side (px) of the random training crop; None trains on whole swatches."""
    n_renders: int = 9
    """Renders per sample for L_R / L_DR (published default 9)."""
    input_scheme: str = "published"
    """Light/view scheme of the input renders (method.material.lightview.SCHEMES)."""
    net: FlatNetConfig = FlatNetConfig()

    def __post_init__(self):
        if self.loss not in FLAT_LOSSES:
            raise ValueError(f"loss: expected one of {FLAT_LOSSES}, got {self.loss!r}")
        if not 1 <= self.min_views <= self.max_views:
            raise ValueError(f"min_views, max_views: expected 1 <= min <= max, got {self.min_views}, {self.max_views}")


def stack_swatches(swatches: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """[{map: (C, H, W)}] of equal size -> {map: (S, C, H, W)} float32 (the four maps only)."""
    if not swatches:
        raise ValueError("swatches: expected at least one swatch")
    missing = [k for k in MAP_CHANNELS if k not in swatches[0]]
    if missing:
        raise ValueError(f"swatches: each swatch needs the maps {list(MAP_CHANNELS)}; missing {missing}")
    return {k: torch.stack([s[k] for s in swatches]).float() for k in MAP_CHANNELS}


def synthetic_swatches(S: int, size: int, generator: torch.Generator) -> dict[str, torch.Tensor]:
    """Analytic stand-in swatches {map: (S, C, size, size)} for runs without a dataset.

    Per swatch: v = ½ + ½ sin(2π (f₀x + f₁y)) on [0, 1]²; diffuse mixes two random albedos by v;
    roughness 0.2 + 0.6 v; specular (grey) 0.04 + 0.3 u v, u ~ U(0, 1); normal ∝ (0.3 cos 2πf₂x, 0.3 sin 2πf₃y, 1),
    f ~ U(1, 6).
    """
    yy, xx = torch.meshgrid(torch.linspace(0, 1, size), torch.linspace(0, 1, size), indexing="ij")
    maps: dict[str, list[torch.Tensor]] = {k: [] for k in MAP_CHANNELS}
    for _ in range(S):
        f = 1 + 5 * torch.rand(4, generator=generator)
        v = 0.5 + 0.5 * torch.sin(2 * math.pi * (f[0] * xx + f[1] * yy))  # (size, size)
        a, b = torch.rand(3, 1, 1, generator=generator), torch.rand(3, 1, 1, generator=generator)
        n = torch.stack([0.3 * torch.cos(2 * math.pi * f[2] * xx), 0.3 * torch.sin(2 * math.pi * f[3] * yy),
                         torch.ones_like(xx)])
        maps["normal"].append(n / n.norm(dim=0, keepdim=True))
        maps["diffuse"].append(a * v + b * (1 - v))
        maps["roughness"].append((0.2 + 0.6 * v)[None])
        maps["specular"].append((0.04 + 0.3 * torch.rand(1, generator=generator) * v)[None].expand(3, size, size))
    return {k: torch.stack(v) for k, v in maps.items()}


def load_swatches(root: str | Path, scene_ids: list[str]) -> dict[str, torch.Tensor]:
    """Load flat swatches (``method.io.dataset.load_swatch``) into {map: (S, C, H, W)}."""
    from method.io.dataset import load_swatch

    return stack_swatches([load_swatch(root, sid) for sid in scene_ids])


def flat_loss(name: str, pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor], *, n_renders: int,
              generator: torch.Generator | None) -> torch.Tensor:
    """The training loss ``name`` (FLAT_LOSSES) of predicted against ground-truth maps."""
    from method.material import losses

    if name == "l1":
        return losses.map_l1_loss(pred, target)
    if name == "rendering":
        return losses.rendering_loss(pred, target, n_renders=n_renders, generator=generator)
    if name == "disentangled":
        return losses.disentangled_rendering_loss(pred, target, n_renders=n_renders, generator=generator)
    if name == "integrated":
        return losses.integrated_rendering_loss(pred, target)
    raise ValueError(f"loss: expected one of {FLAT_LOSSES}, got {name!r}")


def render_inputs(maps: dict[str, torch.Tensor], views: int, generator: torch.Generator,
                  scheme: str = "published") -> torch.Tensor:
    """Input images (B, V, 3, H, W) of the maps (B, C, H, W) under ``views`` random configurations."""
    from method.material.lightview import sample_flat_lightview
    from method.material.render_flat import render_flat

    B, _, H, W = maps["diffuse"].shape
    lv = sample_flat_lightview(B, H, W, n=views, generator=generator, scheme=scheme,
                               dtype=maps["diffuse"].dtype, device=maps["diffuse"].device)
    return render_flat(maps, lv)


class FlatTask:
    """:class:`method.train.loop.Task` for :class:`FlatMultiViewNet`.

    Args:
        config: the task config.
        swatches: training maps {map: (S, C, H, W)} (from :func:`load_swatches` or made by hand).
        source: a JSON-able description of where the swatches came from (saved in config.json).
    """

    def __init__(self, config: FlatTaskConfig, swatches: dict[str, torch.Tensor], source: Any = None):
        self.config = config
        self.swatches = swatches
        self.source = source
        S, _, H, W = swatches["diffuse"].shape
        if config.crop is not None and (config.crop > H or config.crop > W):
            raise ValueError(f"crop: {config.crop} px exceeds the swatch size {H}×{W}")

    def config_dict(self) -> dict[str, Any]:
        return {"kind": "flat", **dataclasses.asdict(self.config), "source": self.source,
                "swatches": int(self.swatches["diffuse"].shape[0])}

    def build_model(self) -> FlatMultiViewNet:
        return FlatMultiViewNet(self.config.net)

    def sample(self, generator: torch.Generator, device: torch.device) -> dict[str, torch.Tensor]:
        """A training batch of maps {map: (B, C, h, w)} on ``device``."""
        c = self.config
        S, _, H, W = self.swatches["diffuse"].shape
        idx = torch.randint(0, S, (c.batch,), generator=generator)
        if c.crop is None:
            return {k: v[idx].to(device) for k, v in self.swatches.items()}
        r0 = torch.randint(0, H - c.crop + 1, (c.batch,), generator=generator)
        c0 = torch.randint(0, W - c.crop + 1, (c.batch,), generator=generator)
        return {k: torch.stack([v[i, :, r:r + c.crop, q:q + c.crop] for i, r, q in zip(idx, r0, c0)]).to(device)
                for k, v in self.swatches.items()}

    def loss(self, model: FlatMultiViewNet, generator: torch.Generator, device: torch.device) -> torch.Tensor:
        c = self.config
        target = self.sample(generator, device)
        views = int(torch.randint(c.min_views, c.max_views + 1, (1,), generator=generator))
        images = render_inputs(target, views, generator, c.input_scheme)  # (B, V, 3, h, w)
        pred = model(images)
        return flat_loss(c.loss, pred, target, n_renders=c.n_renders, generator=generator)


def evaluate_flat(model: FlatMultiViewNet, swatches: dict[str, torch.Tensor], *, views: int = 10, seed: int = 0,
                  scheme: str = "published", chunk: int = 4) -> dict[str, float]:
    """Mean SSIM per map (and "mean" over the maps) on ``swatches`` {map: (S, C, H, W)}.

    The ``views`` input renders are drawn from a generator seeded with ``seed``, so every model is scored
    on the same inputs (the thesis feeds 10 renders per test swatch, §4.5.1).
    """
    device = next(model.parameters()).device
    generator = torch.Generator().manual_seed(seed)
    was_training = model.training
    model.eval()
    scores: dict[str, list[torch.Tensor]] = {}
    S = swatches["diffuse"].shape[0]
    for s in range(0, S, chunk):
        target = {k: v[s:s + chunk].to(device) for k, v in swatches.items()}
        images = render_inputs(target, views, generator, scheme)
        with torch.no_grad():
            pred = model(images)
        for k, v in map_ssim(pred, target).items():
            if k == "mean":
                continue
            scores.setdefault(k, []).append(v.cpu())
    model.train(was_training)
    out = {k: float(torch.cat(v).mean()) for k, v in scores.items()}
    out["mean"] = sum(out.values()) / len(out)
    return out
