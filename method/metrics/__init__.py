"""Metrics a method needs: SSIM (DESIGN.md), per-map SSIM and RMSE, and intervals over seeds and swatches."""

from method.metrics.intervals import Interval, crossed_interval, holm, p_value, seed_interval, verdict
from method.metrics.maps import MAP_NAMES, map_errors, map_ssim, normal_angle_deg, rmse, srgb_encode, to_unit_range
from method.metrics.ssim import ssim, ssim_map

__all__ = ["Interval", "MAP_NAMES", "crossed_interval", "holm", "map_errors", "map_ssim", "normal_angle_deg",
           "p_value", "rmse", "seed_interval", "srgb_encode", "ssim", "ssim_map", "to_unit_range", "verdict"]
