"""cameras.json: the intrinsics and poses of a room scene's frames.

Convention (DESIGN.md): OpenCV camera (x right, y down, z forward); ``K = [[fx, 0, cx], [0, fy, cy],
[0, 0, 1]]`` in pixels with pixel (col, row) centred at (col, row); ``T_world_cam`` (4, 4) maps camera
points to world points (camera-to-world), one per frame; depth in the EXRs is z along the optical axis.

File::

    {"width": W, "height": H, "K": [[...], [...], [...]], "T_world_cam": [[[...] x4] per frame],
     "convention": "<the sentence of CONVENTION>"}

The camera in a frame EXR's header (:func:`exr_camera_attributes`), so that compositors and other EXR
readers see it, in OpenEXR's own conventions (ImfStandardAttributes.h):

- ``worldToCamera`` (M44f): world points to OpenEXR's camera space, which is RenderMan's: left-handed,
  x right, y **up**, z along the viewing direction (points in front have z > 0). From our OpenCV camera
  (y down) that is a flip of y: ``diag(1, -1, 1) · T_cam_world``.
- ``worldToNDC`` (M44f): world points to RenderMan's NDC: x right, y down, (0, 0) the upper-left and
  (1, 1) the lower-right corner of the image (the outer pixel edges), so the centre of pixel (col, row)
  is at ``((col + 0.5) / W, (row + 0.5) / H)``. Multiply, divide by w, discard z; our z after the
  divide is 1/depth (m⁻¹), which keeps the matrix invertible.
- Imath matrices multiply **row** vectors from the left (``p' = [x y z 1] · M``, translation in the last
  row, then a divide by w: ``Matrix44::multVecMatrix``), so the file holds the transposes of our
  column-vector matrices.
- ``intrinsics`` (M33f, custom): our OpenCV K in pixels, pixel (col, row) centred at (col, row).

Stored as 32-bit floats (the standard's M44f): about 7 significant digits; cameras.json stays the exact
(float64) record, which :func:`exr_camera_problems` checks the header against.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dataformat.atomic import atomic_write_json

__all__ = [
    "CONVENTION",
    "EXR_CAMERA_ATTRIBUTES",
    "EXR_CAMERA_TOLERANCE",
    "Cameras",
    "cameras_dict",
    "cameras_from_exr_attributes",
    "exr_camera_attributes",
    "exr_camera_problems",
    "read_cameras",
    "write_cameras",
]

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


EXR_CAMERA_ATTRIBUTES = ("worldToCamera", "worldToNDC", "intrinsics")
"""The header attributes of a room frame's camera (module docstring)."""

_EXRCAM_FROM_CV = np.diag([1.0, -1.0, 1.0, 1.0])
"""OpenCV camera (y down) to OpenEXR's / RenderMan's camera (y up); its own inverse."""

EXR_CAMERA_TOLERANCE = 1e-6
"""Relative tolerance (of max(1, |value|)) when checking header matrices: float32 rounds to 6e-8 relative."""


def _cam_from_world(T_world_cam: np.ndarray) -> np.ndarray:
    """Inverse of a rigid camera-to-world pose, as ``[R^T, -R^T t]`` (exact, no general inverse)."""
    R, t = T_world_cam[:3, :3], T_world_cam[:3, 3]
    T = np.eye(4)
    T[:3, :3] = R.T
    T[:3, 3] = -R.T @ t
    return T


def _ndc_from_cam(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(4, 4) column-vector map of OpenCV camera points to homogeneous NDC (u·z, v·z, 1, z).

    u = (col + 0.5) / W with col = (fx·x + s·y)/z + cx (s = K[0, 1], 0 for our cameras); likewise v.
    """
    fx, s, cx = K[0]
    fy, cy = K[1, 1], K[1, 2]
    return np.array([[fx / width, s / width, (cx + 0.5) / width, 0.0],
                     [0.0, fy / height, (cy + 0.5) / height, 0.0],
                     [0.0, 0.0, 0.0, 1.0],
                     [0.0, 0.0, 1.0, 0.0]])


def exr_camera_attributes(K, T_world_cam, width: int, height: int) -> dict[str, np.ndarray]:
    """The header attributes of one room frame (module docstring): float32 arrays for ``write_exr``.

    Args:
        K: (3, 3) OpenCV intrinsics in pixels.
        T_world_cam: (4, 4) camera-to-world pose (OpenCV camera), rigid.
        width, height: image size in pixels (NDC spans it).

    Returns:
        ``{"worldToCamera": (4, 4), "worldToNDC": (4, 4), "intrinsics": (3, 3)}``, float32, the first two
        transposed for Imath's row vectors.

    Example:
        >>> K = np.array([[50.0, 0, 31.5], [0, 50.0, 23.5], [0, 0, 1]])
        >>> a = exr_camera_attributes(K, np.eye(4), 64, 48)
        >>> p = np.array([0.0, 0.0, 2.0, 1.0]) @ a["worldToNDC"]  # on the optical axis, 2 m ahead
        >>> (p[:2] / p[3]).tolist()  # the centre of pixel (31.5, 23.5): the image centre
        [0.5, 0.5]
    """
    K = np.asarray(K, dtype=np.float64)
    T = np.asarray(T_world_cam, dtype=np.float64)
    if K.shape != (3, 3) or T.shape != (4, 4):
        raise ValueError(f"exr_camera_attributes: expected K (3, 3) and T_world_cam (4, 4), got {K.shape}, {T.shape}")
    T_cam_world = _cam_from_world(T)
    return {  # C order: the OpenEXR binding ignores strides (dataformat.exr.write_exr copies too)
        "worldToCamera": np.ascontiguousarray((_EXRCAM_FROM_CV @ T_cam_world).T, dtype=np.float32),
        "worldToNDC": np.ascontiguousarray((_ndc_from_cam(K, width, height) @ T_cam_world).T, dtype=np.float32),
        "intrinsics": np.ascontiguousarray(K, dtype=np.float32),
    }


def cameras_from_exr_attributes(attributes: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(K (3, 3), T_world_cam (4, 4))``, float64, back from a header's ``intrinsics`` and ``worldToCamera``.

    Accurate to the header's float32 (about 1e-7 relative). Raises ``KeyError`` naming a missing attribute.
    """
    missing = [k for k in ("worldToCamera", "intrinsics") if k not in attributes]
    if missing:
        raise KeyError(f"EXR header lacks the camera attribute(s) {missing}")
    C = np.asarray(attributes["worldToCamera"], dtype=np.float64).T  # column-vector form
    T_cam_world = _EXRCAM_FROM_CV @ C
    return np.asarray(attributes["intrinsics"], dtype=np.float64), _cam_from_world(T_cam_world)


def exr_camera_problems(attributes: dict, K, T_world_cam, width: int, height: int) -> list[str]:
    """What differs between a header's camera attributes and the camera they should hold (empty: none).

    Each attribute must be present, of its shape, and within :data:`EXR_CAMERA_TOLERANCE` of
    :func:`exr_camera_attributes` (float32 storage).
    """
    want = exr_camera_attributes(K, T_world_cam, width, height)
    problems = []
    for name, w in want.items():
        if name not in attributes:
            problems.append(f"lacks the header attribute {name!r}")
            continue
        got = np.asarray(attributes[name], dtype=np.float64)
        if got.shape != w.shape:
            problems.append(f"header attribute {name!r} has shape {got.shape}, expected {w.shape}")
            continue
        w64 = w.astype(np.float64)
        err = np.abs(got - w64) / np.maximum(1.0, np.abs(w64))
        if not np.all(err <= EXR_CAMERA_TOLERANCE):  # also catches NaN
            problems.append(f"header attribute {name!r} differs from cameras.json (largest relative difference "
                            f"{np.nanmax(err) if np.isfinite(err).any() else float('nan'):.3g})")
    return problems
