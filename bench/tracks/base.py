"""The interface every benchmark track implements.

A track reads a dataset (``data/<name>/``), runs its measurements and writes raw tidy tables
(CSV, one row per run/setting, every row with a ``wall_s`` column: the wall seconds that row cost),
JSON and PNG plots into ``results/<dataset>/<track>/`` (through :mod:`bench.io`: atomic writes). It never
writes a number by hand into a table: :meth:`Track.report_items` reads its own CSVs back into tidy
:class:`bench.report.Table` frames (what tests check), and :meth:`Track.report` renders them with
:func:`bench.report.render_report` (:class:`ReportFromItems` gives that method).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, Protocol

from bench.report import Figure, Table, render_report
from dataformat import layout


@dataclasses.dataclass(frozen=True)
class TrackContext:
    """What a track gets from the runner."""

    dataset_dir: Path
    """data/<name>/ (holds dataset.json, manifest.jsonl, frames.csv, scenes/)."""
    out_dir: Path
    """results/<name>/<track>/ — created by the runner; the track writes only here."""
    profile: str
    """"quick" (CI: a few minutes for all tracks), "default" (~45 min on 2 cores for all), or "full" (GPU).

    ``python -m bench run data/default --profile PROFILE`` prints each track's wall seconds."""
    seed: int
    """Seed for every random generator the track makes."""
    device: str
    """"cpu" or "cuda"."""

    def dataset_info(self) -> dict[str, Any]:
        """The parsed dataset.json."""
        return json.loads((self.dataset_dir / layout.DATASET_JSON).read_text())


class Track(Protocol):
    name: str
    """Short id, also the results sub-folder name (e.g. "geometry")."""

    def skip_reason(self, ctx: TrackContext) -> str | None:
        """Why the dataset cannot support this track (e.g. "no depth pass"), or None to run it."""

    def run(self, ctx: TrackContext) -> None:
        """Measure and write CSV/JSON/PNG under ctx.out_dir. Resumable where it is long."""

    def report_items(self, out_dir: Path) -> list[Table | Figure | str]:
        """The report as tidy tables, figures and prose, built only from out_dir's files."""

    def report(self, out_dir: Path) -> str:
        """Markdown of :meth:`report_items` (plot links relative to out_dir's parent)."""


class ReportFromItems:
    """Mixin: ``report(out_dir)`` = :func:`bench.report.render_report` of ``self.report_items(out_dir)``."""

    def report(self, out_dir: Path) -> str:
        return render_report(self.report_items(Path(out_dir)), Path(out_dir).name)
