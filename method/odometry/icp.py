"""Point-to-plane ICP with Levenberg–Marquardt (hard accept/reject of each step).

One call tracks a batch of live frames against a batch of targets (frame-to-frame or frame-to-model:
whatever :class:`~method.odometry.base.OdometryTarget` holds). Per iteration: pair the (downsampled)
live points with target points (projective association by default, or the voxel-grid nearest
neighbour of :mod:`method.odometry.nn`), gate the pairs, solve the damped point-to-plane normal
equations (:mod:`method.odometry.lm`), evaluate the error at the look-ahead pose with the same pairs,
accept the step and lower λ if the error did not grow, else keep the pose and raise λ.

Failure (``OdometryResult.failed``) is reported, never NaN:
    * "no overlap": fewer than ``min_inliers`` gated pairs at the final estimate (the initial pose is
      returned);
    * "degenerate geometry": the normal matrix constrains fewer than 6 directions (eigenvalue ratio
      below 1/``max_condition``), e.g. a single plane or a sphere seen from its centre; the returned
      pose is the bounded, regularised estimate.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from method._check import check_shape
from method.geometry.se3 import transform_points
from method.odometry.association import ProjectiveAssociation, gate_pairs, gather_pairs
from method.odometry.base import LiveFrame, OdometryResult, OdometryTarget
from method.odometry.lm import (
    constrained_directions,
    mean_square_residual,
    point_to_plane_system,
    pose_update,
    solve_damped,
)

__all__ = ["ICPOptions", "ICPOdometry"]


@dataclasses.dataclass(frozen=True)
class ICPOptions:
    """Options shared by ICP and ∇LM (``make_odometry(name, **options)`` sets them by keyword)."""

    iterations: int = 20
    """Maximum number of LM iterations."""
    downsample: int = 2
    """Use every ``downsample``-th live pixel in rows and columns (1 = all)."""
    association: str = "projective"
    """"projective" (target rendered into the initial camera, z-buffered) or "nn" (voxel-grid nearest neighbour)."""
    nn_cell: float = 0.02
    """Voxel size (m) of the "nn" association: one target point per voxel, exact nearest within this radius."""
    max_distance: float = 0.1
    """Pairs farther apart than this (m) are dropped."""
    max_normal_angle_deg: float = 30.0
    """Pairs whose normals differ by more than this angle are dropped."""
    lambda_init: float = 1e-4
    """Initial LM damping λ (relative to diag(H))."""
    lambda_bounds: tuple[float, float] = (1e-8, 1e4)
    """λ is kept within these bounds."""
    lambda_factor: float = 4.0
    """Hard LM: λ /= factor after an accepted step, λ *= factor after a rejected one."""
    max_translation: float = 0.2
    """Largest translation of one step (m)."""
    max_rotation: float = 0.3
    """Largest rotation of one step (rad)."""
    tolerance: float = 1e-6
    """Stop when every batch element's proposed step is below this (m and rad)."""
    min_inliers: int = 100
    """Fewer gated pairs than this at the final estimate ⇒ failed ("no overlap")."""
    max_condition: float = 1e2
    """Eigenvalue ratio of the scaled normal matrix below 1/max_condition ⇒ failed ("degenerate geometry").
    Measured: views of the analytic box room have ratios ≥ 0.024; the tiny rendered room whose pairs ICP
    mis-registers by 0.2–0.4 m (48×64, 6° per frame, corridor-like view) has 2–3e-3."""

    def __post_init__(self):
        if self.association not in ("projective", "nn"):
            raise ValueError(f"association: expected 'projective' or 'nn', got {self.association!r}")
        if self.downsample < 1 or self.iterations < 0:
            raise ValueError(f"downsample >= 1 and iterations >= 0 expected, got {self.downsample}, {self.iterations}")


class ICPOdometry:
    """Point-to-plane ICP with hard Levenberg–Marquardt steps. ``ICPOdometry(**ICPOptions fields)``."""

    def __init__(self, **options):
        self.options = ICPOptions(**options)

    # --- the loop shared with ∇LM ------------------------------------------------------------------------
    def __call__(self, live: LiveFrame, target: OdometryTarget, T_world_cam_init: torch.Tensor) -> OdometryResult:
        """Estimate ``T_world_cam`` (B, 4, 4) of ``live`` against ``target``, starting at ``T_world_cam_init``."""
        o = self.options
        B, H, W = live.shape
        check_shape(T_world_cam_init, f"{B} 4 4", "T_world_cam_init")
        if target.points_world.shape[0] != B:
            raise ValueError(f"target.points_world: expected batch size {B} (as live), "
                             f"got {target.points_world.shape[0]}")
        s = o.downsample
        p_cam = live.vertex_map_cam[:, ::s, ::s].reshape(B, -1, 3)  # (B, N, 3)
        n_cam = live.normal_map_cam[:, ::s, ::s].reshape(B, -1, 3)
        ok = live.valid[:, ::s, ::s].reshape(B, -1) & torch.isfinite(p_cam).all(-1) & torch.isfinite(n_cam).all(-1)
        p_cam = torch.where(ok[..., None], p_cam, torch.zeros_like(p_cam))
        n_cam = torch.where(ok[..., None], n_cam, torch.zeros_like(n_cam))
        tgt_ok = (target.valid & torch.isfinite(target.points_world).all(-1)
                  & torch.isfinite(target.normals_world).all(-1))
        q_all = torch.where(tgt_ok[..., None], target.points_world, torch.zeros_like(target.points_world))
        nq_all = torch.where(tgt_ok[..., None], target.normals_world, torch.zeros_like(target.normals_world))
        assoc = self._association(q_all, tgt_ok, T_world_cam_init, live.K, H, W)
        min_cos = math.cos(math.radians(o.max_normal_angle_deg))

        def pairs(T):
            x = transform_points(T, p_cam)  # (B, N, 3) world
            nx = n_cam @ T[:, :3, :3].transpose(-1, -2)
            q, nq, has = gather_pairs(q_all, nq_all, assoc.lookup(x))
            w = gate_pairs(x, nx, q, nq, has & ok, o.max_distance, min_cos).to(x.dtype)
            return x, q, nq, w

        def linearise(T, last):
            """(T, pairs, normal equations) at T; a step that changed nothing returns T itself, so ``last`` holds."""
            if last is not None and last[0] is T:
                return last
            x, q, nq, w = pairs(T)
            return T, (x, q, nq, w), point_to_plane_system(x, q, nq, w)

        T = T_world_cam_init
        lam = torch.full((B,), o.lambda_init, dtype=p_cam.dtype, device=p_cam.device)
        active = torch.ones(B, dtype=torch.bool, device=p_cam.device)
        iterations = 0
        last = None
        for _ in range(o.iterations):
            iterations += 1
            last = linearise(T, last)
            _, (x, q, nq, w), system = last
            xi = solve_damped(system.H, system.g, lam)
            D, twist = pose_update(xi, system.centroid, system.spread, o.max_translation, o.max_rotation)
            e1 = mean_square_residual(transform_points(D, x), q, nq, w)
            T, lam, step = self._step(T, D, twist, system, e1, lam, active, xi)
            with torch.no_grad():
                converged = (step < o.tolerance) | (lam >= o.lambda_bounds[1])
                active = active & ~converged
            if not bool(active.any()):
                break
        return self._result(T, T_world_cam_init, linearise(T, last), iterations)

    def _association(self, q_all, tgt_ok, T_init, K, H, W):
        if self.options.association == "nn":
            from method.odometry.nn import NNAssociation

            return NNAssociation(q_all, tgt_ok, self.options.nn_cell)
        return ProjectiveAssociation(q_all, tgt_ok, T_init, K, H, W)

    def _step(self, T, D, twist, system, e1, lam, active, xi):
        """Hard LM: accept where the look-ahead error did not grow. Returns (T, λ, applied step size (B,))."""
        o = self.options
        with torch.no_grad():
            accept = (e1 <= system.error) & active & (system.count > 0)
            lam = torch.where(accept, lam / o.lambda_factor, lam * o.lambda_factor).clamp(*o.lambda_bounds)
            # converged once the proposed step is tiny, accepted or not (at the optimum, noise makes
            # the look-ahead error a hair larger and LM would otherwise raise λ to its bound)
            step = torch.where(system.count > 0, twist.norm(dim=-1), torch.zeros_like(lam))
            if not bool(accept.any()):
                return T, lam, step  # T itself: the next iteration re-uses its pairs and normal equations
        T = torch.where(accept[:, None, None], D @ T, T)
        return T, lam, step

    def _result(self, T, T_init, linearised, iterations) -> OdometryResult:
        """Failure flags and residual at the final T; ``linearised`` = (T, pairs, normal equations) there."""
        o = self.options
        system = linearised[2]
        n_ok, ratio = constrained_directions(system.H, o.max_condition)
        count = system.count.detach()
        no_overlap = count < o.min_inliers
        degenerate = ~no_overlap & (n_ok < 6)
        T = torch.where(no_overlap[:, None, None], T_init, T)
        reasons = []
        for b in range(T.shape[0]):
            if no_overlap[b]:
                reasons.append(f"no overlap: {int(count[b])} inlier pairs < min_inliers={o.min_inliers}")
            elif degenerate[b]:
                reasons.append(f"degenerate geometry: {6 - int(n_ok[b])} of 6 directions unconstrained "
                               f"(eigenvalue ratio {float(ratio[b]):.1e} < 1/max_condition={1 / o.max_condition:.0e})")
            else:
                reasons.append("")
        pos = system.error > 0
        residual = torch.where(pos, torch.where(pos, system.error, torch.ones_like(system.error)).sqrt(),
                               torch.zeros_like(system.error))  # sqrt without an infinite gradient at 0
        return OdometryResult(T, no_overlap | degenerate, reasons, iterations, residual)
