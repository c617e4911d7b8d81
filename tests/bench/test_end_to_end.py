"""End to end on the tiny dataset: ``python -m bench run --profile quick`` then ``python -m bench tables``.

Runs every registered track whose module exists, checks the contract of bench/tracks/base.py (every
CSV has a ``wall_s`` column — or ``wall_s_mean`` for a summary over seeds —, a PNG plot, a report with
tables, README links that resolve), and recomputes every number of every report table from the
track's raw CSVs with an independent loop below (mean and sample std over the rows of a group, or a
matching CSV row). Registered track modules that do not exist make the test fail at the end.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.runner import load_track
from bench.tables import demote_headings, format_number, rebase_links
from bench.tracks import TRACKS

REPO = Path(__file__).resolve().parents[2]
MAX_FILTER_VALUES = 30
"""A table built from a subset of a CSV is matched by trying one extra equality filter on a column with
at most this many distinct values (e.g. the materials track's per-model tables)."""


def _module_exists(spec: str) -> bool:
    module = spec.split(":")[0]
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def _split_row(line: str) -> list[str]:
    cells = re.split(r"(?<!\\)\|", line.strip()[1:-1])
    return [c.strip().replace("\\|", "|") for c in cells]


def _tables(md: str) -> list[tuple[list[str], list[list[str]]]]:
    """Markdown tables as (header, rows)."""
    out, block = [], []
    for line in md.splitlines() + [""]:
        if line.strip().startswith("|"):
            block.append(line)
            continue
        if len(block) >= 2 and re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", block[1].strip()):
            out.append((_split_row(block[0]), [_split_row(l) for l in block[2:]]))
        block = []
    return out


BLANK = ("", "–", "nan", "NaN", "None")
"""Cells that stand for a missing value (NaN in the CSV)."""


def _as_float(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def _number_matches(cell: str, value) -> bool:
    """A displayed number matches a value if it is the value rounded to the digits shown.

    Format-agnostic (tracks may print 3 or 4 significant digits, fixed or scientific): the tolerance
    is half a unit of the last digit shown ("0.09414" ± 5e-6, "7.943e-05" ± 5e-9, "20687" ± 0.5).
    """
    if cell in BLANK:
        return value is None or (isinstance(value, float) and math.isnan(value))
    x = _as_float(cell)
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False
    if x is None or math.isnan(v):
        return False
    if math.isinf(x) or math.isinf(v):
        return x == v
    mantissa, _, exp = cell.lower().lstrip("+-").partition("e")
    decimals = len(mantissa.partition(".")[2])
    unit = 10.0 ** (-decimals) * 10.0 ** (int(exp) if exp else 0)
    return abs(x - v) <= 0.5 * unit * (1 + 1e-9) + 1e-300


def _cell_matches(cell: str, value) -> bool:
    """Numbers by value (see :func:`_number_matches`), anything else as format_number prints it."""
    if cell in BLANK or _as_float(cell) is not None:
        if isinstance(value, (bool, np.bool_)):
            return cell == str(bool(value))
        return _number_matches(cell, value)
    return cell == format_number(value).replace("\\|", "|")


def _mean_std_matches(cell: str, values: pd.Series) -> bool:
    """Independent "mean ± std" over the non-NaN rows (sample std, ddof = 1), as pandas' groupby does."""
    v = pd.to_numeric(values, errors="coerce").to_numpy(dtype=float)
    v = v[~np.isnan(v)]
    if len(v) == 0:
        return cell in BLANK
    m = float(sum(v) / len(v))
    mean_cell, _, std_cell = cell.partition(" ± ")
    if len(v) == 1 or not std_cell:
        return not std_cell and _number_matches(mean_cell, m) and (len(v) == 1 or float(np.std(v)) == 0.0)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1))
    return _number_matches(mean_cell, m) and _number_matches(std_cell, s)


def _filters(df: pd.DataFrame, header: list[str]):
    yield df
    for c in df.columns:
        if c in header:
            continue
        vals = df[c].dropna().unique()
        if 1 < len(vals) <= MAX_FILTER_VALUES:
            for v in vals:
                yield df[df[c] == v]


def _summary_row_ok(df: pd.DataFrame, header: list[str], row: list[str], k: int, has_n: bool) -> bool:
    by, values = header[:k], header[k:len(header) - has_n]
    for sub in _filters(df, header):
        grp = sub
        for c, cell in zip(by, row[:k]):
            grp = grp[grp[c].map(lambda v, cell=cell: _cell_matches(cell, v))]
        if len(grp) == 0:
            continue
        if has_n and row[-1] != str(len(grp)):
            continue
        if all(_mean_std_matches(cell, grp[c]) for c, cell in zip(values, row[k:k + len(values)])):
            return True
    return False


def _plain_row_ok(df: pd.DataFrame, header: list[str], row: list[str]) -> bool:
    ok = np.ones(len(df), dtype=bool)
    for c, cell in zip(header, row):
        ok &= df[c].map(lambda v, cell=cell: _cell_matches(cell, v)).to_numpy(dtype=bool)
        if not ok.any():
            return False
    return True


def _is_number(cell: str) -> bool:
    try:
        float(cell.split(" ± ")[0])
        return True
    except ValueError:
        return False


def verify_table(csvs: dict[str, pd.DataFrame], header: list[str], rows: list[list[str]]) -> str | None:
    """None if every row is a CSV row or a group's mean ± std of some CSV of the track; else why not.

    A column the CSV lacks is accepted only if none of its cells is a number (e.g. a "yes"/"no"
    verdict the report derives): every number must come from the CSV.
    """
    has_n = header[-1] == "n"
    cols = header[:-1] if has_n else header
    if not any(_is_number(c) for r in rows for c in r):
        return None  # no number to recompute (prose cells such as "0.05 s/frame, 5×" are not checked)
    summary_style = has_n or any(" ± " in c for r in rows for c in r)
    tried = []
    for name, df in csvs.items():
        keep = [i for i, c in enumerate(cols) if c in df.columns]
        textual = all(not _is_number(r[i]) for i, c in enumerate(cols) if c not in df.columns for r in rows)
        if not keep or not textual:
            continue
        tried.append(name)
        if has_n:
            keep.append(len(header) - 1)
        h = [header[i] for i in keep]
        sub = [[r[i] for i in keep] for r in rows]
        if summary_style:
            for k in range(1, len(h) - has_n):
                if all(_summary_row_ok(df, h, r, k, has_n) for r in sub):
                    return None
        elif all(_plain_row_ok(df, h, r) for r in sub):
            return None
    if not tried:
        return f"no CSV of the track has the (numeric) columns {cols}"
    return f"rows not recomputable from {sorted(tried)}: {rows[:3]}"


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_quick_run_and_tables(tiny_dataset, tmp_path):
    present = [n for n, spec in TRACKS.items() if _module_exists(spec)]
    missing = sorted(set(TRACKS) - set(present))
    results = tmp_path / "results"
    out = results / Path(tiny_dataset).name
    cmd = [sys.executable, "-m", "bench", "run", str(tiny_dataset), "--profile", "quick", "--out", str(out),
           "--device", "cpu", "--no-progress", "--tracks", ",".join(present)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    run = json.loads((out / "run.json").read_text())
    failed = {n: t.get("traceback", "") for n, t in run["tracks"].items() if t["status"] == "failed"}
    assert not failed, "tracks failed:\n" + "\n".join(f"--- {n}\n{tb}" for n, tb in failed.items())
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert run["settings"]["profile"] == "quick" and run["versions"]["torch"] and run["machine"]["cores"]

    readme = results / "README.md"
    proc = subprocess.run([sys.executable, "-m", "bench", "tables", str(results), "--out", str(readme),
                           "--allow-dirty"],  # the suite also runs on a checkout with uncommitted changes
                          cwd=REPO, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = readme.read_text()
    assert "gaussian_weights=True" in text and "version torch" in text

    skipped = json.loads((out / "skipped.json").read_text())
    problems = []
    for name in present:
        status = run["tracks"][name]["status"]
        if status == "skipped":
            assert skipped[name] and f"| {name} | {format_number(skipped[name])} |" in text
            continue
        assert status == "done", (name, status)
        tdir = out / name
        csvs = {str(p.relative_to(tdir)): pd.read_csv(p) for p in sorted(tdir.rglob("*.csv"))}
        assert csvs, f"{name}: wrote no CSV"
        for f, df in csvs.items():
            if not any(c == "wall_s" or c.startswith("wall_s_") for c in df.columns):
                problems.append(f"{name}/{f}: no wall_s column (bench/tracks/base.py contract)")
        pngs = sorted(tdir.rglob("*.png"))
        if not pngs:
            problems.append(f"{name}: no PNG plot")
        md = load_track(name).report(tdir)
        assert rebase_links(demote_headings(md.strip()), out.name) in text, f"{name}: report missing from README"
        for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", rebase_links(md, out.name)):
            if not (readme.parent / link).exists():
                problems.append(f"{name}: README links to missing {link}")
        tables = _tables(md)
        if not tables:
            problems.append(f"{name}: report has no table")
        for header, rows in tables:
            why = verify_table(csvs, header, rows)
            if why:
                problems.append(f"{name}: table {header}: {why}")
    assert not problems, "\n".join(problems)
    if missing:
        pytest.fail(f"registered track modules missing: {', '.join(missing)} (bench/tracks/__init__.py TRACKS)")


class TestVerifier:
    """The recomputation above must reject tables that do not come from the CSV."""

    def test_accepts_and_rejects(self):
        from bench.tables import frame_markdown, markdown_table

        df = pd.DataFrame({"model": ["a"] * 4 + ["b"] * 4, "loss": ["L1", "L1", "LR", "LR"] * 2,
                           "seed": [0, 1] * 4, "ssim": np.linspace(0.1, 0.8, 8), "wall_s": np.arange(8.0)})
        csvs = {"r.csv": df}
        for md in (markdown_table(df[df.model == "b"], ["loss"], ["ssim", "wall_s"]),
                   markdown_table(df, ["model", "loss"], ["ssim"]), frame_markdown(df, ["model", "seed", "ssim"])):
            [(h, rows)] = _tables(md)
            assert verify_table(csvs, h, rows) is None, md
        # Another track's own 4-significant-digit formatting is matched by value.
        four = "| model | seed | ssim |\n|---|---|---|\n" + "".join(
            f"| {m} | {s} | {v:.4g} |\n" for m, s, v in zip(df.model, df.seed, df.ssim))
        [(h, rows)] = _tables(four)
        assert verify_table(csvs, h, rows) is None
        bad = markdown_table(df.assign(ssim=df.ssim + 0.01), ["model", "loss"], ["ssim"])
        [(h, rows)] = _tables(bad)
        assert "not recomputable" in verify_table(csvs, h, rows)
        [(h, rows)] = _tables(frame_markdown(df.assign(extra=1), ["model", "extra"]))
        assert "no CSV of the track has the (numeric) columns" in verify_table(csvs, h, rows)
        [(h, rows)] = _tables(frame_markdown(df.assign(verdict="yes"), ["model", "seed", "verdict"]))
        assert verify_table(csvs, h, rows) is None  # a derived text column is fine
