"""Score per-point predictions splatted into each frame against that frame's per-pixel passes.

The splat itself is :func:`method.geometry.zbuffer.splat_points` (re-exported here): OpenCV pinhole,
nearest pixel centre ``col = floor(u + 0.5)``, the smallest depth wins, ties to the lower point index.
"""

from __future__ import annotations

import torch

from bench.metrics.maps import rmse
from method import check_shape
from method.geometry.zbuffer import splat_points

__all__ = ["splat_points", "splat_rmse"]


def splat_rmse(
    points_world: torch.Tensor,
    values: torch.Tensor,
    K: torch.Tensor,
    T_world_cam: torch.Tensor,
    target: torch.Tensor,
    target_valid: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Score per-point predictions against each frame's per-pixel pass.

    Args:
        points_world: (N,3) points (m, world frame); values: (N,C) predictions.
        K: (3,3) intrinsics; T_world_cam: (L,4,4) camera-to-world poses of the L frames.
        target: (L,C,H,W) the frames' pass (channels first).
        target_valid: optional bool (L,H,W) pixels with ground truth (e.g. depth > 0).

    Returns:
        rmse (L,) over pixels both splatted and valid (NaN where none), and coverage (L,): the
        fraction of valid pixels that received a point.
    """
    check_shape(T_world_cam, "L 4 4", "T_world_cam")
    L = T_world_cam.shape[0]
    check_shape(target, f"{L} {values.shape[1]} H W", "target")
    _, C, H, W = target.shape
    if target_valid is None:
        target_valid = torch.ones(L, H, W, dtype=torch.bool, device=target.device)
    check_shape(target_valid, f"{L} {H} {W}", "target_valid")
    images, masks = zip(*(splat_points(points_world, values, K, T_world_cam[i], H, W) for i in range(L)))
    images = torch.stack(images).to(target.dtype)  # (L,C,H,W)
    masks = torch.stack(masks) & target_valid  # (L,H,W)
    coverage = masks.sum(dim=(1, 2)) / target_valid.sum(dim=(1, 2)).clamp_min(1)
    return rmse(images, target, masks), coverage.to(target.dtype)
