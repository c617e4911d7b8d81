"""Projective data association: pair live points with target points seen along the same pixel ray.

The target (world points) is rendered once per tracking call into a *reference* camera (the initial
pose estimate, live intrinsics and image size) with the z-buffer of :mod:`method.geometry.zbuffer`
(nearest pixel centre; the nearest point per pixel wins, ties to the lower index). At every ICP
iteration the live points, moved to the world by the current estimate, are projected into that
reference camera and paired with the target point that won their pixel (KinectFusion's projective
association; it costs one projection and one gather per iteration, instead of a nearest-neighbour
search). Pairs are then gated by distance and normal angle
(see :func:`gate_pairs`).

Indices are computed without gradient; gradients flow through the gathered points and normals.
"""

from __future__ import annotations

import torch

from method.geometry.se3 import se3_inverse, transform_points
from method.geometry.zbuffer import pixel_index, zbuffer

__all__ = ["MIN_RENDER_DEPTH", "ProjectiveAssociation", "gather_pairs", "gather_rows", "gate_pairs"]

MIN_RENDER_DEPTH = 1e-3
"""Target points closer than 1 mm to the reference camera (or behind it) are not rendered (m)."""


class ProjectiveAssociation:
    """Index map of the target rendered into a reference camera.

    Args:
        points_world: (B, M, 3) target points.
        valid: (B, M) bool.
        T_world_ref: (B, 4, 4) pose of the reference camera (usually the initial estimate).
        K: (B, 3, 3) intrinsics of the reference camera.
        H, W: image size of the reference camera (pixels).
    """

    def __init__(self, points_world: torch.Tensor, valid: torch.Tensor, T_world_ref: torch.Tensor,
                 K: torch.Tensor, H: int, W: int):
        with torch.no_grad():
            B, M, _ = points_world.shape
            self.B, self.M, self.H, self.W = B, M, H, W
            self.T_ref_world = se3_inverse(T_world_ref.detach())
            self.K = K.detach()
            pix, z, ok = self._project(points_world.detach())
            flat = pix + torch.arange(B, device=pix.device)[:, None] * (H * W)  # (B, M) global pixel id
            winner = zbuffer(flat.reshape(-1), z.reshape(-1), (ok & valid).reshape(-1), B * H * W)  # b·M + m
            has = winner >= 0
            self.index_map = torch.where(has, winner % max(M, 1), winner).reshape(B, H * W)  # (B, H*W), -1: none

    def _project(self, points_world: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Pixel id (row·W + col), depth and landed mask of world points (B, N, 3) in the reference camera."""
        p_ref = transform_points(self.T_ref_world, points_world)  # (B, N, 3)
        pix, ok = pixel_index(p_ref, self.K, self.H, self.W, min_depth=MIN_RENDER_DEPTH)
        return pix, p_ref[..., 2], ok

    def lookup(self, points_world: torch.Tensor) -> torch.Tensor:
        """Target index (B, N) long paired with each query point (B, N, 3); -1 where none."""
        with torch.no_grad():
            pix, _, ok = self._project(points_world.detach())
            idx = torch.gather(self.index_map, 1, pix)
            return torch.where(ok, idx, torch.full_like(idx, -1))


def _flat_index(idx: torch.Tensor, M: int) -> torch.Tensor:
    """Row (b·M + m) of the flattened batch for indices (B, N) into M rows (−1 → row 0), flattened (B·N,)."""
    return (idx.clamp_min(0) + torch.arange(idx.shape[0], device=idx.device)[:, None] * M).reshape(-1)


def gather_rows(rows: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """rows (B, M, C) at indices (B, N) → (B, N, C) (−1 → row 0). One row ``index_select`` on the flattened batch,
    instead of a ``gather`` with an index expanded to (B, N, C); gradients flow to the gathered rows."""
    B, M, C = rows.shape
    return rows.reshape(B * M, C).index_select(0, _flat_index(idx, M)).reshape(*idx.shape, C)


def gather_pairs(target_points: torch.Tensor, target_normals: torch.Tensor, idx: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Target points and normals (B, N, 3) for indices (B, N) into (B, M, 3) (−1 → index 0, flagged False
    in the mask), as :func:`gather_rows` with one flattened index for both."""
    B, M = target_points.shape[:2]
    flat = _flat_index(idx, M)
    return (target_points.reshape(B * M, 3).index_select(0, flat).reshape(*idx.shape, 3),
            target_normals.reshape(B * M, 3).index_select(0, flat).reshape(*idx.shape, 3), idx >= 0)


def gate_pairs(src_world: torch.Tensor, src_normals_world: torch.Tensor, q: torch.Tensor, n: torch.Tensor,
               has: torch.Tensor, max_distance: float, min_normal_cos: float) -> torch.Tensor:
    """Inlier mask (B, N): a pair is kept if |p − q| ≤ max_distance (m) and n_src · n_tgt ≥ min_normal_cos."""
    with torch.no_grad():
        d2 = ((src_world - q) ** 2).sum(-1)
        cos = (src_normals_world * n).sum(-1)
        return has & (d2 <= max_distance * max_distance) & (cos >= min_normal_cos)
