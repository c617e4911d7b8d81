"""``python -m bench run DATA_DIR ...``, ``python -m bench tables RESULTS_ROOT ...`` and ``python -m bench compare A B``
(see --help)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def check_device(device: str) -> str:
    """``device`` if torch can run on it here (``cpu``, ``cuda``, ``cuda:N`` with that GPU present); else ValueError."""
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, ValueError):
        raise ValueError(f"--device {device!r}: expected cpu, cuda or cuda:N") from None
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"--device {device!r}: expected cpu, cuda or cuda:N")
    if dev.type == "cuda" and (not torch.cuda.is_available() or (dev.index or 0) >= torch.cuda.device_count()):
        raise ValueError(f"--device {device!r}: no such CUDA device here (use --device cpu)")
    return device


def main(argv: list[str] | None = None, registry=None) -> int:
    """The CLI; ``registry`` replaces bench.tracks.TRACKS (tests)."""
    from bench.runner import PROFILES

    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run every benchmark track the dataset supports")
    r.add_argument("dataset_dir", type=Path, help="data/<name>/ (holds dataset.json)")
    r.add_argument("--profile", choices=PROFILES, default="default",
                   help="quick (CI, minutes), default (the main job on 2 cores; run.json records each "
                        "track's seconds), paper (one track's thesis-scale run on 2 cores), full (GPU)")
    r.add_argument("--out", type=Path, default=None, help="results/<name>/ (default: results/<dataset name>)")
    r.add_argument("--tracks", default=None, help="comma-separated subset of tracks (default: all)")
    r.add_argument("--force", action="store_true", help="re-run tracks whose results are current")
    r.add_argument("--device", default=None, help="cpu or cuda (default: cuda when available)")
    r.add_argument("--seed", type=int, default=0, help="base seed of every track")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    t = sub.add_parser("tables", help="render results/README.md from every results/<dataset>/")
    t.add_argument("results_root", type=Path, help="results/")
    t.add_argument("--out", type=Path, default=None, help="Markdown file (default: RESULTS_ROOT/README.md)")
    t.add_argument("--allow-dirty", action="store_true",
                   help="publish even if the results or this checkout have uncommitted changes (the tables say so)")
    c = sub.add_parser("compare", help="do two runs agree on every table, timings aside? (exit 1 if not)")
    c.add_argument("run_a", type=Path, help="results folder of the first run")
    c.add_argument("run_b", type=Path, help="results folder of the second run")
    c.add_argument("--rtol", type=float, default=0.0, help="relative tolerance of numbers (default 0: exact)")
    c.add_argument("--atol", type=float, default=0.0, help="absolute tolerance of numbers (default 0)")
    a = p.parse_args(argv)

    if a.cmd == "compare":
        from bench.compare import main as compare

        return compare(a.run_a, a.run_b, rtol=a.rtol, atol=a.atol)

    if a.cmd == "run":
        from bench.runner import RunSettings, default_device, run

        tracks = None if a.tracks is None else tuple(s.strip() for s in a.tracks.split(",") if s.strip())
        if tracks == ():
            print(f"error: --tracks {a.tracks!r} names no track (comma-separated names, or leave it out for all)",
                  file=sys.stderr)
            return 2
        try:
            device = check_device(a.device) if a.device else default_device()
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        settings = RunSettings(
            dataset_dir=a.dataset_dir,
            out_dir=a.out or Path("results") / a.dataset_dir.resolve().name,
            profile=a.profile,
            seed=a.seed,
            device=device,
            tracks=tracks,
            force=a.force,
        )
        try:
            outcomes = run(settings, progress=not a.no_progress, registry=registry)
        except (ValueError, OSError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        for o in outcomes:
            print(f"{o.name:16s} {o.status:8s} {o.wall_s:8.1f} s" + (f"  {o.reason.strip().splitlines()[-1]}"
                                                                     if o.reason else ""))
        failed = [o.name for o in outcomes if o.status == "failed"]
        if failed:
            print(f"failed tracks: {', '.join(failed)} (tracebacks in {settings.out_dir / 'run.json'})",
                  file=sys.stderr)
            return 1
        return 0

    from bench.tables import UnpublishableError, render_readme

    out = a.out or a.results_root / "README.md"
    try:
        problems = render_readme(a.results_root, out, registry, allow_dirty=a.allow_dirty)
    except (FileNotFoundError, UnpublishableError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    for pr in problems:
        print(f"problem: {pr}", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
