"""Render per-point materials (point clouds) under per-point light/view directions.

Per-point values are channels last, as ``Pointclouds.features_padded``: diffuse (B,N,3),
roughness (B,N,1), specular (B,N,3); normals (B,N,3). Directions come from
:func:`method.material.lightview.sample_point_lightview` (uniform over the hemisphere about each
normal). Convention (method.material.numerics): radiance = π · f · max(N·l, 0).
"""

from __future__ import annotations

import torch

from method._check import check_shape
from method.material.brdf import radiance
from method.material.lightview import LightView


def render_points(
    normals: torch.Tensor,
    diffuse: torch.Tensor,
    roughness: torch.Tensor,
    specular: torch.Tensor,
    lightview: LightView,
) -> torch.Tensor:
    """Radiance of every point under each of its n light/view samples.

    Args:
        normals: (B, N, 3) point normals.
        diffuse: (B, N, 3); roughness: (B, N, 1); specular: (B, N, 3).
        lightview: ``light``, ``view`` (B, n, N, 3).

    Returns:
        (B, n, N, 3) linear radiance, ≥ 0.

    Example:
        >>> from method.material.lightview import sample_point_lightview
        >>> nrm = torch.nn.functional.normalize(torch.randn(2, 5, 3), dim=-1)
        >>> lv = sample_point_lightview(nrm, n=4, generator=torch.Generator().manual_seed(0))
        >>> render_points(nrm, torch.rand(2, 5, 3), torch.rand(2, 5, 1), torch.rand(2, 5, 3), lv).shape
        torch.Size([2, 4, 5, 3])
    """
    check_shape(normals, "B N 3", "normals")
    check_shape(roughness, "B N 1", "roughness")
    check_shape(lightview.light, "B K N 3", "lightview.light")
    return radiance(
        normals[:, None], diffuse[:, None], roughness[:, None], specular[:, None], lightview.light, lightview.view
    )
