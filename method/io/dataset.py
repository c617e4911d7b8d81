"""Reading our dataset (DESIGN.md layout, through :mod:`dataformat`) into torch.

``data/<name>/manifest.jsonl`` indexes every finished frame (scene_id, family, split, frame, file, passes,
implied); ``scenes/<id>/cameras.json`` holds K (3×3, OpenCV integer pixel centres) and one
``T_world_cam`` (4×4, camera-to-world) per frame; ``frames/<frame:06d>.exr`` holds all passes of a frame
with the channel names of :data:`PASS_CHANNELS`. Depth is z-depth along the optical axis (metres,
0 = no hit). Passes a scene leaves out are absent from the result and reported with their implied
value (``SceneFrames.implied``); nothing is fabricated.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dataformat import PASS_CHANNELS, SPLITS, DatasetReader, FrameRecord, layout, read_exr
from method.structures.rgbdimages import RGBDImages

__all__ = ["SceneFrames", "list_scenes", "load_scene", "load_swatch", "read_records"]


@dataclass(frozen=True)
class SceneFrames:
    """Frames of one room scene.

    Attributes:
        scene_id: e.g. "room_0000".
        split: "train" | "val" | "test" (the manifest's field).
        frames: the frame numbers loaded, in order (L,).
        rgbd: RGBDImages (1, L, H, W) with poses; ``rgbd.features`` holds the passes asked for as features.
        passes: {pass: (1, L, H, W, C)} for every pass present (rgb and depth included).
        implied: {absent pass: value the scene implies, e.g. "ior": 1.5, or None}.
        K: (3, 3) intrinsics.
        T_world_cam: (L, 4, 4) camera-to-world poses.
    """

    scene_id: str
    split: str
    frames: tuple[int, ...]
    rgbd: RGBDImages
    passes: dict[str, torch.Tensor]
    implied: dict
    K: torch.Tensor
    T_world_cam: torch.Tensor


def read_records(root: str | os.PathLike) -> list[FrameRecord]:
    """The latest manifest record (:class:`dataformat.FrameRecord`) per (scene_id, frame), sorted, of a sealed
    dataset (:class:`dataformat.DatasetReader`: an unsealed, half-built or changed dataset raises
    ``dataformat.UnsealedError`` saying how to resume; a malformed line raises naming file and line)."""
    return DatasetReader(root).records


def list_scenes(root: str | os.PathLike, family: str = "room", split: str | None = None) -> list[str]:
    """Scene ids of ``family`` ("room" | "flat"), optionally only those of ``split``, sorted."""
    if split is not None and split not in SPLITS:
        raise ValueError(f"split: expected one of {SPLITS} or None, got {split!r}")
    out = set()
    for rec in read_records(root):
        if rec.family == family and (split is None or rec.split == split):
            out.add(rec.scene_id)
    return sorted(out)


def _read_passes(path: Path, passes: list[str]) -> dict[str, np.ndarray]:
    chans = read_exr(path)
    out = {}
    for p in passes:
        names = PASS_CHANNELS.get(p)
        if names is None:
            raise ValueError(f"{path}: unknown pass {p!r} in the manifest (known: {sorted(PASS_CHANNELS)})")
        missing = [c for c in names if c not in chans]
        if missing:
            raise ValueError(f"{path}: pass {p!r} listed in the manifest but channels {missing} are missing")
        out[p] = np.stack([chans[c] for c in names], -1)  # (H, W, C)
    return out


def load_scene(root: str | os.PathLike, scene_id: str, frames=None, device="cpu", dtype=torch.float32,
               features: tuple[str, ...] = ()) -> SceneFrames:
    """Load frames of a room scene.

    Args:
        root: the dataset folder data/<name>/.
        scene_id: e.g. "room_0000".
        frames: frame numbers to load (default: every finished frame, in order).
        device, dtype: of the returned tensors.
        features: passes to also attach to ``rgbd.features`` (e.g. ("diffuse", "roughness")); absent ones are
            skipped (see ``implied``), so fusion carries exactly what exists.

    Returns:
        :class:`SceneFrames`.
    """
    root = Path(root)
    reader = DatasetReader(root)
    recs = reader.scene_records(scene_id)
    if not recs:
        raise ValueError(f"scene_id: {scene_id!r} has no finished frames in {Path(root) / layout.MANIFEST}")
    reader.scene_spec(scene_id)  # sealed, and the scene.json its frames were rendered from (no mixed dataset)
    frames = sorted(recs) if frames is None else [int(f) for f in frames]
    missing = [f for f in frames if f not in recs]
    if missing:
        raise ValueError(f"frames: {missing} of {scene_id} are not in the manifest (have {sorted(recs)})")
    if not frames:
        raise ValueError("frames: expected at least one frame")
    passes = list(recs[frames[0]].passes)
    for f in frames:
        if list(recs[f].passes) != passes:
            raise ValueError(f"{scene_id}: frame {f} has passes {list(recs[f].passes)}, frame {frames[0]} {passes}")
    if "rgb" not in passes or "depth" not in passes:
        raise ValueError(f"{scene_id}: passes {passes} lack rgb/depth; flat swatches load with load_swatch")
    cams_path = root / layout.cameras_file(scene_id)
    cams = reader.cameras(scene_id)
    poses_all = cams.T_world_cam
    if max(frames) >= len(poses_all):
        raise ValueError(f"{cams_path}: T_world_cam: expected poses covering frames {frames}, "
                         f"got {len(poses_all)}")
    data = {p: [] for p in passes}
    for f in frames:
        for p, arr in _read_passes(reader.frame_path(recs[f]), passes).items():
            data[p].append(arr)
    cast = dict(device=device, dtype=dtype)
    tens = {p: torch.from_numpy(np.stack(v))[None].to(**cast) for p, v in data.items()}  # (1, L, H, W, C)
    K = torch.from_numpy(cams.K)
    K4 = torch.eye(4, dtype=torch.float64)
    K4[:3, :3] = K
    poses = torch.from_numpy(poses_all[frames])
    feats = {p: tens[p] for p in features if p in tens}
    try:
        rgbd = RGBDImages(tens["rgb"], tens["depth"], K4[None, None].to(**cast), poses[None].to(**cast), feats)
    except ValueError as e:
        raise ValueError(f"{root / layout.scene_dir(scene_id)}: {e}") from e
    return SceneFrames(scene_id, recs[frames[0]].split, tuple(frames), rgbd, tens,
                       dict(recs[frames[0]].implied), K.to(**cast), poses.to(**cast))


def load_swatch(root: str | os.PathLike, scene_id: str, device="cpu", dtype=torch.float32) -> dict[str, torch.Tensor]:
    """The maps of a flat swatch (frame 0): {pass: (C, H, W)} for every pass present.

    Normals are in the swatch frame (x along columns, y along rows, z out of the surface), unit length.
    """
    reader = DatasetReader(root)
    rec = reader.scene_records(scene_id).get(0)
    if rec is None:
        raise ValueError(f"scene_id: {scene_id!r} has no frame 0 in {Path(root) / layout.MANIFEST}")
    reader.scene_spec(scene_id)
    maps = _read_passes(reader.frame_path(rec), list(rec.passes))
    return {p: torch.from_numpy(a).permute(2, 0, 1).to(device=device, dtype=dtype) for p, a in maps.items()}
