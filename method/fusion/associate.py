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
   live pixel is matched ring by ring: its own cell first, then the 8 cells of ring 1, then the 16 of
   ring 2 … up to ``search_px`` = s, each ring searched only for the pixels that no inner ring matched. In
   a ring it takes, among the candidates that pass the angle gate and lie within ``dist_th`` of the live
   vertex along its normal, the one nearest to it along the surface, if that is within ρ; a pixel that no
   cell of its (2s+1)² neighbourhood matches becomes a new map point. Every observed surface location then
   lies within ρ of a map point, and new points are never created within ρ of a visible one (a
   Poisson-disk-like density of one point per ~ρ²: Keller's merge radius in place of "absorb the
   neighbourhood"). The inner rings first: the cells of ring k lie ≥ k − ½ pixel footprints away, and
   searching all (2s+1)² cells for every pixel (the implementation before this one) cost more than ring by
   ring. The map's points and normals are first laid out on the padded index map (NaN in empty cells), so that
   a ring's cells are read at the pixels' positions plus an offset (a streaming gather) rather than through
   the index map into the map's order (at 480×640 the default fusion went from 1.48× to 1.33× the plain
   fusion's CPU time per frame, 12 frames side by side, single-threaded:
   ``python -m method.fusion.timing --sizes 480x640 --frames 12 --presets plain default``); given the same map,
   a pixel becomes a new point under exactly the same condition in every variant.

Layout: every per-point and per-pixel vector here is a channel-first plane (3, N) (map points, the live
pixels' vertices and normals) and images are (B, 3, H, W): the distance and angle gates are then sums over
whole rows, which this CPU build runs several times faster than over a trailing axis of size 3. The gates compare
the map with the live pixels in the world frame (distances and angles do not depend on the frame); the
index map's "closest landing point" compares them in the live camera's frame.
"""

from __future__ import annotations

import math

import torch

from method.geometry.zbuffer import pixel_index, zbuffer

__all__ = ["associate", "candidates", "transform_planes"]


def transform_planes(T: torch.Tensor, x: torch.Tensor, cloud_idx: torch.Tensor, *, rotate_only: bool = False):
    """Apply per-cloud rigid transforms T (B, 4, 4) to vectors x (3, N) of clouds ``cloud_idx`` (N,): (3, N)."""
    R, t = T[:, :3, :3], T[:, :3, 3]
    if T.shape[0] == 1:
        y = R[0] @ x
        return y if rotate_only else y + t[0, :, None]
    y = torch.einsum("nij,jn->in", R.index_select(0, cloud_idx), x)  # (3, N)
    return y if rotate_only else y + t.index_select(0, cloud_idx).T


def _index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam):
    """Keller's index map (B·H·W,) long (−1: empty): per pixel, the landing map point closest to the live vertex."""
    B, _, H, W = vertices_cam.shape
    HW = H * W
    p_c = transform_planes(T_cam_world, points_world, cloud_idx)  # (3, P) map in the live camera
    Kp = K.index_select(0, cloud_idx) if B > 1 else K[0]  # (P, 3, 3) or (3, 3)
    pix, inview = pixel_index(p_c.T, Kp, H, W)  # the shared rounding rule (nearest pixel centre, z > 0)
    key = cloud_idx * HW + pix if B > 1 else pix  # (P,) flat pixel id b·HW + row·W + col
    v = vertices_cam.transpose(0, 1).reshape(3, B * HW) if B > 1 else vertices_cam.reshape(3, HW)
    d = ((p_c - v.index_select(1, key)) ** 2).sum(0)  # (P,) squared distance to the live vertex there
    return zbuffer(key, d, inview, B * HW)


def _padded(index_map, B, H, W, S, pixel_idx):
    """The index map padded by S (−1) on every side (B·Hp·Wp,), each live pixel's position in it (Q,) and Wp."""
    Hp, Wp = H + 2 * S, W + 2 * S
    gi = torch.nn.functional.pad(index_map.reshape(B, H, W), (S,) * 4, value=-1).reshape(-1)
    b, rc = pixel_idx // (H * W), pixel_idx % (H * W)
    return gi, b * (Hp * Wp) + (rc // W + S) * Wp + (rc % W + S), Wp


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
    B, _, H, W = vertices_cam.shape
    S = search_px
    gi, base, Wp = _padded(_index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam), B, H, W, S, pixel_idx)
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
    live_points_world: torch.Tensor,
    live_normals_world: torch.Tensor,
    pixel_idx: torch.Tensor,
    *,
    dist_th: float,
    angle_th_deg: float,
    search_px: int = 1,
    merge_radius: torch.Tensor | None = None,
) -> torch.Tensor:
    """Match live pixels to map points.

    Args:
        points_world, normals_world: (3, P) map points (m) and unit normals, world frame.
        cloud_idx: (P,) long, cloud (batch) index of each map point.
        T_cam_world: (B, 4, 4) world → live camera.
        K: (B, 3, 3) live intrinsics.
        vertices_cam: (B, 3, H, W) live vertex planes (camera frame; for the index map).
        live_points_world, live_normals_world: (3, Q) the live pixels' vertices and unit normals, world frame.
        pixel_idx: (Q,) long, flat indices b·H·W + row·W + col of the live pixels to match (valid ones).
        dist_th: metres; angle_th_deg: degrees; search_px: neighbourhood half-size in pixels.
        merge_radius: None (rule 3 of the module docstring) or (Q,) metres per live pixel (rule 3'): the
            candidate must also lie within this distance of the live vertex *along the surface* (the
            component of p − x orthogonal to the live normal); the distance gate then applies to the
            component along the normal, and the candidate nearest along the surface wins.

    Returns:
        (Q,) long: the matched map point's packed index, −1 for none.
    """
    B, _, H, W = vertices_cam.shape
    S = search_px
    gi, base, Wp = _padded(_index_map(points_world, cloud_idx, T_cam_world, K, vertices_cam), B, H, W, S, pixel_idx)
    cos_th = math.cos(math.radians(angle_th_deg))
    if merge_radius is not None:
        return _merge_within(points_world, normals_world, gi, base, Wp, live_points_world, live_normals_world, S,
                             dist_th, cos_th, merge_radius)

    def test(idx, v, n, best_d):
        """Candidates at padded-grid positions idx (R,) for live points v, normals n (3, R): (cand, dist, ok)."""
        cand = gi.index_select(0, idx)
        safe = cand.clamp_min(0)
        e = points_world.index_select(1, safe) - v
        dist = (e * e).sum(0)
        ok = (cand >= 0) & (dist < best_d) & ((normals_world.index_select(1, safe) * n).sum(0) > cos_th)
        return cand, dist, ok

    # 1) the pixel's own cell; 2) for pixels it does not explain, the closest passing neighbour
    v, n = live_points_world, live_normals_world
    cand, dist, ok = test(base, v, n, torch.full_like(v[0], dist_th * dist_th))
    match = torch.where(ok, cand, torch.full_like(cand, -1))
    rest = (~ok).nonzero()[:, 0]
    if S > 0 and rest.numel():
        vr, nr = v.index_select(1, rest), n.index_select(1, rest)
        base_r = base.index_select(0, rest)
        best_d = torch.full_like(vr[0], dist_th * dist_th)
        best_c = torch.full_like(base_r, -1)
        for dv in range(-S, S + 1):
            for du in range(-S, S + 1):
                if dv == 0 and du == 0:
                    continue
                cand, dist, ok = test(base_r + dv * Wp + du, vr, nr, best_d)
                best_d = torch.where(ok, dist, best_d)
                best_c = torch.where(ok, cand, best_c)
        match = match.index_copy(0, rest, best_c)
    return match


RING_BATCH_MAX = 1 << 16
"""Rule 3' tests a ring's (R pixels × C cells) candidates in one batch of (3, R, C) gathers where R·C is at most
this, else cell by cell: the batch saves the ops' fixed cost that dominates small frames (120×160), the cell
loop keeps large frames' gathers in cache (faster at 480×640)."""


def _merge_within(pw, nw, gi, base, Wp, v, n, S, dist_th, cos_th, merge_radius):
    """Rule 3' (module docstring): ring k = 0 (the own cell), 1, …, S, each for the pixels (R,) no inner ring
    matched; within a ring the candidate nearest along the surface wins (ties: the earlier cell, row by row),
    within ``merge_radius`` (Q,) or (1,) m along the surface and ``dist_th`` along the live normal, normals
    within the angle gate. Returns (Q,) long packed map indices, −1 for none."""
    best_c = torch.full_like(base, -1)
    r_sq = merge_radius * merge_radius  # (Q,) or (1,)
    # the map's points and normals laid out on the padded index map (3, B·Hp·Wp), NaN in empty cells (every gate
    # then fails there): a ring's cells are read at the pixels' own positions plus an offset, in the pixels' order,
    # instead of through the index map into the map points' order
    occ = (gi >= 0).nonzero()[:, 0]
    at = gi.index_select(0, occ)
    pwg = torch.full((3, gi.shape[0]), float("nan"), dtype=pw.dtype, device=pw.device)
    nwg = torch.full_like(pwg, float("nan"))
    pwg[:, occ] = pw.index_select(1, at)
    nwg[:, occ] = nw.index_select(1, at)
    rows = None  # (R,) the live rows still searched (None: all)
    for k in range(0, S + 1):
        ring = [(dv, du) for dv in range(-k, k + 1) for du in range(-k, k + 1) if max(abs(dv), abs(du)) == k]
        if k > 0:
            rows = (best_c < 0).nonzero()[:, 0]
            if not rows.numel():
                break
        b = base if rows is None else base.index_select(0, rows)  # (R,)
        vr = v if rows is None else v.index_select(1, rows)  # (3, R)
        nr = n if rows is None else n.index_select(1, rows)
        rr = r_sq if rows is None or r_sq.numel() == 1 else r_sq.index_select(0, rows)  # (R,) or (1,)
        off = torch.tensor([dv * Wp + du for dv, du in ring], dtype=b.dtype, device=b.device)  # (C,)
        ring_test = _ring_batched if b.shape[0] * len(ring) <= RING_BATCH_MAX else _ring_by_cell
        bc = ring_test(pwg, nwg, gi, b, off, vr, nr, rr, dist_th, cos_th)
        best_c = bc if rows is None else best_c.index_copy(0, rows, bc)
    return best_c


def _ring_batched(pwg, nwg, gi, b, off, vr, nr, rr, dist_th, cos_th):
    """One ring of rule 3' for pixels at padded positions b (R,) and cell offsets off (C,), with the map's points
    and normals on the padded grid pwg, nwg (3, B·Hp·Wp) (NaN: empty cell): (R,) winners or −1."""
    at = (b[:, None] + off).reshape(-1)  # (R·C,) the cells' padded positions
    e = pwg.index_select(1, at).reshape(3, -1, off.shape[0]) - vr[:, :, None]  # (3, R, C) candidate − live vertex
    dn = (e * nr[:, :, None]).sum(0)  # (R, C) along the live normal
    t_sq = (e * e).sum(0) - dn * dn  # (R, C) along the surface (squared)
    ok = ((dn * dn < dist_th * dist_th) & (t_sq <= rr[:, None])
          & ((nwg.index_select(1, at).reshape(3, -1, off.shape[0]) * nr[:, :, None]).sum(0) > cos_th))
    t_min, j = torch.where(ok, t_sq, torch.full_like(t_sq, float("inf"))).min(1)  # ties: the first cell
    won = gi.index_select(0, b + off.index_select(0, j))
    return torch.where(torch.isfinite(t_min), won, torch.full_like(b, -1))


def _ring_by_cell(pwg, nwg, gi, b, off, vr, nr, rr, dist_th, cos_th):
    """:func:`_ring_batched` cell by cell ((3, R) gathers per cell; the same result)."""
    best_t = torch.full_like(vr[0], float("inf"))
    best_j = torch.full_like(b, -1)  # the winning cell's slot in off (−1: none yet)
    for j, o in enumerate(off.tolist()):
        at = b + o
        e = pwg.index_select(1, at) - vr  # (3, R) candidate minus live vertex (world frame)
        dn = (e * nr).sum(0)  # along the live normal
        t_sq = (e * e).sum(0) - dn * dn  # along the surface (squared)
        ok = ((dn * dn < dist_th * dist_th) & ((nwg.index_select(1, at) * nr).sum(0) > cos_th)
              & (t_sq <= rr) & (t_sq < best_t))  # strictly: an earlier cell keeps a tie
        best_t = torch.where(ok, t_sq, best_t)
        best_j = torch.where(ok, j, best_j)
    won = gi.index_select(0, b + off.index_select(0, best_j.clamp_min(0)))
    return torch.where(best_j < 0, best_j, won)
