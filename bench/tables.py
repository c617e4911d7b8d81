"""Markdown from tidy results: the published results/README.md and its parts.

Every number in the published Markdown comes from a CSV/JSON a track or the runner wrote; nothing is
typed by hand. The report layer (:class:`Table`, :class:`Figure`, :func:`render_report`, the number
format) lives in :mod:`bench.report` and is re-exported here; this module assembles the reports of every
track of every ``results/<dataset>/`` into one file, with the run's settings and wall times, and refuses
results that a committed tree did not make (:func:`unpublishable`).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

from bench.report import (
    DIGITS,
    PM,
    Figure,
    Table,
    _markdown,
    format_number,
    frame_markdown,
    markdown_table,
    mean_pm_std,
    render_report,
    summarize,
)
from dataformat.atomic import atomic_write_text

__all__ = ["DIGITS", "PM", "Figure", "Table", "UnpublishableError", "demote_headings", "format_number",
           "frame_markdown", "markdown_table", "mean_pm_std", "rebase_links", "render_dataset", "render_readme",
           "render_report", "summarize", "unpublishable", "unpublishable_tracks"]

_LINK = re.compile(r"(!?\[[^\]]*\]\()([^)\s]+)(\))|(src=\")([^\"]+)(\")")


def rebase_links(markdown: str, prefix: str) -> str:
    """Prefix relative link/image targets with ``prefix`` (absolute, URL and #anchor targets are left)."""

    def fix(m: re.Match) -> str:
        a, target, b = (m.group(1), m.group(2), m.group(3)) if m.group(1) else (m.group(4), m.group(5), m.group(6))
        if re.match(r"^([a-z]+:|/|#)", target):
            return m.group(0)
        return f"{a}{prefix.rstrip('/')}/{target}{b}"

    return _LINK.sub(fix, markdown)


TRACK_HEADING_LEVEL = 4
"""results/README.md is ``#`` title, ``##`` dataset, ``###`` track: a track's own headings start at ``####``."""
_ATX = re.compile(r"^( {0,3})(#{1,6})(?=[ \t]|$)(.*)$")
_SETEXT = re.compile(r"^ {0,3}(=+|-+)[ \t]*$")
_FENCE = re.compile(r"^ {0,3}(`{3,}|~{3,})")


def demote_headings(markdown: str, level: int = TRACK_HEADING_LEVEL) -> str:
    r"""Shift every heading of ``markdown`` by one amount so that the shallowest becomes ``level``.

    ATX headings (``## x``) and setext headings (a line underlined with ``===`` / ``---``, written
    back as ATX) are moved; lines inside fenced code blocks, table rows and ``#`` without a following
    space (``#5``) are not headings and stay. Depths beyond 6 (Markdown's deepest) become 6. Text
    without headings is returned unchanged; a report may start deeper than ``level`` (it is moved up).

    Example:
        >>> print(demote_headings("## Title\ntext\n### Sub"))
        #### Title
        text
        ##### Sub
    """
    lines = markdown.split("\n")
    heads: dict[int, tuple[int, str]] = {}  # line index -> (depth, text); setext: index of the text line
    drop: set[int] = set()  # setext underlines
    fence = None
    for i, line in enumerate(lines):
        m = _FENCE.match(line)
        if fence is not None:
            if m and m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence) and not line.strip(" `~"):
                fence = None
            continue
        if m:
            fence = m.group(1)
            continue
        a = _ATX.match(line)
        if a:
            heads[i] = (len(a.group(2)), re.sub(r"[ \t]+#+[ \t]*$|^[ \t]*#+[ \t]*$", "", a.group(3)).strip())
            continue
        u = _SETEXT.match(line)
        prev = lines[i - 1] if i else ""
        if (u and prev.strip() and i - 1 not in heads and not prev.lstrip().startswith(("|", ">", "-", "*", "+"))
                and not _SETEXT.match(prev)):
            heads[i - 1] = (1 if u.group(1)[0] == "=" else 2, prev.strip())
            drop.add(i)
    if not heads:
        return markdown
    shift = level - min(d for d, _ in heads.values())
    out = []
    for i, line in enumerate(lines):
        if i in drop:
            continue
        if i in heads:
            d, text = heads[i]
            line = "#" * min(max(d + shift, 1), 6) + (f" {text}" if text else "")
        out.append(line)
    return "\n".join(out)


def _settings_section(run: dict) -> str:
    s = run.get("settings", {})
    rows = [[k, format_number(s.get(k))] for k in ("profile", "seed", "device", "dataset_dir", "force")]
    rows += [["command", f"`{run.get('command')}`"], ["started (UTC)", str(run.get("started"))],
             ["finished (UTC)", str(run.get("finished"))],
             ["dataset fingerprint (sha256 of SHA256SUMS)", f"`{str(run.get('dataset_fingerprint'))[:16]}…`"]]
    for k, v in (run.get("dataset") or {}).items():
        if v is not None:
            rows.append([f"dataset {k}", format_number(json.dumps(v) if isinstance(v, dict) else v)])
    for k, v in (run.get("machine") or {}).items():
        rows.append([f"machine {k}", format_number(v)])
    for k, v in (run.get("versions") or {}).items():
        rows.append([f"version {k}", format_number(v)])
    text = "#### Settings\n\n" + _markdown(["setting", "value"], rows)
    text += f"\nSSIM: {run.get('ssim_call')}\n"
    return text


def render_dataset(results_dir: Path, readme_dir: Path, registry=None) -> tuple[str, list[str]]:
    """Markdown for one results/<dataset>/ and the list of problems (failed tracks or reports).

    ``registry`` is the runner's (default bench.tracks.TRACKS); reports appear in its order.
    """
    from bench.runner import load_track
    from bench.tracks import TRACKS

    registry = TRACKS if registry is None else registry
    run = json.loads((results_dir / "run.json").read_text())
    tracks = run.get("tracks", {})
    problems = []
    parts = [f"## {results_dir.name}\n", _settings_section(run)]
    wall = [[n, t.get("status", "?"), format_number(float(t.get("wall_s", float("nan"))))] for n, t in tracks.items()]
    parts.append("#### Wall time per track (s)\n\n" + _markdown(["track", "status", "wall_s"], wall))
    skipped = {}
    if (results_dir / "skipped.json").exists():
        skipped = json.loads((results_dir / "skipped.json").read_text())
    if skipped:
        parts.append("#### Skipped tracks\n\n" + _markdown(["track", "reason"],
                                                            [[n, format_number(r)] for n, r in skipped.items()]))
    failed = {n: t for n, t in tracks.items() if t.get("status") == "failed"}
    if failed:
        last = {n: ((t.get("traceback") or "").strip().splitlines() or [""])[-1] for n, t in failed.items()}
        rows = [[n, format_number(line)] for n, line in last.items()]
        parts.append("#### Failed tracks\n\n" + _markdown(["track", "error (last line; full traceback in run.json)"],
                                                           rows))
        problems += [f"{results_dir.name}/{n}: track failed" for n in failed]
    prefix = os.path.relpath(results_dir, readme_dir)
    for name in [n for n in registry if tracks.get(n, {}).get("status") in ("done", "current")]:
        try:
            md = load_track(name, registry).report(results_dir / name)
        except Exception as e:  # noqa: BLE001 - one broken report must not hide the others
            md = f"_report() failed: {type(e).__name__}: {e}_\n"
            problems.append(f"{results_dir.name}/{name}: report failed: {e}")
        parts.append(f"### {name}\n\n" + rebase_links(demote_headings(md.strip()), prefix) + "\n")
    return "\n".join(parts), problems


class UnpublishableError(RuntimeError):
    """Results (or the tree rendering them) have uncommitted changes and ``--allow-dirty`` was not given."""


def unpublishable(results_root: Path, checkout_version: str | None) -> list[str]:
    """Why the results under ``results_root`` cannot be published as they are (empty: they can).

    Each track of each ``<dataset>/run.json`` must have been run from a clean commit (its ``code_version``),
    and the checkout rendering the tables must be clean too (``checkout_version``, see bench.provenance).
    """
    from bench.provenance import is_publishable

    reasons = []
    if not is_publishable(checkout_version):
        reasons.append(f"this checkout is {checkout_version or 'not a git checkout'}")
    for d in sorted(d for d in Path(results_root).iterdir() if (d / "run.json").exists()):
        reasons += unpublishable_tracks(d)
    return reasons


def unpublishable_tracks(results_dir: Path) -> list[str]:
    """The finished tracks of one ``results/<dataset>/`` that no clean commit ran (their run.json
    ``code_version`` is unknown or ``…-dirty``), as "<dataset>/<track> was run at <version>"."""
    from bench.provenance import is_publishable

    tracks = json.loads((Path(results_dir) / "run.json").read_text()).get("tracks", {})
    return [f"{Path(results_dir).name}/{name} was run at {t.get('code_version') or 'an unknown version'}"
            for name, t in tracks.items()
            if t.get("status") in ("done", "current") and not is_publishable(t.get("code_version"))]


def render_readme(results_root: Path, out: Path, registry=None, *, allow_dirty: bool = False,
                  checkout_version: str | None = None) -> list[str]:
    """Write ``out`` (atomically) from every results_root/<dataset>/run.json; returns the problems found.

    Raises :class:`UnpublishableError` when :func:`unpublishable` names a reason and ``allow_dirty`` is
    False; with ``allow_dirty`` the reasons are printed at the top of the tables. ``checkout_version``
    defaults to this checkout's (bench.provenance.code_version).
    """
    from bench.provenance import code_version

    results_root, out = Path(results_root), Path(out)
    dirs = sorted(d for d in results_root.iterdir() if (d / "run.json").exists())
    if not dirs:
        raise FileNotFoundError(f"{results_root}: no results/<dataset>/run.json found; run `python -m bench run` first")
    dirty = unpublishable(results_root, checkout_version if checkout_version is not None else code_version())
    if dirty and not allow_dirty:
        raise UnpublishableError("refusing to publish results from uncommitted code (" + "; ".join(dirty)
                                 + "): commit, re-run the tracks, or pass --allow-dirty")
    out.parent.mkdir(parents=True, exist_ok=True)
    parts = [
        "# Benchmark results\n",
        f"Generated by `python -m bench tables {results_root} --out {out}` from the CSV/JSON files under "
        f"`{results_root}/` (every number comes from those files). Do not edit by hand.\n",
    ]
    if dirty:
        parts.append("> **Published with `--allow-dirty`:** " + "; ".join(dirty) + ". These numbers cannot be "
                     "reproduced from a commit.\n")
    problems = []
    for d in dirs:
        md, p = render_dataset(d, out.parent, registry)
        parts.append(md)
        problems += p
    atomic_write_text(out, "\n".join(parts))
    return problems
