"""SE(3) exponential and logarithm, rigid transforms of point sets; batched and differentiable.

Convention:
    A twist is ``xi = [v, ω]`` (translation part first, then rotation), shape (..., 6). ``se3_exp(xi)``
    returns the 4×4 homogeneous matrix ``exp([ω]× v; 0 0)`` with column vectors, so ``T @ [p; 1]`` maps
    points of the source frame into the target frame (``T_world_cam`` maps ``points_cam`` to
    ``points_world``). ``se3_log`` is its inverse for rotation angles θ ∈ [0, π].

    R = I + A [ω]× + B [ω]×²,  V = I + B [ω]× + C [ω]×²,  t = V v,
    A = sin θ/θ,  B = (1 − cos θ)/θ²,  C = (θ − sin θ)/θ³,  θ = |ω|.

Numerics (the one place where the branch points are defined):
    * Below ``θ² < SMALL_ANGLE_SQ[dtype]`` the coefficients come from their Taylor series (through θ⁴).
      The thresholds balance the truncation error of the series against the cancellation of the
      closed forms; both branches are evaluated on safe inputs so that ``torch.where`` never
      propagates a NaN gradient (gradients at exactly the identity are finite and exact).
    * B uses 2 sin²(θ/2)/θ² (no cancellation of 1 − cos θ).
    * The log takes θ = atan2(|vee(R − Rᵀ)|/2, (tr R − 1)/2), accurate at 0 and at π (for
      sin² θ < ``LOG_SMALL_SIN_SQ`` the ratio θ/sin θ comes from its series). Beyond
      ``cos θ < NEAR_PI_COS`` the axis is read from the symmetric part (R + Rᵀ)/2 − cos θ·I =
      (1 − cos θ) k kᵀ, its sign from the antisymmetric part; at exactly θ = π either sign is a valid
      logarithm.
"""

from __future__ import annotations

import torch

from method._check import check_shape

__all__ = ["SMALL_ANGLE_SQ", "LOG_SMALL_SIN_SQ", "NEAR_PI_COS", "hat", "vee", "se3_exp", "se3_log", "se3_inverse",
           "transform_points"]

SMALL_ANGLE_SQ = {torch.float16: 1e-1, torch.bfloat16: 1e-1, torch.float32: 1e-1, torch.float64: 1e-3}
"""θ² below which the Taylor branch is used, per dtype (float32: θ < 0.32 rad, float64: θ < 0.032 rad)."""

LOG_SMALL_SIN_SQ = 1e-6
"""sin² θ below which the log uses the series of θ/sin θ (its truncation error, 5/112·sin⁶θ, is < 1e-19)."""

NEAR_PI_COS = -0.9
"""cos θ below which (θ > 2.69 rad) the log reads the rotation axis from the symmetric part of R."""


def _small(dtype: torch.dtype) -> float:
    return SMALL_ANGLE_SQ.get(dtype, 1e-3)


def hat(w: torch.Tensor) -> torch.Tensor:
    """Skew-symmetric matrix [w]× with [w]× u = w × u.

    Args:
        w: (..., 3).

    Returns:
        (..., 3, 3).

    Example:
        >>> hat(torch.tensor([0.0, 0.0, 1.0])) @ torch.tensor([1.0, 0.0, 0.0])
        tensor([0., 1., 0.])
    """
    x, y, z = w.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack([o, -z, y, z, o, -x, -y, x, o], dim=-1).reshape(*w.shape[:-1], 3, 3)


def vee(m: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`hat` applied to the antisymmetric part: (m − mᵀ)/2 → (..., 3)."""
    return 0.5 * torch.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], dim=-1
    )


def _exp_coefficients(theta_sq: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A, B, C of the module docstring as functions of θ² (shape (...,))."""
    small = theta_sq < _small(theta_sq.dtype)
    t2 = torch.where(small, theta_sq, torch.zeros_like(theta_sq))  # series input, stays small
    t4 = t2 * t2
    a_s = 1.0 - t2 / 6.0 + t4 / 120.0
    b_s = 0.5 - t2 / 24.0 + t4 / 720.0
    c_s = 1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0
    th_sq = torch.where(small, torch.ones_like(theta_sq), theta_sq)  # closed-form input, never 0
    th = th_sq.sqrt()
    s = torch.sin(th)
    a_c = s / th
    b_c = 2.0 * torch.sin(0.5 * th) ** 2 / th_sq
    c_c = (th - s) / (th_sq * th)
    return torch.where(small, a_s, a_c), torch.where(small, b_s, b_c), torch.where(small, c_s, c_c)


def se3_exp(xi: torch.Tensor) -> torch.Tensor:
    """Exponential map se(3) → SE(3).

    Args:
        xi: twists (..., 6) = [v (m), ω (rad, axis·angle)].

    Returns:
        T: (..., 4, 4) homogeneous transforms, same dtype/device as ``xi``.

    Example:
        >>> T = se3_exp(torch.tensor([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        >>> T[:3, 3]
        tensor([1., 0., 0.])
    """
    check_shape(xi, "* 6", "xi")
    v, w = xi[..., :3], xi[..., 3:]
    theta_sq = (w * w).sum(-1)
    a, b, c = _exp_coefficients(theta_sq)
    W = hat(w)
    W2 = W @ W
    eye = torch.eye(3, dtype=xi.dtype, device=xi.device).expand(W.shape)
    R = eye + a[..., None, None] * W + b[..., None, None] * W2
    V = eye + b[..., None, None] * W + c[..., None, None] * W2
    t = (V @ v[..., None])[..., 0]
    top = torch.cat([R, t[..., None]], dim=-1)  # (..., 3, 4)
    bottom = torch.zeros(*xi.shape[:-1], 1, 4, dtype=xi.dtype, device=xi.device)
    bottom[..., 0, 3] = 1.0
    return torch.cat([top, bottom], dim=-2)


def _so3_log(R: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) → axis·angle (..., 3), θ ∈ [0, π]."""
    s_vec = vee(R)  # sin θ · k
    ssq = (s_vec * s_vec).sum(-1)  # sin² θ
    cos_t = 0.5 * (R[..., 0, 0] + R[..., 1, 1] + R[..., 2, 2] - 1.0)
    small = (ssq < LOG_SMALL_SIN_SQ) & (cos_t > 0)
    near_pi = cos_t < NEAR_PI_COS
    regular = ~small & ~near_pi
    # Small angles: θ / sin θ = asin(s)/s = 1 + s²/6 + 3s⁴/40 + O(s⁶), no square root of sin² θ.
    s2 = torch.where(small, ssq, torch.zeros_like(ssq))
    ratio_small = 1.0 + s2 / 6.0 + 3.0 * s2 * s2 / 40.0
    # Regular: θ = atan2(sin θ, cos θ), ω = θ / sin θ · s_vec.
    sin_r = torch.where(regular, ssq, torch.ones_like(ssq)).sqrt()
    ratio_regular = torch.atan2(sin_r, torch.where(regular, cos_t, torch.zeros_like(cos_t))) / sin_r
    ratio = torch.where(small, ratio_small, ratio_regular)
    w_regular = ratio[..., None] * s_vec
    # Near π: (R + Rᵀ)/2 − cos θ I = (1 − cos θ) k kᵀ; take the column of the largest diagonal.
    theta_pi = torch.atan2(ssq.clamp_min(1e-30).sqrt(), cos_t)
    eye = torch.eye(3, dtype=R.dtype, device=R.device)
    one_minus_cos = torch.where(near_pi, 1.0 - cos_t, torch.ones_like(cos_t))
    kk = (0.5 * (R + R.transpose(-1, -2)) - cos_t[..., None, None] * eye) / one_minus_cos[..., None, None]
    diag = torch.diagonal(kk, dim1=-2, dim2=-1)  # (..., 3)
    j = diag.argmax(-1, keepdim=True)  # (..., 1)
    col = torch.gather(kk, -1, j[..., None].expand(*kk.shape[:-1], 1))[..., 0]  # (..., 3)
    k = col / torch.gather(diag, -1, j).clamp_min(1e-12).sqrt()
    sign = torch.where((k * s_vec).sum(-1) < 0, -torch.ones_like(cos_t), torch.ones_like(cos_t))
    w_pi = (sign * theta_pi)[..., None] * k
    return torch.where(near_pi[..., None], w_pi, w_regular)


def se3_log(T: torch.Tensor) -> torch.Tensor:
    """Logarithm SE(3) → se(3), the inverse of :func:`se3_exp` for θ ∈ [0, π].

    Args:
        T: (..., 4, 4) rigid transforms (the last row is ignored).

    Returns:
        xi: (..., 6) = [v, ω].

    Example:
        >>> xi = torch.tensor([0.1, -0.2, 0.3, 0.4, 0.5, -0.6], dtype=torch.float64)
        >>> torch.allclose(se3_log(se3_exp(xi)), xi)
        True
    """
    check_shape(T, "* 4 4", "T")
    R, t = T[..., :3, :3], T[..., :3, 3]
    w = _so3_log(R)
    theta_sq = (w * w).sum(-1)
    # V⁻¹ = I − ½[ω]× + D [ω]×²,  D = (1 − (θ/2) cot(θ/2)) / θ².
    small = theta_sq < _small(T.dtype)
    t2 = torch.where(small, theta_sq, torch.zeros_like(theta_sq))
    d_s = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    th_sq = torch.where(small, torch.ones_like(theta_sq), theta_sq)
    half = 0.5 * th_sq.sqrt()
    d_c = (1.0 - half * torch.cos(half) / torch.sin(half)) / th_sq
    d = torch.where(small, d_s, d_c)
    W = hat(w)
    eye = torch.eye(3, dtype=T.dtype, device=T.device).expand(W.shape)
    V_inv = eye - 0.5 * W + d[..., None, None] * (W @ W)
    v = (V_inv @ t[..., None])[..., 0]
    return torch.cat([v, w], dim=-1)


def se3_inverse(T: torch.Tensor) -> torch.Tensor:
    """Inverse of rigid transforms (..., 4, 4): ``T_b_a`` from ``T_a_b`` (uses Rᵀ, no matrix inverse)."""
    check_shape(T, "* 4 4", "T")
    Rt = T[..., :3, :3].transpose(-1, -2)
    t = -(Rt @ T[..., :3, 3:4])
    return torch.cat([torch.cat([Rt, t], dim=-1), T[..., 3:4, :]], dim=-2)


def transform_points(T: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Apply rigid transforms to point sets: ``points_b = R points_a + t`` for ``T = T_b_a``.

    Args:
        T: (..., 4, 4), broadcast against the leading dims of ``points``.
        points: (..., N, 3) in frame a.

    Returns:
        (..., N, 3) in frame b.

    Example:
        >>> T = se3_exp(torch.tensor([0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))
        >>> transform_points(T, torch.zeros(2, 3))
        tensor([[0., 0., 1.],
                [0., 0., 1.]])
    """
    check_shape(T, "* 4 4", "T")
    check_shape(points, "* N 3", "points")
    R = T[..., :3, :3]
    t = T[..., None, :3, 3]  # (..., 1, 3)
    return points @ R.transpose(-1, -2) + t
