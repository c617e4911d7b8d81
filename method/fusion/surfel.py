"""Per-pixel surfel attributes of a live frame: fusion confidence and surfel radius (Keller et al. 2013).

Confidence (Keller et al. 2013, §4; the falloff the thesis cites in §3.3.2, footnote 2):
    α(u, v) = exp(−γ² / (2σ²)),  γ = ‖(u, v) − (cx, cy)‖ / r_max,  r_max = ½‖(W − 1, H − 1)‖,
so γ is the radial distance of the pixel centre from the principal point, 1 at the corners of a centred
image; σ = 0.6 as in Keller et al. Measurements near the image centre (less lens distortion and depth
noise) get more weight. α ∈ (0, 1], differentiable in cx, cy.

What the thesis specifies and what we do (§3.3.2–3.3.3, §3.4.1): the thesis uses the Gaussian falloff
exp(−r(P)²/2σ²) with r(P) the distance *from the viewing ray* to weight a *soft* association of each
live point with nearby map candidates, and (§3.3.3) a logistic falloff (like its eq. 1) in place of the
fusion thresholds so that gradients do not stop abruptly at them; the fusion rules themselves are
Keller's (§3.4.1). We use the Gaussian only as Keller's per-measurement confidence α (weights of the
running average), and :mod:`method.fusion.associate` uses **hard** distance/angle gates and one
winner per pixel: the association is piecewise constant, no gradient flows through a gate or through
the choice of match, and a measurement just beyond a gate becomes a new point instead of fusing with a
small weight. Gradients reach every fused value through α, the radius and the vertex/normal maps.

Radius (surfel disk that covers the pixel's footprint on the surface):
    r = d / (√2 f) / max(|n_z|, 1 / RADIUS_MAX_STRETCH),  f = (fx + fy) / 2,
with d the z-depth and n_z the normal's camera-frame z component: d/f is the side of the pixel
footprint at depth d, d/(√2 f) the radius of the disk circumscribing it, 1/|n_z| the stretch on a
slanted surface; the stretch is capped at 2 (60°) as in ElasticFusion (Whelan et al. 2015). Its base
radius is √2·d/f, twice ours (a disk of radius one pixel diagonal); ours is the smallest disk that covers
the pixel. Association does not use the radius, so the choice changes only the exported surfel size.
"""

from __future__ import annotations

import math

import torch

from method._check import check_shape
from method.geometry.projection import pixel_axes

__all__ = ["DEFAULT_SIGMA", "RADIUS_MAX_STRETCH", "radial_confidence", "radius_of", "surfel_radius"]

DEFAULT_SIGMA = 0.6
"""σ of the radial confidence falloff (Keller et al. 2013)."""

RADIUS_MAX_STRETCH = 2.0
"""Largest factor 1/|n_z| applied to the fronto-parallel radius (grazing views; ElasticFusion's cap)."""


def radial_confidence(K: torch.Tensor, H: int, W: int, sigma: float = DEFAULT_SIGMA) -> torch.Tensor:
    """Confidence α of every pixel of an H × W image, from its distance to the principal point.

    Args:
        K: (B, 3, 3) intrinsics.
        H, W: image size.
        sigma: falloff σ (γ is normalised to 1 at the corners of a centred image).

    Returns:
        (B, H, W) values in (0, 1].

    Example:
        >>> K = torch.tensor([[[10.0, 0, 1.0], [0, 10.0, 1.0], [0, 0, 1]]])
        >>> radial_confidence(K, 3, 3)[0, 0, 0]  # corner: γ = 1, exp(−1/(2·0.36))
        tensor(0.2494)
    """
    check_shape(K, "B 3 3", "K")
    u, v = pixel_axes(H, W, device=K.device, dtype=K.dtype)  # (1, 1, W), (1, H, 1)
    cx, cy = K[:, 0, 2, None, None], K[:, 1, 2, None, None]  # (B, 1, 1)
    r_max = 0.5 * math.hypot(W - 1, H - 1) if max(H, W) > 1 else 1.0
    gamma_sq = ((u - cx) ** 2 + (v - cy) ** 2) / r_max**2  # (B, H, W)
    return torch.exp(-gamma_sq / (2.0 * sigma * sigma))


def surfel_radius(depth: torch.Tensor, normals_cam: torch.Tensor, K: torch.Tensor) -> torch.Tensor:
    """Surfel radius (metres) of each pixel.

    Args:
        depth: (B, H, W) z-depth in metres.
        normals_cam: (B, H, W, 3) unit normals, camera frame.
        K: (B, 3, 3) intrinsics.

    Returns:
        (B, H, W) radius ``d / (√2 f) / max(|n_z|, 1/RADIUS_MAX_STRETCH)``.
    """
    check_shape(depth, "B H W", "depth")
    check_shape(normals_cam, "B H W 3", "normals_cam")
    return radius_of(depth, normals_cam[..., 2], 0.5 * (K[:, 0, 0] + K[:, 1, 1])[:, None, None])


def radius_of(depth: torch.Tensor, normal_z: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
    """:func:`surfel_radius` of z-depths (...) (m) with their normals' camera-frame z components (...) and focal
    lengths f (...) (px), all broadcastable: ``depth / (√2 f) / max(|n_z|, 1/RADIUS_MAX_STRETCH)``."""
    return depth / (math.sqrt(2.0) * f) / normal_z.abs().clamp_min(1.0 / RADIUS_MAX_STRETCH)
