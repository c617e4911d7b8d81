"""The flat multi-image SVBRDF network of thesis §4.6.1 (Deschaintre et al. 2019, "Flexible SVBRDF capture
with a multi-image deep network").

Each input view of a near-flat swatch goes through the same U-Net with a global fully connected track
(:class:`method.nets.unet.UNet`), giving a per-pixel feature map and a global vector per view. Both are
max-pooled over the views (element-wise, so the network takes any number of views and is invariant to
their order — the thesis's reason for max-pooling); the pooled global vector is broadcast to every pixel and
concatenated to the pooled feature map, and "3 layers of convolutions with non-linearities" turn the result
into the four maps. The thesis pools at the output of the per-view network (64 channels in the paper);
``features`` sets that width here (smaller by default, for CPU).

Outputs (the map dict of DESIGN.md, channels first):
    normal (B, 3, H, W): unit vectors in the swatch frame (x along columns, y along rows, z out of the
        surface), built as normalise(a_x, a_y, 1) from two unbounded outputs (Deschaintre 2018), so z > 0;
    diffuse (B, 3, H, W), roughness (B, 1, H, W), specular (B, 3, H, W): sigmoid outputs in (0, 1).

Inputs (B, V, 3, H, W): capture-like 8-bit images in [0, 1] (:mod:`method.material.capture`), mapped inside the
network by ``input_transform``: ``"linear"`` linearises them first, x ↦ 2·x^2.2 − 1, as the published code does
(Deschaintre et al. 2019, dataReader.py: ``pow(inputs, 2.2)`` then ``preprocess`` to [−1, 1]; its optional log is
off by default); ``"unit"`` feeds the gamma-encoded values, x ↦ 2x − 1; ``"log1p"`` takes linear radiance,
tone-mapped by log(1 + x).

Backbones: ``"unet"`` (:class:`method.nets.unet.UNet`, small padded 3×3 convolutions, sized for CPU) or
``"deschaintre"`` (:class:`method.nets.deschaintre.DeschaintreUNet`, the published 8-level network with instance
normalisation; the decoder after pooling then uses instance normalisation too, as published).
"""

from __future__ import annotations

import dataclasses

import torch
import torch.nn.functional as F
from torch import nn

from method._check import check_shape
from method.material.render_flat import MAP_CHANNELS  # noqa: F401 - re-exported: the maps the network predicts
from method.nets.deschaintre import DeschaintreUNet
from method.nets.unet import UNet

BACKBONES = ("unet", "deschaintre")
HEAD_CHANNELS = {"normal": 2, "diffuse": 3, "roughness": 1, "specular": 3}
"""The last layer's output channels per map, in order (the normal's two are a_x, a_y)."""
PRIOR_EPS = 1e-3
"""Clamp of a map mean before the sigmoid's inverse (:meth:`FlatMultiViewNet.start_at`): logit(1e-3) = −6.9, so a
map that is 0 in every training texel (a metal's diffuse) still starts where its gradient is not vanishing."""
INPUT_TRANSFORMS = ("unit", "linear", "log1p")
INPUT_GAMMA = 2.2
"""The gamma ``input_transform="linear"`` undoes: the published inputs' and
:class:`method.material.capture.CaptureConfig`'s default."""


@dataclasses.dataclass(frozen=True)
class FlatNetConfig:
    """Widths of :class:`FlatMultiViewNet` (defaults sized for CPU; the thesis's paper uses 64 features)."""

    widths: tuple[int, ...] = (16, 32, 64)
    """U-Net channels per level (``len(widths) - 1`` poolings)."""
    global_width: int = 32
    """Width of the global fully connected track."""
    features: int = 32
    """Channels of the per-view feature map that is max-pooled over views."""
    head_width: int = 32
    """Channels of the 3-layer convolutional decoder after pooling (published: 64 then 32)."""
    backbone: str = "unet"
    """"unet" (``widths``) or "deschaintre" (``ngf``, ``levels``, ``dropout``; module docstring)."""
    ngf: int = 64
    """Base width of the "deschaintre" backbone (published 64)."""
    levels: int = 8
    """Encoder levels of the "deschaintre" backbone (published 8)."""
    dropout: float = 0.5
    """Dropout of the first three decoder levels of the "deschaintre" backbone (published 0.5)."""
    input_transform: str = "unit"
    """"unit": 8-bit captures in [0, 1] → 2x − 1; "linear": → 2·x^2.2 − 1 (linearised, as published); "log1p":
    linear radiance → log(1 + x)."""

    def __post_init__(self):
        if self.backbone not in BACKBONES:
            raise ValueError(f"backbone: expected one of {BACKBONES}, got {self.backbone!r}")
        if self.input_transform not in INPUT_TRANSFORMS:
            raise ValueError(f"input_transform: expected one of {INPUT_TRANSFORMS}, got {self.input_transform!r}")


class FlatMultiViewNet(nn.Module):
    """Multi-view SVBRDF network; see the module docstring.

    Shapes:
        ``forward(images (B, V, 3, H, W), view_valid (B, V) bool | None) -> {map: (B, C, H, W)}``.
        ``view_valid`` marks which of the V slots hold a view (samples of one batch may have different
        numbers of views); each sample needs at least one.

    Example:
        >>> net = FlatMultiViewNet(FlatNetConfig(widths=(4, 8), global_width=4, features=4, head_width=4))
        >>> maps = net(torch.rand(2, 3, 3, 8, 8))
        >>> {k: tuple(v.shape) for k, v in maps.items()}
        {'normal': (2, 3, 8, 8), 'diffuse': (2, 3, 8, 8), 'roughness': (2, 1, 8, 8), 'specular': (2, 3, 8, 8)}
    """

    def __init__(self, config: FlatNetConfig = FlatNetConfig()):
        super().__init__()
        self.config = config
        if config.backbone == "unet":
            self.per_view = UNet(3, config.features, widths=config.widths, global_width=config.global_width)
            c_in = config.features + config.global_width
            norm = nn.Identity
            second = config.head_width
        else:
            self.per_view = DeschaintreUNet(3, config.features, ngf=config.ngf, levels=config.levels,
                                            dropout=config.dropout)
            c_in = 2 * config.features  # pooled features and the pooled global vector (width = features)
            norm = lambda c: nn.InstanceNorm2d(c, affine=True)  # noqa: E731
            second = max(config.head_width // 2, 1)  # published 64 → 32 → 9
        self.head = nn.Sequential(
            nn.Conv2d(c_in, config.head_width, 3, padding=1),
            norm(config.head_width),
            nn.LeakyReLU(0.2),
            nn.Conv2d(config.head_width, second, 3, padding=1),
            norm(second),
            nn.LeakyReLU(0.2),
            nn.Conv2d(second, sum(HEAD_CHANNELS.values()), 3, padding=1),
        )

    def start_at(self, means: dict[str, torch.Tensor]) -> None:
        """Set the last layer's bias so that the outputs start at ``means`` {diffuse (3,), roughness (1,), specular
        (3,)}: the sigmoid's inverse of each (clamped to [PRIOR_EPS, 1 − PRIOR_EPS]), and a flat normal (a_xy = 0).
        The network then starts at the trivial ``train_mean`` predictor up to its last layer's weights (He-scaled,
        so the inputs still reach the outputs), and what a loss adds over that predictor is what it taught."""
        with torch.no_grad():
            for name, bias in zip(HEAD_CHANNELS, self.head[-1].bias.split(list(HEAD_CHANNELS.values()))):
                if name == "normal":
                    bias.zero_()
                    continue
                m = torch.as_tensor(means[name], dtype=torch.float64).reshape(-1)
                if m.numel() != bias.numel():
                    raise ValueError(f"means[{name!r}]: expected {bias.numel()} channels, got shape {tuple(m.shape)}")
                bias.copy_(torch.logit(m.clamp(PRIOR_EPS, 1 - PRIOR_EPS)))

    def forward(self, images: torch.Tensor, view_valid: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        check_shape(images, "B V 3 H W", "images")
        B, V, _, H, W = images.shape
        t = self.config.input_transform
        if t == "unit":
            x = 2 * images - 1
        elif t == "linear":
            x = 2 * images.clamp_min(0) ** INPUT_GAMMA - 1
        else:
            x = torch.log1p(images.clamp_min(0))
        feats, g = self.per_view(x.reshape(B * V, 3, H, W))
        feats = feats.reshape(B, V, -1, H, W)  # (B, V, F, H, W)
        g = g.reshape(B, V, -1)  # (B, V, G)
        if view_valid is not None:
            check_shape(view_valid, f"{B} {V}", "view_valid")
            if not bool(view_valid.any(dim=1).all()):
                raise ValueError("view_valid: every sample needs at least one valid view")
            feats = feats.masked_fill(~view_valid[:, :, None, None, None], float("-inf"))
            g = g.masked_fill(~view_valid[:, :, None], float("-inf"))
        pooled = feats.amax(dim=1)  # (B, F, H, W): max over views
        g = g.amax(dim=1)[:, :, None, None].expand(B, -1, H, W)  # (B, G, H, W)
        out = self.head(torch.cat([pooled, g], dim=1))  # (B, 9, H, W)
        a_xy, diffuse, roughness, specular = out.split(list(HEAD_CHANNELS.values()), dim=1)
        normal = F.normalize(torch.cat([a_xy, torch.ones_like(a_xy[:, :1])], dim=1), dim=1)  # (B, 3, H, W)
        return {
            "normal": normal,
            "diffuse": torch.sigmoid(diffuse),
            "roughness": torch.sigmoid(roughness),
            "specular": torch.sigmoid(specular),
        }
