"""New points of a frame grouped by world voxel: one surfel per occupied voxel instead of one per pixel.

Keller et al.'s fusion adds every unmatched live pixel as a new surfel, so a frame whose pixel footprint
(z/f) is finer than the map needs adds more points than the surface needs. With a voxel edge v
(``FusionConfig.new_point_voxel_m``), the unmatched pixels of one frame are grouped by the world-frame voxel
``floor(p / v)`` their vertex falls in (per cloud) and each group becomes one surfel: the confidence-weighted
mean of its pixels' points, normals (re-normalised), colours and "mean" features, the element-wise max of
"max" features, the sum of their confidences, and radius ``max(weighted mean radius, v / √2)`` (the disk
that covers the voxel's face). On a plane the map then holds about one point per v² of surface, every
surface location within ~v/√2 of one, wherever the footprint is below v; coarser pixels stay one point each.

The grouping is a discrete decision (no autograd); the means are differentiable in every pixel's values and
confidences, so gradients reach depth, colour, features and pose as in fusion.
"""

from __future__ import annotations

import math

import torch

__all__ = ["group_by_voxel"]


@torch.no_grad()
def _voxel_groups(points: torch.Tensor, cloud_idx: torch.Tensor, voxel_m: float) -> tuple[torch.Tensor, int]:
    """Group id (A,) long of each point (sorted by cloud, then voxel) and the group count."""
    ijk = torch.floor(points / voxel_m).to(torch.int64)  # (A, 3)
    ijk = ijk - ijk.min(0).values
    span = ijk.max(0).values + 1  # (3,) extent per axis (≥ 1)
    key = ((cloud_idx.to(torch.int64) * span[0] + ijk[:, 0]) * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
    uniq, inv = torch.unique(key, sorted=True, return_inverse=True)
    return inv, int(uniq.numel())


def group_by_voxel(
    attrs: dict[str, torch.Tensor],
    feats: dict[str, torch.Tensor],
    cloud_idx: torch.Tensor,
    voxel_m: float,
    feature_rules: dict[str, str],
    normal_floor: float,
) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor], torch.Tensor]:
    """Merge new points that share a world voxel (module docstring).

    Args:
        attrs: per new point (A rows): "points" (A, 3) m world, "normals" (A, 3) unit world, "colors" (A, 3),
            "radius" (A,) m, "confidence" (A,) > 0, "first_seen" (A,) (equal within a frame).
        feats: {name: (A, C)} feature channels.
        cloud_idx: (A,) long cloud of each point.
        voxel_m: voxel edge v (m), > 0.
        feature_rules: {name: "mean" | "max"} (unnamed: "mean").
        normal_floor: norm floor when re-normalising the averaged normals.

    Returns:
        (attrs, feats, cloud_idx) of the G ≤ A groups, ordered by cloud then voxel.
    """
    if not voxel_m > 0:
        raise ValueError(f"voxel_m: expected > 0, got {voxel_m}")
    A = attrs["points"].shape[0]
    if A == 0:
        return attrs, feats, cloud_idx
    g, G = _voxel_groups(attrs["points"].detach(), cloud_idx, voxel_m)
    w = attrs["confidence"]  # (A,)
    w_sum = w.new_zeros(G).index_add(0, g, w)  # (G,)

    def mean(x):
        x2 = x if x.dim() == 2 else x[:, None]
        m = x2.new_zeros(G, x2.shape[1]).index_add(0, g, w[:, None] * x2) / w_sum[:, None]
        return m if x.dim() == 2 else m[:, 0]

    first = torch.full((G,), A, dtype=torch.int64, device=g.device).scatter_reduce(
        0, g, torch.arange(A, device=g.device), "amin")  # a representative row of each group
    nrm = mean(attrs["normals"])
    out = {
        "points": mean(attrs["points"]),
        "normals": nrm / nrm.norm(dim=-1, keepdim=True).clamp_min(normal_floor),
        "colors": mean(attrs["colors"]),
        "radius": mean(attrs["radius"]).clamp_min(voxel_m / math.sqrt(2.0)),
        "confidence": w_sum,
        "first_seen": attrs["first_seen"].index_select(0, first),
    }
    out_feats = {}
    for k, x in feats.items():
        if feature_rules.get(k, "mean") == "max":
            idx = g[:, None].expand(-1, x.shape[1])
            out_feats[k] = x.new_zeros(G, x.shape[1]).scatter_reduce(0, idx, x, "amax", include_self=False)
        else:
            out_feats[k] = mean(x)
    return out, out_feats, cloud_idx.index_select(0, first)
