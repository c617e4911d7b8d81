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

A poorly conditioned estimate (ratio below ``wide_retry_ratio``, degenerate or not) is first tracked once more
with wider distance gates (``wide_gate_scale``), and the better-conditioned of the two is returned.
"""

from __future__ import annotations

import dataclasses
import math

import torch

from method._check import check_shape
from method.geometry.se3 import transform_points
from method.odometry.association import ProjectiveAssociation, gate_pairs, gather_pairs, gather_rows
from method.odometry.base import LiveFrame, OdometryResult, OdometryTarget
from method.odometry.color import ColorPairs, huber_weighted, relative_intensity, tangent_gradients
from method.odometry.lm import (
    constrained_directions,
    mean_square_residual,
    point_to_plane_system,
    pose_update,
    solve_damped,
)

__all__ = ["ICPOptions", "ICPOdometry"]


MAX_COARSE_ANGLE_DEG = 75.0
"""Cap of the normal-angle gate at coarse pyramid levels (degrees; beyond it, pairs face apart)."""


@dataclasses.dataclass(frozen=True)
class ICPOptions:
    """Options shared by ICP and ∇LM (``make_odometry(name, **options)`` sets them by keyword).

    The live frame is tracked coarse to fine on an image pyramid of ``levels`` levels: level l (0 = finest)
    keeps every (downsample·2^l)-th pixel in rows and columns (a subsample: its points stay exactly on the
    measured surface), pairs them with the target rendered at full resolution into the live camera at the
    estimate reached so far (re-rendered at the start of every level), and gates the pairs with
    ``max_distance``·``coarse_gate_scale``^l and ``max_normal_angle_deg``·``coarse_gate_scale``^l (capped at
    :data:`MAX_COARSE_ANGLE_DEG`). Wide gates on few points find the basin; the finest level,
    with the tight gates, sets the accuracy.
    """

    iterations: int = 20
    """Maximum number of LM iterations at the finest level."""
    levels: int = 3
    """Pyramid levels (1 = the single-level ICP)."""
    coarse_iterations: int = 10
    """Maximum number of LM iterations at each coarser level."""
    coarse_gate_scale: float = 2.0
    """Factor by which the distance and angle gates grow per coarser level."""
    min_level_pixels: int = 256
    """A coarser level whose subsample has fewer pixels than this is skipped (at 48×64 with downsample 2, the
    third level would hold 6×8 pixels: too few points to constrain a pose with gates 4× as wide)."""
    downsample: int = 2
    """Stride of the finest level: every ``downsample``-th live pixel in rows and columns (1 = all)."""
    association: str = "projective"
    """"projective" (target rendered into the level's camera, z-buffered) or "nn" (voxel-grid nearest neighbour)."""
    nn_cell: float = 0.02
    """Voxel size (m) of the "nn" association at the finest level (× coarse_gate_scale^l at level l): one
    target point per voxel, exact nearest within this radius."""
    max_distance: float = 0.1
    """Pairs farther apart than this (m) are dropped (finest level)."""
    max_normal_angle_deg: float = 30.0
    """Pairs whose normals differ by more than this angle are dropped (finest level)."""
    lambda_init: float = 1e-4
    """Initial LM damping λ (relative to diag(H)), at the start of every level."""
    lambda_bounds: tuple[float, float] = (1e-8, 1e4)
    """λ is kept within these bounds."""
    lambda_factor: float = 4.0
    """Hard LM: λ /= factor after an accepted step, λ *= factor after a rejected one."""
    max_translation: float = 0.2
    """Largest translation of one step (m)."""
    max_rotation: float = 0.3
    """Largest rotation of one step (rad)."""
    tolerance: float = 1e-6
    """Stop a level when every batch element's proposed step is below this (m and rad)."""
    min_inliers: int = 100
    """Fewer gated pairs than this at the final estimate ⇒ failed ("no overlap")."""
    color_weight: float = 0.0
    """Weight (m² per unit intensity²) of the colour term (:mod:`method.odometry.color`, Park et al. 2017); 0 =
    geometry only. Needs ``LiveFrame.intensity``, ``OdometryTarget.intensity`` and projective association. Park et
    al.'s σ = 0.968 is (1 − σ)/σ = 0.033."""
    color_huber: float = 0.02
    """Huber threshold δ of the colour residual (relative intensity, ``method.odometry.color.relative_intensity``);
    0 = plain least squares. Each linearisation weights a pair's colour term by min(1, δ / |r_C|) (fixed weights,
    no gradient through them), so specular highlights and noisy texels that break brightness constancy count
    linearly. Why 0.02: docs/methods.md (*Odometry*, colour term); the geometry track's rows use the default."""
    wide_gate_scale: float | None = 2.0
    """If set, a batch element whose estimate has an eigenvalue ratio below ``wide_retry_ratio`` is tracked once
    more from the same start with every level's distance gate × this factor, then refined at the finest level
    with the usual gates; the retry is kept where its normal matrix is better conditioned (a larger ratio).
    A poorly conditioned outcome of a view that is well conditioned at its true pose is a wrong basin: on the
    jerky 10°/20 cm path of the geometry track the estimate slid along a corner (its ratio far below the true
    pose's), and on one default room (14 cm and up to 17° per frame) slid further, with few of the points paired.
    With the retry every tracker of the track stays on course on both (their ATE: the geometry track's
    measurements.csv, ``python -m bench run data/default --profile default --tracks geometry``). Wider gates on every
    frame instead cost another room its basin (docs/methods.md, *Odometry*), so they are only the second try.
    None = no retry."""
    wide_retry_ratio: float = 0.03
    """Eigenvalue ratio below which an estimate is tracked once more with wider gates (``wide_gate_scale``)."""
    max_condition: float = 1e2
    """Eigenvalue ratio of the scaled normal matrix below 1/max_condition ⇒ failed ("degenerate geometry").
    Measured: views of the analytic box room have ratios ≥ 0.024; the tiny rendered room whose pairs ICP
    mis-registers by 0.2–0.4 m (48×64, 6° per frame, corridor-like view) has 2–3e-3
    (``pytest tests/method/odometry/test_odometry_icp.py -k rendered_pairs`` runs those pairs)."""

    def __post_init__(self):
        if self.association not in ("projective", "nn"):
            raise ValueError(f"association: expected 'projective' or 'nn', got {self.association!r}")
        if self.downsample < 1 or self.iterations < 0 or self.coarse_iterations < 0:
            raise ValueError(f"downsample >= 1, iterations >= 0 and coarse_iterations >= 0 expected, got "
                             f"{self.downsample}, {self.iterations}, {self.coarse_iterations}")
        if not (self.color_weight >= 0 and self.color_huber >= 0):
            raise ValueError(f"color_weight and color_huber: expected >= 0, got {self.color_weight}, "
                             f"{self.color_huber}")
        if self.color_weight > 0 and self.association != "projective":
            raise ValueError(f"color_weight = {self.color_weight}: the colour term needs association='projective' "
                             f"(its gradients come from the target rendered into the reference camera), got "
                             f"{self.association!r}")
        if self.wide_gate_scale is not None and not self.wide_gate_scale > 1:
            raise ValueError(f"wide_gate_scale: expected None or > 1, got {self.wide_gate_scale}")
        if not 0 <= self.wide_retry_ratio <= 1:
            raise ValueError(f"wide_retry_ratio: expected an eigenvalue ratio in [0, 1], got {self.wide_retry_ratio}")
        if self.levels < 1 or not self.coarse_gate_scale >= 1:
            raise ValueError(f"levels >= 1 and coarse_gate_scale >= 1 expected, got {self.levels}, "
                             f"{self.coarse_gate_scale}")

    def pyramid(self, H: int, W: int) -> list[tuple[int, int, float, float, float]]:
        """Levels coarse to fine for an H × W live frame: (stride, iterations, max_distance m, min normal
        cosine, nn cell m); the finest level always, coarser ones with at least ``min_level_pixels`` pixels."""
        out = []
        for lvl in reversed(range(self.levels)):
            stride = self.downsample * 2**lvl
            if lvl and -(-H // stride) * -(-W // stride) < self.min_level_pixels:
                continue
            g = self.coarse_gate_scale**lvl
            angle = min(self.max_normal_angle_deg * g, max(MAX_COARSE_ANGLE_DEG, self.max_normal_angle_deg))
            out.append((stride, self.coarse_iterations if lvl else self.iterations,
                        self.max_distance * g, math.cos(math.radians(angle)), self.nn_cell * g))
        return out


def _level(live: LiveFrame, stride: int):
    """Level of the live pyramid: points, normals (B, N, 3), mask (B, N) and intensities (B, N) or None of the
    subsample."""
    B = live.shape[0]
    p = live.vertex_map_cam[:, ::stride, ::stride].reshape(B, -1, 3)  # (B, N, 3)
    n = live.normal_map_cam[:, ::stride, ::stride].reshape(B, -1, 3)
    ok = live.valid[:, ::stride, ::stride].reshape(B, -1) & torch.isfinite(p).all(-1) & torch.isfinite(n).all(-1)
    p = torch.where(ok[..., None], p, torch.zeros_like(p))
    n = torch.where(ok[..., None], n, torch.zeros_like(n))
    i = None if live.intensity is None else live.intensity[:, ::stride, ::stride].reshape(B, -1)
    return p, n, ok, i


def orthonormalised(T: torch.Tensor) -> torch.Tensor:
    """T (B, 4, 4) with its rotation re-orthonormalised by Gram–Schmidt on the first two columns
    (differentiable; removes the rounding drift of many composed float32 updates)."""
    x = T[:, :3, 0] / T[:, :3, 0].norm(dim=-1, keepdim=True)
    y = T[:, :3, 1] - (x * T[:, :3, 1]).sum(-1, keepdim=True) * x
    y = y / y.norm(dim=-1, keepdim=True)
    R = torch.stack([x, y, torch.linalg.cross(x, y)], -1)  # (B, 3, 3)
    return torch.cat([torch.cat([R, T[:, :3, 3:]], -1), T[:, 3:]], -2)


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
        tgt_ok = (target.valid & torch.isfinite(target.points_world).all(-1)
                  & torch.isfinite(target.normals_world).all(-1))
        q_all = torch.where(tgt_ok[..., None], target.points_world, torch.zeros_like(target.points_world))
        nq_all = torch.where(tgt_ok[..., None], target.normals_world, torch.zeros_like(target.normals_world))
        colored = o.color_weight > 0
        if colored and (live.intensity is None or target.intensity is None):
            raise ValueError(f"color_weight = {o.color_weight}: live.intensity (B, H, W) and target.intensity (B, M) "
                             f"are needed, got {'None' if live.intensity is None else 'a tensor'} and "
                             f"{'None' if target.intensity is None else 'a tensor'}")
        tgt_i = None
        if colored:
            live_i, tgt_i = relative_intensity(live.intensity, target.intensity, tgt_ok)
            live = dataclasses.replace(live, intensity=live_i)
        T, last, iterations = self._track(live, q_all, nq_all, tgt_ok, tgt_i, T_world_cam_init, 1.0)
        result, ratio = self._result(T, T_world_cam_init, last, iterations)
        retry = ~result.no_overlap & (ratio < o.wide_retry_ratio)
        if o.wide_gate_scale is None or not bool(retry.any()):
            return result
        # a second try, with wider distance gates, of the poorly conditioned batch elements only
        # (ICPOptions.wide_gate_scale)
        idx = retry.nonzero()[:, 0]
        sub = lambda x: None if x is None else x.index_select(0, idx)  # noqa: E731
        args = (live.select(idx), sub(q_all), sub(nq_all), sub(tgt_ok), sub(tgt_i))
        T2, _, it2 = self._track(*args, sub(T_world_cam_init), o.wide_gate_scale)
        T2, last2, it3 = self._track(*args, T2, 1.0, finest_only=True)  # refined with the usual gates
        again, ratio2 = self._result(T2, sub(T_world_cam_init), last2, it2 + it3)
        use = ~again.no_overlap & (ratio2 > ratio.index_select(0, idx))  # (k,) the retry is better conditioned
        idx, rows = idx[use], use.nonzero()[:, 0]
        reason = list(result.reason)
        for j, b in zip(rows.tolist(), idx.tolist()):
            reason[b] = again.reason[j]
        put = lambda a, b: a.index_put((idx,), b.index_select(0, rows))  # noqa: E731
        return OdometryResult(put(result.T_world_cam, again.T_world_cam), put(result.failed, again.failed), reason,
                              iterations + it2 + it3, put(result.residual, again.residual))

    def _track(self, live, q_all, nq_all, tgt_ok, tgt_i, T_world_cam_init, gate_scale: float, *,
               finest_only: bool = False):
        """The coarse-to-fine LM loop from ``T_world_cam_init`` with every distance gate × ``gate_scale`` (only the
        finest level if ``finest_only``): (T (B, 4, 4), its (T, pairs, normal equations), iterations)."""
        o = self.options
        B, H, W = live.shape
        colored = tgt_i is not None
        T = T_world_cam_init
        iterations = 0
        last = None
        for stride, n_iter, max_distance, min_cos, cell in o.pyramid(H, W)[-1:] if finest_only else o.pyramid(H, W):
            max_distance = max_distance * gate_scale
            p_cam, n_cam, ok, i_cam = _level(live, stride)
            assoc = self._association(q_all, tgt_ok, T, live.K, H, W, cell)
            # the colour model of the target at this level's reference camera: (B, M, 4) gradient and intensity
            color_all = (torch.cat([tangent_gradients(assoc, q_all, nq_all, tgt_i), tgt_i[..., None]], -1)
                         if colored else None)

            def linearise(T, last, p_cam=p_cam, n_cam=n_cam, ok=ok, i_cam=i_cam, assoc=assoc, color_all=color_all,
                          max_distance=max_distance, min_cos=min_cos):
                """(T, pairs, normal equations) at T; a step that changed nothing returns T itself (``last`` holds)."""
                if last is not None and last[0] is T:
                    return last
                x = transform_points(T, p_cam)  # (B, N, 3) world
                nx = n_cam @ T[:, :3, :3].transpose(-1, -2)
                idx = assoc.lookup(x)
                q, nq, has = gather_pairs(q_all, nq_all, idx)
                w = gate_pairs(x, nx, q, nq, has & ok, max_distance, min_cos).to(x.dtype)
                color = None
                if color_all is not None:
                    c = gather_rows(color_all, idx)  # (B, N, 4)
                    color = huber_weighted(ColorPairs(c[..., :3], c[..., 3] - i_cam, o.color_weight), x, q,
                                           o.color_huber)
                return T, (x, q, nq, w, color), point_to_plane_system(x, q, nq, w, color)

            lam = torch.full((B,), o.lambda_init, dtype=p_cam.dtype, device=p_cam.device)
            active = torch.ones(B, dtype=torch.bool, device=p_cam.device)
            last = None
            for _ in range(n_iter):
                iterations += 1
                last = linearise(T, last)
                _, (x, q, nq, w, color), system = last
                xi = solve_damped(system.H, system.g, lam)
                D, twist = pose_update(xi, system.centroid, system.spread, o.max_translation, o.max_rotation)
                e1 = mean_square_residual(transform_points(D, x), q, nq, w, color)
                T, lam, step = self._step(T, D, twist, system, e1, lam, active, xi)
                with torch.no_grad():
                    converged = (step < o.tolerance) | (lam >= o.lambda_bounds[1])
                    active = active & ~converged
                if not bool(active.any()):
                    break
        return T, linearise(T, last), iterations

    def _association(self, q_all, tgt_ok, T_ref, K, H, W, cell):
        if self.options.association == "nn":
            from method.odometry.nn import NNAssociation

            return NNAssociation(q_all, tgt_ok, cell)
        return ProjectiveAssociation(q_all, tgt_ok, T_ref, K, H, W)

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
        T = torch.where(accept[:, None, None], orthonormalised(D @ T), T)
        return T, lam, step

    def _result(self, T, T_init, linearised, iterations) -> tuple[OdometryResult, torch.Tensor]:
        """Failure flags and residual at the final T, and the normal matrix's eigenvalue ratio (B,) there;
        ``linearised`` = (T, pairs, normal equations) there."""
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
        return OdometryResult(T, no_overlap | degenerate, reasons, iterations, residual), ratio
