"""Splat per-point predictions into a camera and score them against that frame's per-pixel passes.

Projection: OpenCV pinhole (x right, y down, z forward), pixel (col, row) centred at integer
(col, row) (DESIGN.md); a point lands in the pixel whose centre is nearest to its projection,
``col = floor(u + 0.5)``, ``row = floor(v + 0.5)``. Where several points land in one pixel the one
with the smallest depth z (distance along the optical axis) wins; ties go to the lower point index,
so the result is deterministic.
"""

from __future__ import annotations

import torch

from bench.metrics.maps import rmse
from method._check import check_shape

MIN_DEPTH_M = 1e-6
"""Points with z <= this (behind or on the camera plane) are not splatted."""


def splat_points(
    points_world: torch.Tensor,
    values: torch.Tensor,
    K: torch.Tensor,
    T_world_cam: torch.Tensor,
    H: int,
    W: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Z-buffered nearest-pixel splat of per-point values.

    Args:
        points_world: (N,3) points in the world frame (m).
        values: (N,C) per-point values (e.g. predicted diffuse albedo).
        K: (3,3) intrinsics [[fx,0,cx],[0,fy,cy],[0,0,1]] (px).
        T_world_cam: (4,4) camera-to-world pose (maps camera points to the world).
        H, W: image size (px).

    Returns:
        image (C,H,W) with the nearest point's value per pixel (0 where no point lands), and
        mask (H,W) bool, True where a point landed.

    Example:
        >>> img, mask = splat_points(torch.tensor([[0., 0., 2.]]), torch.tensor([[7.]]),
        ...                          torch.tensor([[1., 0., 1.], [0., 1., 1.], [0., 0., 1.]]), torch.eye(4), 3, 3)
        >>> img[0, 1, 1].item(), int(mask.sum())
        (7.0, 1)
    """
    check_shape(points_world, "N 3", "points_world")
    N = points_world.shape[0]
    check_shape(values, f"{N} C", "values")
    check_shape(K, "3 3", "K")
    check_shape(T_world_cam, "4 4", "T_world_cam")
    if H <= 0 or W <= 0:
        raise ValueError(f"H, W: expected a positive image size, got {H}×{W}")
    C = values.shape[1]
    T_cam_world = torch.linalg.inv(T_world_cam.to(points_world.dtype))
    points_cam = points_world @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]  # (N,3)
    z = points_cam[:, 2]
    zs = z.clamp_min(MIN_DEPTH_M)
    K = K.to(points_world.dtype)
    u = K[0, 0] * points_cam[:, 0] / zs + K[0, 1] * points_cam[:, 1] / zs + K[0, 2]
    v = K[1, 1] * points_cam[:, 1] / zs + K[1, 2]
    col = torch.floor(u + 0.5)
    row = torch.floor(v + 0.5)
    keep = (z > MIN_DEPTH_M) & (col >= 0) & (col < W) & (row >= 0) & (row < H) & torch.isfinite(u + v)
    idx = torch.nonzero(keep).squeeze(1)  # (M,)
    pix = (row[idx] * W + col[idx]).long()  # (M,) linear pixel index
    zk = z[idx]
    device = points_world.device
    zbuf = torch.full((H * W,), float("inf"), dtype=z.dtype, device=device)
    zbuf = zbuf.scatter_reduce(0, pix, zk, reduce="amin")
    front = zk == zbuf[pix]  # (M,) points at the front of their pixel
    big = torch.full((H * W,), N, dtype=torch.long, device=device)
    winner = big.scatter_reduce(0, pix[front], idx[front], reduce="amin")  # (H*W,) point index or N
    mask = winner < N
    image = torch.zeros(H * W, C, dtype=values.dtype, device=device)
    image[mask] = values[winner[mask]]
    return image.T.reshape(C, H, W), mask.reshape(H, W)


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
