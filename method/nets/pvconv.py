"""Point-voxel convolution (Liu et al. 2019, "Point-Voxel CNN for Efficient 3D Deep Learning") in pure PyTorch.

The published PVConv needs its own CUDA kernels; this one is three tensor ops (``index_add_`` scatter,
3D convolution, an 8-corner gather) and runs wherever torch runs, differentiable throughout.

Voxel frame (thesis §2 "Point-Voxel CNN", PVCNN's ``Voxelization``): the valid points of each cloud are
centred on their mean and scaled so that they lie in a sphere of unit diameter centred at (0.5, 0.5, 0.5);
multiplied by ``R - 1`` this gives continuous voxel coordinates ``coords`` in [0, R - 1]³. Voxel
``(i, j, k)`` has its centre at the integer coordinates (i, j, k) and holds the mean of the features of
the points whose rounded coordinates are (i, j, k) (:func:`voxelize`); :func:`devoxelize` reads a grid
back at the continuous coordinates by trilinear interpolation between voxel centres, so points that share
a voxel get distinct features. Grids are laid out (B, C, R, R, R) and indexed ``grid[b, c, i, j, k]``
with (i, j, k) along the voxel frame's (x, y, z).
"""

from __future__ import annotations

import torch
from torch import nn

from method._check import check_shape

_SCALE_EPS = 1e-8
"""Floor (metres) on the cloud radius when normalising, so a single point or a coincident cloud maps to the centre."""

_NEG_SLOPE = 0.1
"""LeakyReLU slope of the voxel and point branches."""


def voxel_coordinates(points: torch.Tensor, resolution: int, valid: torch.Tensor | None = None) -> torch.Tensor:
    """Continuous voxel coordinates in [0, R - 1]³ of each point (the normalisation in the module docstring).

    Args:
        points: (B, N, 3) positions (any frame; metres).
        resolution: R, voxels per side.
        valid: (B, N) bool, False for padding; padded points are ignored by the mean and radius and get
            coordinates that are still finite. None: all valid.

    Returns:
        (B, N, 3) coordinates, differentiable with respect to ``points``.
    """
    check_shape(points, "B N 3", "points")
    if valid is None:
        valid = torch.ones(points.shape[:2], dtype=torch.bool, device=points.device)
    w = valid.to(points.dtype)[..., None]  # (B, N, 1)
    center = (points * w).sum(1, keepdim=True) / w.sum(1, keepdim=True).clamp_min(1.0)  # (B, 1, 3)
    centred = (points - center) * w  # (B, N, 3), padding at the centre
    radius = centred.norm(dim=-1).amax(dim=1)[:, None, None]  # (B, 1, 1)
    unit = centred / (2.0 * radius + _SCALE_EPS) + 0.5  # (B, N, 3) in the unit-diameter sphere about 0.5
    return unit * (resolution - 1)


def voxelize(features: torch.Tensor, coords: torch.Tensor, resolution: int,
             valid: torch.Tensor | None = None) -> torch.Tensor:
    """Average point features into voxels (scatter mean; empty voxels are 0).

    Args:
        features: (B, N, C) per-point features.
        coords: (B, N, 3) continuous voxel coordinates in [0, R - 1] (see :func:`voxel_coordinates`);
            a point belongs to the voxel at ``round(coords)`` (clamped into the grid).
        resolution: R.
        valid: (B, N) bool; invalid points contribute nothing. None: all valid.

    Returns:
        (B, C, R, R, R) grid, differentiable with respect to ``features`` (not ``coords``: the assignment
        of points to voxels is piecewise constant).
    """
    check_shape(features, "B N C", "features")
    check_shape(coords, "B N 3", "coords")
    B, N, C = features.shape
    R = resolution
    idx = coords.detach().round().long().clamp(0, R - 1)  # (B, N, 3)
    flat = ((torch.arange(B, device=idx.device)[:, None] * R + idx[..., 0]) * R + idx[..., 1]) * R + idx[..., 2]
    w = torch.ones(B, N, dtype=features.dtype, device=features.device) if valid is None else valid.to(features.dtype)
    flat = flat.reshape(-1)  # (B*N,)
    sums = features.new_zeros(B * R**3, C).index_add(0, flat, (features * w[..., None]).reshape(-1, C))
    counts = features.new_zeros(B * R**3).index_add(0, flat, w.reshape(-1))  # (B*R³,)
    mean = sums / counts.clamp_min(1.0)[:, None]  # (B*R³, C)
    return mean.reshape(B, R, R, R, C).permute(0, 4, 1, 2, 3).contiguous()  # (B, C, R, R, R)


def devoxelize(grid: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
    """Trilinear interpolation of a voxel grid at continuous voxel coordinates.

    Args:
        grid: (B, C, R, R, R), values at the voxel centres (integer coordinates).
        coords: (B, N, 3) in [0, R - 1]; values outside are clamped to the grid.

    Returns:
        (B, N, C), differentiable with respect to ``grid`` and ``coords``. An affine field
        ``grid[b, :, i, j, k] = a·(i, j, k) + c`` is reproduced exactly inside the grid.
    """
    check_shape(grid, "B C R R R", "grid")
    check_shape(coords, "B N 3", "coords")
    B, C, R = grid.shape[:3]
    x = coords.clamp(0, R - 1)
    lo = x.detach().floor().clamp(0, max(R - 2, 0)).long()  # (B, N, 3); the top cell is
    t = x - lo.to(x.dtype)  # (B, N, 3) in [0, 1]
    hi = (lo + 1).clamp(max=R - 1)
    flat_grid = grid.reshape(B, C, R**3)
    out = 0
    for corner in range(8):
        bits = [(corner >> a) & 1 for a in range(3)]
        ijk = [hi[..., a] if bits[a] else lo[..., a] for a in range(3)]
        weight = torch.ones_like(t[..., 0])
        for a in range(3):
            weight = weight * (t[..., a] if bits[a] else 1 - t[..., a])  # (B, N)
        index = (ijk[0] * R + ijk[1]) * R + ijk[2]  # (B, N)
        values = flat_grid.gather(2, index[:, None, :].expand(B, C, -1))  # (B, C, N)
        out = out + values * weight[:, None, :]
    return out.transpose(1, 2)  # (B, N, C)


class PVConv(nn.Module):
    """One point-voxel convolution: voxel branch (voxelize → 2× [Conv3d, GroupNorm, LeakyReLU] →
    devoxelize) plus a point-wise branch (Linear + LeakyReLU), summed.

    GroupNorm (statistics over one sample's grid) replaces PVCNN's BatchNorm so that a cloud's output does
    not depend on the others in its batch, nor on its padding.

    Shapes: ``forward(features (B, N, C_in), coords (B, N, 3), valid (B, N) | None) -> (B, N, C_out)``;
    outputs of invalid points are 0.
    """

    def __init__(self, in_channels: int, out_channels: int, resolution: int, *, kernel_size: int = 3):
        super().__init__()
        self.resolution = resolution
        groups = 4 if out_channels % 4 == 0 else 1
        pad = kernel_size // 2
        self.voxel = nn.Sequential(
            nn.Conv3d(in_channels, out_channels, kernel_size, padding=pad),
            nn.GroupNorm(groups, out_channels),
            nn.LeakyReLU(_NEG_SLOPE),
            nn.Conv3d(out_channels, out_channels, kernel_size, padding=pad),
            nn.GroupNorm(groups, out_channels),
            nn.LeakyReLU(_NEG_SLOPE),
        )
        self.point = nn.Sequential(nn.Linear(in_channels, out_channels), nn.LeakyReLU(_NEG_SLOPE))

    def forward(self, features: torch.Tensor, coords: torch.Tensor, valid: torch.Tensor | None = None) -> torch.Tensor:
        grid = self.voxel(voxelize(features, coords, self.resolution, valid))  # (B, C_out, R, R, R)
        out = devoxelize(grid, coords) + self.point(features)  # (B, N, C_out)
        return out if valid is None else out * valid[..., None].to(out.dtype)


class PointVoxelNet(nn.Module):
    """A small PVCNN for per-point prediction: a stack of :class:`PVConv` on (position, features), a global
    max-pooled descriptor appended to every point, and a point-wise MLP head.

    Args:
        in_features: F, per-point input channels (besides the 3 normalised coordinates, always added).
        outputs: {name: channels} of the head, each squashed to (0, 1) by a sigmoid.
        widths: channels of the successive PVConv layers.
        resolutions: voxel grid side R of each layer (same length as ``widths``).
        head_width: hidden width of the head.

    Shapes:
        ``forward(points (B, N, 3), features (B, N, F), valid (B, N) bool | None) -> {name: (B, N, C)}``.
        Any N ≥ 1; the prediction at a point depends on the cloud as a set (permuting the points permutes
        the outputs, padding changes nothing), up to float summation order in the voxel means.

    Example:
        >>> net = PointVoxelNet(4, {"diffuse": 3, "roughness": 1}, widths=(8,), resolutions=(4,), head_width=8)
        >>> out = net(torch.rand(2, 10, 3), torch.rand(2, 10, 4))
        >>> tuple(out["diffuse"].shape), tuple(out["roughness"].shape)
        ((2, 10, 3), (2, 10, 1))
    """

    def __init__(self, in_features: int, outputs: dict[str, int], *, widths: tuple[int, ...] = (32, 32),
                 resolutions: tuple[int, ...] = (16, 8), head_width: int = 64):
        super().__init__()
        if len(widths) != len(resolutions) or not widths:
            raise ValueError(f"widths {widths!r} and resolutions {resolutions!r}: expected equal, non-zero lengths")
        self.in_features = in_features
        self.outputs = dict(outputs)
        channels = [in_features + 3, *widths]
        self.layers = nn.ModuleList(
            [PVConv(channels[i], channels[i + 1], r) for i, r in enumerate(resolutions)]
        )
        self.head = nn.Sequential(
            nn.Linear(2 * widths[-1], head_width),
            nn.LeakyReLU(_NEG_SLOPE),
            nn.Linear(head_width, head_width),
            nn.LeakyReLU(_NEG_SLOPE),
            nn.Linear(head_width, sum(self.outputs.values())),
        )

    def forward(self, points: torch.Tensor, features: torch.Tensor,
                valid: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        check_shape(points, "B N 3", "points")
        check_shape(features, f"B N {self.in_features}", "features")
        unit = voxel_coordinates(points, 2, valid)  # (B, N, 3) in [0, 1]: the normalised positions
        x = torch.cat([unit - 0.5, features], dim=-1)  # (B, N, 3 + F)
        for layer in self.layers:
            x = layer(x, unit * (layer.resolution - 1), valid)  # (B, N, C_l)
        masked = x if valid is None else x.masked_fill(~valid[..., None], float("-inf"))
        pooled = masked.amax(dim=1, keepdim=True).expand_as(x)  # (B, N, C): the cloud's global descriptor
        y = torch.sigmoid(self.head(torch.cat([x, pooled], dim=-1)))  # (B, N, ΣC)
        return dict(zip(self.outputs, y.split(list(self.outputs.values()), dim=-1)))


class PointMLP(nn.Module):
    """The per-point counterpart of :class:`PointVoxelNet`: the same inputs (normalised coordinates and
    features) and the same sigmoid outputs, through a stack of point-wise layers only — no voxel branch and no
    global descriptor, so each point's prediction depends on that point alone (what "no 3-D context" means in
    the Scan2Material ablation).

    Args:
        in_features: F, per-point input channels (besides the 3 normalised coordinates, always added).
        outputs: {name: channels}, each squashed to (0, 1) by a sigmoid.
        width: hidden width of every layer.
        depth: number of hidden layers (Linear + LeakyReLU).

    Shapes:
        ``forward(points (B, N, 3), features (B, N, F), valid (B, N) bool | None) -> {name: (B, N, C)}``; the
        coordinates are normalised per cloud as :func:`voxel_coordinates` does (the only place other points
        enter), so a point's output changes with the others only through that normalisation.

    Example:
        >>> net = PointMLP(4, {"diffuse": 3, "roughness": 1}, width=8, depth=2)
        >>> out = net(torch.rand(2, 10, 3), torch.rand(2, 10, 4))
        >>> tuple(out["diffuse"].shape), tuple(out["roughness"].shape)
        ((2, 10, 3), (2, 10, 1))
    """

    def __init__(self, in_features: int, outputs: dict[str, int], *, width: int = 64, depth: int = 4):
        super().__init__()
        if depth < 1 or width < 1:
            raise ValueError(f"width, depth: expected ≥ 1, got {width}, {depth}")
        self.in_features = in_features
        self.outputs = dict(outputs)
        layers: list[nn.Module] = []
        c = in_features + 3
        for _ in range(depth):
            layers += [nn.Linear(c, width), nn.LeakyReLU(_NEG_SLOPE)]
            c = width
        layers.append(nn.Linear(c, sum(self.outputs.values())))
        self.mlp = nn.Sequential(*layers)

    @classmethod
    def matching(cls, target_params: int, in_features: int, outputs: dict[str, int], *, depth: int = 4) -> PointMLP:
        """The narrowest PointMLP of ``depth`` hidden layers with at least ``target_params`` parameters (the same
        capacity as a given network, e.g. a :class:`PointVoxelNet`)."""
        width = 1
        while sum(p.numel() for p in cls(in_features, outputs, width=width, depth=depth).parameters()) < target_params:
            width *= 2
        lo, hi = width // 2 + 1, width  # the count grows with the width: bisect the last doubling
        while lo < hi:
            mid = (lo + hi) // 2
            if sum(p.numel() for p in cls(in_features, outputs, width=mid, depth=depth).parameters()) >= target_params:
                hi = mid
            else:
                lo = mid + 1
        return cls(in_features, outputs, width=hi, depth=depth)

    def forward(self, points: torch.Tensor, features: torch.Tensor,
                valid: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
        check_shape(points, "B N 3", "points")
        check_shape(features, f"B N {self.in_features}", "features")
        unit = voxel_coordinates(points, 2, valid)  # (B, N, 3) in [0, 1], as PointVoxelNet's input
        y = torch.sigmoid(self.mlp(torch.cat([unit - 0.5, features], dim=-1)))  # (B, N, ΣC)
        if valid is not None:
            y = y * valid[..., None].to(y.dtype)
        return dict(zip(self.outputs, y.split(list(self.outputs.values()), dim=-1)))
