"""Camera conventions shared by the spec, the Blender backend and the worker (pure numpy, no bpy).

Convention (DESIGN.md): OpenCV camera — x right, y down, z forward; ``T_world_cam`` (4, 4) maps
camera points to world points (camera-to-world); ``depth`` is the distance along the optical axis (z).
Pixel (col, row) has its centre at (col, row), so an unshifted Blender camera has
``cx = W/2 - 0.5``, ``cy = H/2 - 0.5`` (Blender's image plane spans [0, W] with centres at +0.5).

:class:`CameraSpec` is a room spec's camera: lens, sensor and one pose per stored frame.

Blender's camera looks down its local -z with +y up, i.e. ``T_world_cam = matrix_world @ diag(1, -1, -1, 1)``
(checked on bpy 5.0.1: back-projected depth lands on the room's planes,
tests/generator/render/test_blender_room.py::test_shell_pixels_on_room_planes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from generator.spec.base import Mat4

#: Flips Blender's camera axes (x right, y up, z backward) to OpenCV's (x right, y down, z forward).
#: Its own inverse.
CV_FROM_BLENDER = np.diag([1.0, -1.0, -1.0, 1.0])


def intrinsics(lens_mm: float, sensor_width_mm: float, width: int, height: int) -> np.ndarray:
    """OpenCV intrinsics K (3, 3) of a Blender camera with ``sensor_fit='HORIZONTAL'``, square pixels, no shift.

    Args:
        lens_mm: focal length in mm.
        sensor_width_mm: sensor width in mm (fitted to the image width).
        width, height: image size in pixels.

    Returns:
        ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` in pixels, ``fx = fy = lens/sensor_width·W``,
        ``cx = W/2 - 0.5``, ``cy = H/2 - 0.5`` (integer pixel centres).

    Example:
        >>> intrinsics(50.0, 36.0, 64, 48)[0].round(3).tolist()
        [88.889, 0.0, 31.5]
    """
    if lens_mm <= 0 or sensor_width_mm <= 0 or width < 1 or height < 1:
        raise ValueError(
            f"camera: expected lens_mm > 0, sensor_width_mm > 0, width/height >= 1, got "
            f"{lens_mm}, {sensor_width_mm}, {width}x{height}"
        )
    f = lens_mm / sensor_width_mm * width
    return np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])


def blender_matrix_world(T_world_cam: np.ndarray) -> np.ndarray:
    """Blender camera ``matrix_world`` (4, 4) for an OpenCV camera-to-world pose ``T_world_cam`` (4, 4)."""
    return np.asarray(T_world_cam, dtype=np.float64) @ CV_FROM_BLENDER


def normals_world_to_cam(normals_world: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Rotate world-space normals (..., 3) into the OpenCV camera frame: ``n_cam = R_world_cam^T n_world``.

    Zero vectors (background) stay zero; others are renormalised to unit length in float64 (Blender's
    normal pass is float32 and unit to ~1e-7).
    """
    R = np.asarray(T_world_cam, dtype=np.float64)[:3, :3]
    n = np.asarray(normals_world, dtype=np.float64) @ R  # (..., 3): row vectors, n_cam^T = n_world^T R
    norm = np.linalg.norm(n, axis=-1, keepdims=True)  # (..., 1)
    return np.where(norm > 0.5, n / np.maximum(norm, 1e-12), 0.0)


@dataclass(frozen=True)
class CameraSpec:
    lens_mm: float
    sensor_width_mm: float
    """Sensor fit horizontal: fx = lens_mm / sensor_width_mm * width (pixels)."""
    T_world_cam: tuple[Mat4, ...]
    """One OpenCV camera-to-world pose per stored frame."""
    path_rate_hz: float = 30.0
    """Sampling rate of the handheld camera path the poses come from (Hz)."""
    stride: int = 1
    """The dataset stores every stride-th pose of that path: frame i is at time i * stride / path_rate_hz (s)."""

    def K(self, width: int, height: int) -> list[list[float]]:
        """3x3 OpenCV intrinsics (pixel centres at integer coordinates, DESIGN.md):
        ``generator.spec.camera.intrinsics``."""
        return intrinsics(self.lens_mm, self.sensor_width_mm, width, height).tolist()
