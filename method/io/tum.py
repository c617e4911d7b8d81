"""TUM RGB-D benchmark folders (Sturm et al. 2012) and TUM-format trajectories.

Folder layout (as downloaded): ``rgb.txt`` and ``depth.txt`` ("timestamp filename" per line, ``#``
comments), ``rgb/*.png`` (8-bit sRGB), ``depth/*.png`` (16-bit, metres × 5000, 0 = no data) and
``groundtruth.txt`` ("timestamp tx ty tz qx qy qz qw": the colour camera's optical centre and orientation
in the motion-capture world, i.e. ``T_world_cam``). Depth and colour are registered 1:1 by the driver.

The format itself (lists, quaternion order, trajectories, depth scale) is defined once, in :mod:`dataformat.tum`,
which the generator's TUM export writes through; this module reads through it into torch.

Association (the benchmark's ``associate.py`` rule): every depth frame takes the colour frame and the
ground-truth pose nearest in time; it is dropped if either is further than ``max_dt`` seconds away.
Intrinsics: the folder's ``intrinsics.txt`` where there is one (our export writes it), else the published
Freiburg calibrations, chosen from "freiburg1/2/3" in the folder name (else the ROS default
525/525/319.5/239.5); they assume OpenCV integer pixel centres. The colour values are
returned as stored (sRGB-encoded, scaled to [0, 1]); images are not undistorted.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dataformat import tum as tumfmt
from dataformat.tum import DEPTH_SCALE as TUM_DEPTH_SCALE
from dataformat.tum import matrix_to_quaternion, quaternion_to_matrix
from dataformat.tum import read_list as _read_list
from dataformat.tum import read_trajectory as read_tum_trajectory
from method.structures.rgbdimages import RGBDImages

__all__ = ["TUM_INTRINSICS", "TUM_DEPTH_SCALE", "RGBDSequence", "load_tum", "read_tum_trajectory",
           "write_tum_trajectory", "quaternion_to_matrix", "matrix_to_quaternion", "read_png"]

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


def write_tum_trajectory(path: str | os.PathLike, timestamps, T_world_cam) -> None:
    """Write poses (N, 4, 4) camera-to-world (tensor or array) with timestamps (N,) as a TUM trajectory,
    atomically (:func:`dataformat.tum.write_trajectory`: three header lines, qw >= 0)."""
    T = np.asarray(torch.as_tensor(T_world_cam).detach().cpu().double(), dtype=np.float64)
    tumfmt.write_trajectory(path, np.asarray(timestamps, dtype=np.float64).reshape(-1), T,
                            title="estimated trajectory (T_world_cam)", source=str(Path(path).name))


def _nearest(query: np.ndarray, ref: np.ndarray, max_dt: float) -> np.ndarray:
    """Index into sorted ``ref`` of the nearest time for each query, −1 if further than max_dt."""
    order = np.argsort(ref)
    r = ref[order]
    i = np.clip(np.searchsorted(r, query), 1, len(r) - 1) if len(r) > 1 else np.zeros(len(query), dtype=int)
    lo = np.maximum(i - 1, 0)
    best = np.where(np.abs(r[lo] - query) <= np.abs(r[i] - query), lo, i)
    return np.where(np.abs(r[best] - query) <= max_dt, order[best], -1)


def _guess_intrinsics(root: Path) -> tuple[float, float, float, float]:
    if (root / tumfmt.INTRINSICS_TXT).is_file():  # our export's
        K, _, _ = tumfmt.read_intrinsics(root / tumfmt.INTRINSICS_TXT)
        return float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])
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
        intrinsics: (fx, fy, cx, cy) overriding intrinsics.txt or the Freiburg calibration.
        depth_scale: PNG units per metre.

    Returns:
        :class:`RGBDSequence`; poses are None when groundtruth.txt is absent.
    """
    root = Path(root)
    depth_rows = _read_list(root / tumfmt.DEPTH_TXT, 2)
    rgb_rows = _read_list(root / tumfmt.RGB_TXT, 2)
    t_depth = np.array([float(r[0]) for r in depth_rows])
    t_rgb = np.array([float(r[0]) for r in rgb_rows])
    ir = _nearest(t_depth, t_rgb, max_dt)
    keep = ir >= 0
    gt = root / tumfmt.GROUNDTRUTH_TXT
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
