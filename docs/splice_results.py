"""README.md's Results: the headline table, copied from the published tables under docs/results/.

    python docs/splice_results.py            # repo root; `make publish` runs it after copying the tables
    python docs/splice_results.py --check    # exit 1 when README.md's Results differ from docs/results
    python docs/splice_results.py --published docs/results/default-default --readme README.md

The headline has one row per question the benchmark answers (:data:`HEADLINE`), each with the anchor it is
read against (gradslam 0.1.0, Open3D, a target, the thesis's Table 1) and a verdict. Every cell is a cell
of a CSV under ``<published>/tables/`` (``bench.publish`` writes them: each titled table of a track's
report, exactly the frame shown), printed with ``bench.report.format_number``, so the headline and the
published Markdown show the same digits. A row names its rows by column values; a value ending in ``*``
matches a prefix; ``pick`` chooses one of several rows (the worst) and adds ``n`` and ``n_met``.

It replaces what lies between README.md's ``## Results`` and the next ``## `` heading (written atomically)
and prints "ok". It refuses — naming what it found — when a table or row is missing, or when the text
would carry a commit hash, a ``-dirty`` build state or a machine path (README.md speaks to users; how the
numbers were made is in the published folder's provenance.json).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from any folder
    sys.path.insert(0, str(REPO))

PUBLISHED = Path("docs/results/default-default")
"""The published run README.md's headline reads (relative to the repository root)."""
README_START = "## Results\n"
_NEXT_SECTION = re.compile(r"^## ", re.M)
TARGETS = "geometry/targets"
STEPS = "loss_estimators/cost_per_training_step"
CLAIMS = "materials/claims_paired_over_seeds_swatches"
THESIS = "materials/thesis_table_1_4_5_1"
S2M_RUN = "scan-paper"
"""The published run beside PUBLISHED that the Scan2Material row reads (the `paper` profile on the `scan` set:
held-out rooms; the default dataset's six rooms are a smoke run)."""
S2M_TARGET = "scan2material/target_the_best_fused_row"


@dataclasses.dataclass(frozen=True)
class Source:
    """Rows of ``tables/<table>.csv`` whose columns equal ``where`` (a value ending in ``*``: a prefix)."""

    table: str
    where: dict
    pick: str | None = None
    """None: exactly one row must match; "max <column>": the matching row with the largest value there."""
    run: str | None = None
    """Another published run, the folder of that name beside the headline's (None: the headline's own)."""


@dataclasses.dataclass(frozen=True)
class Row:
    """One headline row: ``ours``, ``anchor`` and ``verdict`` are templates over the sources' cells."""

    question: str
    sources: dict[str, Source]
    ours: str
    anchor: str
    verdict: str


def _target(target: str, method: str, sequence: str = "synthetic_240x320", **more) -> Source:
    return Source(TARGETS, {"target": target, "sequence": sequence, "method": method, **more})


HEADLINE = (
    Row("Is ∇PointFusion faster than gradslam? (s per frame, 240×320, 32 frames)",
        {"r": _target("fusion ≥ 5× gradslam's speed", "ours_fusion", frames=32)},
        "{r[measured]}", "gradslam 0.1.0: {r[reference]}", "{r[ratio]}× faster; target ≥ 5×: {r[met]}"),
    Row("Is ICP fast enough? (s per frame, 240×320)", {"r": _target("ICP ≤ 0.1 s/frame", "ours_icp", frames=32)},
        "{r[measured]}", "target: {r[reference]}", "{r[met]}"),
    Row("Is the map smaller than gradslam's? (points after 32 frames, 240×320)",
        {"r": _target("map ≤ 0.5× gradslam's points", "ours_fusion")},
        "{r[measured]}", "gradslam 0.1.0: {r[reference]}", "{r[ratio]}×; target ≤ 0.5×: {r[met]}"),
    Row("… and as complete? (recall within 1 cm)", {"r": _target("recall@1cm ≥ gradslam's", "ours_fusion")},
        "{r[measured]}", "gradslam 0.1.0: {r[reference]}", "{r[met]}"),
    Row("… and as accurate? (mean exact surface error, m)",
        {"r": _target("mean surface error ≤ gradslam's (m)", "ours_fusion")},
        "{r[measured]}", "gradslam 0.1.0: {r[reference]}", "{r[ratio]}×; {r[met]}"),
    Row("Does ICP track the rendered rooms as well as Open3D? (ATE in m, the room where Open3D comes closest)",
        {"r": Source(TARGETS, {"target": "ATE ≤ 1.25× Open3D multi-scale", "sequence": "room_*",
                               "method": "ours_icp"}, pick="max ratio")},
        "{r[measured]} ({r[sequence]})", "Open3D multi-scale ICP: {r[reference]}",
        "≤ 1.25× Open3D's on {r[n_met]} of {r[n]} rooms"),
    Row("Are L_IR and L_DR cheap? (cost of a training step, × L_R with 9 renders)",
        {"i": Source(STEPS, {"loss": "L_IR"}), "d": Source(STEPS, {"loss": "L_DR"})},
        "L_IR {i[ratio_to_lr9]}×, L_DR {d[ratio_to_lr9]}×", "targets: ≤ {i[target_ratio]}×, ≤ {d[target_ratio]}×",
        "met: {i[meets_target]}, {d[meets_target]}"),
    Row("Does L_DR beat L_R on flat swatches? (mean SSIM, paired difference, 95 % interval)",
        {"c": Source(CLAIMS, {"claim": "flat: L_DR > L_R (mean)"}), "a": Source(THESIS, {"loss": "L_DR"}),
         "b": Source(THESIS, {"loss": "L_R"})},
        "{c[diff]} [{c[ci95_low]}, {c[ci95_high]}]", "thesis: {a[mean]} vs {b[mean]}", "{c[verdict]}"),
    Row("Does L_IR beat L_R on specular albedo? (SSIM, same)",
        {"c": Source(CLAIMS, {"claim": "flat: L_IR > L_R (specular)"}), "a": Source(THESIS, {"loss": "L_IR"}),
         "b": Source(THESIS, {"loss": "L_R"})},
        "{c[diff]} [{c[ci95_low]}, {c[ci95_high]}]", "thesis: {a[specular]} vs {b[specular]}", "{c[verdict]}"),
    Row("Does Scan2Material beat its baselines on rooms it never saw? (mean SSIM, best fused row − no fusion, same)",
        {"a": Source(S2M_TARGET, {"target": "best fused row > no fusion"}, run=S2M_RUN),
         "b": Source(S2M_TARGET, {"target": "best fused row > train_mean"}, run=S2M_RUN)},
        "{a[diff]} [{a[ci95_low]}, {a[ci95_high]}]",
        "− train_mean: {b[diff]} [{b[ci95_low]}, {b[ci95_high]}]", "{a[verdict]}; vs train_mean {b[verdict]}"),
)
"""The questions the benchmark answers, one row each (at most 10: the full tables are a link away)."""

# What README.md must not carry: a git hash (7–40 hex digits with a letter and a digit), a build state, a path
# under a machine's folders.
_FORBIDDEN = {
    "a commit hash": re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b"),
    "a build state": re.compile(r"-dirty\b"),
    "a machine path": re.compile(r"(?<![\w.~])/(?:home|work|tmp|root|Users|mnt|scratch|data|var)/"),
}


class SpliceError(ValueError):
    """The published tables lack a table or row the headline needs, or the text would leak provenance."""


def _read(published: Path, table: str):
    import pandas as pd

    path = published / "tables" / f"{table}.csv"
    if not path.exists():
        raise SpliceError(f"{path}: missing (is {published} a folder `make publish` wrote?)")
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


def _cells(row, group) -> dict[str, str]:
    import numpy as np

    from bench.report import format_number

    cells = {c: ("met" if v else "not met") if isinstance(v, bool | np.bool_) else format_number(v)
             for c, v in row.items()}
    cells["n"] = str(len(group))
    if "met" in group.columns:
        cells["n_met"] = str(int(group["met"].astype(bool).sum()))
    return cells


def _select(published: Path, src: Source, question: str) -> dict[str, str]:
    df = _read(published.parent / src.run if src.run else published, src.table)
    mask = df.index == df.index
    for col, want in src.where.items():
        if col not in df.columns:
            raise SpliceError(f"tables/{src.table}.csv: no column {col!r} (has {list(df.columns)})")
        if isinstance(want, str) and want.endswith("*"):
            mask &= df[col].astype(str).str.startswith(want[:-1])
        else:
            mask &= df[col] == want
    rows = df[mask]
    if rows.empty or (src.pick is None and len(rows) != 1):
        raise SpliceError(f"tables/{src.table}.csv: {len(rows)} rows where {src.where} (the headline row "
                          f"{question!r} needs {'one' if src.pick is None else 'some'})")
    if src.pick is None:
        return _cells(rows.iloc[0], rows)
    _, col = src.pick.split()
    return _cells(rows.loc[rows[col].idxmax()], rows)


def headline(published: Path) -> str:
    """The Markdown of the headline table, every cell from ``published/tables/``."""
    from bench.report import _markdown

    out = []
    for row in HEADLINE:
        cells = {name: _select(published, src, row.question) for name, src in row.sources.items()}
        out.append([row.question, *(t.format(**cells) for t in (row.ours, row.anchor, row.verdict))])
    return _markdown(["question", "this benchmark", "anchor", "verdict"], out)


def results_section(published: Path, link: str) -> str:
    """README.md's Results section (without its heading) from ``published``; ``link``: its path from README."""
    from bench.report import format_number

    wall = _read(published, "wall")
    per_track = ", ".join(f"{t} {format_number(w)}" for t, w in zip(wall["track"], wall["wall_s"], strict=True))
    s2m = f"{link.rsplit('/', 1)[0]}/{S2M_RUN}" if "/" in link else S2M_RUN
    body = f"""
One run of the `default` profile on 2 CPU cores (`make benchmark`; the last row: the `paper` profile on
the `scan` set's held-out rooms, [its tables]({s2m}/README.md)). Every number is copied from
[the published tables]({link}/README.md) (`make publish`: every table in full, its CSV, and
how the run was made); [docs/benchmark.md](docs/benchmark.md) explains each track.

{headline(published)}
Wall seconds per track in that run: {per_track}.

"""
    leaks = [f"{what} ({m.group(0)!r})" for what, rx in _FORBIDDEN.items() for m in [rx.search(body)] if m]
    if leaks:
        raise SpliceError(f"{published}: the Results would put {', '.join(leaks)} into README.md")
    return body


def splice(readme_md: str, published: Path, link: str = str(PUBLISHED)) -> str:
    """``readme_md`` with its Results section (``## Results`` up to the next ``## `` heading) replaced."""
    if README_START not in readme_md:
        raise SpliceError(f"README.md: needs a '{README_START.strip()}' section")
    start = readme_md.index(README_START) + len(README_START)
    nxt = _NEXT_SECTION.search(readme_md, start)
    end = nxt.start() if nxt else len(readme_md)
    return readme_md[:start] + results_section(published, link) + readme_md[end:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--published", type=Path, default=REPO / PUBLISHED, help="a folder `make publish` wrote")
    ap.add_argument("--readme", type=Path, default=REPO / "README.md", help="rewritten in place")
    ap.add_argument("--check", action="store_true", help="change nothing; exit 1 if README.md is not up to date")
    args = ap.parse_args(argv)
    import os

    from dataformat.atomic import atomic_write_text

    link = Path(os.path.relpath(args.published.resolve(), args.readme.resolve().parent)).as_posix()
    try:
        old = args.readme.read_text()
        text = splice(old, args.published, link)
    except (OSError, SpliceError) as e:
        print(f"splice_results: {e}", file=sys.stderr)
        return 1
    if args.check:
        if text != old:
            print(f"splice_results: {args.readme}'s Results differ from {args.published}: run "
                  "`python docs/splice_results.py`", file=sys.stderr)
            return 1
        print("ok")
        return 0
    atomic_write_text(args.readme, text)
    print("ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
