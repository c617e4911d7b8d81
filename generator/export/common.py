"""What the three exports share: shard planning, the progress bar, the summary they return and write."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dataformat import SPLITS, atomic_write_json
from dataformat.record import FrameRecord
from generator.export.source import DatasetSource

__all__ = ["DEFAULT_MIN_SHARDS", "DEFAULT_SHARD_MB", "SUMMARY", "ExportResult", "ProgressBar", "Shard", "iter_loaded",
           "plan_shards", "write_summary"]

DEFAULT_SHARD_MB = 256.0
"""Default shard size: at most this many MiB of uncompressed arrays per shard (Parquet, tar). Hugging Face
suggests Parquet shards of a few hundred MB; WebDataset suggests 100 MB to 1 GB per tar."""

DEFAULT_MIN_SHARDS = 8
"""Default least number of shards per split of the WebDataset export (fewer where a split has fewer frames): a
``DataLoader`` splits shards between its workers, and a worker without a shard raises, so ``num_workers`` up to
this works on every split."""

SUMMARY = "export.json"
"""The summary every export writes into OUT: format, source, options, digest, what was written."""


@dataclass(frozen=True)
class Shard:
    """One output file of frames of one family and split: ``frames`` in export order."""

    family: str
    split: str
    index: int
    count: int
    frames: tuple[FrameRecord, ...]

    @property
    def unit(self) -> str:
        """Its name as a resumable unit: ``<family>-<split>-<index:05d>``."""
        return f"{self.family}-{self.split}-{self.index:05d}"


@dataclass(frozen=True)
class ExportResult:
    """What an export wrote: ``out``, ``frames`` written, ``frames_skipped`` (resumed), and ``summary``."""

    out: Path
    frames: int
    frames_skipped: int
    summary: dict[str, Any]


def plan_shards(source: DatasetSource, shard_mb: float, min_shards: int = 1) -> list[Shard]:
    """Frames grouped by (family, split) and cut into shards of at most ``shard_mb`` MiB of arrays (at least
    one frame each) and at least ``min(min_shards, frames of the split)`` shards per split, consecutive frames
    spread evenly (shard sizes differ by at most one). Depends only on the source's frames and the two
    options: a resumed export plans the same."""
    if not shard_mb > 0:
        raise ValueError(f"shard size: expected MiB > 0, got {shard_mb}")
    if isinstance(min_shards, bool) or not isinstance(min_shards, int) or min_shards < 1:
        raise ValueError(f"min_shards: expected an integer >= 1, got {min_shards!r}")
    shards = []
    for family in source.families():
        per_shard = max(1, math.floor(shard_mb * 2**20 / source.frame_bytes(family)))
        for split in SPLITS:
            refs = source.frames(family, split)
            n = max(math.ceil(len(refs) / per_shard), min(min_shards, len(refs)))
            bounds = [-(-i * len(refs) // n) for i in range(n + 1)] if n else []  # ceil: the larger shards first
            for i in range(n):
                shards.append(Shard(family, split, i, n, tuple(refs[bounds[i]:bounds[i + 1]])))
    return shards


class ProgressBar:
    """tqdm over frames (``unit="frame"``), or nothing when ``enabled`` is False."""

    def __init__(self, total: int, desc: str, enabled: bool) -> None:
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit="frame", dynamic_ncols=True)

    def update(self, n: int = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc) -> None:
        if self._bar is not None:
            self._bar.close()


def write_summary(folder: Path, summary: dict[str, Any]) -> None:
    """``folder/export.json`` (atomically)."""
    atomic_write_json(folder / SUMMARY, summary)


def iter_loaded(source: DatasetSource, refs: tuple[FrameRecord, ...], bar: ProgressBar) -> Iterator:
    """Load the frames one at a time, advancing the bar after each."""
    for ref in refs:
        yield source.load(ref)
        bar.update()
