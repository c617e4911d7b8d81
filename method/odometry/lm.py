"""Point-to-plane normal equations, the damped solve and the pose update shared by ICP and ∇LM.

Parametrisation (why the system is well conditioned):
    The update acts on world points about the weighted centroid c of the current pairs, with the
    rotation scaled by their RMS spread L:  x' = c + exp([ω]×)(x − c) + v,  ξ = [v, L·ω]. Then both
    halves of the Jacobian J = [n, (x − c) × n / L] are dimensionless and O(1), and the normal matrix
    H = Σ w JᵀJ / Σ w has eigenvalues in [0, 1]; its eigenvalue ratio measures how well the geometry
    constrains each direction (a single plane leaves 3 of 6 unconstrained, a sphere seen from its
    centre leaves the 3 rotations).

Numerics (all clamps in one place):
    * The solve uses (H + λ diag(H) + (REG_RELATIVE · tr(H)/6 + REG_ABSOLUTE) I) ξ = −g: Marquardt's
      scaled damping plus a Tikhonov floor, so the matrix is positive definite even with no pairs
      (ξ = 0 then) or in degenerate directions (where g is ~0, the step stays bounded).
    * Steps are clipped to ``max_translation`` (m) and ``max_rotation`` (rad) by one common scale.
    * L is floored at ``MIN_SPREAD`` (m).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import torch

from method.geometry.se3 import se3_exp

if TYPE_CHECKING:
    from method.odometry.color import ColorPairs

__all__ = ["REG_RELATIVE", "REG_ABSOLUTE", "MIN_SPREAD", "PlaneSystem", "point_to_plane_system", "solve_damped",
           "pose_update", "mean_square_residual", "constrained_directions"]

REG_RELATIVE = 1e-6
"""Tikhonov floor relative to the mean eigenvalue of H (bounds steps along unconstrained directions)."""

REG_ABSOLUTE = 1e-12
"""Absolute floor on the diagonal (keeps an empty system, H = 0, solvable: ξ = 0)."""

MIN_SPREAD = 1e-3
"""Floor of the RMS spread L of the pairs about their centroid (m)."""


@dataclasses.dataclass(frozen=True)
class PlaneSystem:
    """Normal equations of one Gauss–Newton step (batched)."""

    H: torch.Tensor
    """(B, 6, 6) Σ w JᵀJ / Σ w."""
    g: torch.Tensor
    """(B, 6) Σ w Jᵀ r / Σ w."""
    error: torch.Tensor
    """(B,) Σ w r² / Σ w, the mean squared point-to-plane residual (m²)."""
    centroid: torch.Tensor
    """(B, 3) c (world, m). It carries gradients: the exponential step about c differs from one about
    the origin at second order, so the step depends on c."""
    spread: torch.Tensor
    """(B,) L (m)."""
    count: torch.Tensor
    """(B,) Σ w (number of inlier pairs for 0/1 weights)."""


def point_to_plane_system(x: torch.Tensor, q: torch.Tensor, n: torch.Tensor, w: torch.Tensor,
                          color: ColorPairs | None = None) -> PlaneSystem:
    """Build H, g for residuals r = n · (x − q) (plus ``color.weight`` · r_C² of the colour term, if given).

    Args:
        x: (B, N, 3) source points at the current estimate (world, m).
        q: (B, N, 3) paired target points (world, m).
        n: (B, N, 3) unit target normals.
        w: (B, N) pair weights ≥ 0 (0 drops a pair).
        color: the pairs' colour part (:mod:`method.odometry.color`): rows [d, (x − c) × d / L] and residuals r_C
            join the system with weight ``color.weight``, so ``error`` is then Σ w (r² + weight r_C²) / Σ w.
    """
    count = w.sum(-1)  # (B,)
    sw = count.clamp_min(1.0)
    c = (w[..., None] * x).sum(1) / sw[:, None]  # (B, 3)
    y = x - c[:, None]
    L = ((w * (y * y).sum(-1)).sum(-1) / sw).clamp_min(MIN_SPREAD**2).sqrt()  # (B,)
    r = (n * (x - q)).sum(-1)  # (B, N)
    J = torch.cat([n, torch.linalg.cross(y, n) / L[:, None, None]], dim=-1)  # (B, N, 6)
    wJ = w[..., None] * J
    H = wJ.transpose(1, 2) @ J / sw[:, None, None]  # (B, 6, 6)
    g = (wJ * r[..., None]).sum(1) / sw[:, None]  # (B, 6)
    error = (w * r * r).sum(-1) / sw
    if color is not None:
        d, rc = color.gradient, color.residual(x, q)
        Jc = torch.cat([d, torch.linalg.cross(y, d) / L[:, None, None]], dim=-1)  # (B, N, 6)
        wJc = (color.weight * w)[..., None] * Jc
        H = H + wJc.transpose(1, 2) @ Jc / sw[:, None, None]
        g = g + (wJc * rc[..., None]).sum(1) / sw[:, None]
        error = error + color.weight * (w * rc * rc).sum(-1) / sw
    return PlaneSystem(H, g, error, c, L, count)


def solve_damped(H: torch.Tensor, g: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
    """Damped step ξ (B, 6) in the scaled parametrisation; ``lam`` (B,) is the LM damping λ ≥ 0."""
    diag = torch.diagonal(H, dim1=-2, dim2=-1)  # (B, 6)
    floor = REG_RELATIVE * diag.sum(-1, keepdim=True) / 6.0 + REG_ABSOLUTE  # (B, 1)
    A = H + torch.diag_embed(lam[:, None] * diag + floor)
    return -torch.linalg.solve(A, g[..., None])[..., 0]


def pose_update(xi_scaled: torch.Tensor, centroid: torch.Tensor, spread: torch.Tensor, max_translation: float,
                max_rotation: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Left update D (B, 4, 4) with x' = D x, for ξ = [v, L·ω] about the centroid; also the clipped twist (B, 6).

    The new estimate is ``T_world_cam ← D @ T_world_cam``.
    """
    v = xi_scaled[:, :3]
    w = xi_scaled[:, 3:] / spread[:, None]
    with torch.no_grad():
        tn, rn = v.norm(dim=-1), w.norm(dim=-1)
        scale = torch.minimum(max_translation / tn.clamp_min(1e-30), max_rotation / rn.clamp_min(1e-30)).clamp(max=1.0)
    twist = torch.cat([v, w], -1) * scale[:, None]  # (B, 6)
    E = se3_exp(twist)  # acts on y = x − c
    R, t = E[:, :3, :3], E[:, :3, 3]
    t_world = t + centroid - (R @ centroid[..., None])[..., 0]
    D = torch.cat([torch.cat([R, t_world[..., None]], -1), E[:, 3:4]], -2)
    return D, twist


def mean_square_residual(x: torch.Tensor, q: torch.Tensor, n: torch.Tensor, w: torch.Tensor,
                         color: ColorPairs | None = None) -> torch.Tensor:
    """Σ w (n · (x − q))² / Σ w, (B,) (plus ``color.weight`` · Σ w r_C² / Σ w, as ``point_to_plane_system``)."""
    r = (n * (x - q)).sum(-1)
    e = (w * r * r).sum(-1)
    if color is not None:
        rc = color.residual(x, q)
        e = e + color.weight * (w * rc * rc).sum(-1)
    return e / w.sum(-1).clamp_min(1.0)


def constrained_directions(H: torch.Tensor, max_condition: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Number of well-constrained directions (B,) long and the eigenvalue ratio λ_min/λ_max (B,) of H.

    A direction counts as constrained if its eigenvalue exceeds λ_max / max_condition.
    """
    with torch.no_grad():
        ev = torch.linalg.eigvalsh(H.double())  # (B, 6) ascending; float64: 6×6, negligible cost
        top = ev[:, -1:].clamp_min(1e-300)
        ok = ev > top / max_condition
        return ok.sum(-1), (ev[:, 0] / top[:, 0]).clamp_min(0.0).to(H.dtype)
