"""Writers every track shares: tidy CSVs, JSON and figures, each written atomically (dataformat.atomic).

A track writes its raw results with these and nothing else, so that a killed run never leaves a torn
file that a resumed run or ``bench tables`` would trip over.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pandas as pd

from dataformat.atomic import atomic_path, atomic_write_json

__all__ = ["read_csv", "save_figure", "write_csv", "write_json"]


def write_csv(path: str | os.PathLike, df: pd.DataFrame) -> Path:
    """Write a tidy table (no index) atomically; returns the path."""
    path = Path(path)
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False)
    return path


def read_csv(path: str | os.PathLike) -> pd.DataFrame:
    """Read a table written by :func:`write_csv`; a missing file is an error naming it and its track."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: missing (has the {path.parent.name} track run?)")
    return pd.read_csv(path)


def write_json(path: str | os.PathLike, obj: Any, *, indent: int = 2) -> Path:
    """Write JSON (sorted keys; NaN refused) atomically; returns the path."""
    atomic_write_json(path, obj, indent=indent)
    return Path(path)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically (the temporary keeps the suffix, so the format is kept) and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
    finally:
        plt.close(fig)
    return path
