"""Light/view configurations: the published flat-swatch scheme and hemisphere sampling about normals.

Seeding: every sampler takes a ``torch.Generator``; draws are made in float64 on the generator's
device and then cast to the requested dtype/device, so one seed gives the same configurations for
float32 and float64 and on CPU and CUDA. ``generator=None`` draws from torch's default generator
(the public loss signatures of DESIGN.md allow it; pass a generator for reproducible runs).

Flat swatch frame (DESIGN.md): x along image columns, y along image rows, z out of the surface;
the swatch spans [−1, 1]² (pixel centres at ``(2c + 1)/W − 1``), the surface is z = 0.

Published scheme (Deschaintre et al. 2018, ``tf_generateDiffuseRendering`` /
``tf_generateSpecularRendering`` of their L_R code), for n configurations per sample:

- ``n // 3`` **directional pairs** (3 of 9): light and view directions drawn independently by the
  published direction sampler (r1 ~ U(0.001, 0.95), r = √r1, φ ~ U(0, 2π), z = √(1 − r1)),
  the same for every pixel.
- ``n − n // 3`` **mirrored point configurations** (6 of 9): a view direction from the same sampler,
  the light direction mirrored about the normal (−x, −y, z); a shift (U(−1,1), U(−1,1), 1e-4);
  independent distances exp(N(0.5, 0.75)) for camera and light; positions = direction · distance +
  shift, so the highlight lands near the shift; per-pixel vectors position − pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from method._check import check_shape
from method.material import numerics as nm

SCHEMES = ("published", "hemisphere", "coincident")


@dataclass(frozen=True)
class LightView:
    """Per-pixel (or per-point) vectors from the surface towards the light and the camera.

    ``light``, ``view``: (B, n, H, W, 3) for flat swatches, (B, n, N, 3) for points; any length
    (the BRDF normalises). ``n`` is the number of configurations (renders).
    """

    light: torch.Tensor
    view: torch.Tensor

    @property
    def n(self) -> int:
        return self.light.shape[1]


def _rand(shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
    device = generator.device if generator is not None else torch.device("cpu")
    return torch.rand(shape, generator=generator, dtype=torch.float64, device=device)


def _randn(shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
    device = generator.device if generator is not None else torch.device("cpu")
    return torch.randn(shape, generator=generator, dtype=torch.float64, device=device)


def published_directions(shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
    """Published direction sampler (float64): r1 ~ U(0.001, 0.95), r = √r1, φ ~ U(0,2π), z = √(1−r1).

    Returns:
        (*shape, 3) unit vectors about +z.
    """
    u = _rand((*shape, 2), generator)
    r1 = nm.DIRECTION_Z_MIN + (nm.DIRECTION_R1_MAX - nm.DIRECTION_Z_MIN) * u[..., 0]
    r = torch.sqrt(r1)
    phi = 2 * math.pi * u[..., 1]
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), torch.sqrt(1.0 - r1)], dim=-1)


def uniform_hemisphere(shape: tuple[int, ...], generator: torch.Generator | None) -> torch.Tensor:
    """Directions uniform in solid angle over the +z hemisphere (float64): z = cos θ ~ U(0, 1).

    Returns:
        (*shape, 3) unit vectors; their z (= N·ω for N = +z) is uniform on [0, 1), the thesis's
        assumption t ~ U(0, 1) behind L_IR (§4.6.3).
    """
    u = _rand((*shape, 2), generator)
    z = u[..., 0]
    r = torch.sqrt((1.0 - z * z).clamp_min(0.0))
    phi = 2 * math.pi * u[..., 1]
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), z], dim=-1)


def flat_positions(height: int, width: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
    """Pixel centres of a flat swatch on z = 0 spanning [−1, 1]²: (H, W, 3), x along columns, y along rows."""
    xs = (2 * torch.arange(width, dtype=dtype, device=device) + 1) / width - 1
    ys = (2 * torch.arange(height, dtype=dtype, device=device) + 1) / height - 1
    yy, xx = torch.meshgrid(ys, xs, indexing="ij")  # (H, W)
    return torch.stack([xx, yy, torch.zeros_like(xx)], dim=-1)


def window_positions(rows0: torch.Tensor, cols0: torch.Tensor, height: int, width: int, full_height: int,
                     full_width: int, dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
    """Pixel centres of ``height``×``width`` windows cut from a ``full_height``×``full_width`` swatch that spans
    [−1, 1]² (:func:`flat_positions` of the full swatch, rows ``r0 … r0 + height − 1``, columns likewise): the
    window keeps the full swatch's per-pixel geometry (a training crop lit as the same texels of the whole swatch).

    Args:
        rows0, cols0: (B,) integer top-left corners, ``0 ≤ r0 ≤ full_height − height`` (not checked).
        height, width: the window's size (px); full_height, full_width: the swatch's.

    Returns:
        (B, height, width, 3) positions on z = 0.

    Example:
        >>> full = flat_positions(8, 8, torch.float64, "cpu")
        >>> win = window_positions(torch.tensor([2]), torch.tensor([4]), 3, 2, 8, 8, torch.float64, "cpu")
        >>> bool(torch.equal(win[0], full[2:5, 4:6]))
        True
    """
    r = rows0.to(device=device, dtype=dtype)[:, None] + torch.arange(height, dtype=dtype, device=device)  # (B, h)
    c = cols0.to(device=device, dtype=dtype)[:, None] + torch.arange(width, dtype=dtype, device=device)  # (B, w)
    ys = (2 * r + 1) / full_height - 1
    xs = (2 * c + 1) / full_width - 1
    B = ys.shape[0]
    yy = ys[:, :, None].expand(B, height, width)  # (B, h, w)
    xx = xs[:, None, :].expand(B, height, width)
    return torch.stack([xx, yy, torch.zeros_like(xx)], dim=-1)


def sample_flat_lightview(
    batch: int,
    height: int,
    width: int,
    n: int = 9,
    generator: torch.Generator | None = None,
    *,
    scheme: str = "published",
    dtype: torch.dtype = torch.float32,
    device: torch.device | str = "cpu",
) -> LightView:
    """n light/view configurations per batch element for a flat swatch.

    Args:
        batch, height, width: B, H, W of the maps.
        n: number of configurations (renders), n ≥ 1.
        generator: the seeded source of randomness.
        scheme: "published" (``n // 3`` directional pairs then ``n − n//3`` mirrored point
            configurations, see the module docstring), "hemisphere" (n directional pairs, light
            and view independent and uniform in solid angle over the upper hemisphere) or "coincident"
            (n directions uniform in solid angle, light = view: the l = v of thesis §4.6.3, eq. 15–18).
        dtype, device: of the returned vectors.

    Returns:
        :class:`LightView` with ``light``, ``view`` of shape (B, n, H, W, 3).
    """
    if n < 1:
        raise ValueError(f"n: expected at least 1 configuration, got {n}")
    if scheme not in SCHEMES:
        raise ValueError(f"scheme: expected one of {SCHEMES}, got {scheme!r}")
    out = dict(dtype=dtype, device=device)
    if scheme in ("hemisphere", "coincident"):
        light = uniform_hemisphere((batch, n), generator)
        view = uniform_hemisphere((batch, n), generator) if scheme == "hemisphere" else light
        shape = (batch, n, height, width, 3)
        light = light[:, :, None, None].to(**out).expand(shape)  # (B, n, H, W, 3)
        return LightView(light, view[:, :, None, None].to(**out).expand(shape))

    n_dir = n // 3
    n_point = n - n_dir
    view_dir = published_directions((batch, n_dir), generator)
    light_dir = published_directions((batch, n_dir), generator)
    mirrored_view = published_directions((batch, n_point), generator)
    mirrored_light = mirrored_view * torch.tensor([-1.0, -1.0, 1.0], dtype=torch.float64, device=mirrored_view.device)
    shift_xy = 2 * _rand((batch, n_point, 2), generator) - 1
    shift = torch.cat([shift_xy, torch.full_like(shift_xy[..., :1], 1e-4)], dim=-1)  # (B, n_point, 3)
    dist = torch.exp(0.5 + 0.75 * _randn((batch, n_point, 2), generator))  # camera, light
    view_pos = (mirrored_view * dist[..., :1] + shift).to(**out)[:, :, None, None]  # (B, n_point, 1, 1, 3)
    light_pos = (mirrored_light * dist[..., 1:] + shift).to(**out)[:, :, None, None]
    surface = flat_positions(height, width, dtype, device)  # (H, W, 3)
    shape = (batch, n_dir, height, width, 3)
    light = torch.cat([light_dir.to(**out)[:, :, None, None].expand(shape), light_pos - surface], dim=1)
    view = torch.cat([view_dir.to(**out)[:, :, None, None].expand(shape), view_pos - surface], dim=1)
    return LightView(light, view)  # (B, n, H, W, 3)


def local_frame(normal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """An orthonormal frame (t1, t2, n̂) about each normal (Duff et al. 2017, branchless), (..., 3) each.

    The normal is normalised with ``numerics.NORM_EPS``; a zero normal gets the frame of +z.
    """
    n = nm.safe_normalize(normal)
    z = torch.zeros_like(n)
    z[..., 2] = 1.0
    n = torch.where((n * n).sum(-1, keepdim=True) > 0.25, n, z)  # zero normal -> +z
    nx, ny, nz = n.unbind(-1)
    sign = torch.where(nz >= 0, torch.ones_like(nz), -torch.ones_like(nz))
    a = -1.0 / (sign + nz)
    b = nx * ny * a
    t1 = torch.stack([1.0 + sign * nx * nx * a, sign * b, -sign * nx], dim=-1)
    t2 = torch.stack([b, sign + ny * ny * a, -ny], dim=-1)
    return t1, t2, n


def sample_point_lightview(
    normals: torch.Tensor, n: int = 9, generator: torch.Generator | None = None
) -> LightView:
    """Per-point light and view directions, independent and uniform in solid angle about each normal.

    Args:
        normals: (B, N, 3) ground-truth normals (any non-zero length; no gradient flows through
            the sampling).
        n: samples per point.
        generator: the seeded source of randomness.

    Returns:
        :class:`LightView` with ``light``, ``view`` unit vectors of shape (B, n, N, 3) in the
        normals' dtype/device; N̂·l and N̂·v are uniform on [0, 1).
    """
    check_shape(normals, "B N 3", "normals")
    B, N, _ = normals.shape
    t1, t2, nn = local_frame(normals.detach())  # (B, N, 3) each
    frame = torch.stack([t1, t2, nn], dim=-2)[:, None]  # (B, 1, N, 3, 3) rows = axes
    out = dict(dtype=normals.dtype, device=normals.device)
    local_l = uniform_hemisphere((B, n, N), generator).to(**out)  # (B, n, N, 3)
    local_v = uniform_hemisphere((B, n, N), generator).to(**out)
    light = (local_l[..., None] * frame).sum(-2)  # (B, n, N, 3)
    view = (local_v[..., None] * frame).sum(-2)
    return LightView(light, view)
