"""U-Net encoder–decoder (Ronneberger et al. 2015) with an optional global fully connected track.

The global track follows Deschaintre et al. 2018 ("Single-image SVBRDF capture with a rendering-aware
deep network", §4): beside the convolutional path runs a vector ``g`` that, at every level, takes in the
spatial mean of the feature map and is added back to every pixel of it, so that information travels
across the whole image in one step (what the thesis, §4.6.1, calls the "fully-connected track which
transmits global information").

Differences from the 2015 paper, chosen for small images on CPU: padded 3×3 convolutions (the output
has the input's size; inputs of any H, W are padded to a multiple of ``2**(levels-1)`` by edge
replication and cropped back), LeakyReLU(0.2), no normalisation layers (so a sample's output never
depends on the other samples of its batch).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from method._check import check_shape

_NEG_SLOPE = 0.2
"""LeakyReLU slope of every convolution."""


def _double_conv(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(c_in, c_out, 3, padding=1),
        nn.LeakyReLU(_NEG_SLOPE),
        nn.Conv2d(c_out, c_out, 3, padding=1),
        nn.LeakyReLU(_NEG_SLOPE),
    )


class _GlobalStep(nn.Module):
    """One level of the global track: g ← SELU(W [g, mean_hw(x)]); x ← x + V g (broadcast over pixels)."""

    def __init__(self, channels: int, global_width: int):
        super().__init__()
        self.update = nn.Linear(global_width + channels, global_width)
        self.inject = nn.Linear(global_width, channels)

    def forward(self, x: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        g = F.selu(self.update(torch.cat([g, x.mean(dim=(2, 3))], dim=1)))  # (N, G)
        return x + self.inject(g)[:, :, None, None], g


class UNet(nn.Module):
    """Image-to-image U-Net; ``widths[l]`` channels at level ``l`` (resolution ``H / 2**l``).

    Args:
        in_channels: C_in of the input images.
        out_channels: C_out of the output map (a linear 1×1 convolution, no activation).
        widths: channels per level; ``len(widths)`` levels, so ``len(widths) - 1`` 2×2 max-pools.
        global_width: width of the global fully connected track; 0 disables it.

    Shapes:
        ``forward(x (N, C_in, H, W)) -> (y (N, C_out, H, W), g (N, global_width))``; ``g`` is the
        global track's final vector (an empty ``(N, 0)`` tensor when the track is disabled).

    Example:
        >>> net = UNet(5, 8, widths=(4, 8), global_width=6)
        >>> y, g = net(torch.zeros(2, 5, 13, 10))
        >>> tuple(y.shape), tuple(g.shape)
        ((2, 8, 13, 10), (2, 6))
    """

    def __init__(self, in_channels: int, out_channels: int, *, widths: tuple[int, ...] = (16, 32, 64),
                 global_width: int = 0):
        super().__init__()
        if len(widths) < 1:
            raise ValueError(f"widths: expected at least one level, got {widths!r}")
        self.in_channels = in_channels
        self.global_width = global_width
        self.down = nn.ModuleList(
            [_double_conv(in_channels if i == 0 else widths[i - 1], w) for i, w in enumerate(widths)]
        )
        self.up = nn.ModuleList(
            [nn.ConvTranspose2d(widths[i + 1], widths[i], 2, stride=2) for i in range(len(widths) - 1)]
        )
        self.up_conv = nn.ModuleList([_double_conv(2 * widths[i], widths[i]) for i in range(len(widths) - 1)])
        self.out = nn.Conv2d(widths[0], out_channels, 1)
        if global_width > 0:
            self.global_in = nn.Linear(in_channels, global_width)
            self.global_down = nn.ModuleList([_GlobalStep(w, global_width) for w in widths])
            self.global_up = nn.ModuleList([_GlobalStep(widths[i], global_width) for i in range(len(widths) - 1)])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        check_shape(x, f"N {self.in_channels} H W", "x")
        N, _, H, W = x.shape
        m = 2 ** (len(self.down) - 1)
        pad_h, pad_w = (-H) % m, (-W) % m
        if pad_h or pad_w:
            x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")  # (N, C_in, H', W'), H' % m == 0
        use_global = self.global_width > 0
        g = F.selu(self.global_in(x.mean(dim=(2, 3)))) if use_global else x.new_zeros(N, 0)  # (N, G)
        skips = []
        for level, block in enumerate(self.down):
            if level > 0:
                x = F.max_pool2d(x, 2)
            x = block(x)
            if use_global:
                x, g = self.global_down[level](x, g)
            skips.append(x)
        for level in reversed(range(len(self.up))):
            x = self.up_conv[level](torch.cat([self.up[level](x), skips[level]], dim=1))
            if use_global:
                x, g = self.global_up[level](x, g)
        y = self.out(x)[:, :, :H, :W]  # (N, C_out, H, W)
        return y, g
