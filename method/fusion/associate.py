"""Projective data association of map surfels with live-frame pixels (Keller et al. 2013, §4.1).

Discrete decisions only, computed without autograd; the fusion that uses them is differentiable.

1. Every map point is moved into the live camera, projected and rounded to its pixel (OpenCV integer
   centres); points behind the camera or outside the image take no part.
2. Per pixel, among the map points landing there, the one closest (3-D) to that pixel's live vertex
   is kept: an index map of at most one map point per pixel (Keller's index map, without supersampling).
3. Each valid live pixel looks at the index map in its (2s+1)² neighbourhood (``search_px`` = s) and
   takes the closest candidate that passes both gates: 3-D distance < ``dist_th`` and angle between
   normals < ``angle_th_deg``. Several pixels may pick the same map point (it then absorbs all of them,
   which keeps the map from growing when the sampling of the surface shifts between frames); a pixel
   without candidate becomes a new map point.
"""

from __future__ import annotations

import math

import torch

__all__ = ["associate", "transform_packed"]


def transform_packed(T: torch.Tensor, x: torch.Tensor, cloud_idx: torch.Tensor, *, rotate_only: bool = False):
    """Apply per-cloud rigid transforms T (B, 4, 4) to packed vectors x (P, 3) of clouds ``cloud_idx`` (P,)."""
    R, t = T[:, :3, :3], T[:, :3, 3]
    if T.shape[0] == 1:
        y = x @ R[0].transpose(0, 1)
        return y if rotate_only else y + t[0]
    y = torch.einsum("pij,pj->pi", R[cloud_idx], x)  # (P, 3)
    return y if rotate_only else y + t[cloud_idx]


@torch.no_grad()
def associate(
    points_world: torch.Tensor,
    normals_world: torch.Tensor,
    cloud_idx: torch.Tensor,
    T_cam_world: torch.Tensor,
    K: torch.Tensor,
    vertices_cam: torch.Tensor,
    normals_cam: torch.Tensor,
    pixel_idx: torch.Tensor,
    *,
    dist_th: float,
    angle_th_deg: float,
    search_px: int = 1,
) -> torch.Tensor:
    """Match live pixels to map points.

    Args:
        points_world, normals_world: (P, 3) packed map.
        cloud_idx: (P,) long, cloud (batch) index of each map point.
        T_cam_world: (B, 4, 4) world → live camera.
        K: (B, 3, 3) live intrinsics.
        vertices_cam, normals_cam: (B, H, W, 3) live vertex and normal maps (camera frame).
        pixel_idx: (Q,) long, flat indices b·H·W + row·W + col of the live pixels to match (valid ones).
        dist_th: metres; angle_th_deg: degrees; search_px: neighbourhood half-size in pixels.

    Returns:
        (Q,) long: the matched map point's packed index, −1 for none.
    """
    B, H, W, _ = vertices_cam.shape
    HW = H * W
    V = vertices_cam.reshape(-1, 3)
    p_c = transform_packed(T_cam_world, points_world, cloud_idx)  # (P, 3)
    n_c = transform_packed(T_cam_world, normals_world, cloud_idx, rotate_only=True)
    if B > 1:
        Kp = K.index_select(0, cloud_idx)  # (P, 3, 3)
        fx, s, cx, fy, cy = Kp[:, 0, 0], Kp[:, 0, 1], Kp[:, 0, 2], Kp[:, 1, 1], Kp[:, 1, 2]
    else:
        fx, s, cx, fy, cy = K[0, 0, 0], K[0, 0, 1], K[0, 0, 2], K[0, 1, 1], K[0, 1, 2]
    z = p_c[:, 2]
    zs = torch.where(z > 0, z, torch.ones_like(z))
    col = torch.round((fx * p_c[:, 0] + s * p_c[:, 1]) / zs + cx)
    row = torch.round(fy * p_c[:, 1] / zs + cy)
    inview = (z > 0) & (col >= 0) & (col <= W - 1) & (row >= 0) & (row <= H - 1)
    pid = inview.nonzero()[:, 0]  # (P',)
    key = cloud_idx.index_select(0, pid) * HW + row.index_select(0, pid).long() * W + col.index_select(0, pid).long()
    # index map: per pixel the landing map point closest to the live vertex there
    diff = p_c.index_select(0, pid) - V.index_select(0, key)
    d = (diff * diff).sum(-1)
    best = torch.full((B * HW,), math.inf, device=d.device, dtype=d.dtype).scatter_reduce(0, key, d, "amin")
    win = d == best.index_select(0, key)
    index_map = torch.full((B * HW,), -1, device=d.device, dtype=torch.long)
    index_map = index_map.scatter_reduce(0, key[win], pid[win], "amax")  # (B·HW,)
    # dense image-shaped buffers of the winners, padded by the search radius
    S = search_px
    has = index_map >= 0
    safe = index_map.clamp_min(0)
    grid_p = torch.where(has[:, None], p_c.index_select(0, safe), V.new_zeros(()))
    grid_n = torch.where(has[:, None], n_c.index_select(0, safe), V.new_zeros(()))
    pad = lambda x, v: torch.nn.functional.pad(x.reshape(B, H, W, -1).permute(0, 3, 1, 2), (S,) * 4,  # noqa: E731
                                               value=v).permute(0, 2, 3, 1)  # (B, H+2S, W+2S, C)
    grid_p, grid_n = pad(grid_p, 0.0), pad(grid_n, 0.0)
    grid_i = pad(index_map[:, None], -1)[..., 0]  # (B, H+2S, W+2S)
    cos_th = math.cos(math.radians(angle_th_deg))
    best_d = torch.full((B, H, W), dist_th * dist_th, device=V.device, dtype=V.dtype)
    match = torch.full((B, H, W), -1, device=V.device, dtype=torch.long)
    for dv in range(-S, S + 1):
        for du in range(-S, S + 1):
            win_rows, win_cols = slice(S + dv, S + dv + H), slice(S + du, S + du + W)
            cand = grid_i[:, win_rows, win_cols]  # (B, H, W)
            diff = grid_p[:, win_rows, win_cols] - vertices_cam
            dist = (diff * diff).sum(-1)
            ok = (cand >= 0) & (dist < best_d) & ((grid_n[:, win_rows, win_cols] * normals_cam).sum(-1) > cos_th)
            best_d = torch.where(ok, dist, best_d)
            match = torch.where(ok, cand, match)
    return match.reshape(-1).index_select(0, pixel_idx)
