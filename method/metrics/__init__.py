"""Metrics a method needs: SSIM (DESIGN.md), per-map SSIM and RMSE, and intervals over seeds and swatches."""

from method.metrics.intervals import Interval, crossed_interval, seed_interval, verdict
from method.metrics.maps import MAP_NAMES, map_ssim, rmse, to_unit_range
from method.metrics.ssim import ssim, ssim_map

__all__ = ["Interval", "MAP_NAMES", "crossed_interval", "map_ssim", "rmse", "seed_interval", "ssim", "ssim_map",
           "to_unit_range", "verdict"]
