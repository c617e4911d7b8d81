"""New points of a frame grouped by world voxel: one surfel per occupied voxel instead of one per pixel.

Keller et al.'s fusion adds every unmatched live pixel as a new surfel, so a frame whose pixel footprint (z/f)
is finer than the map needs adds more points than the surface needs. With a voxel edge v
(``FusionConfig.new_point_voxel_m``), the unmatched pixels of one frame are grouped by the world-frame voxel
``floor(p / v)`` their vertex falls in (per cloud, and per :func:`normal_bin`: the cube face their normal
points at, so that a voxel across a crease keeps one group per face) and each group becomes one surfel: the
confidence-weighted mean of its pixels' points, normals (re-normalised), colours and "mean" features, the
element-wise max of "max" features, the sum of their confidences, and radius
``max(weighted mean radius, v / √2)`` (the disk that covers the voxel's face). On a plane the map then holds about
one point per v² of surface, every surface location within ~v/√2 of one, wherever the footprint is below v;
coarser pixels stay one point each.

The grouping is a discrete decision (no autograd); the means are differentiable in every pixel's values and
confidences, so gradients reach depth, colour, features and pose as in fusion.
"""

from __future__ import annotations

import math

import torch

from method._check import check_shape

__all__ = ["group_by_voxel"]


@torch.no_grad()
def normal_bin(normals: torch.Tensor) -> torch.Tensor:
    """(A,) long in [0, 6): the cube face that unit normals (3, A) point at, 2·argmax|n_i| + (n_i < 0)."""
    axis = normals.abs().argmax(0)  # (A,)
    return 2 * axis + (normals.gather(0, axis[None])[0] < 0).to(torch.int64)


@torch.no_grad()
def _voxel_groups(points: torch.Tensor, normals: torch.Tensor, cloud_idx: torch.Tensor,
                  voxel_m: float | torch.Tensor) -> tuple[torch.Tensor, int]:
    """Group id (A,) long of each point (3, A) with unit normal (3, A) (sorted by cloud, normal bin, voxel) and
    the group count. Points whose normals point at different cube faces (:func:`normal_bin`) never share a
    group: a voxel across a crease would otherwise average the two faces into a point off both (on the analytic
    room at 480×640 after 8 frames, the mean exact surface error of the map was 1.6 µm with one group per
    voxel, 0.2 µm without grouping)."""
    ijk = torch.floor(points / voxel_m).to(torch.int64)  # (3, A)
    ijk = ijk - ijk.min(1, keepdim=True).values
    span = ijk.max(1).values + 1  # (3,) extent per axis (≥ 1)
    cell = cloud_idx.to(torch.int64) * 6 + normal_bin(normals)  # (A,)
    key = ((cell * span[0] + ijk[0]) * span[1] + ijk[1]) * span[2] + ijk[2]
    uniq, inv = torch.unique(key, sorted=True, return_inverse=True)
    return inv, int(uniq.numel())


def group_by_voxel(
    attrs: dict[str, torch.Tensor],
    feats: dict[str, torch.Tensor],
    cloud_idx: torch.Tensor,
    voxel_m: float | torch.Tensor,
    feature_rules: dict[str, str],
    normal_floor: float,
) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor], torch.Tensor]:
    """Merge new points that share a world voxel (module docstring).

    Args:
        attrs: per new point (A columns, channel-first as fusion computes): "points" (3, A) m world, "normals"
            (3, A) unit world, "colors" (3, A), "radius" (A,) m, "confidence" (A,) > 0, "first_seen" (A,)
            (equal within a frame).
        feats: {name: (C, A)} feature channels.
        cloud_idx: (A,) long cloud of each point.
        voxel_m: voxel edge v (m), > 0: one for all, or (A,) one per point (points of a cloud share one).
        feature_rules: {name: "mean" | "max"} (unnamed: "mean").
        normal_floor: norm floor when re-normalising the averaged normals.

    Returns:
        (attrs, feats, cloud_idx) of the G ≤ A groups, ordered by cloud, normal bin and voxel, in the same
        layout.
    """
    A = attrs["points"].shape[-1]
    if isinstance(voxel_m, torch.Tensor):
        check_shape(voxel_m, f"{A}", "voxel_m")
    if not bool(torch.as_tensor(voxel_m > 0).all()):
        raise ValueError(f"voxel_m: expected > 0, got {voxel_m}")
    if A == 0:
        return attrs, feats, cloud_idx
    g, G = _voxel_groups(attrs["points"].detach(), attrs["normals"].detach(), cloud_idx, voxel_m)
    w = attrs["confidence"]  # (A,)
    w_sum = w.new_zeros(G).index_add(0, g, w)  # (G,)

    def mean(x):  # (C, A) or (A,) → (C, G) or (G,)
        return x.new_zeros(x.shape[:-1] + (G,)).index_add(x.dim() - 1, g, w * x) / w_sum

    first = torch.full((G,), A, dtype=torch.int64, device=g.device).scatter_reduce(
        0, g, torch.arange(A, device=g.device), "amin")  # a representative column of each group
    # one weighted sum for the geometry: points, normals, colours (3 rows each) and radius stacked (10, A)
    stacked = mean(torch.cat([attrs["points"], attrs["normals"], attrs["colors"], attrs["radius"][None]]))  # (10, G)
    nrm = stacked[3:6]
    out = {
        "points": stacked[0:3],
        "normals": nrm / (nrm * nrm).sum(0, keepdim=True).sqrt().clamp_min(normal_floor),
        "colors": stacked[6:9],
        "radius": (stacked[9].clamp_min(voxel_m / math.sqrt(2.0)) if not isinstance(voxel_m, torch.Tensor)
                   else torch.maximum(stacked[9], voxel_m.index_select(0, first) / math.sqrt(2.0))),
        "confidence": w_sum,
        "first_seen": attrs["first_seen"].index_select(0, first),
    }
    out_feats = {}
    for k, x in feats.items():
        if feature_rules.get(k, "mean") == "max":
            idx = g[None].expand(x.shape[0], -1)
            out_feats[k] = x.new_zeros(x.shape[0], G).scatter_reduce(1, idx, x, "amax", include_self=False)
        else:
            out_feats[k] = mean(x)
    return out, out_feats, cloud_idx.index_select(0, first)
