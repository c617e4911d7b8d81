"""Do two benchmark runs agree on every table, timings aside? ``python -m bench compare RUN_A RUN_B``.

Every CSV under the two result folders (matched by relative path) is read and compared cell by cell, in row
order. Left out of the comparison, because they measure the machine rather than the method:

- **timing and resource columns** (:data:`TIMING_COLUMN`): ``wall_s`` and every ``*_s``, seconds, times,
  ``s_per_frame``, milliseconds, fps, calibration, dates and code versions, and memory (``*_mb``, bytes, RSS);
- **rows read from timings** (:data:`TIMING_ROW`): a row whose text names a time or a speed (a target such as
  "fusion ≥ 5× gradslam's speed") has only its text compared, not its numbers or verdict.

Numbers compare equal when both are NaN or when ``|a − b| ≤ atol + rtol·|b|`` (default 0, 0: exactly).
The result is one line per table (``same``, ``differs``, ``only in A/B``) and, for a table that differs, its
columns with the number of differing cells and the largest absolute and relative difference.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["TIMING_COLUMN", "TIMING_ROW", "TableDiff", "compare_runs", "compare_tables", "main"]

TIMING_COLUMN = re.compile(r"(^|_)(s|seconds|sec|time|times|ms|fps|mb|bytes|rss|date|started|finished)(_|$)"
                           r"|^s_per_|_s_per_|calibration|code_version|timer|threads|^python$"
                           r"|^labels_share$|^overhead_share|^ratio_to_lr9$|^meets_target$", re.I)
"""Column names that hold timings (and shares or ratios of times: render's ``labels_share`` and
``overhead_share*``, loss_estimators' ``ratio_to_lr9`` and its verdict ``meets_target``), memory, or the
machine's and code's identity."""
TIMING_ROW = re.compile(r"\btime\b|speed|s/frame|seconds|step time", re.I)
"""Text that marks a row as read from timings (its numbers and verdict are then timings too)."""


@dataclasses.dataclass(frozen=True)
class TableDiff:
    """How one table of run B differs from run A's.

    ``status``: "same", "differs", "only in A" or "only in B"; ``columns``: per differing column, (cells
    differing, largest |Δ|, largest |Δ|/|a|) (NaN for text columns); ``shape``: a row or column-set mismatch,
    or ""; ``ignored``: the columns left out as timings.
    """

    path: str
    status: str
    columns: dict[str, tuple[int, float, float]] = dataclasses.field(default_factory=dict)
    shape: str = ""
    ignored: tuple[str, ...] = ()


def _timing_rows(df: pd.DataFrame) -> np.ndarray:
    """(rows,) bool: rows whose text cells name a time or a speed."""
    text = df.select_dtypes(include=["object", "string"])
    if text.empty:
        return np.zeros(len(df), bool)
    return text.apply(lambda col: col.astype(str).str.contains(TIMING_ROW)).any(axis=1).to_numpy()


def compare_tables(a: pd.DataFrame, b: pd.DataFrame, path: str = "", *, rtol: float = 0.0,
                   atol: float = 0.0) -> TableDiff:
    """Compare table b against a (timing columns and the numbers of timing rows left out)."""
    ignored = tuple(c for c in dict.fromkeys([*a.columns, *b.columns]) if TIMING_COLUMN.search(str(c)))
    a, b = a.drop(columns=[c for c in ignored if c in a]), b.drop(columns=[c for c in ignored if c in b])
    shape = []
    if list(a.columns) != list(b.columns):
        shape.append(f"columns only in A: {sorted(set(a.columns) - set(b.columns))}, only in B: "
                     f"{sorted(set(b.columns) - set(a.columns))}")
    if len(a) != len(b):
        shape.append(f"{len(a)} rows in A, {len(b)} in B")
    n = min(len(a), len(b))
    a, b = a.iloc[:n].reset_index(drop=True), b.iloc[:n].reset_index(drop=True)
    timing = _timing_rows(a) | _timing_rows(b)
    cols = {}
    for c in [c for c in a.columns if c in b.columns]:
        x, y = a[c], b[c]
        numeric = pd.api.types.is_numeric_dtype(x) and pd.api.types.is_numeric_dtype(y) \
            and not pd.api.types.is_bool_dtype(x) and not pd.api.types.is_bool_dtype(y)
        if numeric:
            xv, yv = x.to_numpy(np.float64), y.to_numpy(np.float64)
            with np.errstate(invalid="ignore", divide="ignore"):
                d = np.abs(xv - yv)
                agree = (xv == yv) | (np.isnan(xv) & np.isnan(yv)) | (d <= atol + rtol * np.abs(xv))  # inf == inf
                rel = d / np.abs(xv)
            bad = ~agree & ~timing  # NaN against a number differs
            if bad.any():
                fin = bad & np.isfinite(d)
                cols[c] = (int(bad.sum()), float(d[fin].max()) if fin.any() else float("inf"),
                           float(rel[fin & np.isfinite(rel)].max()) if (fin & np.isfinite(rel)).any() else float("nan"))
        else:
            bad = ~((x.astype(str) == y.astype(str)) | (x.isna() & y.isna())).to_numpy()
            bad &= ~timing if c not in ("target", "claim") else np.ones(n, bool)  # a timing row's text still counts
            if bad.any():
                cols[c] = (int(bad.sum()), float("nan"), float("nan"))
    status = "same" if not cols and not shape else "differs"
    return TableDiff(path, status, cols, "; ".join(shape), ignored)


def compare_runs(run_a: Path, run_b: Path, *, rtol: float = 0.0, atol: float = 0.0) -> list[TableDiff]:
    """Every CSV of two result folders, matched by path relative to the folder, compared by :func:`compare_tables`."""
    run_a, run_b = Path(run_a), Path(run_b)
    paths_a = {p.relative_to(run_a).as_posix() for p in run_a.rglob("*.csv")}
    paths_b = {p.relative_to(run_b).as_posix() for p in run_b.rglob("*.csv")}
    out = []
    for rel in sorted(paths_a | paths_b):
        if rel not in paths_b:
            out.append(TableDiff(rel, "only in A"))
        elif rel not in paths_a:
            out.append(TableDiff(rel, "only in B"))
        else:
            out.append(compare_tables(pd.read_csv(run_a / rel), pd.read_csv(run_b / rel), rel, rtol=rtol, atol=atol))
    return out


def format_diffs(diffs: list[TableDiff]) -> str:
    """One line per table, and per differing column its cell count and largest differences."""
    lines = []
    for d in diffs:
        lines.append(f"{d.status:9s} {d.path}" + (f"  [{d.shape}]" if d.shape else ""))
        for c, (n, dabs, drel) in d.columns.items():
            lines.append(f"          {c}: {n} cells, max |Δ| {dabs:.3g}, max |Δ|/|a| {drel:.3g}")
    same = sum(d.status == "same" for d in diffs)
    lines.append(f"{same} of {len(diffs)} tables agree (timing columns and timing rows aside)")
    return "\n".join(lines)


def main(run_a: Path, run_b: Path, *, rtol: float = 0.0, atol: float = 0.0) -> int:
    """Print the comparison; 0 when every table agrees, 1 otherwise, 2 when a folder is missing."""
    missing = [str(p) for p in (run_a, run_b) if not Path(p).is_dir()]
    if missing:
        print(f"error: no results folder at {', '.join(missing)}")
        return 2
    diffs = compare_runs(run_a, run_b, rtol=rtol, atol=atol)
    print(format_diffs(diffs))
    return 0 if all(d.status == "same" for d in diffs) else 1
