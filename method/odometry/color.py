"""The colour term of ICP (Park, Zhou & Koltun, "Colored point cloud registration revisited", ICCV 2017).

Each target point q carries an intensity I_q and the gradient d_q (per metre) of intensity along its tangent plane.
A live point x (world, at the current estimate) with intensity I_x, paired with q, has the photometric residual

    r_C = I_q + d_q · (x − q) − I_x

the intensity that q's tangent-plane colour model predicts at x, minus the live one (d_q ⊥ n_q, so projecting x
onto the plane first changes nothing). For the left update about the pairs' centroid c (:mod:`method.odometry.lm`)
its Jacobian is [d_q, (x − c) × d_q / L], the point-to-plane row with n_q replaced by d_q; the two terms are summed
as r_G² + ``color_weight`` · r_C² (Park et al.'s (1 − σ) E_C + σ E_G up to a common factor).

The gradients d_q come from the target rendered into the reference camera of projective association (its index
map, :class:`~method.odometry.association.ProjectiveAssociation`): central differences of the rendered points and
intensities along pixel columns and rows give two tangent steps t_u, t_v (m) and intensity steps δ_u, δ_v, and d
solves d · t_u = δ_u, d · t_v = δ_v, d · n = 0 (Cramer's rule). A point gets d = 0 (no colour term) where a
neighbour is missing, where a step is longer than ``EDGE_FACTOR`` times the pixel footprint (a depth edge), or
where t_u, t_v and n are nearly coplanar (``MIN_SINE``).

Intensity is the Rec. 709 luminance of linear colour (:func:`luminance`), divided in ICP by the target's
median intensity and compressed into [0, 1) (:func:`relative_intensity`), so that the term does not depend on the
colour's scale (scene-referred radiance, exposed or not) and light sources do not dominate it: ``color_weight`` is in
m² per unit relative intensity², as Park et al.'s weight is for colour in [0, 1]. Residuals are Huber-weighted
(:func:`huber_weighted`, ``ICPOptions.color_huber``): brightness constancy fails at specular highlights.
"""

from __future__ import annotations

import dataclasses

import torch

from method.odometry.association import ProjectiveAssociation, gather_rows

__all__ = ["EDGE_FACTOR", "LUMA", "MIN_MEDIAN_INTENSITY", "MIN_SINE", "ColorPairs", "huber_weighted", "luminance",
           "relative_intensity", "tangent_gradients"]

LUMA = (0.2126, 0.7152, 0.0722)
"""Rec. 709 luminance weights of linear R, G, B."""

EDGE_FACTOR = 4.0
"""A central-difference step (spanning 2 pixels) longer than EDGE_FACTOR · 2 z / f (m; z the point's depth, f the
focal length in pixels) crosses a depth edge: no gradient there. 4 allows surfaces up to ~75° from the view."""

MIN_SINE = 1e-3
"""|t_u · (t_v × n)| below MIN_SINE · |t_u| |t_v| (near-coplanar steps and normal): no gradient there."""


MIN_MEDIAN_INTENSITY = 1e-12
"""Floor of the target's median intensity that :func:`relative_intensity` divides by (a black target: no division
by zero; its intensities, and so the colour term, stay 0)."""


def relative_intensity(live: torch.Tensor, target: torch.Tensor, target_valid: torch.Tensor
                       ) -> tuple[torch.Tensor, torch.Tensor]:
    """Live (B, ...) and target (B, M) intensities on a bounded, scale-free scale: divided by the target's median
    over ``target_valid`` (B, M) (floored at ``MIN_MEDIAN_INTENSITY``), one scale per batch element, then
    compressed by r / (1 + r) into [0, 1) (the median maps to 1/2). Light sources and sunlit patches, orders of
    magnitude above the rest of an indoor scene, saturate near 1 instead of dominating the term with their edges."""
    with torch.no_grad():
        med = torch.nanmedian(torch.where(target_valid, target, torch.full_like(target, float("nan"))), dim=-1).values
        med = torch.nan_to_num(med, nan=0.0).clamp_min(MIN_MEDIAN_INTENSITY)  # (B,)
    rl = live.clamp_min(0.0) / med.reshape(-1, *[1] * (live.dim() - 1))
    rt = target.clamp_min(0.0) / med[:, None]
    return rl / (1.0 + rl), rt / (1.0 + rt)


def luminance(rgb: torch.Tensor) -> torch.Tensor:
    """Intensity (...,) of linear colour (..., 3): Rec. 709 luminance (``LUMA``)."""
    if rgb.shape[-1:] != (3,):
        raise ValueError(f"rgb: expected (..., 3) linear colour, got {tuple(rgb.shape)}")
    w = torch.tensor(LUMA, dtype=rgb.dtype, device=rgb.device)
    return rgb @ w


@dataclasses.dataclass(frozen=True)
class ColorPairs:
    """The colour part of a set of pairs (module docstring).

    Attributes:
        gradient: (B, N, 3) d_q of each pair's target point (world, per metre; 0 where it has none).
        offset: (B, N) I_q − I_x.
        weight: ``color_weight`` (m² per unit intensity²).
    """

    gradient: torch.Tensor
    offset: torch.Tensor
    weight: float

    def residual(self, x: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
        """r_C (B, N) of live points x at the estimate (B, N, 3) paired with target points q (B, N, 3)."""
        return self.offset + (self.gradient * (x - q)).sum(-1)


def huber_weighted(pairs: ColorPairs, x: torch.Tensor, q: torch.Tensor, delta: float) -> ColorPairs:
    """``pairs`` with each row scaled by sqrt(min(1, δ / |r_C|)) at the estimate x (B, N, 3): one IRLS step of the
    Huber loss of threshold ``delta`` (its weights fixed, without gradient); ``delta`` = 0 returns ``pairs``."""
    if delta <= 0:
        return pairs
    with torch.no_grad():
        s = (delta / pairs.residual(x, q).abs().clamp_min(delta * 1e-12)).clamp(max=1.0).sqrt()
    return ColorPairs(pairs.gradient * s[..., None], pairs.offset * s, pairs.weight)


def tangent_gradients(assoc: ProjectiveAssociation, points_world: torch.Tensor, normals_world: torch.Tensor,
                      intensity: torch.Tensor) -> torch.Tensor:
    """d_q (B, M, 3) of every target point (world, intensity per metre): see the module docstring.

    Args:
        assoc: the target rendered into the reference camera (its ``index_map`` (B, H·W), K, H, W).
        points_world, normals_world: (B, M, 3) the target (rows that won no pixel get d = 0).
        intensity: (B, M) the target's intensities.

    Differentiable in the points, normals and intensities (the index map carries no gradient).
    """
    B, M, _ = points_world.shape
    H, W = assoc.H, assoc.W
    idx = assoc.index_map  # (B, H*W), -1 where no point
    has = idx >= 0
    img = gather_rows(torch.cat([points_world, normals_world, intensity[..., None]], -1), idx).reshape(B, H, W, 7)
    ok = has.reshape(B, H, W)
    p, n, i = img[..., :3], img[..., 3:6], img[..., 6]

    # central differences at the interior pixels (H-2, W-2): along columns (u) and rows (v)
    t_u, t_v = p[:, 1:-1, 2:] - p[:, 1:-1, :-2], p[:, 2:, 1:-1] - p[:, :-2, 1:-1]
    d_u, d_v = i[:, 1:-1, 2:] - i[:, 1:-1, :-2], i[:, 2:, 1:-1] - i[:, :-2, 1:-1]
    nc = n[:, 1:-1, 1:-1]
    both = ok[:, 1:-1, 2:] & ok[:, 1:-1, :-2] & ok[:, 2:, 1:-1] & ok[:, :-2, 1:-1] & ok[:, 1:-1, 1:-1]
    # depth of the centre pixel in the reference camera, for the footprint gate
    R, t = assoc.T_ref_world[:, :3, :3], assoc.T_ref_world[:, :3, 3]
    z = (p[:, 1:-1, 1:-1].detach() * R[:, 2][:, None, None, :]).sum(-1) + t[:, 2, None, None]
    f = torch.minimum(assoc.K[:, 0, 0], assoc.K[:, 1, 1])[:, None, None]
    reach = EDGE_FACTOR * 2.0 * z / f  # (B, H-2, W-2) m
    lu, lv = t_u.detach().norm(dim=-1), t_v.detach().norm(dim=-1)
    c_vn, c_nu = torch.linalg.cross(t_v, nc), torch.linalg.cross(nc, t_u)
    det = (t_u * c_vn).sum(-1)  # t_u · (t_v × n)
    good = both & (lu <= reach) & (lv <= reach) & (det.detach().abs() > MIN_SINE * lu * lv)
    safe = torch.where(good, det, torch.ones_like(det))
    # Cramer: d = (δ_u (t_v × n) + δ_v (n × t_u) + 0 · (t_u × t_v)) / det
    d = (d_u[..., None] * c_vn + d_v[..., None] * c_nu) / safe[..., None]
    d = torch.where(good[..., None], d, torch.zeros_like(d))
    grad_img = torch.nn.functional.pad(d, (0, 0, 1, 1, 1, 1)).reshape(B * H * W, 3)  # border pixels: 0
    # every target point wins at most one pixel: scatter the pixels' gradients back to their points
    won = has.reshape(-1)
    rows = (idx + torch.arange(B, device=idx.device)[:, None] * M).reshape(-1)[won]  # b·M + m of each winner
    return torch.zeros(B * M, 3, dtype=d.dtype, device=d.device).index_put((rows,), grad_img[won]).reshape(B, M, 3)
