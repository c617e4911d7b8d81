"""The odometry interface (COMMON.md interface 7): what an odometry gets and what it returns.

Frames and directions:
    ``LiveFrame`` holds the live frame in its own camera frame (OpenCV: x right, y down, z forward),
    ``OdometryTarget`` holds world-frame points (the map for frame-to-model tracking, or the previous
    frame's points for frame-to-frame). An odometry estimates ``T_world_cam`` of the live frame: the
    transform that maps the live ``points_cam`` onto the target's ``points_world``.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import torch

from method._check import check_same_device_dtype, check_shape
from method.geometry.se3 import transform_points

__all__ = ["LiveFrame", "OdometryTarget", "OdometryResult", "Odometry"]


@dataclasses.dataclass(frozen=True)
class LiveFrame:
    """The frame to track.

    Attributes:
        vertex_map_cam: (B, H, W, 3) camera-frame points (m); anything at invalid pixels.
        normal_map_cam: (B, H, W, 3) unit camera-frame normals; anything at invalid pixels.
        valid: (B, H, W) bool, pixels with a point and a normal.
        K: (B, 3, 3) intrinsics (OpenCV, integer pixel centres).
        intensity: (B, H, W) per-pixel intensity (``method.odometry.color.luminance`` of linear colour), or None;
            needed by the colour term (``color_weight`` > 0).
    """

    vertex_map_cam: torch.Tensor
    normal_map_cam: torch.Tensor
    valid: torch.Tensor
    K: torch.Tensor
    intensity: torch.Tensor | None = None

    def __post_init__(self):
        check_shape(self.vertex_map_cam, "B H W 3", "vertex_map_cam")
        B, H, W, _ = self.vertex_map_cam.shape
        check_shape(self.normal_map_cam, f"{B} {H} {W} 3", "normal_map_cam")
        check_shape(self.valid, f"{B} {H} {W}", "valid")
        check_shape(self.K, f"{B} 3 3", "K")
        check_same_device_dtype("vertex_map_cam", self.vertex_map_cam, "normal_map_cam", self.normal_map_cam)
        check_same_device_dtype("vertex_map_cam", self.vertex_map_cam, "K", self.K)
        if self.valid.dtype != torch.bool:
            raise ValueError(f"valid: expected dtype torch.bool, got {self.valid.dtype}")
        if self.intensity is not None:
            check_shape(self.intensity, f"{B} {H} {W}", "intensity")
            check_same_device_dtype("vertex_map_cam", self.vertex_map_cam, "intensity", self.intensity)

    @property
    def shape(self) -> tuple[int, int, int]:
        """(B, H, W)."""
        return tuple(self.valid.shape)

    def select(self, idx: torch.Tensor) -> LiveFrame:
        """The batch elements ``idx`` (long (k,))."""
        return LiveFrame(self.vertex_map_cam[idx], self.normal_map_cam[idx], self.valid[idx], self.K[idx],
                         None if self.intensity is None else self.intensity[idx])


@dataclasses.dataclass(frozen=True)
class OdometryTarget:
    """What the live frame is aligned to, in world coordinates.

    Attributes:
        points_world: (B, M, 3) points (m).
        normals_world: (B, M, 3) unit normals.
        valid: (B, M) bool; padded entries are False.
        intensity: (B, M) per-point intensity, or None (as ``LiveFrame.intensity``).
    """

    points_world: torch.Tensor
    normals_world: torch.Tensor
    valid: torch.Tensor
    intensity: torch.Tensor | None = None

    def __post_init__(self):
        check_shape(self.points_world, "B M 3", "points_world")
        B, M, _ = self.points_world.shape
        check_shape(self.normals_world, f"{B} {M} 3", "normals_world")
        check_shape(self.valid, f"{B} {M}", "valid")
        check_same_device_dtype("points_world", self.points_world, "normals_world", self.normals_world)
        if self.valid.dtype != torch.bool:
            raise ValueError(f"valid: expected dtype torch.bool, got {self.valid.dtype}")
        if self.intensity is not None:
            check_shape(self.intensity, f"{B} {M}", "intensity")
            check_same_device_dtype("points_world", self.points_world, "intensity", self.intensity)

    def select(self, idx: torch.Tensor) -> OdometryTarget:
        """The batch elements ``idx`` (long (k,))."""
        return OdometryTarget(self.points_world[idx], self.normals_world[idx], self.valid[idx],
                              None if self.intensity is None else self.intensity[idx])

    @classmethod
    def from_frame(cls, frame: LiveFrame, T_world_cam: torch.Tensor) -> OdometryTarget:
        """Frame-to-frame target: every pixel of ``frame`` (B, H·W points, with its intensities if any) moved to
        the world by ``T_world_cam`` (B, 4, 4)."""
        check_shape(T_world_cam, f"{frame.shape[0]} 4 4", "T_world_cam")
        B = frame.shape[0]
        p = transform_points(T_world_cam, frame.vertex_map_cam.reshape(B, -1, 3))  # (B, H*W, 3)
        n = frame.normal_map_cam.reshape(B, -1, 3) @ T_world_cam[:, :3, :3].transpose(-1, -2)
        i = None if frame.intensity is None else frame.intensity.reshape(B, -1)
        return cls(p, n, frame.valid.reshape(B, -1), i)


@dataclasses.dataclass(frozen=True)
class OdometryResult:
    """Outcome of one tracking call.

    Attributes:
        T_world_cam: (B, 4, 4) estimated live camera-to-world pose (the initial pose where nothing helped).
        failed: (B,) bool; True where the estimate must not be trusted (see ``reason``).
        reason: one string per batch element, "" where not failed.
        iterations: iterations run (the largest over the batch).
        residual: (B,) RMS point-to-plane residual (m) of the inlier pairs at the final estimate.
    """

    T_world_cam: torch.Tensor
    failed: torch.Tensor
    reason: list[str]
    iterations: int
    residual: torch.Tensor

    @property
    def no_overlap(self) -> torch.Tensor:
        """(B,) bool: failed for lack of pairs (``T_world_cam`` is then the initial pose). The other failure,
        "degenerate geometry", returns the bounded, regularised estimate: its constrained directions solved,
        the others kept near the start."""
        return torch.tensor([r.startswith("no overlap") for r in self.reason], device=self.failed.device)


class Odometry(Protocol):
    """``odom(live, target, T_world_cam_init (B,4,4)) -> OdometryResult``."""

    def __call__(self, live: LiveFrame, target: OdometryTarget, T_world_cam_init: torch.Tensor) -> OdometryResult:
        ...
