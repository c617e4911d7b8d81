"""ICL-NUIM sequences (Handa et al. 2014) in their TUM-compatible release.

Supported: the "TUM RGB-D compatible" archives (e.g. ``living_room_traj0_frei_png``): ``rgb/<i>.png``,
``depth/<i>.png`` (16-bit, metres × 5000, z-depth), ``associations.txt`` ("t_depth depth/<i>.png t_rgb
rgb/<i>.png" per line) and a Freiburg-format trajectory (``*.gt.freiburg`` or ``groundtruth.txt``, "t tx ty tz
qx qy qz qw", camera-to-world). Intrinsics fx = 481.20, fy = 480.00, cx = 319.50, cy = 239.50 (OpenCV
centres); the published K has fy = −480 for the native POV-Ray files, whose y axis points up — the
TUM-compatible depth PNGs and poses are used with +480 (as ElasticFusion, SLAMBench and others do).
Not supported: the native POV-Ray release (``scene_00_0000.depth`` ray distances + ``.txt`` camera files).

Poses pair with frames by line order when the trajectory has one line per association (the release's
timestamps are frame numbers and may start at 0 or 1), otherwise by nearest timestamp.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

from dataformat import tum as tumfmt
from method.io.tum import TUM_DEPTH_SCALE, RGBDSequence, _nearest, _read_list, frames_to_rgbd, read_tum_trajectory

__all__ = ["ICL_INTRINSICS", "load_iclnuim"]

ICL_INTRINSICS = (481.20, 480.00, 319.50, 239.50)
"""(fx, fy, cx, cy) in pixels for the TUM-compatible ICL-NUIM release (fy sign: see the module docstring)."""


def load_iclnuim(root: str | os.PathLike, frames=None, *, intrinsics=ICL_INTRINSICS,
                 depth_scale: float = TUM_DEPTH_SCALE, device="cpu", dtype=torch.float32) -> RGBDSequence:
    """Load a TUM-compatible ICL-NUIM folder.

    Args:
        root: folder with associations.txt, rgb/, depth/ and a ``*.gt.freiburg`` / groundtruth.txt trajectory.
        frames: indices into the association list (default: all).
        intrinsics: (fx, fy, cx, cy).
        depth_scale: PNG units per metre.

    Returns:
        :class:`method.io.tum.RGBDSequence` (poses None if there is no trajectory file).
    """
    root = Path(root)
    rows = _read_list(root / tumfmt.ASSOCIATIONS_TXT, 4)
    t = np.array([float(r[0]) for r in rows])
    pairs_all = [(r[3], r[1]) for r in rows]  # (rgb, depth)
    gts = sorted(root.glob("*.gt.freiburg"))
    if (root / tumfmt.GROUNDTRUTH_TXT).is_file():
        gts.append(root / tumfmt.GROUNDTRUTH_TXT)
    T = None
    if gts:
        t_gt, T_gt = read_tum_trajectory(gts[0])
        if len(t_gt) == len(rows):
            T = T_gt
        else:
            ig = _nearest(t, t_gt, 0.5)
            if (ig < 0).any():
                raise ValueError(f"{gts[0]}: no pose for association timestamps {t[ig < 0][:5].tolist()}")
            T = T_gt[ig]
    idx = np.arange(len(rows)) if frames is None else np.asarray(list(frames), dtype=int)
    if len(idx) == 0 or idx.min() < 0 or idx.max() >= len(rows):
        raise ValueError(f"frames: expected indices in [0, {len(rows)}), got {idx.tolist()}")
    pairs = tuple(pairs_all[i] for i in idx)
    fx, fy, cx, cy = intrinsics
    K = torch.tensor([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], dtype=torch.float64)
    T_sel = None if T is None else T[idx]
    rgbd = frames_to_rgbd(root, pairs, T_sel, K, depth_scale, device, dtype)
    return RGBDSequence(rgbd, t[idx], K.to(device=device, dtype=dtype),
                        None if T_sel is None else torch.as_tensor(T_sel).to(device=device, dtype=dtype), pairs)
