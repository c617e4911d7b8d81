"""∇LM point-to-plane ICP: Levenberg–Marquardt with the soft damping gates of ∇SLAM (thesis §3.3.1, eq. 1).

Hard LM decides per step whether to accept it and whether to raise or lower λ; that switch has no
gradient. ∇LM replaces both decisions by smooth gates of the relative error change at the look-ahead
pose, Δ = (r₁ − r₀)/(r₀ + ERROR_EPS) (r = mean squared point-to-plane residual with the pairs fixed):

    λ₁ = λ₀ · Q_λ,   Q_λ = λ_down + (λ_up − λ_down) · sigmoid(σ (Δ − m))       (eq. 1, first line)
    x₁ = exp(Q_x · δx) x₀,   Q_x = sigmoid(−σ (Δ − m))                         (eq. 1, second line)

with σ = ``gate_sharpness``, m = ``gate_margin`` and λ_down = 1/λ_up = 1/``lambda_factor``. Eq. 1's
falloff constant D is exp(σ m): 1/(1 + D e^{−σΔ}) = sigmoid(σΔ − ln D). Deviations from the text,
stated: (1) eq. 1 as printed gates the step by 1/(1 + e^{−(r₁−r₀)}), which grows when the error grows;
we use the sign that reduces to LM's accept-if-better in the hard limit σ → ∞ (gradslam 0.1.0 instead
raises the gate to the power 1/ν with ν = 200, which keeps it near 1 for every Δ). (2) Δ is relative,
so σ does not depend on the scene's units or the number of pairs. (3) λ multiplies (as in gradslam),
and is clamped to ``lambda_bounds``. The sigmoids are ``torch.sigmoid`` (no exp overflow for any Δ).
"""

from __future__ import annotations

import dataclasses

import torch

from method.geometry.se3 import transform_points
from method.odometry.color import ColorPairs
from method.odometry.icp import ICPOdometry, ICPOptions, orthonormalised
from method.odometry.lm import mean_square_residual, point_to_plane_system, pose_update, solve_damped

__all__ = ["ERROR_EPS", "GradICPOptions", "GradICPOdometry", "soft_lm_update"]

ERROR_EPS = 1e-12
"""Floor (m², i.e. 1 µm RMS) of the denominator of the relative error change Δ."""


@dataclasses.dataclass(frozen=True)
class GradICPOptions(ICPOptions):
    """ICP options plus the ∇LM gate parameters."""

    gate_sharpness: float = 50.0
    """σ of eq. 1 (per unit relative error change)."""
    gate_margin: float = 0.06
    """m: the gates switch at Δ = m; Q_x(Δ=0) = sigmoid(σ m) = 0.95 with the defaults."""


def soft_lm_update(T: torch.Tensor, points_cam: torch.Tensor, q: torch.Tensor, n: torch.Tensor, w: torch.Tensor,
                   lam: torch.Tensor, options: GradICPOptions, color: ColorPairs | None = None
                   ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One ∇LM iteration with fixed pairs (differentiable in every tensor argument).

    Args:
        T: (B, 4, 4) current ``T_world_cam``.
        points_cam: (B, N, 3) live points (camera frame).
        q, n: (B, N, 3) paired target points and unit normals (world).
        w: (B, N) pair weights.
        lam: (B,) damping λ.
        options: gate parameters and step bounds.
        color: the pairs' colour term (:mod:`method.odometry.color`), or None.

    Returns:
        (T₁ (B, 4, 4), λ₁ (B,), size of the applied twist (B,)).
    """
    x = transform_points(T, points_cam)
    system = point_to_plane_system(x, q, n, w, color)
    xi = solve_damped(system.H, system.g, lam)
    D, twist = pose_update(xi, system.centroid, system.spread, options.max_translation, options.max_rotation)
    e1 = mean_square_residual(transform_points(D, x), q, n, w, color)
    return _gated(T, twist, system, e1, lam, options)


def _gated(T, twist, system, e1, lam, o: GradICPOptions):
    delta = (e1 - system.error) / (system.error + ERROR_EPS)  # (B,) relative change, ≥ −1
    z = o.gate_sharpness * (delta - o.gate_margin)
    q_x = torch.sigmoid(-z)
    down = 1.0 / o.lambda_factor
    q_lam = down + (o.lambda_factor - down) * torch.sigmoid(z)
    lam1 = (lam * q_lam).clamp(*o.lambda_bounds)
    has = (system.count > 0).to(T.dtype)
    applied = twist * (q_x * has)[:, None]  # no pairs ⇒ no step
    D, _ = pose_update(applied, system.centroid, torch.ones_like(system.spread), float("inf"), float("inf"))
    return orthonormalised(D @ T), lam1, applied.detach().norm(dim=-1)


class GradICPOdometry(ICPOdometry):
    """∇LM point-to-plane ICP; ``GradICPOdometry(**GradICPOptions fields)``.

    The estimate is differentiable with respect to the live vertices and normals, the target points and
    normals and the initial pose; the pairing (which target point each live pixel meets) is piecewise
    constant and carries no gradient.
    """

    def __init__(self, **options):
        self.options = GradICPOptions(**options)

    def _step(self, T, D, twist, system, e1, lam, active, xi):
        T1, lam1, step = _gated(T, twist, system, e1, lam, self.options)
        act = active[:, None, None]
        step = torch.where(active, step, torch.zeros_like(step))
        return torch.where(act, T1, T), torch.where(active, lam1, lam), step
