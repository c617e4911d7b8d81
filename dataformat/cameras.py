"""cameras.json: the intrinsics and poses of a room scene's frames.

Convention (DESIGN.md): OpenCV camera (x right, y down, z forward); ``K = [[fx, 0, cx], [0, fy, cy],
[0, 0, 1]]`` in pixels with pixel (col, row) centred at (col, row); ``T_world_cam`` (4, 4) maps camera
points to world points (camera-to-world), one per frame; depth in the EXRs is z along the optical axis.

File::

    {"width": W, "height": H, "K": [[...], [...], [...]], "T_world_cam": [[[...] x4] per frame],
     "convention": "<the sentence of CONVENTION>"}
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataformat.atomic import atomic_write_json

__all__ = ["CONVENTION", "Cameras", "cameras_dict", "read_cameras", "write_cameras"]

CONVENTION = ("OpenCV (x right, y down, z forward); T_world_cam maps camera to world; "
              "pixel (col,row) centre at (col,row); depth = z along the optical axis")


@dataclass(frozen=True)
class Cameras:
    """The cameras of one scene: ``K`` (3, 3) float64, ``T_world_cam`` (N, 4, 4) float64, image size (px)."""

    width: int
    height: int
    K: np.ndarray
    T_world_cam: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.T_world_cam.shape[0])


def cameras_dict(width: int, height: int, K, T_world_cam) -> dict:
    """The JSON object of cameras.json (validated: K (3, 3), T_world_cam (N, 4, 4), finite)."""
    cams = _validated("cameras", {"width": width, "height": height, "K": np.asarray(K, dtype=np.float64).tolist(),
                                  "T_world_cam": np.asarray(T_world_cam, dtype=np.float64).tolist()})
    return {"width": cams.width, "height": cams.height, "K": cams.K.tolist(), "T_world_cam": cams.T_world_cam.tolist(),
            "convention": CONVENTION}


def write_cameras(path: str | os.PathLike, width: int, height: int, K, T_world_cam) -> None:
    """Write cameras.json atomically."""
    atomic_write_json(path, cameras_dict(width, height, K, T_world_cam), indent=1)


def read_cameras(path: str | os.PathLike) -> Cameras:
    """Read and validate cameras.json; errors name the file and the field.

    Example:
        >>> import tempfile
        >>> p = Path(tempfile.mkdtemp()) / "cameras.json"
        >>> write_cameras(p, 64, 48, [[50, 0, 31.5], [0, 50, 23.5], [0, 0, 1]], [np.eye(4)] * 2)
        >>> c = read_cameras(p); c.num_frames, c.K[0, 2]
        (2, 31.5)
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no cameras.json (a room scene needs one)")
    try:
        obj = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from e
    return _validated(str(path), obj)


def _validated(where: str, obj) -> Cameras:
    if not isinstance(obj, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(obj).__name__}")
    for key in ("width", "height", "K", "T_world_cam"):
        if key not in obj:
            raise ValueError(f"{where}: field {key!r} is missing")
    w, h = obj["width"], obj["height"]
    if not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in (w, h)):
        raise ValueError(f"{where}: width, height = {w!r}, {h!r}: expected integers >= 1")
    try:
        K = np.asarray(obj["K"], dtype=np.float64)
        T = np.asarray(obj["T_world_cam"], dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: K / T_world_cam: expected numbers ({e})") from e
    if K.shape != (3, 3) or not np.isfinite(K).all() or K[2].tolist() != [0.0, 0.0, 1.0]:
        raise ValueError(f"{where}: K: expected a finite 3x3 [[fx,0,cx],[0,fy,cy],[0,0,1]], got {obj['K']!r}")
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(T) == 0 or not np.isfinite(T).all():
        raise ValueError(f"{where}: T_world_cam: expected a non-empty list of finite 4x4 poses, got shape {T.shape}")
    return Cameras(width=w, height=h, K=K, T_world_cam=T)
