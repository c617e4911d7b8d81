"""Camera geometry: projection, the z-buffer (fusion, odometry, splatting), vertex/normal maps and SE(3)."""

from __future__ import annotations

import importlib

from method.geometry.projection import broadcast_K, pixel_grid, pixel_rays, project_points, unproject_depth
from method.geometry.vertex_normal import normal_map, vertex_map
from method.geometry.zbuffer import pixel_index, splat_points, zbuffer

_SE3 = ("hat", "vee", "se3_exp", "se3_log", "se3_inverse", "transform_points")

__all__ = ["broadcast_K", "pixel_grid", "pixel_rays", "project_points", "unproject_depth", "normal_map",
           "vertex_map", "pixel_index", "zbuffer", "splat_points", *_SE3]


def __getattr__(name: str):
    if name in _SE3:  # loaded on first use: method.geometry.se3 is written alongside
        return getattr(importlib.import_module("method.geometry.se3"), name)
    raise AttributeError(f"module 'method.geometry' has no attribute {name!r}")
