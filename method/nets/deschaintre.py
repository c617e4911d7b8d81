"""The per-view network of Deschaintre et al. 2019 (the thesis's §4.6.1 network): an 8-level U-Net with instance
normalisation and a global fully connected track, for the ``full`` profile (a GPU).

Read from the published multi-image code (``model.py``; facts, not a copy): every encoder level is a 4×4
convolution with stride 2 (``ngf · (1, 2, 4, 8, 8, 8, 8, 8)`` channels, ngf = 64), preceded by LeakyReLU(0.2)
from level 2 on and followed by instance normalisation on levels 2–7 (not on the first and the last); the
decoder mirrors it with 4×4 transposed convolutions of stride 2 over the concatenation with the encoder's skip,
instance normalisation (not on the last) and dropout 0.5 on its first three levels. Beside the convolutional path
runs a global vector: at every level it takes in the spatial mean of the feature map (SELU of a fully connected
layer of [previous vector, mean]) and, through another fully connected layer, is added to every pixel. The
published network outputs 64 feature channels per view; the multi-view head (max-pool, then 3×3 convolutions
64 → 32 → 9 with instance normalisation) lives in :class:`method.nets.flat_net.FlatMultiViewNet`.

Inputs of any H, W are padded to a multiple of ``2**levels`` by edge replication and the output is cropped back
(256×256 crops, as published, need no padding). Dropout draws from torch's global generator (seeded by
:func:`method.train.loop.seed_everything`); set ``dropout=0`` for runs that must resume bit for bit.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from method._check import check_shape

_NEG_SLOPE = 0.2


class _Global(nn.Module):
    """One global-track step: x ← x + A g (broadcast), g ← SELU(B [g, mean_hw(x before the addition)])."""

    def __init__(self, g_in: int, channels: int):
        super().__init__()
        self.inject = nn.Linear(g_in, channels)
        self.update = nn.Linear(g_in + channels, channels)

    def forward(self, x: torch.Tensor, g: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean = x.mean(dim=(2, 3))  # (N, C)
        g_next = F.selu(self.update(torch.cat([g, mean], dim=1)))  # (N, C)
        return x + self.inject(g)[:, :, None, None], g_next


class DeschaintreUNet(nn.Module):
    """Per-view U-Net of Deschaintre et al. 2019 (module docstring).

    Args:
        in_channels: C_in of the inputs (3: an RGB view).
        out_channels: C_out of the per-pixel feature map (64 as published).
        ngf: base width (64 as published).
        levels: encoder levels (8 as published): ``2**levels`` divides the (padded) input size.
        dropout: dropout probability of the first three decoder levels (0.5 as published).

    Shapes:
        ``forward(x (N, C_in, H, W)) -> (y (N, C_out, H, W), g (N, C_out))``.

    Example:
        >>> net = DeschaintreUNet(3, 4, ngf=2, levels=4, dropout=0.0)
        >>> y, g = net(torch.rand(2, 3, 20, 16))
        >>> tuple(y.shape), tuple(g.shape)
        ((2, 4, 20, 16), (2, 4))
    """

    def __init__(self, in_channels: int = 3, out_channels: int = 64, *, ngf: int = 64, levels: int = 8,
                 dropout: float = 0.5):
        super().__init__()
        if levels < 2:
            raise ValueError(f"levels: expected at least 2, got {levels}")
        self.in_channels, self.levels = in_channels, levels
        ch = [ngf * min(2**i, 8) for i in range(levels)]  # encoder widths, (64, 128, 256, 512, 512, ...)
        self.enc = nn.ModuleList([nn.Conv2d(in_channels if i == 0 else ch[i - 1], c, 4, stride=2, padding=1)
                                  for i, c in enumerate(ch)])
        self.enc_norm = nn.ModuleList([nn.InstanceNorm2d(c, affine=True) if 0 < i < levels - 1 else nn.Identity()
                                       for i, c in enumerate(ch)])
        self.g0 = nn.Linear(in_channels, ch[0])
        g_widths = [ch[0], *ch]  # width of g entering level i
        self.enc_global = nn.ModuleList([_Global(g_widths[i], c) for i, c in enumerate(ch)])
        # decoder level j (j = levels−1 … 1) goes from the resolution of encoder level j to that of level j−1
        dec_out = [ch[j - 1] for j in range(levels - 1, 0, -1)] + [out_channels]
        dec_in = [ch[-1]] + [2 * c for c in dec_out[:-1]]
        self.dec = nn.ModuleList([nn.ConvTranspose2d(ci, co, 4, stride=2, padding=1)
                                  for ci, co in zip(dec_in, dec_out)])
        self.dec_norm = nn.ModuleList([nn.InstanceNorm2d(co, affine=True) if j < levels - 1 else nn.Identity()
                                       for j, co in enumerate(dec_out)])
        g_dec = [ch[-1], *dec_out]
        self.dec_global = nn.ModuleList([_Global(g_dec[j], co) for j, co in enumerate(dec_out)])
        self.dropout = nn.ModuleList([nn.Dropout(dropout if j < 3 else 0.0) for j in range(levels)])

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        check_shape(x, f"N {self.in_channels} H W", "x")
        N, _, H, W = x.shape
        m = 2**self.levels
        pad_h, pad_w = (-H) % m, (-W) % m
        if pad_h or pad_w:
            x = F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")  # (N, C_in, H', W'), H' % 2**levels == 0
        g = F.selu(self.g0(x.mean(dim=(2, 3))))  # (N, ngf)
        skips = []
        for i, (conv, norm, glob) in enumerate(zip(self.enc, self.enc_norm, self.enc_global)):
            x = norm(conv(x if i == 0 else F.leaky_relu(x, _NEG_SLOPE)))
            x, g = glob(x, g)
            skips.append(x)
        for j, (deconv, norm, glob, drop) in enumerate(zip(self.dec, self.dec_norm, self.dec_global, self.dropout)):
            inp = x if j == 0 else torch.cat([x, skips[self.levels - 1 - j]], dim=1)
            x = norm(deconv(F.leaky_relu(inp, _NEG_SLOPE)))
            x, g = glob(x, g)
            x = drop(x)
        return x[:, :, :H, :W], g  # (N, C_out, H, W), (N, C_out)
