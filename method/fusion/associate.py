"""Projective data association of map surfels with live-frame pixels (Keller et al. 2013, §4.1).

Discrete decisions only, computed without autograd; the fusion that uses them is differentiable.

1. Every map point is moved into the live camera and projected to its pixel
   (:func:`method.geometry.zbuffer.pixel_index`: nearest OpenCV pixel centre); points behind the camera
   or outside the image take no part.
2. Per pixel, among the map points landing there, the one closest (3-D) to that pixel's live vertex
   is kept (:func:`method.geometry.zbuffer.zbuffer` with that distance as the score, ties to the lower
   index): an index map of at most one map point per pixel (Keller's index map, without supersampling).
3. Each valid live pixel takes the map point of its own cell if it passes both gates (3-D distance
   < ``dist_th``, angle between normals < ``angle_th_deg``); otherwise the closest passing candidate in
   its (2s+1)² neighbourhood (``search_px`` = s). Several pixels may pick the same map point (it then
   absorbs all of them, which keeps the map from growing when the sampling of the surface shifts between
   frames); a pixel without candidate becomes a new map point.
"""

from __future__ import annotations

import math

import torch

from method.geometry.zbuffer import pixel_index, zbuffer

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
    HW, S = H * W, search_px
    p_c = transform_packed(T_cam_world, points_world, cloud_idx)  # (P, 3)
    Kp = K.index_select(0, cloud_idx) if B > 1 else K[0]  # (P, 3, 3) or (3, 3)
    pix, inview = pixel_index(p_c, Kp, H, W)  # the shared rounding rule (nearest pixel centre, z > 0)
    key = cloud_idx * HW + pix  # (P,) flat pixel id b·HW + row·W + col
    V_flat = vertices_cam.reshape(-1, 3)
    d = ((p_c - V_flat.index_select(0, key)) ** 2).sum(-1)  # (P,) squared distance to the live vertex there
    # index map: per pixel the landing map point closest to the live vertex there (Keller's index map)
    index_map = zbuffer(key, d, inview, B * HW)  # (B·HW,)
    # dense channel-first grids of the winners (camera frame), padded by the search radius
    has = index_map >= 0
    safe = index_map.clamp_min(0)
    nw = normals_world.index_select(0, safe).reshape(B, HW, 3)
    n_c = (nw @ T_cam_world[:, :3, :3].transpose(1, 2)).reshape(-1, 3)  # winners' normals, camera frame
    zero = p_c.new_zeros(())
    grid_p = torch.where(has[:, None], p_c.index_select(0, safe), zero)  # (B·HW, 3)
    grid_n = torch.where(has[:, None], n_c, zero)
    planes = lambda x, v: torch.nn.functional.pad(  # noqa: E731
        x.reshape(B, H, W, -1).permute(3, 0, 1, 2), (S,) * 4, value=v).reshape(x.shape[-1], -1)  # (C, B·Hp·Wp)
    gp, gn, gi = planes(grid_p, 0.0), planes(grid_n, 0.0), planes(index_map[:, None], -1)[0]
    Hp, Wp = H + 2 * S, W + 2 * S
    b, rc = pixel_idx // HW, pixel_idx % HW
    base = b * (Hp * Wp) + (rc // W + S) * Wp + (rc % W + S)  # (Q,) padded-grid index of each live pixel
    v = vertices_cam.reshape(-1, 3).index_select(0, pixel_idx).T.contiguous()  # (3, Q)
    n = normals_cam.reshape(-1, 3).index_select(0, pixel_idx).T.contiguous()
    cos_th = math.cos(math.radians(angle_th_deg))

    def test(idx, best_d):
        """Candidates at padded-grid positions idx (R,) for live points v, n[:, rows]: (cand, dist, ok)."""
        g = gp.index_select(1, idx)
        h = gn.index_select(1, idx)
        cand = gi.index_select(0, idx)
        dist = (g[0] - vr[0]) ** 2 + (g[1] - vr[1]) ** 2 + (g[2] - vr[2]) ** 2
        ok = (cand >= 0) & (dist < best_d) & (h[0] * nr[0] + h[1] * nr[1] + h[2] * nr[2] > cos_th)
        return cand, dist, ok

    # 1) the pixel's own cell; 2) for pixels it does not explain, the closest passing neighbour
    vr, nr = v, n
    cand, dist, ok = test(base, torch.full_like(v[0], dist_th * dist_th))
    match = torch.where(ok, cand, torch.full_like(cand, -1))
    rest = (~ok).nonzero()[:, 0]
    if S > 0 and rest.numel():
        vr, nr = v[:, rest], n[:, rest]
        base_r = base.index_select(0, rest)
        best_d = torch.full_like(vr[0], dist_th * dist_th)
        best_c = torch.full_like(base_r, -1)
        for dv in range(-S, S + 1):
            for du in range(-S, S + 1):
                if dv == 0 and du == 0:
                    continue
                cand, dist, ok = test(base_r + dv * Wp + du, best_d)
                best_d = torch.where(ok, dist, best_d)
                best_c = torch.where(ok, cand, best_c)
        match = match.index_copy(0, rest, best_c)
    return match
