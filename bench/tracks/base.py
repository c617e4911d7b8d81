"""The interface every benchmark track implements.

A track reads a dataset (``data/<name>/``), runs its measurements and writes raw tidy tables
(CSV, one row per run/setting, every row with a ``wall_s`` column: the wall seconds that row cost),
JSON and PNG plots into ``results/<dataset>/<track>/``. It never writes a number by hand into a table:
:meth:`Track.report` renders Markdown from its own CSVs.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Protocol


@dataclasses.dataclass(frozen=True)
class TrackContext:
    """What a track gets from the runner."""

    dataset_dir: Path
    """data/<name>/ (holds dataset.json, manifest.jsonl, frames.csv, scenes/)."""
    out_dir: Path
    """results/<name>/<track>/ — created by the runner; the track writes only here."""
    profile: str
    """"quick" (CI: a few minutes for all tracks), "default" (~45 min on 2 cores for all), or "full" (GPU)."""
    seed: int
    """Seed for every random generator the track makes."""
    device: str
    """"cpu" or "cuda"."""

    def dataset_info(self) -> dict[str, Any]:
        """The parsed dataset.json."""
        return json.loads((self.dataset_dir / "dataset.json").read_text())


class Track(Protocol):
    name: str
    """Short id, also the results sub-folder name (e.g. "geometry")."""

    def skip_reason(self, ctx: TrackContext) -> str | None:
        """Why the dataset cannot support this track (e.g. "no depth pass"), or None to run it."""

    def run(self, ctx: TrackContext) -> None:
        """Measure and write CSV/JSON/PNG under ctx.out_dir. Resumable where it is long."""

    def report(self, out_dir: Path) -> str:
        """Markdown (tables, plot links relative to out_dir's parent) built only from out_dir's files."""
