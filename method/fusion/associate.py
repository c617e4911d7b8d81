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
3'. With a merge radius ρ (``associate(merge_radius=...)``, FusionConfig ``merge_radius_px``): each valid
   live pixel takes, among the candidates of its (2s+1)² cells that pass the angle gate and lie within
   ``dist_th`` of the live vertex along its normal, the one nearest to it along the surface, if that is
   within ρ; otherwise it becomes a new map point. Every observed surface location then lies within ρ
   of a map point, and new points are never created within ρ of a visible one (a Poisson-disk-like
   density of one point per ~ρ²: Keller's merge radius in place of "absorb the neighbourhood").
"""

from __future__ import annotations

import math

import torch

from method.geometry.zbuffer import pixel_index, zbuffer

__all__ = ["associate", "candidates", "transform_packed"]


def transform_packed(T: torch.Tensor, x: torch.Tensor, cloud_idx: torch.Tensor, *, rotate_only: bool = False):
    """Apply per-cloud rigid transforms T (B, 4, 4) to packed vectors x (P, 3) of clouds ``cloud_idx`` (P,)."""
    R, t = T[:, :3, :3], T[:, :3, 3]
    if T.shape[0] == 1:
        y = x @ R[0].transpose(0, 1)
        return y if rotate_only else y + t[0]
    y = torch.einsum("pij,pj->pi", R[cloud_idx], x)  # (P, 3)
    return y if rotate_only else y + t[cloud_idx]


def _index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam):
    """Keller's index map (B·H·W,) long (−1: empty) and the map points in the live camera (P, 3)."""
    B, H, W, _ = vertices_cam.shape
    HW = H * W
    p_c = transform_packed(T_cam_world, points_world, cloud_idx)  # (P, 3)
    Kp = K.index_select(0, cloud_idx) if B > 1 else K[0]  # (P, 3, 3) or (3, 3)
    pix, inview = pixel_index(p_c, Kp, H, W)  # the shared rounding rule (nearest pixel centre, z > 0)
    key = cloud_idx * HW + pix  # (P,) flat pixel id b·HW + row·W + col
    d = ((p_c - vertices_cam.reshape(-1, 3).index_select(0, key)) ** 2).sum(-1)  # (P,) squared distance to the
    # live vertex there; per pixel the landing map point closest to it wins (Keller's index map)
    return zbuffer(key, d, inview, B * HW), p_c


def _padded_base(pixel_idx, H, W, S):
    """Index (Q,) of each live pixel b·HW + row·W + col in grids padded by S on every side, and the padded width."""
    Hp, Wp = H + 2 * S, W + 2 * S
    b, rc = pixel_idx // (H * W), pixel_idx % (H * W)
    return b * (Hp * Wp) + (rc // W + S) * Wp + (rc % W + S), Wp


@torch.no_grad()
def candidates(
    points_world: torch.Tensor,
    cloud_idx: torch.Tensor,
    T_cam_world: torch.Tensor,
    K: torch.Tensor,
    vertices_cam: torch.Tensor,
    pixel_idx: torch.Tensor,
    *,
    search_px: int = 1,
) -> torch.Tensor:
    """The index-map winners in every live pixel's (2s+1)² neighbourhood, for the soft association.

    Args: as :func:`associate` (``search_px`` = s).

    Returns:
        (Q, (2s+1)²) long packed map indices, −1 where a cell holds no map point; column 0 is the pixel's
        own cell, the others follow row by row.
    """
    B, H, W, _ = vertices_cam.shape
    S = search_px
    index_map, _ = _index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam)
    gi = torch.nn.functional.pad(index_map.reshape(B, H, W), (S,) * 4, value=-1).reshape(-1)  # (B·Hp·Wp,)
    base, Wp = _padded_base(pixel_idx, H, W, S)
    offsets = [0] + [dv * Wp + du for dv in range(-S, S + 1) for du in range(-S, S + 1) if dv or du]
    off = torch.tensor(offsets, dtype=base.dtype, device=base.device)
    return gi[base[:, None] + off]  # (Q, C)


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
    merge_radius: torch.Tensor | None = None,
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
        merge_radius: None (rule 3 of the module docstring) or (Q,) metres per live pixel (rule 3'): the
            candidate must also lie within this distance of the live vertex *along the surface* (the
            component of p − x orthogonal to the live normal); the distance gate then applies to the
            component along the normal, and the candidate nearest along the surface wins.

    Returns:
        (Q,) long: the matched map point's packed index, −1 for none.
    """
    B, H, W, _ = vertices_cam.shape
    HW, S = H * W, search_px
    index_map, p_c = _index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam)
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
    base, Wp = _padded_base(pixel_idx, H, W, S)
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

    if merge_radius is not None:
        return _merge_within(gp, gn, gi, base, Wp, v, n, S, dist_th, cos_th, merge_radius)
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


def _merge_within(gp, gn, gi, base, Wp, v, n, S, dist_th, cos_th, merge_radius):
    """Rule 3': the candidate of the (2S+1)² cells nearest to the live vertex along its surface, within
    ``merge_radius`` (Q,) along it and ``dist_th`` along the normal, normals within the angle gate."""
    best_t = torch.full_like(v[0], float("inf"))
    best_c = torch.full_like(base, -1)
    r_sq = merge_radius * merge_radius
    offsets = [(0, 0)] + [(dv, du) for dv in range(-S, S + 1) for du in range(-S, S + 1) if dv or du]
    for dv, du in offsets:  # own cell first: it wins ties
        idx = base + dv * Wp + du
        e = gp.index_select(1, idx) - v  # (3, Q) candidate minus live vertex (camera frame)
        h = gn.index_select(1, idx)
        cand = gi.index_select(0, idx)
        dn = (e * n).sum(0)  # along the live normal
        t_sq = (e * e).sum(0) - dn * dn  # along the surface (squared)
        ok = ((cand >= 0) & (dn * dn < dist_th * dist_th) & ((h * n).sum(0) > cos_th) & (t_sq <= r_sq)
              & (t_sq < best_t))
        best_t = torch.where(ok, t_sq, best_t)
        best_c = torch.where(ok, cand, best_c)
    return best_c
