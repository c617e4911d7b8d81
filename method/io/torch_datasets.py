"""``torch.utils.data.Dataset``s over a dataset folder: frames, fixed-length sequences and swatches.

Each opens the folder once through :class:`dataformat.DatasetReader` (the seal is checked, and each scene's
scene.json is the one its frames were rendered from; an unsealed, changed or mixed dataset is refused in one
line), keeps only plain data (the folder's path, manifest records, cameras
as numpy arrays) and reads one EXR per frame in ``__getitem__`` — no open file, no torch state — so a
``DataLoader`` with any ``num_workers`` (fork or spawn) works, and every item is the same in every worker.

================ ========================================== ============================================
dataset          one item                                   batch (default collate, or the one named)
================ ========================================== ============================================
FrameDataset     a frame: ``{pass: (H, W, C)}`` for the     ``{pass: (B, H, W, C)}``, ``K`` (B, 3, 3),
                 passes asked for, ``K`` (3, 3) and         ``T_world_cam`` (B, 4, 4), ``scene_id``
                 ``T_world_cam`` (4, 4) for rooms, ids      (list), ``frame`` (B,)
SequenceDataset  ``seqlen`` stored frames of one room:      :func:`collate_rgbd` → ``method.RGBDImages``
                 rgb (L, H, W, 3), depth (L, H, W, 1),      (B, L, H, W) with intrinsics (B, 1, 4, 4),
                 intrinsics (1, 4, 4), T_world_cam          poses (B, L, 4, 4) and the feature passes
                 (L, 4, 4), feature passes (L, H, W, C)     (B, L, H, W, C)
SwatchDataset    a flat swatch: ``normal diffuse roughness  maps (B, C, H, W), inputs (B, V, 3, H, W)
                 specular`` (C, H, W) and ``views``
                 capture-like inputs (V, 3, H, W)
================ ========================================== ============================================

Conventions (DESIGN.md): channels last for frames and sequences (gradslam's shapes), channels first for
swatch maps (the losses' layout); the arrays are the EXR channels as stored — rgb linear, depth z along the
optical axis in metres (0 = no hit), normals in the OpenCV camera frame (swatches: the swatch frame) —
``K`` OpenCV (pixel (col, row) centred at (col, row)), ``T_world_cam`` camera-to-world. A pass a frame does
not have is never fabricated: asking for it is an error naming the frames and the value the scene implies.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.utils.data

from dataformat import MAP_NAMES, PASS_CHANNELS, SPLITS, DatasetReader, FrameRecord, read_exr
from method.structures.rgbdimages import RGBDImages

__all__ = ["FrameDataset", "SequenceDataset", "SwatchDataset", "collate_rgbd"]


def _splits(split: str | Sequence[str] | None) -> tuple[str, ...]:
    if split is None:
        return tuple(SPLITS)
    out = (split,) if isinstance(split, str) else tuple(split)
    bad = [s for s in out if s not in SPLITS]
    if bad:
        raise ValueError(f"split: expected one of {list(SPLITS)} (or a list of them, or None), got {bad}")
    return out


def _select(reader: DatasetReader, family: str, split, scenes) -> list[FrameRecord]:
    """The records of ``family`` in ``split`` (and ``scenes``), sorted by (scene_id, frame); each scene's scene.json
    checked to be the sealed one its frames were rendered from (no mixed dataset)."""
    splits = _splits(split)
    recs = [r for r in reader.records if r.family == family and r.split in splits]
    if scenes is not None:
        unknown = sorted(set(scenes) - {r.scene_id for r in reader.records if r.family == family})
        if unknown:
            raise ValueError(f"scenes: {unknown} are not {family} scenes of {reader.root}")
        recs = [r for r in recs if r.scene_id in set(scenes)]
    if not recs:
        raise ValueError(f"{reader.root}: no {family} frames in the splits {list(splits)}"
                         + (f" of the scenes {list(scenes)}" if scenes is not None else ""))
    for sid in dict.fromkeys(r.scene_id for r in recs):
        reader.scene_spec(sid)
    return recs


def _check_passes(recs: list[FrameRecord], passes: Sequence[str] | None, where: Path) -> tuple[str, ...]:
    """The passes asked for (in channel order), each present in every record; None: those every record has."""
    have = [set(r.passes) for r in recs]
    if passes is None:
        common = set.intersection(*have)
        return tuple(p for p in PASS_CHANNELS if p in common)
    unknown = [p for p in passes if p not in PASS_CHANNELS]
    if unknown:
        raise ValueError(f"passes: unknown {unknown}; known: {list(PASS_CHANNELS)}")
    for p in passes:
        lacking = [r for r in recs if p not in r.passes]
        if lacking:
            implied = sorted({repr(r.implied.get(p)) for r in lacking})
            names = ", ".join(f"{r.scene_id}:{r.frame}" for r in lacking[:5])
            raise ValueError(f"{where}: pass {p!r} is left out of {len(lacking)} frame(s) ({names}"
                             f"{', …' if len(lacking) > 5 else ''}; implied value {', '.join(implied)}); "
                             "ask only for passes the frames have (nothing is fabricated)")
    return tuple(p for p in PASS_CHANNELS if p in passes)


def _read_frame(path: Path, passes: Sequence[str], dtype: torch.dtype) -> dict[str, torch.Tensor]:
    """``{pass: (H, W, C)}`` of one EXR (channels in :data:`dataformat.PASS_CHANNELS` order)."""
    ch = read_exr(path)
    out = {}
    for p in passes:
        missing = [c for c in PASS_CHANNELS[p] if c not in ch]
        if missing:
            raise ValueError(f"{path}: pass {p!r} listed in the manifest but channels {missing} are missing")
        a = np.stack([ch[c] for c in PASS_CHANNELS[p]], -1)  # (H, W, C)
        out[p] = torch.from_numpy(np.ascontiguousarray(a)).to(dtype)
    return out


class FrameDataset(torch.utils.data.Dataset):
    """Every stored frame of one family, one item per frame (module docstring).

    Args:
        root: the dataset folder (``data/<name>``).
        family: "room" or "flat".
        split: "train" | "val" | "test", a list of them, or None (all).
        passes: the passes to read (any subset, e.g. ``("rgb", "depth")``); None: those every selected frame
            has. A pass left out of a selected frame is an error (module docstring).
        scenes: only these scene ids (default: all of the family).
        dtype: of the pass tensors (``K`` and ``T_world_cam`` are float64, as in cameras.json).

    Item: ``{"scene_id": str, "split": str, "frame": int, <pass>: (H, W, C) tensor, ...}`` plus, for rooms,
    ``"K"`` (3, 3) and ``"T_world_cam"`` (4, 4). ``dataset.records[i]`` is item i's manifest record (a
    :class:`dataformat.FrameRecord`, its ``implied`` values included).
    """

    def __init__(self, root: str | os.PathLike, *, family: str = "room", split: str | Sequence[str] | None = None,
                 passes: Sequence[str] | None = None, scenes: Sequence[str] | None = None,
                 dtype: torch.dtype = torch.float32) -> None:
        if family not in ("room", "flat"):
            raise ValueError(f"family: expected 'room' or 'flat', got {family!r}")
        reader = DatasetReader(root)
        self.root = reader.root
        self.family = family
        self.records = _select(reader, family, split, scenes)
        self.passes = _check_passes(self.records, passes, self.root)
        self.dtype = dtype
        self._paths = [reader.frame_path(r) for r in self.records]
        self._cameras: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        if family == "room":
            for sid in dict.fromkeys(r.scene_id for r in self.records):
                cams = reader.cameras(sid)
                self._cameras[sid] = (cams.K, cams.T_world_cam)

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> dict[str, Any]:
        r = self.records[i]
        item: dict[str, Any] = {"scene_id": r.scene_id, "split": r.split, "frame": r.frame}
        item.update(_read_frame(self._paths[i], self.passes, self.dtype))
        if self.family == "room":
            K, T = self._cameras[r.scene_id]
            item["K"] = torch.from_numpy(K.copy())
            item["T_world_cam"] = torch.from_numpy(T[r.frame].copy())
        return item


class SequenceDataset(torch.utils.data.Dataset):
    """Fixed-length windows of consecutive stored frames of each room, for fusion and Scan2Material.

    Windows are cut as gradslam's datasets cut them: ``seqlen`` frames, ``dilation`` stored frames skipped
    between two of a window, a new window every ``stride`` stored frames (default ``seqlen · (dilation + 1)``:
    no overlap); a room with fewer frames than a window gives none. Collate with :func:`collate_rgbd`.

    Args:
        root: the dataset folder.
        seqlen: frames per window (L).
        stride: stored frames between the first frames of two windows of a room.
        dilation: stored frames skipped between consecutive frames of a window.
        split: "train" | "val" | "test", a list, or None.
        features: passes carried as ``RGBDImages.features`` (e.g. the material maps ``("normal", "diffuse",
            "roughness", "specular")`` for Scan2Material); each must be present in every frame.
        scenes: only these room scene ids.
        dtype: of every tensor.

    Item: ``{"scene_id": str, "frames": (L,) int64, "rgb": (L, H, W, 3), "depth": (L, H, W, 1),
    "intrinsics": (1, 4, 4), "T_world_cam": (L, 4, 4), <feature>: (L, H, W, C)}``. ``dataset.windows[i]`` is
    (scene_id, frame numbers) of item i.
    """

    def __init__(self, root: str | os.PathLike, seqlen: int, *, stride: int | None = None, dilation: int = 0,
                 split: str | Sequence[str] | None = None, features: Sequence[str] = (),
                 scenes: Sequence[str] | None = None, dtype: torch.dtype = torch.float32) -> None:
        if seqlen < 1 or dilation < 0 or (stride is not None and stride < 1):
            raise ValueError(f"seqlen >= 1, dilation >= 0, stride >= 1 expected; got {seqlen}, {dilation}, {stride}")
        reader = DatasetReader(root)
        self.root = reader.root
        recs = _select(reader, "room", split, scenes)
        self.features = _check_passes(recs, tuple(features), self.root) if features else ()
        self.passes = _check_passes(recs, ("rgb", "depth", *self.features), self.root)
        self.dtype = dtype
        stride = seqlen * (dilation + 1) if stride is None else stride
        by_scene: dict[str, list[FrameRecord]] = {}
        for r in recs:
            by_scene.setdefault(r.scene_id, []).append(r)
        self.windows: list[tuple[str, tuple[int, ...]]] = []
        self._paths: dict[tuple[str, int], Path] = {}
        self._cameras: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        span = (seqlen - 1) * (dilation + 1)
        for sid, rs in by_scene.items():
            frames = [r.frame for r in rs]  # sorted: the reader's records are
            for start in range(0, len(frames) - span, stride):
                self.windows.append((sid, tuple(frames[start:start + span + 1:dilation + 1])))
            for r in rs:
                self._paths[(sid, r.frame)] = reader.frame_path(r)
            cams = reader.cameras(sid)
            self._cameras[sid] = (cams.K, cams.T_world_cam)
        if not self.windows:
            raise ValueError(f"{self.root}: no room has {span + 1} stored frames for a window of {seqlen} "
                             f"(dilation {dilation})")

    def __len__(self) -> int:
        return len(self.windows)

    def __getitem__(self, i: int) -> dict[str, Any]:
        sid, frames = self.windows[i]
        reads = [_read_frame(self._paths[(sid, f)], self.passes, self.dtype) for f in frames]
        K, T = self._cameras[sid]
        K4 = torch.eye(4, dtype=self.dtype)
        K4[:3, :3] = torch.from_numpy(K).to(self.dtype)
        item: dict[str, Any] = {"scene_id": sid, "frames": torch.tensor(frames, dtype=torch.int64),
                                "intrinsics": K4[None],  # (1, 4, 4)
                                "T_world_cam": torch.from_numpy(T[list(frames)]).to(self.dtype)}  # (L, 4, 4)
        for p in self.passes:
            item[p] = torch.stack([r[p] for r in reads])  # (L, H, W, C)
        return item


def collate_rgbd(batch: list[dict[str, Any]]) -> RGBDImages:
    """Stack :class:`SequenceDataset` items into ``method.RGBDImages``: rgb (B, L, H, W, 3), depth
    (B, L, H, W, 1), intrinsics (B, 1, 4, 4), poses (B, L, 4, 4) = T_world_cam, and every other pass of the
    items as ``features`` (B, L, H, W, C). Pass it as ``DataLoader(..., collate_fn=collate_rgbd)``."""
    keys = [k for k in batch[0] if k in PASS_CHANNELS and k not in ("rgb", "depth")]
    stack = lambda k: torch.stack([b[k] for b in batch])
    return RGBDImages(stack("rgb"), stack("depth"), stack("intrinsics"), stack("T_world_cam"),
                      {k: stack(k) for k in keys})


class SwatchDataset(torch.utils.data.Dataset):
    """Flat swatches with their capture-like inputs, one item per swatch.

    The inputs are :func:`method.material.capture.capture` of the swatch's maps — ``views`` renders with the
    benchmark's BRDF (view 0 the flash shot), exposure, white balance, noise, gamma and 8 bits — drawn from
    the generator :func:`method.train.flat.swatch_generator` ``(seed, i)``: the same for item i in every epoch
    and every worker, and for the benchmark's evaluation the same as ``evaluation_inputs`` of swatch i.

    Args:
        root: the dataset folder.
        split: "train" | "val" | "test", a list, or None.
        views: capture-like inputs per swatch (V); 0 for the maps alone.
        seed: of the inputs.
        config: a :class:`method.material.capture.CaptureConfig` (default: the published settings).
        scenes: only these flat scene ids.
        dtype: of every tensor.

    Item: ``{"scene_id": str, "normal": (3, H, W), "diffuse": (3, H, W), "roughness": (1, H, W),
    "specular": (3, H, W), "inputs": (V, 3, H, W)}`` (``inputs`` only when ``views`` > 0); normals in the
    swatch frame (x along columns, y along rows, z out of the surface).
    """

    def __init__(self, root: str | os.PathLike, *, split: str | Sequence[str] | None = None, views: int = 1,
                 seed: int = 0, config=None, scenes: Sequence[str] | None = None,
                 dtype: torch.dtype = torch.float32) -> None:
        from method.material.capture import CaptureConfig

        if views < 0:
            raise ValueError(f"views: expected >= 0, got {views}")
        reader = DatasetReader(root)
        self.root = reader.root
        self.records = [r for r in _select(reader, "flat", split, scenes) if r.frame == 0]
        _check_passes(self.records, MAP_NAMES, self.root)
        self.views, self.seed, self.dtype = views, seed, dtype
        self.config = CaptureConfig() if config is None else config
        self._paths = [reader.frame_path(r) for r in self.records]

    def __len__(self) -> int:
        return len(self.records)

    def __getitem__(self, i: int) -> dict[str, Any]:
        maps = {p: a.permute(2, 0, 1) for p, a in _read_frame(self._paths[i], MAP_NAMES, self.dtype).items()}
        item: dict[str, Any] = {"scene_id": self.records[i].scene_id, **maps}  # (C, H, W) each
        if self.views:
            from method.material.capture import capture
            from method.train.flat import swatch_generator

            one = {k: v[None] for k, v in maps.items()}  # (1, C, H, W)
            item["inputs"] = capture(one, self.views, swatch_generator(self.seed, i), self.config)[0]
        return item
