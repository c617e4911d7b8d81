"""Training task of the flat multi-image network (thesis §4.6.1–4.6.2) on the dataset's flat swatches.

Each step (all randomness from the step's generator, see :mod:`method.train.loop`):
1. draws ``batch`` swatches (with replacement) and, when ``crop`` is set, one random ``crop``×``crop``
   window of each; with ``crop_geometry="window"`` the window is rendered at its place in the full swatch's
   [−1, 1]² (:func:`method.material.lightview.window_positions`), so every texel sees the per-pixel light and view
   geometry it has when the whole swatch is scored; ``"whole"`` renders the crop as if it were a whole swatch;
2. draws the number of views V uniformly in [min_views, max_views] (thesis: 1–5), one V for the batch;
3. renders V capture-like input images (:func:`method.material.capture.capture` under ``capture``: view 0 a
   flash shot, the others on the hemisphere, 1/d², exposure, white balance, noise, clip, gamma, 8 bits);
4. predicts the maps and returns the training loss ``loss`` (:data:`FLAT_LOSSES`, in ``convention``):
   "l1" (the map L1), "mixed" (L_R + 0.1·L1, Deschaintre's mixed loss), "rendering" (L_R), "disentangled"
   (L_DR), "integrated" (L_IR), from :mod:`method.material.losses`.

Evaluation (:func:`evaluate_flat_swatches`): every swatch at full resolution with ``views`` capture-like inputs
drawn from a generator seeded by (seed, swatch index), so every model — and every chunking — sees the same
inputs; SSIM per map by the one rule of :func:`method.metrics.maps.map_ssim`. The trivial predictors
(:func:`constant_maps`, :func:`train_mean_maps`, :func:`oracle_constant_maps`) are scored the same way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Any

import torch

from method.material.capture import CaptureConfig, capture
from method.material.conventions import DEFAULT_CONVENTION, get_convention
from method.material.lightview import window_positions
from method.metrics.maps import map_ssim
from method.nets.flat_net import MAP_CHANNELS, FlatMultiViewNet, FlatNetConfig

FLAT_LOSSES = ("l1", "mixed", "rendering", "disentangled", "integrated")
CROP_GEOMETRIES = ("window", "whole")


@dataclasses.dataclass(frozen=True)
class FlatTaskConfig:
    """What the flat network learns from."""

    loss: str = "l1"
    """One of FLAT_LOSSES."""
    convention: str = DEFAULT_CONVENTION
    """Loss convention (method.material.conventions.CONVENTIONS): "deschaintre" or "thesis"."""
    batch: int = 2
    """Swatches per step (thesis: 2)."""
    min_views: int = 1
    max_views: int = 5
    """Input views per sample, drawn uniformly in [min_views, max_views] per step (thesis: 1–5)."""
    crop: int | None = 32
    """Side (px) of the random training crop; None trains on whole swatches."""
    crop_geometry: str = "window"
    """How a crop is rendered: "window" (at its place in the full swatch's [−1, 1]²: the geometry of scoring) or
    "whole" (as a swatch of its own spanning [−1, 1]²: a 64² crop of a 256² swatch then sees each pixel's light
    and view directions vary 4× faster than the scored swatch does)."""
    n_renders: int = 9
    """Renders per sample for L_R / L_DR (published default 9)."""
    normal_weight: float = 1.0
    """Weight of the normal's map L1 term in the losses that have one (:data:`NORMAL_WEIGHTED`; 1: as published)."""
    capture: CaptureConfig = CaptureConfig()
    """How the input images are simulated (shared with the evaluation)."""
    net: FlatNetConfig = FlatNetConfig()
    start_at_mean: bool = True
    """Start the network's outputs at the training swatches' mean maps (FlatMultiViewNet.start_at): every loss then
    starts from the ``train_mean`` baseline. At a sigmoid's 0.5, a dielectric's specular (F0 ~ 0.04) is far off, and
    in the default profile's 400 steps L_R ended under train_mean's mean SSIM."""

    def __post_init__(self):
        if self.loss not in FLAT_LOSSES:
            raise ValueError(f"loss: expected one of {FLAT_LOSSES}, got {self.loss!r}")
        if self.normal_weight != 1.0 and self.loss not in NORMAL_WEIGHTED:
            raise ValueError(f"normal_weight: loss {self.loss!r} has no map L1 term on the normal")
        if self.crop_geometry not in CROP_GEOMETRIES:
            raise ValueError(f"crop_geometry: expected one of {CROP_GEOMETRIES}, got {self.crop_geometry!r}")
        if not 1 <= self.min_views <= self.max_views:
            raise ValueError(f"min_views, max_views: expected 1 <= min <= max, got {self.min_views}, {self.max_views}")
        get_convention(self.convention)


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


NORMAL_WEIGHTED = {"l1": 1.0, "mixed": None, "integrated": 1.0}
"""Losses that hold a map L1 term on the normal, mean |N̂ − N|, and its coefficient in them (None: the convention's
``mixed_l1_weight``): the ones ``normal_weight`` can re-weight."""


def flat_loss(name: str, pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor], *, n_renders: int,
              generator: torch.Generator | None, convention: str = DEFAULT_CONVENTION,
              normal_weight: float = 1.0) -> torch.Tensor:
    """The training loss ``name`` (FLAT_LOSSES) of predicted against ground-truth maps, in ``convention``.

    ``normal_weight`` w multiplies the normal's mean |N̂ − N| term of the losses of :data:`NORMAL_WEIGHTED` (it
    adds (w − 1) · c · mean |N̂ − N|, c the term's coefficient in that loss); 1 leaves every loss as published.
    """
    from method.material import losses

    if normal_weight != 1.0:
        if name not in NORMAL_WEIGHTED:
            raise ValueError(f"normal_weight: {name!r} has no map L1 term on the normal; expected one of "
                             f"{sorted(NORMAL_WEIGHTED)} (or normal_weight = 1)")
        base = flat_loss(name, pred, target, n_renders=n_renders, generator=generator, convention=convention)
        if "normal" not in target:
            return base
        c = NORMAL_WEIGHTED[name]
        c = get_convention(convention).mixed_l1_weight if c is None else c
        return base + (normal_weight - 1.0) * c * (pred["normal"] - target["normal"].detach()).abs().mean()

    kw = dict(n_renders=n_renders, generator=generator, convention=convention)
    if name == "l1":
        return losses.map_l1_loss(pred, target, convention=convention)
    if name == "mixed":
        return losses.mixed_rendering_loss(pred, target, **kw)
    if name == "rendering":
        return losses.rendering_loss(pred, target, **kw)
    if name == "disentangled":
        return losses.disentangled_rendering_loss(pred, target, **kw)
    if name == "integrated":
        return losses.integrated_rendering_loss(pred, target)
    raise ValueError(f"loss: expected one of {FLAT_LOSSES}, got {name!r}")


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
        """The network, started at the training swatches' mean maps (``start_at`` of :func:`map_means`) when
        ``config.start_at_mean``."""
        model = FlatMultiViewNet(self.config.net)
        if self.config.start_at_mean:
            model.start_at(map_means(self.swatches))
        return model

    def sample(self, generator: torch.Generator, device: torch.device) -> dict[str, torch.Tensor]:
        """A training batch of maps {map: (B, C, h, w)} on ``device``."""
        return self.sample_with_surface(generator, device)[0]

    def sample_with_surface(self, generator: torch.Generator, device: torch.device
                            ) -> tuple[dict[str, torch.Tensor], torch.Tensor | None]:
        """A training batch of maps {map: (B, C, h, w)} and where its pixels lie for the capture: (B, h, w, 3)
        window positions (``crop_geometry="window"`` with a crop), else None (the maps span [−1, 1]²)."""
        c = self.config
        S, _, H, W = self.swatches["diffuse"].shape
        idx = torch.randint(0, S, (c.batch,), generator=generator)
        if c.crop is None:
            return {k: v[idx].to(device) for k, v in self.swatches.items()}, None
        r0 = torch.randint(0, H - c.crop + 1, (c.batch,), generator=generator)
        c0 = torch.randint(0, W - c.crop + 1, (c.batch,), generator=generator)
        maps = {k: torch.stack([v[i, :, r:r + c.crop, q:q + c.crop] for i, r, q in zip(idx, r0, c0)]).to(device)
                for k, v in self.swatches.items()}
        if c.crop_geometry == "whole":
            return maps, None
        return maps, window_positions(r0, c0, c.crop, c.crop, H, W, torch.float32, device)

    def loss(self, model: FlatMultiViewNet, generator: torch.Generator, device: torch.device) -> torch.Tensor:
        c = self.config
        target, surface = self.sample_with_surface(generator, device)
        views = int(torch.randint(c.min_views, c.max_views + 1, (1,), generator=generator))
        images = capture(target, views, generator, c.capture, surface=surface)  # (B, V, 3, h, w)
        pred = model(images)
        return flat_loss(c.loss, pred, target, n_renders=c.n_renders, generator=generator, convention=c.convention,
                         normal_weight=c.normal_weight)


def swatch_generator(seed: int, index: int) -> torch.Generator:
    """The CPU generator of the evaluation inputs of swatch ``index``: a stable hash of (seed, index)."""
    digest = hashlib.sha256(f"eval:{seed}:{index}".encode()).digest()
    return torch.Generator().manual_seed(int.from_bytes(digest[:8], "little") & (2**63 - 1))


def evaluation_inputs(swatches: dict[str, torch.Tensor], index: int, *, views: int, seed: int,
                      config: CaptureConfig) -> torch.Tensor:
    """The ``views`` capture-like inputs (1, views, 3, H, W) of swatch ``index`` that every model is scored on."""
    one = {k: v[index:index + 1] for k, v in swatches.items()}
    return capture(one, views, swatch_generator(seed, index), config)


def evaluation_inputs_u8(swatches: dict[str, torch.Tensor], *, views: int, seed: int, config: CaptureConfig,
                         indices: list[int] | None = None) -> list[torch.Tensor]:
    """:func:`evaluation_inputs` of each swatch (or of ``indices``) as uint8 levels, [(1, views, 3, H, W)]: lossless
    for 8-bit captures (``config.bits == 8``: the values are k/255), 4× smaller than float32, so a process can keep
    them and score every model it trains on the same inputs without rendering them again."""
    if config.bits != 8:
        raise ValueError(f"config.bits: uint8 holds 8-bit captures only, got {config.bits}")
    idx = list(range(swatches["diffuse"].shape[0])) if indices is None else list(indices)
    return [torch.round(evaluation_inputs(swatches, i, views=views, seed=seed, config=config) * 255).to(torch.uint8)
            for i in idx]


def constant_maps(like: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The trivial predictor ``constant``: 0.5 in every albedo/roughness channel and the flat normal (0, 0, 1)."""
    out = {k: torch.full_like(v, 0.5) for k, v in like.items() if k != "normal"}
    n = torch.zeros_like(like["normal"])
    n[:, 2] = 1.0
    return {"normal": n, **out}


def map_means(train: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Each map's per-channel mean (C,) float64 over the training swatches {map: (S, C, H, W)} (all pixels), the
    normal left out: what ``train_mean`` predicts."""
    return {k: v.double().mean(dim=(0, 2, 3)) for k, v in train.items() if k != "normal"}


def train_mean_maps(train: dict[str, torch.Tensor], like: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The trivial predictor ``train_mean``: :func:`map_means` of the training swatches, the flat normal (0, 0, 1);
    shaped like ``like`` {map: (S, C, H, W)}."""
    out = constant_maps(like)
    for k, mean in map_means(train).items():
        if k in like:
            out[k] = mean.to(like[k].dtype).view(1, -1, 1, 1).expand_as(like[k]).contiguous()
    return out


def oracle_constant_maps(swatches: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The trivial predictor ``oracle_constant``: each swatch's **own** per-channel mean of every map (an oracle: it
    reads the swatch it predicts), constant over the swatch; the normal is the swatch's mean normal re-normalised
    (norm floor 1e-8; a mean normal of zero length gives (0, 0, 1)).

    Args:
        swatches: {map: (S, C, H, W)}.
    Returns:
        {map: (S, C, H, W)}, in each map's dtype.
    """
    out = {}
    for k, v in swatches.items():
        mean = v.double().mean(dim=(2, 3), keepdim=True)  # (S, C, 1, 1)
        if k == "normal":
            norm = mean.norm(dim=1, keepdim=True)  # (S, 1, 1, 1)
            flat = torch.zeros_like(mean)
            flat[:, 2] = 1.0
            mean = torch.where(norm > 1e-8, mean / norm.clamp_min(1e-8), flat)
        out[k] = mean.to(v.dtype).expand_as(v).contiguous()
    return out


def score_maps(pred: dict[str, torch.Tensor], swatches: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """SSIM per swatch and map (S,) (method.metrics.map_ssim, the one rule), "mean" over the four maps."""
    return {k: v.cpu() for k, v in map_ssim(pred, swatches).items()}


def evaluate_flat_swatches(model: FlatMultiViewNet, swatches: dict[str, torch.Tensor], *, views: int = 10,
                           seed: int = 0, config: CaptureConfig | None = None,
                           indices: list[int] | None = None,
                           inputs: list[torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """SSIM per swatch and map of ``model`` on ``swatches`` {map: (S, C, H, W)} (or the subset ``indices``):
    {map: (S',)} and "mean", each swatch at full resolution with its :func:`evaluation_inputs` (or ``inputs``, one
    per scored swatch, as :func:`predict_flat_swatches` takes them)."""
    idx = list(range(swatches["diffuse"].shape[0])) if indices is None else list(indices)
    preds = predict_flat_swatches(model, swatches, views=views, seed=seed, config=config, indices=idx, inputs=inputs)
    return score_maps(preds, {k: v[idx] for k, v in swatches.items()})


def predict_flat_swatches(model: FlatMultiViewNet, swatches: dict[str, torch.Tensor], *, views: int = 10,
                          seed: int = 0, config: CaptureConfig | None = None,
                          indices: list[int] | None = None,
                          inputs: list[torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """The maps ``model`` predicts {map: (S', C, H, W)} (CPU) for ``swatches`` {map: (S, C, H, W)} (or the subset
    ``indices``), each swatch at full resolution from its :func:`evaluation_inputs` (what
    :func:`evaluate_flat_swatches` scores). ``inputs``: those inputs already made, one (1, views, 3, H, W) per
    scored swatch in order, float in [0, 1] or the uint8 levels of :func:`evaluation_inputs_u8` (read as k/255)."""
    config = CaptureConfig() if config is None else config
    device = next(model.parameters()).device
    was_training = model.training
    model.eval()
    idx = list(range(swatches["diffuse"].shape[0])) if indices is None else list(indices)
    preds: dict[str, list[torch.Tensor]] = {k: [] for k in swatches}
    with torch.no_grad():
        if inputs is not None and len(inputs) != len(idx):
            raise ValueError(f"inputs: expected one per scored swatch ({len(idx)}), got {len(inputs)}")
        for j, i in enumerate(idx):
            if inputs is None:
                images = evaluation_inputs(swatches, i, views=views, seed=seed, config=config).to(device)
            else:
                x = inputs[j]
                images = (x.float() / 255 if x.dtype == torch.uint8 else x).to(device)
            for k, v in model(images).items():
                preds[k].append(v.cpu())
    model.train(was_training)
    return {k: torch.cat(v) for k, v in preds.items()}


def evaluate_flat(model: FlatMultiViewNet, swatches: dict[str, torch.Tensor], *, views: int = 10, seed: int = 0,
                  config: CaptureConfig | None = None, indices: list[int] | None = None,
                  inputs: list[torch.Tensor] | None = None) -> dict[str, float]:
    """Mean SSIM per map (and "mean" over the maps) of :func:`evaluate_flat_swatches` (for SSIM-vs-time curves)."""
    per = evaluate_flat_swatches(model, swatches, views=views, seed=seed, config=config, indices=indices,
                                 inputs=inputs)
    return {k: float(v.double().mean()) for k, v in per.items()}
