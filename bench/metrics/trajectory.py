"""Trajectory errors: ATE RMSE after alignment (Umeyama 1991) and relative pose error per frame.

Poses are camera-to-world ``T_world_cam`` (4×4, metres). Computation is in float64 NumPy; inputs may
be torch tensors or arrays. Conventions follow Sturm et al. 2012 (TUM RGB-D benchmark):
ATE aligns the estimated camera positions to the ground-truth ones with the transform S minimising
Σ‖p_gt,i − S p_est,i‖² (SE(3), or Sim(3) for monocular scale) and reports sqrt(mean ‖·‖²);
RPE compares the relative motions over ``delta`` frames, E_i = (G_i⁻¹G_{i+δ})⁻¹ (P_i⁻¹P_{i+δ}).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bench.metrics._arrays import finite_float64

POSE_TOL = 1e-4
"""How far a pose may be from a rigid transform (‖RᵀR − I‖∞, bottom row) before it is rejected."""


class Alignment(NamedTuple):
    """p_gt ≈ scale · R @ p_est + t."""

    R: np.ndarray  # (3,3)
    t: np.ndarray  # (3,)
    scale: float


class RPE(NamedTuple):
    """Relative pose error per frame pair (i, i+delta)."""

    trans_m: np.ndarray  # (N-delta,) translation error (m)
    rot_deg: np.ndarray  # (N-delta,) rotation error (degrees)


def _poses(T, name: str) -> np.ndarray:
    T = finite_float64(T, "N 4 4", name, "poses")
    R = T[:, :3, :3]
    ortho = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max()
    bottom = np.abs(T[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max()
    det = np.linalg.det(R).min()
    if ortho > POSE_TOL or bottom > POSE_TOL or det < 0:
        raise ValueError(
            f"{name}: expected rigid 4×4 transforms (RᵀR = I, det R = +1, last row 0 0 0 1 within {POSE_TOL}),"
            f" got ‖RᵀR−I‖ {ortho:.2e}, last-row error {bottom:.2e}, min det {det:.3f}"
        )
    return T


def _pair(T_est, T_gt) -> tuple[np.ndarray, np.ndarray]:
    est, gt = _poses(T_est, "T_est"), _poses(T_gt, "T_gt")
    if est.shape != gt.shape:
        raise ValueError(f"T_est: expected as many poses as T_gt {gt.shape}, got {est.shape}")
    return est, gt


def umeyama_alignment(src: np.ndarray, dst: np.ndarray, with_scale: bool = False) -> Alignment:
    """Least-squares similarity (or rigid) transform taking src points to dst points (Umeyama 1991).

    Args:
        src, dst: (N,3) corresponding points.
        with_scale: estimate the scale (Sim(3)); else scale = 1 (SE(3)).

    Returns:
        Alignment with dst ≈ scale · R @ src + t; R is a proper rotation (det +1).
    """
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d  # (N,3)
    cov = xd.T @ xs / len(src)  # (3,3) Σ_dst,src
    U, D, Vt = np.linalg.svd(cov)
    Sg = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        Sg[2, 2] = -1.0  # reflection -> rotation (Umeyama eq. 39)
    R = U @ Sg @ Vt
    var_s = (xs**2).sum() / len(src)
    scale = float((D * np.diag(Sg)).sum() / var_s) if with_scale and var_s > 0 else 1.0
    t = mu_d - scale * R @ mu_s
    return Alignment(R, t, scale)


def ate_rmse(T_est, T_gt, sim3: bool = False) -> float:
    """Absolute trajectory error: RMSE (m) of camera positions after alignment.

    Args:
        T_est: (N,4,4) estimated camera-to-world poses; T_gt: (N,4,4) ground truth, same frames.
        sim3: align with a similarity (scale too) instead of a rigid transform.

    Returns:
        sqrt(mean_i ‖p_gt,i − (s R p_est,i + t)‖²) in metres.

    Example:
        >>> T = torch.eye(4).repeat(3, 1, 1); T[:, 0, 3] = torch.tensor([0., 1., 2.])
        >>> S = torch.eye(4); S[1, 3] = 5.0
        >>> round(ate_rmse(S @ T, T), 9)
        0.0
    """
    est, gt = _pair(T_est, T_gt)
    p_est, p_gt = est[:, :3, 3], gt[:, :3, 3]
    a = umeyama_alignment(p_est, p_gt, with_scale=sim3)
    aligned = a.scale * p_est @ a.R.T + a.t
    return float(np.sqrt(((aligned - p_gt) ** 2).sum(1).mean()))


def rotation_angle_deg(R: np.ndarray) -> np.ndarray:
    """Rotation angle (degrees) of (...,3,3) rotations, via atan2(|axis|, cos) — accurate near 0 and π."""
    R = np.asarray(R, np.float64)
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1) / 2
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    sin = np.linalg.norm(w, axis=-1) / 2
    return np.degrees(np.arctan2(sin, cos))


def rpe(T_est, T_gt, delta: int = 1) -> RPE:
    """Relative pose error over ``delta`` frames, per frame pair (needs no alignment).

    Args:
        T_est, T_gt: (N,4,4) camera-to-world poses of the same N frames.
        delta: frame offset, 1 <= delta < N.

    Returns:
        RPE(trans_m (N−δ,), rot_deg (N−δ,)).
    """
    est, gt = _pair(T_est, T_gt)
    N = est.shape[0]
    if not 1 <= delta < N:
        raise ValueError(f"delta: expected 1 <= delta < N = {N}, got {delta}")
    inv = np.linalg.inv
    rel_est = inv(est[:-delta]) @ est[delta:]  # (N-δ,4,4)
    rel_gt = inv(gt[:-delta]) @ gt[delta:]
    E = inv(rel_gt) @ rel_est
    return RPE(np.linalg.norm(E[:, :3, 3], axis=1), rotation_angle_deg(E[:, :3, :3]))


def rpe_rmse(T_est, T_gt, delta: int = 1) -> tuple[float, float]:
    """RMSE of :func:`rpe`'s translation (m) and rotation (degrees) errors."""
    e = rpe(T_est, T_gt, delta)
    return math.sqrt(float((e.trans_m**2).mean())), math.sqrt(float((e.rot_deg**2).mean()))
