"""Publish one benchmark run: ``results/<dataset>/`` → ``docs/results/<dataset>-<profile>/`` (``make publish``).

    python -m bench.publish results/default --profile default      # --out docs/results/default-default

What is copied is what a reader of the repository needs and git should hold: the Markdown tables of every
finished track (:func:`bench.tables.render_dataset`, figures named but not copied: renders stay in
results/), each table of a track's report as a CSV (``tables/<track>/<title>.csv``, or ``table_<k>.csv``
for the k-th table if untitled: exactly the frame shown, full precision), the wall time per track
(``tables/wall.csv``), every CSV the tracks wrote (``<track>/….csv``, as in results/) and
``provenance.json`` (profile, code version of each track, dataset, machine, package versions, when).
README.md's headline reads its numbers from ``tables/`` (docs/splice_results.py).

It refuses, naming why, unless the run was made by a committed, clean tree: every finished track's
``code_version`` in run.json is a clean commit, and so is this checkout (bench.provenance); and the run's
profile must be ``--profile``. The folder is built beside its destination and swapped in whole; an
existing destination is replaced only if it holds a ``provenance.json`` (a folder this command made).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import re
import shutil
import sys
from pathlib import Path

import pandas as pd

from bench import provenance
from bench.report import Table
from bench.runner import load_track
from bench.tables import render_dataset, unpublishable_tracks
from bench.tracks import TRACKS
from dataformat.atomic import OWN_PREFIX

__all__ = ["PublishError", "publish", "table_slug"]

MARK = "provenance.json"
"""The file that marks a folder as made by :func:`publish` (and holds how its numbers were made)."""
MAX_CSV_BYTES = 1 << 20
"""A track CSV larger than this (1 MiB: raw per-case rows, not a table a reader needs) stays in results/; the
published folder lists it in provenance.json's ``left_out`` with its size. Git holds tables, not raw results."""
MACHINE_PATH = re.compile(r"(?<![\w.~])/(?:home|work|tmp|root|Users|mnt|scratch|data|var)/[^\s|`)]*")
"""An absolute path under a machine's folders: the published README speaks to users (provenance.json keeps the
paths the run used)."""
_IMAGE = re.compile(r"!\[([^\]]*)\]\([^)\s]*\)")


class PublishError(RuntimeError):
    """The run cannot be published as it is (the message says why and what to do)."""


def table_slug(title: str) -> str:
    """The file name (no suffix) of a table titled ``title``.

    Example:
        >>> table_slug("Claims (paired over seeds × swatches)"), table_slug("Thesis Table 1 (§4.5.1)")
        ('claims_paired_over_seeds_swatches', 'thesis_table_1_4_5_1')
    """
    return re.sub(r"[^a-z0-9]+", "_", title.lower()).strip("_") or "table"


def _check(results_dir: Path, profile: str, run: dict, checkout_version: str | None) -> None:
    reasons = []
    if run.get("settings", {}).get("profile") != profile:
        reasons.append(f"{results_dir} was run with --profile {run.get('settings', {}).get('profile')}, not {profile}")
    if not provenance.is_publishable(checkout_version):
        reasons.append(f"this checkout is {checkout_version or 'not a git checkout'}")
    reasons += unpublishable_tracks(results_dir)
    if not [n for n, t in run.get("tracks", {}).items() if t.get("status") in ("done", "current")]:
        reasons.append(f"{results_dir}/run.json records no finished track")
    if reasons:
        raise PublishError("refusing to publish (" + "; ".join(reasons) + "): commit, re-run `make benchmark`, "
                           "then `make publish`")


def _provenance(run: dict, dataset: str, profile: str, checkout_version: str | None) -> dict:
    return {
        "made_by": f"make benchmark DATASET={dataset} PROFILE={profile}, then make publish",
        "dataset": dataset,
        "profile": profile,
        "published": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "published_from": checkout_version,
        "tracks": {n: {k: t.get(k) for k in ("status", "wall_s", "code_version", "calibration")}
                   for n, t in run.get("tracks", {}).items()},  # calibration: the machine's speed before and after
        **{k: run.get(k) for k in ("command", "started", "dataset", "dataset_fingerprint", "machine", "versions",
                                   "seeds")},
    }


def public_text(md: str, run: dict, results_dir: Path) -> str:
    """``md`` (the README, or provenance.json's text) as a user reads it: the run's dataset folder written
    ``data/<name>``, its results folder ``results/<dataset>``, the dataset's generator version (a commit) left to
    provenance.json; raises :class:`PublishError` naming any other machine path that would remain
    (:data:`MACHINE_PATH`)."""
    settings = run.get("settings", {})
    subs = {}
    for key, public in (("dataset_dir", "data/{}"), ("out_dir", "results/{}")):
        if settings.get(key):
            p = Path(settings[key])
            subs[str(p)] = subs[str(p.resolve())] = public.format(p.name)
    subs.setdefault(str(results_dir.resolve()), f"results/{results_dir.name}")
    for old in sorted(subs, key=len, reverse=True):  # longest first: a folder inside another is replaced whole
        md = md.replace(old, subs[old])
    md = re.sub(r"^\| dataset generator_version \|[^\n]*$", "| dataset generator_version | in provenance.json |",
                md, flags=re.M)
    left = sorted(set(MACHINE_PATH.findall(md)))
    if left:
        raise PublishError(f"{results_dir}: the published README would name machine paths {left[:3]}")
    return md


def _write_tables(results_dir: Path, run: dict, dest: Path, registry) -> None:
    registry = TRACKS if registry is None else registry
    tables = dest / "tables"
    tables.mkdir(parents=True)
    wall = [(n, t.get("status"), t.get("wall_s")) for n, t in run.get("tracks", {}).items()]
    pd.DataFrame(wall, columns=["track", "status", "wall_s"]).to_csv(tables / "wall.csv", index=False)
    for name in [n for n in registry if run.get("tracks", {}).get(n, {}).get("status") in ("done", "current")]:
        track = load_track(name, registry)
        items = track.report_items(results_dir / name) if hasattr(track, "report_items") else []
        shown = [item for item in items if isinstance(item, Table)]
        for k, item in enumerate(shown):
            (tables / name).mkdir(exist_ok=True)
            slug = table_slug(item.title) if item.title else f"table_{k}"  # untitled: by position in the report
            item.frame.to_csv(tables / name / f"{slug}.csv", index=False)


def publish(results_dir: Path, out: Path, profile: str, *, registry=None, checkout_version: str | None = None) -> Path:
    """Check and copy ``results_dir`` (one ``results/<dataset>/``) into ``out``; returns ``out``.

    ``checkout_version`` defaults to this checkout's (:func:`bench.provenance.code_version`). Raises
    :class:`PublishError` when the run was not made by a clean commit, has another profile, or ``out``
    exists and was not made by this function.
    """
    results_dir, out = Path(results_dir), Path(out)
    if not (results_dir / "run.json").exists():
        raise PublishError(f"{results_dir}/run.json not found: run `make benchmark` first")
    src, dst = results_dir.resolve(), out.resolve()
    if src in (dst, *dst.parents) or dst in src.parents:
        raise PublishError(f"--out {out} may not equal, contain or lie inside {results_dir}")
    if out.exists() and not (out / MARK).exists():
        raise PublishError(f"{out} exists and holds no {MARK}: not a folder `make publish` made; not replacing it")
    run = json.loads((results_dir / "run.json").read_text())
    version = provenance.code_version() if checkout_version is None else checkout_version
    _check(results_dir, profile, run, version)
    dataset = results_dir.name

    # this program's own prefix (dataformat.atomic.OWN_PREFIX): the only names a cleanup here may remove
    tmp = out.with_name(f"{OWN_PREFIX}publish-tmp-{out.name}")
    old = out.with_name(f"{OWN_PREFIX}publish-old-{out.name}")
    for own in (tmp, old):  # leftovers of an interrupted publish: names only this function writes
        if own.exists():
            shutil.rmtree(own)
    tmp.mkdir(parents=True)
    try:
        md, problems = render_dataset(results_dir, results_dir, registry)
        if problems:
            raise PublishError(f"{results_dir}: " + "; ".join(problems))
        md = _IMAGE.sub(lambda m: f"_(figure: {m.group(1)}; `make benchmark` draws it under results/{dataset}/)_", md)
        md = public_text(md, run, results_dir)
        head = (f"# Benchmark results: {dataset}, profile {profile}\n\n"
                f"Made by `make benchmark DATASET={dataset} PROFILE={profile}` on a committed, clean tree and copied "
                "here by `make publish` (`python -m bench.publish`); every number comes from the CSVs beside this "
                f"file (`tables/`: each table as shown; the tracks' own CSVs by track). How it was made — code "
                f"version of every track, machine, package versions, dates — is in [{MARK}]({MARK}). Do not edit "
                "by hand: the next `make publish` replaces this folder.\n\n")
        (tmp / "README.md").write_text(head + md)
        _write_tables(results_dir, run, tmp, registry)
        left_out = {}
        for csv in sorted(results_dir.rglob("*.csv")):
            rel = csv.relative_to(results_dir)
            if any(part.startswith(".") for part in rel.parts):  # .baselines/ and other scratch
                continue
            if csv.stat().st_size > MAX_CSV_BYTES:
                left_out[rel.as_posix()] = csv.stat().st_size
                continue
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(csv, tmp / rel)
        prov = {**_provenance(run, dataset, profile, version), "left_out": left_out}
        (tmp / MARK).write_text(public_text(json.dumps(prov, indent=2), run, results_dir) + "\n")  # no machine paths
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    if old.exists():
        shutil.rmtree(old)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.publish", description=__doc__.split("\n")[0])
    ap.add_argument("results_dir", type=Path, help="results/<dataset>/ (holds run.json)")
    ap.add_argument("--profile", required=True, help="the profile the run used (checked against run.json)")
    ap.add_argument("--out", type=Path, default=None, help="default: docs/results/<dataset>-<profile>/")
    args = ap.parse_args(argv)
    out = args.out or provenance.REPO / "docs" / "results" / f"{args.results_dir.name}-{args.profile}"
    try:
        publish(args.results_dir, out, args.profile)
    except (PublishError, OSError) as e:
        print(f"publish: {e}", file=sys.stderr)
        return 1
    print(f"published {args.results_dir} -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
