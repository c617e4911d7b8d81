"""SSIM of DESIGN.md (Wang et al. 2004), batched in torch (re-exported as ``bench.ssim``).

Definition, matching scikit-image's
``structural_similarity(x, y, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
data_range=R, channel_axis=0)`` per image:

- local means/variances/covariance with an 11×11 separable Gaussian window, σ = 1.5 (skimage/scipy
  truncate 3.5 ⇒ radius int(3.5·1.5 + 0.5) = 5), weights normalised to sum 1;
- population (co)variances: σ_xy = E[xy] − E[x]E[y];
- S = (2μxμy + C1)(2σxy + C2) / ((μx² + μy² + C1)(σx² + σy² + C2)), C1 = (K1·R)², C2 = (K2·R)²,
  K1 = 0.01, K2 = 0.03;
- mean of S over the valid region — skimage filters with ``mode='reflect'`` and then crops the
  radius (5 px) from every border, so only windows lying wholly inside the image count; we use a
  "valid" convolution, which gives exactly those windows (output (H−10)×(W−10));
- mean over channels.

The maps of the benchmark are stored in [0, 1] (normals as (n+1)/2), so ``data_range`` is 1.0.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from method._check import check_shape

SIGMA = 1.5
"""Gaussian window standard deviation (px)."""
TRUNCATE = 3.5
"""Window half-width in units of σ, as scikit-image sets it for ``gaussian_weights=True``."""
RADIUS = int(TRUNCATE * SIGMA + 0.5)
"""Window radius (px) = 5, so the window is 11×11 (scipy.ndimage's rounding)."""
WIN_SIZE = 2 * RADIUS + 1
K1 = 0.01
K2 = 0.03
RANGE_TOL = 1e-6
"""Values may leave [0, data_range] by this fraction of data_range (rounding of e.g. (n+1)/2) before we reject them."""


def gaussian_window(dtype: torch.dtype, device: torch.device | str) -> torch.Tensor:
    """The 1-D window (WIN_SIZE,), as scipy.ndimage's ``_gaussian_kernel1d``: exp(−x²/2σ²), normalised to sum 1."""
    x = torch.arange(-RADIUS, RADIUS + 1, dtype=torch.float64)
    w = torch.exp(-0.5 * (x / SIGMA) ** 2)
    return (w / w.sum()).to(dtype=dtype, device=device)


def _filter(x: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Separable valid Gaussian filter of (N,1,H,W) → (N,1,H−2r,W−2r)."""
    x = F.conv2d(x, w.view(1, 1, 1, -1))  # (N,1,H,W-2r)
    return F.conv2d(x, w.view(1, 1, -1, 1))  # (N,1,H-2r,W-2r)


def ssim_map(x: torch.Tensor, y: torch.Tensor, data_range: float = 1.0) -> torch.Tensor:
    """Per-pixel SSIM over the valid region.

    Args:
        x, y: images (B,C,H,W) with values in [0, data_range], H, W >= 11; same shape, dtype and device.
        data_range: R, the span of the value range (1.0 for the benchmark's maps).

    Returns:
        (B,C,H−10,W−10) SSIM of each window that lies wholly inside the image (differentiable).
    """
    check_shape(x, "B C H W", "x")
    if y.shape != x.shape:
        raise ValueError(f"y: expected the shape of x {tuple(x.shape)}, got {tuple(y.shape)}")
    if y.dtype != x.dtype or y.device != x.device:
        raise ValueError(f"y: expected dtype/device {x.dtype}/{x.device} (as x), got {y.dtype}/{y.device}")
    B, C, H, W = x.shape
    if H < WIN_SIZE or W < WIN_SIZE:
        raise ValueError(f"x: SSIM needs images of at least {WIN_SIZE}×{WIN_SIZE} px (its window), got {H}×{W}")
    if not (data_range > 0 and math.isfinite(data_range)):
        raise ValueError(f"data_range: expected a positive finite number, got {data_range}")
    tol = RANGE_TOL * data_range
    for name, img in (("x", x), ("y", y)):
        with torch.no_grad():
            lo, hi = img.min().item(), img.max().item()
        if not (lo >= -tol and hi <= data_range + tol):  # also catches NaN
            raise ValueError(f"{name}: expected values in [0, {data_range}] (data_range), got min {lo}, max {hi}")
    w = gaussian_window(x.dtype, x.device)
    # Centre each image channel on its global mean before forming E[x²] − E[x]²: (co)variances do not
    # change, and the cancellation shrinks (float32 on a constant image: exactly 0, not ~1e-8 noise
    # that is 1e-4 of C2).
    mx = x.mean(dim=(2, 3), keepdim=True).detach()  # (B,C,1,1)
    my = y.mean(dim=(2, 3), keepdim=True).detach()
    xs = (x - mx).reshape(B * C, 1, H, W)
    ys = (y - my).reshape(B * C, 1, H, W)
    stacked = torch.cat([xs, ys, xs * xs, ys * ys, xs * ys], 0)  # (5BC,1,H,W)
    m_x, m_y, e_xx, e_yy, e_xy = _filter(stacked, w).split(B * C, 0)
    var_x = e_xx - m_x * m_x  # population variance (use_sample_covariance=False)
    var_y = e_yy - m_y * m_y
    cov_xy = e_xy - m_x * m_y
    mu_x = m_x + mx.reshape(B * C, 1, 1, 1)  # (BC,1,H-2r,W-2r) local means of the uncentred images
    mu_y = m_y + my.reshape(B * C, 1, 1, 1)
    c1 = (K1 * data_range) ** 2
    c2 = (K2 * data_range) ** 2
    s = ((2 * mu_x * mu_y + c1) * (2 * cov_xy + c2)) / ((mu_x**2 + mu_y**2 + c1) * (var_x + var_y + c2))
    return s.reshape(B, C, H - 2 * RADIUS, W - 2 * RADIUS)


def ssim(x: torch.Tensor, y: torch.Tensor, data_range: float = 1.0) -> torch.Tensor:
    """Mean SSIM per image (DESIGN.md): valid-region mean, then channel mean.

    Args:
        x, y: images (B,C,H,W), values in [0, data_range], H, W >= 11.
        data_range: span of the value range; 1.0 for maps stored in [0, 1] (normals as (n+1)/2).

    Returns:
        (B,) SSIM in [−1, 1], dtype/device of x; 1 for identical images.

    Raises:
        ValueError: mismatched shapes/dtypes, images smaller than the window, values outside [0, data_range].

    Example:
        >>> x = torch.rand(2, 3, 16, 16, dtype=torch.float64)
        >>> ssim(x, x)
        tensor([1., 1.], dtype=torch.float64)
    """
    return ssim_map(x, y, data_range).mean(dim=(2, 3)).mean(dim=1)
