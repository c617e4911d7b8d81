"""Per-map metrics (RMSE, per-map SSIM): method's :mod:`method.metrics.maps`, re-exported for the tracks."""

from method.metrics.maps import MAP_NAMES, map_ssim, rmse, to_unit_range

__all__ = ["MAP_NAMES", "map_ssim", "rmse", "to_unit_range"]
