"""Tidy frames to Markdown: the report layer every track's ``report_items`` is rendered through.

A track describes its report as a list of :class:`Table` (a tidy DataFrame exactly as shown), :class:`Figure`
and prose; :func:`render_report` turns that list into Markdown, so tests check the frames and every table
reads alike. :func:`markdown_table` (mean ± std over seeds) and :func:`frame_markdown` (one row per
DataFrame row) are the two table layouts. This module imports nothing of bench, so the track interface
(:mod:`bench.tracks.base`) and the published tables (:mod:`bench.tables`) can both build on it.

Numbers are printed with :data:`DIGITS` significant digits by :func:`format_number` (fixed point for
1e-4 <= |x| < 1e6, else scientific); ``mean ± std`` uses the sample standard deviation (ddof = 1) over the
rows of a group and omits it for one row.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence

import pandas as pd

__all__ = ["DIGITS", "PM", "Figure", "Table", "format_number", "frame_markdown", "markdown_table", "mean_pm_std",
           "render_report", "summarize"]

DIGITS = 3
"""Significant digits of every number in the published tables."""
PM = " ± "


def format_number(x, digits: int = DIGITS) -> str:
    """One cell: integers as is, floats with ``digits`` significant digits, NaN as "–", text unchanged."""
    if isinstance(x, bool) or x is None:
        return str(x)
    if getattr(getattr(x, "dtype", None), "kind", "") == "b":  # numpy bool
        return str(bool(x))
    if isinstance(x, int) or (hasattr(x, "dtype") and getattr(x.dtype, "kind", "") in "iu"):
        return str(int(x))
    if isinstance(x, float) or hasattr(x, "dtype"):
        x = float(x)
        if math.isnan(x):
            return "–"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        if x == 0:
            return "0"
        e = math.floor(math.log10(abs(x)))
        if -4 <= e < 6:  # fixed point with `digits` significant digits (trailing zeros kept)
            return f"{x:.{max(digits - 1 - e, 0)}f}"
        return f"{x:.{digits - 1}e}"
    return str(x).replace("|", "\\|").replace("\n", " ")


def _markdown(header: list[str], rows: Iterable[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def frame_markdown(df: pd.DataFrame, columns: list[str] | None = None, digits: int = DIGITS) -> str:
    """A DataFrame as a Markdown table, one row per DataFrame row (``columns`` selects and orders)."""
    columns = list(df.columns) if columns is None else columns
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise KeyError(f"frame_markdown: columns {missing} not in the table (has {list(df.columns)})")
    return _markdown(columns, ([format_number(v, digits) for v in row] for row in df[columns].itertuples(index=False)))


def summarize(df: pd.DataFrame, by: list[str], values: list[str]) -> pd.DataFrame:
    """Mean, sample std and count of ``values`` over the rows sharing ``by`` (usually: over seeds).

    Returns:
        one row per group (in first-appearance order) with columns ``by``, ``<v>_mean``, ``<v>_std``
        (NaN for a single row) and ``n`` (rows in the group).
    """
    missing = [c for c in [*by, *values] if c not in df.columns]
    if missing:
        raise KeyError(f"summarize: columns {missing} not in the table (has {list(df.columns)})")
    g = df.groupby(by, sort=False, dropna=False)[values]
    out = pd.concat([g.mean().add_suffix("_mean"), g.std(ddof=1).add_suffix("_std")], axis=1)
    out["n"] = g.size()
    return out.reset_index()


def mean_pm_std(mean: float, std: float, digits: int = DIGITS) -> str:
    """"m ± s" (or "m" when std is NaN, i.e. one seed)."""
    if std is None or (isinstance(std, float) and math.isnan(std)):
        return format_number(mean, digits)
    return format_number(mean, digits) + PM + format_number(std, digits)


def markdown_table(
    df: pd.DataFrame,
    by: list[str],
    values: list[str],
    digits: int = DIGITS,
    headers: dict[str, str] | None = None,
    show_n: bool = True,
) -> str:
    """Markdown of :func:`summarize`: one row per group, each value as "mean ± std" over its rows.

    Args:
        df: tidy results, one row per (setting, seed).
        by: the columns naming a setting (e.g. ["model", "loss"]).
        values: the measured columns (e.g. ["ssim_normal", "wall_s"]).
        headers: optional display names for columns.
        show_n: add an "n" column (rows = seeds averaged).

    Example:
        >>> df = pd.DataFrame({"loss": ["L1", "L1"], "seed": [0, 1], "ssim": [0.5, 0.7]})
        >>> print(markdown_table(df, ["loss"], ["ssim"]), end="")
        | loss | ssim | n |
        |---|---|---|
        | L1 | 0.600 ± 0.141 | 2 |
    """
    headers = headers or {}
    s = summarize(df, by, values)
    cols = [headers.get(c, c) for c in [*by, *values]] + (["n"] if show_n else [])
    rows = []
    for _, r in s.iterrows():
        row = [format_number(r[c], digits) for c in by]
        row += [mean_pm_std(r[f"{v}_mean"], r[f"{v}_std"], digits) for v in values]
        rows.append(row + ([str(int(r["n"]))] if show_n else []))
    return _markdown(cols, rows)


@dataclasses.dataclass(frozen=True)
class Table:
    """One table of a report: ``frame`` holds exactly the rows and columns shown (what tests check).

    ``pm`` maps a shown value column to its spread column (e.g. ``{"ssim": "ssim_std"}``): the cell reads
    "value ± spread" and the spread column is not shown on its own.
    """

    frame: pd.DataFrame
    title: str = ""
    """A heading above the table (rendered one level below the track's heading); "" for none."""
    caption: str = ""
    """Prose between the heading and the table."""
    columns: tuple[str, ...] | None = None
    """Columns shown, in order (default: every column of ``frame`` but the spread columns of ``pm``)."""
    pm: dict[str, str] = dataclasses.field(default_factory=dict)

    def markdown(self, digits: int = DIGITS) -> str:
        spread = set(self.pm.values())
        cols = list(self.columns) if self.columns is not None else [c for c in self.frame.columns if c not in spread]
        missing = [c for c in [*cols, *spread] if c not in self.frame.columns]
        if missing:
            raise KeyError(f"Table {self.title!r}: columns {missing} not in the frame (has {list(self.frame.columns)})")
        rows = []
        for _, r in self.frame.iterrows():
            rows.append([mean_pm_std(r[c], r[self.pm[c]], digits) if c in self.pm else format_number(r[c], digits)
                         for c in cols])
        return _markdown(cols, rows)


@dataclasses.dataclass(frozen=True)
class Figure:
    """A figure of a report: ``path`` relative to the track's results folder."""

    path: str
    alt: str
    caption: str = ""


def render_report(items: Sequence[Table | Figure | str], track_dir: str) -> str:
    """Markdown of a track's report items (``track_dir``: the results sub-folder, for figure links).

    Tables titled "x" become ``### x`` headings (the published README demotes them under the track),
    prose is kept as is, figures become image links relative to the dataset's results folder.

    Example:
        >>> t = Table(pd.DataFrame({"loss": ["L1"], "ssim": [0.6], "ssim_std": [0.1]}), title="SSIM",
        ...           pm={"ssim": "ssim_std"})
        >>> print(render_report(["Intro.", t], "materials"), end="")
        Intro.
        <BLANKLINE>
        ### SSIM
        <BLANKLINE>
        | loss | ssim |
        |---|---|
        | L1 | 0.600 ± 0.100 |
    """
    out = []
    for item in items:
        if isinstance(item, Table):
            head = f"### {item.title}\n\n" if item.title else ""
            cap = f"{item.caption}\n\n" if item.caption else ""
            out.append(head + cap + item.markdown())
        elif isinstance(item, Figure):
            out.append(f"![{item.alt}]({track_dir}/{item.path})" + (f"\n\n{item.caption}" if item.caption else ""))
        else:
            out.append(str(item).strip())
    return "\n\n".join(x.rstrip("\n") for x in out if x) + "\n"
