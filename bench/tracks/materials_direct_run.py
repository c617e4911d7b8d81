"""``python -m bench.tracks.materials_direct_run DATA --out OUT``: the materials track's direct optimisation and
landscape alone, without training a network (its own module, so that the track and its parts import one way)."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from bench.tracks.materials import PROFILES, _flat_data, _split_scenes, usable_scenes
from bench.tracks.materials_direct import DIRECT_PROFILES, run_direct
from bench.tracks.materials_landscape import LANDSCAPE_PROFILES, run_landscape


def main(argv: list[str] | None = None) -> None:
    """``python -m bench.tracks.materials_direct_run DATA --out OUT [--profile P] [--max-swatches N]``: the direct
    optimisation and the landscape of the materials track alone (no network is trained), into OUT."""
    import argparse
    import json

    ap = argparse.ArgumentParser(prog="python -m bench.tracks.materials_direct_run", description=main.__doc__)
    ap.add_argument("dataset_dir", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--profile", default="default", choices=sorted(DIRECT_PROFILES))
    ap.add_argument("--max-swatches", type=int, default=None, help="optimise at most this many held-out swatches")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    train_ids, held_ids, split = _split_scenes(usable_scenes(args.dataset_dir)["flat"])
    if not train_ids or not held_ids:
        raise SystemExit(f"{args.dataset_dir}: needs flat swatches in train and in test (or val)")
    train_sw, held_sw = _flat_data(str(args.dataset_dir), tuple(train_ids), tuple(held_ids))
    prof = DIRECT_PROFILES[args.profile]
    if args.max_swatches is not None:
        prof = dataclasses.replace(prof, max_swatches=args.max_swatches)
    args.out.mkdir(parents=True, exist_ok=True)
    convention = PROFILES[args.profile].convention
    t0 = time.perf_counter()
    run_direct(train_sw, held_sw, held_ids, prof, convention=convention, seed=args.seed, out_dir=args.out)
    t1 = time.perf_counter()
    run_landscape(held_sw, held_ids, LANDSCAPE_PROFILES[args.profile], convention=convention, seed=args.seed,
                  out_dir=args.out)
    (args.out / "direct_notes.json").write_text(json.dumps({
        "dataset": str(args.dataset_dir), "held_out_split": split, "held_out": held_ids, "train": len(train_ids),
        "direct": dataclasses.asdict(prof), "landscape": dataclasses.asdict(LANDSCAPE_PROFILES[args.profile]),
        "convention": convention, "direct_wall_s": t1 - t0, "landscape_wall_s": time.perf_counter() - t1},
        indent=2))


if __name__ == "__main__":
    main()
