"""Soft association weights of ∇PointFusion (thesis §3.3.2–3.3.3): ``PointFusion(association="soft")``.

Every valid live pixel i meets the candidates j of :func:`method.fusion.associate.candidates` (the index-map
winners of its (2s+1)² neighbourhood) and weighs each by

    a_ij = exp(−r_ij² / 2σ_i²) · g_d(d_ij) · g_n(n_i · n_j),
    r_ij = |(p_j − c) × u_i|                      distance of map point p_j from the viewing ray of pixel i
                                                  (camera centre c, unit direction u_i towards the live vertex x_i),
    σ_i  = ``soft_sigma_px`` · z_i / f           that distance in pixel footprints (z_i the live depth, f = (fx+fy)/2),
    g_d  = sigmoid((τ_d² − d_ij²) / (w τ_d²))      logistic distance gate, d_ij = |p_j − x_i|, τ_d = ``dist_th``,
    g_n  = sigmoid((cos_ij − cos τ_n) / (w (1 − cos τ_n)))   logistic normal gate, τ_n = ``angle_th_deg``,

with w = ``soft_gate_width`` (the logistic's width relative to the threshold; it is written in d², so no
square root is differentiated at d = 0). Both gates equal ½ exactly at the hard thresholds, so a pixel
becomes a new map point exactly where the hard association would make it one (no candidate with
d < τ_d and angle < τ_n): the map grows as with ``association="hard"``. The others fuse into *every*
candidate with weight α_i · a_ij (α_i the radial confidence of :mod:`method.fusion.surfel`):

    x̄_j ← (c̄_j x̄_j + Σ_i α_i a_ij x_i) / (c̄_j + Σ_i α_i a_ij),   c̄_j ← c̄_j + Σ_i α_i a_ij,

for points, normals (re-normalised), colours, radii and "mean" features; a "max" feature takes the max
over the pairs. Gradients reach the live depth, colour and pose through x_i, u_i, σ_i and the gates of
every a_ij; the candidate sets and the new-point decision are piecewise constant.
"""

from __future__ import annotations

import math

import torch

__all__ = ["soft_weights"]


def soft_weights(
    x_live: torch.Tensor,
    n_live: torch.Tensor,
    centre: torch.Tensor,
    sigma: torch.Tensor,
    p_map: torch.Tensor,
    n_map: torch.Tensor,
    *,
    dist_th: float,
    angle_th_deg: float,
    gate_width: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Soft weights a_ij (Q, C) and the hard-gate pass mask (Q, C) of the module docstring (world frame).

    Args:
        x_live, n_live: (Q, 3) live vertices and unit normals.
        centre: (Q, 3) the live camera centre of each pixel.
        sigma: (Q,) σ_i (m) of the ray-distance Gaussian.
        p_map, n_map: (Q, C, 3) candidate map points and unit normals (anything where absent; mask the result).
        dist_th: τ_d (m); angle_th_deg: τ_n (degrees); gate_width: w (> 0).
    """
    u = x_live - centre
    u = u / u.norm(dim=-1, keepdim=True)  # (Q, 3) unit ray direction (x_i is ≥ 1 depth unit from c)
    r_sq = (torch.linalg.cross(p_map - centre[:, None], u[:, None].expand_as(p_map)) ** 2).sum(-1)  # (Q, C)
    d_sq = ((p_map - x_live[:, None]) ** 2).sum(-1)
    cos = (n_map * n_live[:, None]).sum(-1)
    cos_th = math.cos(math.radians(angle_th_deg))
    g_d = torch.sigmoid((dist_th**2 - d_sq) / (gate_width * dist_th**2))
    g_n = torch.sigmoid((cos - cos_th) / (gate_width * (1.0 - cos_th)))
    a = torch.exp(-r_sq / (2.0 * sigma[:, None] ** 2)) * g_d * g_n
    passes = (d_sq.detach() < dist_th**2) & (cos.detach() > cos_th)
    return a, passes
