"""Odometry: point-to-plane ICP with Levenberg–Marquardt and its differentiable ∇LM variant.

``make_odometry("icp" | "gradicp", **options)`` returns an object with
``odom(live: LiveFrame, target: OdometryTarget, T_world_cam_init (B,4,4)) -> OdometryResult``
(COMMON.md interface 7). Options are the fields of :class:`ICPOptions` / :class:`GradICPOptions`.
Ground-truth odometry ("gt") is handled by PointFusion itself.
"""

from __future__ import annotations

from method.odometry.base import LiveFrame, Odometry, OdometryResult, OdometryTarget
from method.odometry.gradicp import GradICPOdometry, GradICPOptions, soft_lm_update
from method.odometry.icp import ICPOdometry, ICPOptions
from method.odometry.nn import VoxelGridNN, nearest_brute

__all__ = ["make_odometry", "LiveFrame", "OdometryTarget", "OdometryResult", "Odometry", "ICPOdometry",
           "ICPOptions", "GradICPOdometry", "GradICPOptions", "soft_lm_update", "VoxelGridNN", "nearest_brute"]

_ODOMETRY = {"icp": ICPOdometry, "gradicp": GradICPOdometry}


def make_odometry(name: str, **options) -> Odometry:
    """Build an odometry by name ("icp" or "gradicp"); unknown names or options raise ``ValueError``/``TypeError``.

    Example:
        >>> odom = make_odometry("icp", iterations=10, downsample=2)
        >>> odom.options.iterations
        10
    """
    if name not in _ODOMETRY:
        raise ValueError(f"odometry name: expected one of {sorted(_ODOMETRY)}, got {name!r}")
    return _ODOMETRY[name](**options)
