"""TUM RGB-D benchmark folders (Sturm et al. 2012) and TUM-format trajectories.

Folder layout (as downloaded): ``rgb.txt`` and ``depth.txt`` ("timestamp filename" per line, ``#``
comments), ``rgb/*.png`` (8-bit sRGB), ``depth/*.png`` (16-bit, metres × 5000, 0 = no data) and
``groundtruth.txt`` ("timestamp tx ty tz qx qy qz qw": the colour camera's optical centre and orientation
in the motion-capture world, i.e. ``T_world_cam``). Depth and colour are registered 1:1 by the driver.

Association (the benchmark's ``associate.py`` rule): every depth frame takes the colour frame and the
ground-truth pose nearest in time; it is dropped if either is further than ``max_dt`` seconds away.
Intrinsics are the published Freiburg calibrations, chosen from "freiburg1/2/3" in the folder name (else
the ROS default 525/525/319.5/239.5); they assume OpenCV integer pixel centres. The colour values are
returned as stored (sRGB-encoded, scaled to [0, 1]); images are not undistorted.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dataformat.atomic import atomic_write_text
from method.structures.rgbdimages import RGBDImages

__all__ = ["TUM_INTRINSICS", "TUM_DEPTH_SCALE", "RGBDSequence", "load_tum", "read_tum_trajectory",
           "write_tum_trajectory", "quaternion_to_matrix", "matrix_to_quaternion", "read_png"]

TUM_DEPTH_SCALE = 5000.0
"""Depth PNG value per metre."""

TUM_INTRINSICS = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
    "default": (525.0, 525.0, 319.5, 239.5),
}
"""(fx, fy, cx, cy) in pixels of the TUM cameras (vision.in.tum.de file formats page)."""


@dataclass(frozen=True)
class RGBDSequence:
    """An RGB-D sequence read from disk.

    Attributes:
        rgbd: RGBDImages (1, L, H, W) with ground-truth poses (None if the folder has none).
        timestamps: (L,) float64 seconds of the depth frames.
        K: (3, 3) intrinsics.
        T_world_cam: (L, 4, 4) or None.
        files: ((rgb, depth) paths relative to the folder) per frame.
    """

    rgbd: RGBDImages
    timestamps: np.ndarray
    K: torch.Tensor
    T_world_cam: torch.Tensor | None
    files: tuple[tuple[str, str], ...]


def read_png(path: Path) -> np.ndarray:
    """A PNG as a numpy array (H, W[, C]) of its stored integer type."""
    from PIL import Image

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such image")
    with Image.open(path) as im:
        return np.array(im)


def _read_list(path: Path, ncols: int) -> list[list[str]]:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing")
    rows = []
    for i, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.replace(",", " ").split()
        if len(parts) < ncols:
            raise ValueError(f"{path}:{i}: expected {ncols} fields, got {len(parts)}: {line!r}")
        rows.append(parts)
    return rows


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from quaternions (..., 4) in TUM's order (qx, qy, qz, qw); normalised first."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Quaternions (..., 4) as (qx, qy, qz, qw) with qw ≥ 0 from rotation matrices (..., 3, 3).

    Shepperd's method: take the largest of 1 + tr, 1 + 2R₀₀ − tr, … under the square root (no cancellation).
    """
    R = np.asarray(R, dtype=np.float64)
    tr = np.trace(R, axis1=-2, axis2=-1)
    cand = np.stack([1 + tr, 1 + 2 * R[..., 0, 0] - tr, 1 + 2 * R[..., 1, 1] - tr, 1 + 2 * R[..., 2, 2] - tr], -1)
    k = np.argmax(cand, -1)
    s = np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))  # = 4·|component|/2
    d = lambda i, j: R[..., i, j] - R[..., j, i]  # noqa: E731
    a = lambda i, j: R[..., i, j] + R[..., j, i]  # noqa: E731
    q = np.where(k[..., None] == 0, np.stack([d(2, 1), d(0, 2), d(1, 0), s * s], -1),
        np.where(k[..., None] == 1, np.stack([s * s, a(0, 1), a(0, 2), d(2, 1)], -1),
        np.where(k[..., None] == 2, np.stack([a(0, 1), s * s, a(1, 2), d(0, 2)], -1),
                 np.stack([a(0, 2), a(1, 2), s * s, d(1, 0)], -1))))  # noqa: E128
    q = q / (2 * s[..., None])
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def read_tum_trajectory(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read "timestamp tx ty tz qx qy qz qw" lines.

    Returns:
        timestamps (N,) float64 and T_world_cam (N, 4, 4) float64.
    """
    rows = np.array([[float(v) for v in r[:8]] for r in _read_list(Path(path), 8)], dtype=np.float64)
    if rows.size == 0:
        raise ValueError(f"{path}: no poses")
    T = np.tile(np.eye(4), (len(rows), 1, 1))
    T[:, :3, :3] = quaternion_to_matrix(rows[:, 4:8])
    T[:, :3, 3] = rows[:, 1:4]
    return rows[:, 0], T


def write_tum_trajectory(path: str | os.PathLike, timestamps, T_world_cam) -> None:
    """Write poses (N, 4, 4) camera-to-world with timestamps (N,) as a TUM trajectory, atomically."""
    T = np.asarray(torch.as_tensor(T_world_cam).detach().cpu().double(), dtype=np.float64)
    ts = np.asarray(timestamps, dtype=np.float64).reshape(-1)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or len(ts) != len(T):
        raise ValueError(f"T_world_cam: expected ({len(ts)}, 4, 4) matching timestamps, got {T.shape}")
    q = matrix_to_quaternion(T[:, :3, :3])
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    lines += [" ".join([f"{t:.6f}"] + [f"{v:.9f}" for v in (*T[i, :3, 3], *q[i])]) for i, t in enumerate(ts)]
    atomic_write_text(path, "\n".join(lines) + "\n")


def _nearest(query: np.ndarray, ref: np.ndarray, max_dt: float) -> np.ndarray:
    """Index into sorted ``ref`` of the nearest time for each query, −1 if further than max_dt."""
    order = np.argsort(ref)
    r = ref[order]
    i = np.clip(np.searchsorted(r, query), 1, len(r) - 1) if len(r) > 1 else np.zeros(len(query), dtype=int)
    lo = np.maximum(i - 1, 0)
    best = np.where(np.abs(r[lo] - query) <= np.abs(r[i] - query), lo, i)
    return np.where(np.abs(r[best] - query) <= max_dt, order[best], -1)


def _guess_intrinsics(root: Path) -> tuple[float, float, float, float]:
    m = re.search(r"freiburg([123])", str(root.resolve()))
    return TUM_INTRINSICS[f"freiburg{m.group(1)}"] if m else TUM_INTRINSICS["default"]


def frames_to_rgbd(root: Path, pairs, poses, K, depth_scale, device, dtype) -> RGBDImages:
    """Read (rgb, depth) file pairs into RGBDImages (1, L, H, W); poses (L, 4, 4) or None."""
    rgbs, depths = [], []
    for rgb_file, depth_file in pairs:
        rgb = read_png(root / rgb_file)
        depth = read_png(root / depth_file)
        if depth.dtype != np.uint16 or depth.ndim != 2:
            raise ValueError(f"{root / depth_file}: expected a 16-bit single-channel depth PNG, got {depth.dtype} "
                             f"{depth.shape}")
        if rgb.ndim == 2:
            rgb = np.repeat(rgb[..., None], 3, -1)
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"{root / rgb_file}: size {rgb.shape[:2]} differs from its depth {depth.shape}")
        rgbs.append(rgb[..., :3].astype(np.float64) / np.iinfo(rgb.dtype).max)
        depths.append(depth.astype(np.float64)[..., None] / depth_scale)
    K4 = torch.eye(4, dtype=torch.float64)
    K4[:3, :3] = K
    cast = dict(device=device, dtype=dtype)
    P = None if poses is None else torch.as_tensor(poses)[None].to(**cast)
    return RGBDImages(torch.from_numpy(np.stack(rgbs))[None].to(**cast),
                      torch.from_numpy(np.stack(depths))[None].to(**cast), K4[None, None].to(**cast), P)


def load_tum(root: str | os.PathLike, frames=None, *, max_dt: float = 0.02, intrinsics=None,
             depth_scale: float = TUM_DEPTH_SCALE, device="cpu", dtype=torch.float32) -> RGBDSequence:
    """Load a TUM RGB-D sequence folder.

    Args:
        root: folder with rgb.txt, depth.txt (and groundtruth.txt for poses).
        frames: indices into the associated frame list (default: all), e.g. ``range(0, 100, 5)``.
        max_dt: largest time offset (s) for colour and pose association.
        intrinsics: (fx, fy, cx, cy) overriding the Freiburg calibration.
        depth_scale: PNG units per metre.

    Returns:
        :class:`RGBDSequence`; poses are None when groundtruth.txt is absent.
    """
    root = Path(root)
    depth_rows = _read_list(root / "depth.txt", 2)
    rgb_rows = _read_list(root / "rgb.txt", 2)
    t_depth = np.array([float(r[0]) for r in depth_rows])
    t_rgb = np.array([float(r[0]) for r in rgb_rows])
    ir = _nearest(t_depth, t_rgb, max_dt)
    keep = ir >= 0
    gt = root / "groundtruth.txt"
    T_all = None
    if gt.is_file():
        t_gt, T_gt = read_tum_trajectory(gt)
        ig = _nearest(t_depth, t_gt, max_dt)
        keep &= ig >= 0
    idx = np.nonzero(keep)[0]
    if frames is not None:
        sel = list(frames)
        if any(f < 0 or f >= len(idx) for f in sel):
            raise ValueError(f"frames: expected indices in [0, {len(idx)}) of the associated frames, got {sel}")
        idx = idx[sel]
    if len(idx) == 0:
        raise ValueError(f"{root}: no depth frame has a colour frame (and pose) within max_dt={max_dt} s")
    pairs = tuple((rgb_rows[ir[i]][1], depth_rows[i][1]) for i in idx)
    if gt.is_file():
        T_all = T_gt[ig[idx]]
    fx, fy, cx, cy = intrinsics if intrinsics is not None else _guess_intrinsics(root)
    K = torch.tensor([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=torch.float64)
    rgbd = frames_to_rgbd(root, pairs, T_all, K, depth_scale, device, dtype)
    return RGBDSequence(rgbd, t_depth[idx], K.to(device=device, dtype=dtype),
                        None if T_all is None else torch.as_tensor(T_all).to(device=device, dtype=dtype), pairs)
