"""Benchmark metrics: SSIM (DESIGN.md), map RMSE, point splatting, trajectories, map quality."""

from bench.metrics.mapquality import MapQuality, accuracy_completeness
from bench.metrics.maps import MAP_NAMES, map_ssim, rmse, to_unit_range
from bench.metrics.splat import splat_points, splat_rmse
from bench.metrics.ssim import ssim, ssim_map
from bench.metrics.trajectory import RPE, Alignment, ate_rmse, rpe, rpe_rmse, umeyama_alignment

__all__ = [
    "RPE",
    "Alignment",
    "MAP_NAMES",
    "MapQuality",
    "accuracy_completeness",
    "ate_rmse",
    "map_ssim",
    "rmse",
    "rpe",
    "rpe_rmse",
    "splat_points",
    "splat_rmse",
    "ssim",
    "ssim_map",
    "to_unit_range",
    "umeyama_alignment",
]
