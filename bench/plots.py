"""The plot helper of the tracks: error (or score) against run time, one line per setting.

Every track reports an error next to the wall seconds it cost; :func:`plot_lines` draws such a table
(``x`` against ``y``, one line per ``group`` value, optionally one panel per ``panel`` value) and saves
it atomically with :func:`bench.io.save_figure`. Matplotlib runs headless (Agg).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from bench.io import save_figure

__all__ = ["new_figure", "plot_lines"]


def new_figure(ncols: int = 1, nrows: int = 1, *, panel_size: tuple[float, float] = (5.0, 3.6)):
    """(figure, axes (nrows, ncols) array) with the Agg backend; save with :func:`bench.io.save_figure`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, figsize=(panel_size[0] * ncols, panel_size[1] * nrows), squeeze=False)


def plot_lines(df: pd.DataFrame, x: str, y: str, path: str | os.PathLike, *, group: str | Sequence[str] | None = None,
               panel: str | None = None, title: str = "", xlabel: str | None = None, ylabel: str | None = None,
               logx: bool = False, logy: bool = False, marker: str = ".") -> Path:
    """Lines of ``y`` against ``x``, one per value of ``group``, one panel per value of ``panel``.

    Args:
        df: a tidy table (one row per point).
        x, y: its columns on the axes (rows sorted by ``x`` within a line).
        path: the PNG to write (atomically).
        group: column(s) whose values make one line each (legend labels "a / b").
        panel: column whose values make one panel each (titled "<title>: <value>").
        logx, logy: log axes.

    Returns:
        ``path``. Raises ``KeyError`` naming a missing column.
    """
    groups = [group] if isinstance(group, str) else list(group or [])
    missing = [c for c in [x, y, *groups, *([panel] if panel else [])] if c not in df.columns]
    if missing:
        raise KeyError(f"plot_lines: columns {missing} not in the table (has {list(df.columns)})")
    panels = list(dict.fromkeys(df[panel])) if panel else [None]
    fig, axes = new_figure(len(panels))
    for ax, p in zip(axes[0], panels):
        sub = df if p is None else df[df[panel] == p]
        lines = sub.groupby(groups, sort=False) if groups else [((), sub)]
        for key, line in lines:
            key = key if isinstance(key, tuple) else (key,)
            line = line.sort_values(x)
            ax.plot(line[x], line[y], marker=marker, label=" / ".join(map(str, key)) or None)
        ax.set_title(f"{title}: {p}" if p is not None and title else (str(p) if p is not None else title), fontsize=9)
        ax.set_xlabel(xlabel or x)
        ax.set_ylabel(ylabel or y)
        if logx:
            ax.set_xscale("log")
        if logy:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        if groups:
            ax.legend(fontsize=7)
    fig.tight_layout()
    return save_figure(fig, path)
