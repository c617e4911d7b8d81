"""The dataset an export reads: a checked view of a dataset folder, through :mod:`dataformat` only.

:class:`DatasetSource` checks everything an export needs **before** anything is written — the seal
(:class:`dataformat.DatasetReader`: an unsealed or changed dataset is refused), the manifest (strict, confined
paths), every frame file the manifest lists, each room's cameras.json with a pose per frame, each scene's
scene.json (sealed, and the one its frames were rendered from), the scene ids asked for — and raises
:class:`ExportError` naming the file or the id and what was expected. Frames are then read one at a time
(:meth:`DatasetSource.load`), each checked against its manifest sha256, so a frame changed since the build is
named instead of exported.

Frame order, everywhere: family (room, flat), split (train, val, test), scene id, frame index.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import PASS_CHANNELS, SPLITS, DatasetReader, FrameRecord, layout, read_exr
from dataformat.cameras import Cameras
from dataformat.checksums import sha256_file, source_digest
from dataformat.lock import FolderLock, LockedError

__all__ = ["FAMILIES", "DatasetSource", "ExportError", "Frame"]

FAMILIES = ("room", "flat")
"""The scene families, in export order."""


class ExportError(ValueError):
    """Bad input to an export (a missing or damaged file, an unknown scene, an output in the way)."""


@dataclass(frozen=True)
class Frame:
    """A frame's pixels and camera.

    Attributes:
        ref: the manifest entry.
        arrays: ``{pass: float32 array}``, (H, W, 3) for rgb, normal, diffuse, specular and (H, W) for
            depth, roughness, ior, emitter, instance — the EXR channels in :data:`dataformat.PASS_CHANNELS`
            order, values as stored. Only the passes the frame has.
        K: (3, 3) float64 OpenCV intrinsics (rooms), else None.
        T_world_cam: (4, 4) float64 camera-to-world pose (rooms), else None.
    """

    ref: FrameRecord
    arrays: dict[str, np.ndarray]
    K: np.ndarray | None
    T_world_cam: np.ndarray | None


class DatasetSource:
    """A dataset folder, checked for what an export needs (module docstring).

    Args:
        root: the dataset folder (data/<name>).
        scenes: scene ids to export (default: every scene of the manifest).
        families: keep only these families (e.g. ``("room",)`` for TUM); a scene asked for by id that is
            of another family is an error.
    """

    def __init__(self, root: str | os.PathLike, scenes: list[str] | None = None,
                 families: tuple[str, ...] = FAMILIES) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise ExportError(f"{self.root}: no such dataset folder")
        try:
            # a shared lock for as long as the export reads: no build changes the dataset meanwhile
            self._lock = FolderLock(self.root, "export", shared=True)
            self._reader = DatasetReader(self.root)  # the seal, the manifest (strict, confined paths)
        except (ValueError, LockedError, NotADirectoryError, FileNotFoundError) as e:
            raise ExportError(str(e)) from e
        self.info: dict[str, Any] = self._reader.info
        man = self.root / layout.MANIFEST
        records = self._reader.records
        known = sorted({r.scene_id for r in records})
        if scenes:
            unknown = [s for s in scenes if s not in known]
            if unknown:
                raise ExportError(f"{self.root}: unknown scene id(s) {unknown}; the dataset has {known}")
            wrong = sorted({r.scene_id for r in records if r.scene_id in scenes and r.family not in families})
            if wrong:
                raise ExportError(f"{self.root}: scene(s) {wrong} are not of the family {list(families)} this "
                                  "export takes")
        keep = set(scenes) if scenes else set(known)
        self.refs: list[FrameRecord] = sorted(
            (self._ref(r, man) for r in records if r.scene_id in keep and r.family in families),
            key=lambda f: (FAMILIES.index(f.family), SPLITS.index(f.split), f.scene_id, f.frame))
        if not self.refs:
            raise ExportError(f"{self.root}: no frames of the families {list(families)} to export")
        self._cameras: dict[str, Cameras] = {}
        self._specs: dict[str, dict] = {}
        self._check_files()

    @staticmethod
    def _ref(r: FrameRecord, man: Path) -> FrameRecord:
        for key in ("width", "height"):
            if not isinstance(getattr(r, key), int):
                raise ExportError(f"{man}: {r.scene_id} frame {r.frame}: {key} = {getattr(r, key)!r}, "
                                  "expected an integer")
        if r.family not in FAMILIES or r.split not in SPLITS:
            raise ExportError(f"{man}: {r.scene_id} frame {r.frame}: family {r.family!r} / split "
                              f"{r.split!r}: expected one of {list(FAMILIES)} / {list(SPLITS)}")
        if r.width is None or r.height is None:
            raise ExportError(f"{man}: {r.scene_id} frame {r.frame}: no width/height (a manifest older than "
                              "this generator); re-run `python -m generator build` on it")
        return r

    def _check_files(self) -> None:
        for ref in self.refs:
            try:
                path = layout.resolve(self.root, ref.file)
            except ValueError as e:
                raise ExportError(str(e)) from e
            if not path.is_file():
                raise ExportError(f"{path}: missing (manifest: {ref.scene_id} frame {ref.frame}); "
                                  "re-run `python -m generator build` to render it")
        for sid in self.scene_ids():
            try:
                self._specs[sid] = self._reader.scene_spec(sid)  # sealed, and the one its frames came from
            except (OSError, ValueError) as e:
                raise ExportError(str(e)) from e
        for sid in self.scene_ids("room"):
            try:
                cams = self._reader.cameras(sid)
            except (OSError, ValueError) as e:
                raise ExportError(str(e)) from e
            frames = [r for r in self.refs if r.scene_id == sid]
            bad = [r.frame for r in frames if r.frame >= cams.num_frames or (r.width, r.height) != (cams.width,
                                                                                                    cams.height)]
            if bad:
                raise ExportError(f"{self.root / layout.cameras_file(sid)}: {cams.num_frames} poses at "
                                  f"{cams.width}x{cams.height}; frames {bad} of the manifest do not fit")
            self._cameras[sid] = cams

    # -- queries --------------------------------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.info.get("name", self.root.name))

    def scene_ids(self, family: str | None = None) -> list[str]:
        """Scene ids in export order, optionally of one family."""
        return list(dict.fromkeys(r.scene_id for r in self.refs if family is None or r.family == family))

    def frames(self, family: str | None = None, split: str | None = None, scene_id: str | None = None
               ) -> list[FrameRecord]:
        return [r for r in self.refs if (family is None or r.family == family) and (split is None or r.split == split)
                and (scene_id is None or r.scene_id == scene_id)]

    def families(self) -> list[str]:
        return [f for f in FAMILIES if any(r.family == f for r in self.refs)]

    def passes(self, family: str) -> list[str]:
        """Passes at least one frame of the family has, in channel order."""
        have = {p for r in self.refs if r.family == family for p in r.passes}
        return [p for p in PASS_CHANNELS if p in have]

    def cameras(self, scene_id: str) -> Cameras:
        return self._cameras[scene_id]

    def spec(self, scene_id: str) -> dict[str, Any]:
        """The scene.json of a scene."""
        return self._specs[scene_id]

    def digest(self) -> str:
        return source_digest((r.file, r.sha256) for r in self.refs)

    def records(self) -> list[FrameRecord]:
        """The manifest records of the exported frames (for the card)."""
        keep = {(r.scene_id, r.frame) for r in self.refs}
        return [rec for rec in self._reader.records if rec.key in keep]

    # -- pixels ---------------------------------------------------------------------------------------
    def load(self, ref: FrameRecord) -> Frame:
        """Read one frame (sha256 checked against the manifest); errors name the file."""
        path = layout.resolve(self.root, ref.file)
        if sha256_file(path) != ref.sha256:
            raise ExportError(f"{path}: sha256 differs from the manifest (changed since the build; run "
                              "`python -m generator verify`)")
        try:
            ch = read_exr(path)
        except (FileNotFoundError, ValueError) as e:
            raise ExportError(str(e)) from e
        arrays = {}
        for p in ref.passes:
            missing = [c for c in PASS_CHANNELS[p] if c not in ch]
            if missing:
                raise ExportError(f"{path}: lacks channels {missing} of pass {p!r} (the manifest lists it)")
            stack = [ch[c] for c in PASS_CHANNELS[p]]
            a = stack[0] if len(stack) == 1 else np.stack(stack, axis=-1)  # (H, W) or (H, W, C)
            if a.shape[:2] != (ref.height, ref.width):
                raise ExportError(f"{path}: pass {p!r} is {a.shape[1]}x{a.shape[0]}, the manifest says "
                                  f"{ref.width}x{ref.height}")
            arrays[p] = np.ascontiguousarray(a, dtype=np.float32)
        K = T = None
        if ref.family == "room":
            cams = self._cameras[ref.scene_id]
            K, T = cams.K, cams.T_world_cam[ref.frame]
        return Frame(ref, arrays, K, T)

    def frame_bytes(self, family: str) -> int:
        """Uncompressed bytes of one frame's arrays in the family (every pass the family has, float32)."""
        r = next(r for r in self.refs if r.family == family)
        return r.width * r.height * 4 * sum(len(PASS_CHANNELS[p]) for p in self.passes(family))
