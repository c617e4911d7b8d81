"""The public SSIM of DESIGN.md (``bench.ssim``): method's own :mod:`method.metrics.ssim`, re-exported."""

from method.metrics.ssim import K1, K2, RADIUS, RANGE_TOL, SIGMA, TRUNCATE, WIN_SIZE, gaussian_window, ssim, ssim_map

__all__ = ["K1", "K2", "RADIUS", "RANGE_TOL", "SIGMA", "TRUNCATE", "WIN_SIZE", "gaussian_window", "ssim", "ssim_map"]
