"""The one way into a dataset folder: :class:`DatasetReader` checks the seal, then serves records and files.

Every reader of the project — the exports, ``method.io``'s loaders and datasets, ``bench run`` — opens a dataset
through it, so that each gets the same guarantees:

- the dataset is sealed (:func:`dataformat.seal.check_seal`: cheap, no frame read);
- every manifest line is a valid, confined record (:class:`dataformat.record.FrameRecord`), the last line
  for a frame wins;
- every path handed out stays inside the folder (:func:`dataformat.layout.resolve`);
- a small JSON file (scene.json, cameras.json …) is the one sealed (sha256 against the seal) and a scene.json is
  the one its frames were rendered from (the records' ``spec_sha256``): a *mixed* dataset is refused.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from dataformat import layout
from dataformat.cameras import Cameras, read_cameras
from dataformat.checksums import sha256_file
from dataformat.manifest import latest_records, read_manifest
from dataformat.record import FrameRecord
from dataformat.seal import SEAL_KEY, UnsealedError, check_seal

__all__ = ["DatasetReader"]


class DatasetReader:
    """A sealed dataset folder, opened for reading (module docstring).

    Args:
        root: the dataset folder (``data/<name>``).

    Raises:
        UnsealedError: the folder is not a sealed dataset (one line saying how to mend it).
        ValueError: a malformed manifest line (naming file and line).

    Attributes:
        root: the folder as given.
        info: dataset.json.
        records: the latest manifest record (:class:`~dataformat.record.FrameRecord`) per (scene_id, frame),
            sorted by (scene_id, frame).
    """

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)
        self.info: dict[str, Any] = check_seal(self.root)
        self._sealed_files: dict[str, str] = dict(self.info[SEAL_KEY].get("files") or {})
        latest = latest_records(read_manifest(self.root / layout.MANIFEST, strict=True))
        self.records: list[FrameRecord] = [latest[k] for k in sorted(latest)]

    # -- index ----------------------------------------------------------------------------------------------
    def scene_ids(self, family: str | None = None, split: str | None = None) -> list[str]:
        """Scene ids with at least one frame, sorted; optionally of one family and/or split."""
        return sorted({r.scene_id for r in self.records
                       if (family is None or r.family == family) and (split is None or r.split == split)})

    def scene_records(self, scene_id: str) -> dict[int, FrameRecord]:
        """``{frame: record}`` of one scene (empty if the scene has no frames)."""
        return {r.frame: r for r in self.records if r.scene_id == scene_id}

    # -- files ----------------------------------------------------------------------------------------------
    def path(self, rel: str) -> Path:
        """The file ``rel`` (relative, as stored in the records) inside the folder; ``ValueError`` if it leaves it."""
        return layout.resolve(self.root, rel)

    def read_bytes_sealed(self, rel: str) -> bytes:
        """The bytes of a small file of the seal (a JSON file under ``scenes/``), checked against it."""
        path = self.path(rel)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: missing (the sealed dataset has it); run `python -m generator verify "
                                    f"{self.root}`") from None
        want = self._sealed_files.get(rel)
        if want is None:
            raise UnsealedError(f"{path}: not part of the sealed dataset; re-run the build to seal it")
        if hashlib.sha256(data).hexdigest() != want:
            raise UnsealedError(f"{path}: changed since the dataset was sealed; run `python -m generator verify "
                                f"{self.root}`")
        return data

    def read_json(self, rel: str) -> Any:
        """A small JSON file of the seal, parsed (:meth:`read_bytes_sealed`)."""
        path = self.path(rel)
        try:
            return json.loads(self.read_bytes_sealed(rel))
        except json.JSONDecodeError as e:
            raise ValueError(f"{path}: not valid JSON ({e})") from None

    def scene_spec(self, scene_id: str) -> dict[str, Any]:
        """scene.json of a scene: sealed, and the one every frame of the scene was rendered from."""
        rel = layout.scene_file(layout.check_scene_id(scene_id))
        data = self.read_bytes_sealed(rel)
        have = hashlib.sha256(data).hexdigest()
        rendered = {r.spec_sha256 for r in self.records if r.scene_id == scene_id} - {None}
        if rendered and rendered != {have}:
            raise UnsealedError(f"{self.path(rel)}: its frames were rendered from another scene.json (a mixed "
                                "dataset); re-run the build to re-render them")
        spec = json.loads(data)
        if not isinstance(spec, dict):
            raise ValueError(f"{self.path(rel)}: expected a JSON object")
        return spec

    def cameras(self, scene_id: str) -> Cameras:
        """cameras.json of a room scene (sealed; :func:`dataformat.cameras.read_cameras`' checks)."""
        rel = layout.cameras_file(layout.check_scene_id(scene_id))
        self.read_bytes_sealed(rel)
        return read_cameras(self.path(rel))

    def frame_path(self, record: FrameRecord, *, check_sha256: bool = False) -> Path:
        """The EXR of a record; with ``check_sha256``, ``ValueError`` when its bytes differ from the manifest."""
        path = self.path(record.file)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing (manifest: {record.scene_id} frame {record.frame}); "
                                    "run `python -m generator verify`")
        if check_sha256 and sha256_file(path) != record.sha256:
            raise ValueError(f"{path}: sha256 differs from the manifest (changed since the build; run "
                             "`python -m generator verify`)")
        return path

    def frames_of(self, keys: Iterable[tuple[str, int]]) -> list[FrameRecord]:
        """Records for ``(scene_id, frame)`` keys, in the order given; ``KeyError`` naming a missing one."""
        index = {r.key: r for r in self.records}
        out = []
        for key in keys:
            if key not in index:
                raise KeyError(f"{self.root / layout.MANIFEST}: no frame {key[1]} of {key[0]}")
            out.append(index[key])
        return out
