"""``python -m generator export webdataset DIR --out OUT``: tar shards that the ``webdataset`` package streams.

::

    OUT/export.json                       what was exported; per family and split: shard names, samples,
                                          and the brace pattern to stream them
    OUT/<family>-<split>-<i:06d>.tar      consecutive frames of one family and split; at least
                                          ``min_shards`` (8) tars per split, or one per frame if it has fewer

One sample per frame, keyed ``<scene_id>_<frame:06d>``; its members:

- ``<key>.<pass>.npy`` for each pass the frame has: float32, (H, W, 3) for rgb, normal, diffuse,
  specular and (H, W) for depth, roughness, ior, emitter, instance — the EXR channels as stored (rgb
  linear, depth z along the optical axis in metres, normal in the OpenCV camera frame);
- ``<key>.k.npy`` (K, 3 × 3) and ``<key>.t_world_cam.npy`` (T_world_cam, 4 × 4), float64, for rooms
  (OpenCV camera, camera-to-world), as in cameras.json — lower case because ``webdataset`` lower-cases
  member names when it reads them;
- ``<key>.json``: scene_id, family, split, frame, passes, implied (values of the absent passes), width,
  height.

``webdataset.WebDataset(url).decode()`` gives ``sample["rgb.npy"]`` etc. as numpy arrays and
``sample["json"]`` as a dict. A ``torch.utils.data.DataLoader`` over a ``WebDataset`` hands each worker its
own shards (``webdataset.split_by_worker``) and a worker left without one raises "No samples found": the
shard count per split (``export.json``: ``shards[family][split]["shards"]``) bounds ``num_workers``, which
is why every split has at least ``min_shards`` of them. The tars are deterministic (sorted members, mtime 0,
uid 0): the same frames give the same bytes.
"""

from __future__ import annotations

import io
import json
import os
import tarfile
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import atomic_path, layout
from generator.export.common import (
    DEFAULT_MIN_SHARDS,
    DEFAULT_SHARD_MB,
    ExportResult,
    ProgressBar,
    Shard,
    iter_loaded,
    plan_shards,
    write_summary,
)
from generator.export.source import DatasetSource, Frame
from generator.export.staging import open_staging

__all__ = ["export_webdataset", "sample_members"]


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def sample_key(rec) -> str:
    """A frame's WebDataset key, ``<scene_id>_<frame:06d>``: unique in a dataset, no dots (the library splits a
    member name at its first dot). ``rec``: a :class:`dataformat.FrameRecord`.

    Example:
        >>> from types import SimpleNamespace
        >>> sample_key(SimpleNamespace(scene_id="room_0003", frame=7))
        'room_0003_000007'
    """
    return f"{rec.scene_id}_{rec.frame:06d}"


def sample_members(f: Frame) -> dict[str, bytes]:
    """``{member suffix: bytes}`` of one frame's sample (module docstring)."""
    r = f.ref
    members = {f"{p}.npy": _npy(a) for p, a in f.arrays.items()}
    if f.K is not None:
        members["k.npy"] = _npy(np.asarray(f.K, dtype=np.float64))
        members["t_world_cam.npy"] = _npy(np.asarray(f.T_world_cam, dtype=np.float64))
    meta = {"scene_id": r.scene_id, "family": r.family, "split": r.split, "frame": r.frame, "passes": list(r.passes),
            "implied": r.implied, "width": r.width, "height": r.height}
    members["json"] = json.dumps(meta, sort_keys=True).encode()
    return members


def _shard_name(s: Shard) -> str:
    return f"{s.family}-{s.split}-{s.index:06d}.tar"


def _write_shard(source: DatasetSource, s: Shard, path: Path, bar: ProgressBar) -> None:
    with atomic_path(path) as tmp, tarfile.open(tmp, "w", format=tarfile.PAX_FORMAT) as tar:
        for f in iter_loaded(source, s.frames, bar):
            for suffix, data in sorted(sample_members(f).items()):
                # a plain relative name, as PEP 706's "data" filter requires of what users extract
                info = tarfile.TarInfo(layout.check_member_name(f"{sample_key(f.ref)}.{suffix}"))
                info.size, info.mtime, info.mode = len(data), 0, 0o444
                tar.addfile(info, io.BytesIO(data))


def export_webdataset(root: str | os.PathLike, out: str | os.PathLike, *, scenes: list[str] | None = None,
                      shard_mb: float = DEFAULT_SHARD_MB, min_shards: int = DEFAULT_MIN_SHARDS,
                      overwrite: bool = False, progress: bool = True) -> ExportResult:
    """Write the WebDataset shards of a dataset (module docstring).

    Args:
        root: the dataset folder.
        out: the output folder.
        scenes: only these scene ids (default: all).
        shard_mb: at most this many MiB of arrays per tar (at least one sample).
        min_shards: at least this many tars per split (one per frame where a split has fewer frames).
        overwrite: replace a non-empty output folder.
        progress: show a progress bar (frames).
    """
    source = DatasetSource(root, scenes)
    shards = plan_shards(source, shard_mb, min_shards)
    params = {"format": "webdataset", "source": source.digest(), "shard_mb": shard_mb, "min_shards": min_shards,
              "scenes": source.scene_ids()}
    staging = open_staging(out, params, overwrite=overwrite, source=source.root)

    def write(s):
        _write_shard(source, s, staging.dir / _shard_name(s), bar)
        return {"file": _shard_name(s), "samples": len(s.frames)}

    with ProgressBar(len(source.refs), f"export webdataset {source.name}", progress) as bar:
        written, skipped = staging.write_shards(shards, bar, write)
    groups: dict[str, dict[str, Any]] = {}
    for s in shards:
        g = groups.setdefault(s.family, {}).setdefault(s.split, {"shards": [], "samples": []})
        g["shards"].append(_shard_name(s))
        g["samples"].append(len(s.frames))
        g["url"] = f"{s.family}-{s.split}-{{000000..{s.count - 1:06d}}}.tar"
    summary = {"format": "webdataset", "dataset": source.name, "source_digest": params["source"],
               "shard_mb": shard_mb, "min_shards": min_shards, "scenes": source.scene_ids(), "frames": len(source.refs),
               "shards": groups}
    write_summary(staging.dir, summary)
    staging.publish()
    return ExportResult(Path(out), written, skipped, summary)
