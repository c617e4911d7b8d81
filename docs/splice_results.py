"""Copy selected sections of results/README.md (made by `make tables`) verbatim into README.md's Results.

    python docs/splice_results.py            # repo root, after `make benchmark && make tables`
    python docs/splice_results.py --results results/README.md --readme README.md --dataset default

The excerpt is taken from the ``## <dataset>`` section that :func:`bench.tables.render_readme` writes: the
wall-time table, the geometry track's "Targets" table, the loss-estimator track's "Cost per training step"
table (with the track's intro), and the materials track's intro, its ``flat`` table, its claims and the
thesis's Table 1. Tracks' own headings are found at whatever depth ``bench.tables.demote_headings`` put
them. It replaces what lies between README.md's ``## Results`` and ``## What is where`` (written atomically)
and prints "ok".

It never copies the Settings section (command, dataset folder, machine, versions), and it refuses — naming
what it found — when the excerpt would carry a commit hash, a ``-dirty`` build state or a machine path, or
when the results were published with ``--allow-dirty`` (README.md speaks to users; provenance lives in
dataset.json and run.json).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from any folder
    sys.path.insert(0, str(REPO))

README_START = "## Results\n"
README_END = "\n## What is where"
WALL = "Wall time per track (s)"
TARGETS = ("geometry", "Targets")
STEPS = ("loss_estimators", "Cost per training step")
FLAT = ("materials", "flat")
CLAIMS = ("materials", "Claims (paired over seeds × swatches)")
THESIS = ("materials", "Thesis Table 1 (§4.5.1)")
DIRTY_BANNER = "Published with `--allow-dirty`"

INTRO = """
The published table is `results/README.md`, rendered by `make tables` from the CSVs of every
`results/<dataset>/` (`python -m bench tables results`); no number in it is typed by hand, and the
excerpt below is copied from it. [docs/benchmark.md](docs/benchmark.md) explains every track and how
to read error against run time.

"""

_HEADING = re.compile(r"^(#{1,6}) (.*)$", re.M)
# What README.md must not carry: a git hash (7–40 hex digits with a letter and a digit), a build state, a path
# under a machine's folders.
_FORBIDDEN = {
    "a commit hash": re.compile(r"\b(?=[0-9a-f]*[a-f])(?=[0-9a-f]*[0-9])[0-9a-f]{7,40}\b"),
    "a build state": re.compile(r"-dirty\b"),
    "a machine path": re.compile(r"(?<![\w.~])/(?:home|work|tmp|root|Users|mnt|scratch|data|var)/"),
}


class SpliceError(ValueError):
    """results/README.md lacks a section the excerpt needs, or the excerpt would leak provenance."""


def _block(md: str, level: int, title: str, where: str) -> str:
    """The text of heading ``#*level title`` of ``md`` up to the next heading of that level or shallower."""
    heads = [(m.start(), m.end(), len(m.group(1)), m.group(2).strip()) for m in _HEADING.finditer(md)]
    for k, (_, end, depth, text) in enumerate(heads):
        if depth == level and text == title:
            stop = next((s for s, _, d, _ in heads[k + 1:] if d <= level), len(md))
            return md[end:stop]
    raise SpliceError(f"{where}: no '{'#' * level} {title}' section (is it the report of `make tables`?)")


def _subsection(md: str, title: str, where: str) -> str:
    """The table titled ``title`` (a heading of any depth): its caption and rows, up to the table's last row.

    A titled table renders as heading, caption, rows (:func:`bench.tables.render_report`); what follows the
    rows (prose, a figure) belongs to the next report item.
    """
    for m in _HEADING.finditer(md):
        if m.group(2).strip() == title:
            nxt = _HEADING.search(md, m.end())
            lines, out = md[m.end():nxt.start() if nxt else len(md)].strip().split("\n"), []
            for i, line in enumerate(lines):
                out.append(line)
                if line.startswith("|") and (i + 1 == len(lines) or not lines[i + 1].startswith("|")):
                    return "\n".join(out)
            raise SpliceError(f"{where}: '{title}' holds no table")
    raise SpliceError(f"{where}: no heading '{title}' (has the track's report changed?)")


def _prose_before_headings(md: str) -> str:
    m = _HEADING.search(md)
    return md[:m.start() if m else len(md)].strip()


def excerpt(results_md: str, dataset: str = "default", where: str = "results/README.md") -> str:
    """The Markdown copied into README.md from the ``## dataset`` section of ``results_md``.

    Raises :class:`SpliceError` naming the missing section, or what would leak (see the module docstring).
    """
    if DIRTY_BANNER in results_md:
        raise SpliceError(f"{where}: published with --allow-dirty; README.md shows only results of a clean "
                          "commit (commit, re-run the tracks and `make tables`)")
    ds = _block(results_md, 2, dataset, where)
    track = {name: _block(ds, 3, name, f"{where} ## {dataset}") for name in ("geometry", "loss_estimators",
                                                                                 "materials")}
    wall = _subsection(ds, WALL, f"{where} ## {dataset}")
    targets = _subsection(track[TARGETS[0]], TARGETS[1], f"{where} ### {TARGETS[0]}")
    steps = (_prose_before_headings(track[STEPS[0]]) + "\n\n"
             + _subsection(track[STEPS[0]], STEPS[1], f"{where} ### {STEPS[0]}"))
    mat_intro = _prose_before_headings(track["materials"])
    flat, claims, thesis = (_subsection(track[t], title, f"{where} ### {t}") for t, title in (FLAT, CLAIMS, THESIS))
    body = f"""From `results/README.md` of one {dataset} run on 2 CPU cores (the full file also has the render,
loss-estimator and stability tables, the plots and every setting, the machine included):

**Wall time per track (s)**

{wall}

**Geometry: the targets on every sequence** (∇PointFusion and ICP against gradslam 0.1.0 and Open3D's
multi-scale ICP, same run; `ratio` is measured / reference, `met` whether the target holds)

{targets}

**Loss cost per training step** (targets: L_IR ≤ 0.2×, L_DR ≤ 1× L_R with 9 renders).
L_R is autograd through the renderer, as the published L_R code; `L_DR` is timed as used (closed-form
per-pixel gradients, `method.material.disentangled`), `L_DR autograd` the like-for-like row.
{steps}

**Materials, flat network (the thesis's Table 1).** {mat_intro}

{flat}

**{CLAIMS[1]}**

{claims}

**{THESIS[1]}**

{thesis}
"""
    from bench.tables import rebase_links

    body = rebase_links(body, "results")  # links of results/README.md are relative to results/
    leaks = [f"{what} ({m.group(0)!r})" for what, rx in _FORBIDDEN.items() for m in [rx.search(body)] if m]
    if leaks:
        raise SpliceError(f"{where}: the excerpt would put {', '.join(leaks)} into README.md")
    return body


def splice(readme_md: str, results_md: str, dataset: str = "default", where: str = "results/README.md") -> str:
    """``readme_md`` with its Results section (``## Results`` … ``## What is where``) replaced."""
    if README_START not in readme_md or README_END not in readme_md:
        raise SpliceError(f"README.md: needs a '{README_START.strip()}' section followed by '{README_END.strip()}'")
    start = readme_md.index(README_START) + len(README_START)
    end = readme_md.index(README_END, start)
    return readme_md[:start] + INTRO + excerpt(results_md, dataset, where) + "\n" + readme_md[end:]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--results", type=Path, default=Path("results/README.md"), help="made by `make tables`")
    ap.add_argument("--readme", type=Path, default=Path("README.md"), help="rewritten in place")
    ap.add_argument("--dataset", default="default", help="the ## section of --results to copy from")
    args = ap.parse_args(argv)
    from dataformat.atomic import atomic_write_text

    try:
        text = splice(args.readme.read_text(), args.results.read_text(), args.dataset, str(args.results))
    except (OSError, SpliceError) as e:
        print(f"splice_results: {e}", file=sys.stderr)
        return 1
    atomic_write_text(args.readme, text)
    print("ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
