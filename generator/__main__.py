"""python -m generator {build,verify,card,export,materials,compare}: build, check, describe, export, compare datasets.

    python -m generator build manifests/default.toml --out data/default [--workers N]
                              [--executor local|ray] [--address ADDR] [--device cpu|gpu]
    python -m generator verify data/default
    python -m generator card data/default
    python -m generator export {hf,tum,webdataset} data/default --out OUT [--overwrite] [--scene ID ...]
    python -m generator materials data/default      # the material targets, measured on the files
    python -m generator compare data/default OTHER   # two builds of one definition agree in their labels

Exit codes: 0 OK; 1 a verify problem or a failed build (the message says what); 2 bad arguments or a bad
definition (nothing rendered, nothing written).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from dataformat import LockedError, checksums, folder_lock, layout
from generator.definition import DefinitionError
from generator.pipeline.build import BuildError, build
from generator.pipeline.card import write_card
from generator.pipeline.errors import os_error_line
from generator.pipeline.verify import verify


def _build(args: argparse.Namespace) -> int:
    try:
        res = build(
            args.definition,
            args.out,
            workers=args.workers,
            executor=args.executor or ("ray" if args.address or os.environ.get("RAY_ADDRESS") else "local"),
            address=args.address,
            device=args.device,
            max_retries=args.max_retries,
            shard_frames=args.shard_frames,
            progress=not args.no_progress,
        )
    except DefinitionError as e:
        print(f"generator build: invalid definition: {e}", file=sys.stderr)
        return 2
    except BuildError as e:
        print(f"generator build: {e}", file=sys.stderr)
        return 1
    except ValueError as e:  # bad options (executor, device, missing Ray address)
        print(f"generator build: {e}", file=sys.stderr)
        return 2
    print(
        f"{res.out_dir}: {res.frames_total} frames ({res.frames_rendered} rendered, {res.frames_skipped} already "
        f"done) in {res.wall_s:.1f} s"
    )
    return 0


def _verify(args: argparse.Namespace) -> int:
    problems = verify(args.dataset, check_channels=not args.no_channels)
    for p in problems:
        print(p)
    if problems:
        print(f"{args.dataset}: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    print(f"{args.dataset}: OK")
    return 0


def _card(args: argparse.Namespace) -> int:
    root = Path(args.dataset)
    if not (root / layout.DATASET_JSON).is_file():
        print(f"generator card: {root / layout.DATASET_JSON}: missing (build the dataset first)", file=sys.stderr)
        return 1
    from generator.pipeline.material_report import SHEET

    with folder_lock(root, "card"):  # no build changes the folder meanwhile
        path = write_card(root)
        if (root / layout.SHA256SUMS).is_file():  # keep SHA256SUMS covering the new card (only on a sealed build)
            sums = checksums.read_sha256sums(root / layout.SHA256SUMS)
            checksums.write_sha256sums(root, {k: v for k, v in sums.items() if k not in (layout.CARD, SHEET)})
    print(path)
    return 0


def _export(args: argparse.Namespace) -> int:
    from generator.export import ExportError, export_hf, export_tum, export_webdataset

    common = dict(scenes=args.scene or None, overwrite=args.overwrite, progress=not args.no_progress)
    try:
        if args.format == "hf":
            res = export_hf(args.dataset, args.out, beside=args.beside, shard_mb=args.shard_mb, **common)
        elif args.format == "tum":
            res = export_tum(args.dataset, args.out, names=args.names, **common)
        else:
            res = export_webdataset(args.dataset, args.out, shard_mb=args.shard_mb, min_shards=args.min_shards,
                                    **common)
    except ExportError as e:
        print(f"generator export {args.format}: {e}", file=sys.stderr)
        return 1
    except ValueError as e:  # bad options (shard size)
        print(f"generator export {args.format}: {e}", file=sys.stderr)
        return 2
    if args.format == "tum":
        for sid, s in res.summary["scenes"].items():
            print(f"{res.out / s.get('folder', sid)}: {s['frames']} frames at {s['fps']:g} Hz; {s['depth_cut']} of "
                  f"{s['pixels']} depth pixels beyond 13.107 m (or not finite) written as 0")
    print(f"{res.out}: {res.frames + res.frames_skipped} frames ({res.frames} written, {res.frames_skipped} resumed)")
    return 0


def _add_export_parser(sub, *, formats: bool) -> None:
    """``export {hf,tum,webdataset}``: the dataset in the formats users' tools read (generator/export/).

    ``formats``: add each format's arguments, which imports the exporters' defaults; only a command line that
    names ``export`` needs them (``generator build`` imports no exporter)."""
    e = sub.add_parser("export", help="write the dataset as Parquet (hf), TUM RGB-D folders (tum) or tar shards "
                       "(webdataset)", description="Exports for the tools users already have; a killed export "
                       "resumes, and OUT appears only when complete.")
    if not formats:
        return
    from generator.export import DEFAULT_MIN_SHARDS, DEFAULT_SHARD_MB

    fmts = e.add_subparsers(dest="format", required=True)
    helps = {
        "hf": "Parquet shards + card: datasets.load_dataset(OUT, 'room'|'flat')",
        "tum": "one TUM RGB-D folder per room scene (rgb/, depth/, *.txt, intrinsics.txt)",
        "webdataset": "tar shards, one sample per frame, for webdataset.WebDataset",
    }
    for fmt, text in helps.items():
        f = fmts.add_parser(fmt, help=text, description=text)
        f.add_argument("dataset", type=Path, help="dataset folder, e.g. data/default")
        if fmt == "hf":
            where = f.add_mutually_exclusive_group(required=True)
            where.add_argument("--out", type=Path, help="output folder")
            where.add_argument("--beside", action="store_true",
                               help="write DIR/parquet/ and point DIR's own card (README.md) at it")
        else:
            f.add_argument("--out", type=Path, required=True, help="output folder")
        f.add_argument("--scene", action="append", metavar="ID",
                       help="export only this scene id (repeatable; default: every scene"
                       + (" of the room family)" if fmt == "tum" else ")"))
        if fmt != "tum":
            f.add_argument("--shard-mb", type=float, default=DEFAULT_SHARD_MB,
                           help="at most this many MiB of uncompressed arrays per shard (default: %(default)s)")
        if fmt == "webdataset":
            f.add_argument("--min-shards", type=int, default=DEFAULT_MIN_SHARDS,
                           help="at least this many shards per split, or one per frame where a split has fewer "
                           "(DataLoader num_workers up to it all get data; default: %(default)s)")
        if fmt == "tum":
            f.add_argument("--names", choices=("scene", "gradslam"), default="scene",
                           help="folder names: the scene id, or rgbd_dataset_freiburg0_<id> as gradslam's TUM loader "
                           "expects (default: %(default)s)")
        f.add_argument("--overwrite", action="store_true", help="replace OUT if it exists and is not empty")
        f.add_argument("--no-progress", action="store_true", help="no progress bar")
        f.set_defaults(func=_export)


def _materials(args: argparse.Namespace) -> int:
    from generator.pipeline.material_report import measure

    for line in measure(args.dataset).lines():
        print(line)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from generator.pipeline.compare import report

    return report(args.a, args.b, beauty_rtol=args.beauty_rtol)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(prog="python -m generator", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)

    b = sub.add_parser("build", help="build or resume data/NAME from a definition TOML",
                       description="Render a dataset; re-running resumes (finished, verified frames are skipped).")
    b.add_argument("definition", type=Path, help="dataset definition TOML, e.g. manifests/default.toml")
    b.add_argument("--out", type=str, required=True, help="output folder, e.g. data/default")
    b.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                   help="local worker processes at once (default: CPU cores, %(default)s here)")
    b.add_argument("--executor", choices=("local", "ray"), default=None,
                   help="where shards run (default: ray when --address or RAY_ADDRESS is given, else local)")
    b.add_argument("--address", default=None,
                   help="Ray cluster address, e.g. auto or HOST:6379 (default: $RAY_ADDRESS)")
    b.add_argument("--device", choices=("cpu", "gpu"), default="cpu", help="Cycles device (default: cpu)")
    b.add_argument("--max-retries", type=int, default=2, help="retries per failed shard (default: 2)")
    b.add_argument("--shard-frames", type=int, default=0,
                   help="frames per worker process (default 0: one process per scene)")
    b.add_argument("--no-progress", action="store_true", help="no progress bar")
    b.set_defaults(func=_build)

    v = sub.add_parser("verify", help="check every sha256, SHA256SUMS and the manifest against the definition",
                       description="Prints each problem and exits 1, or prints OK.")
    v.add_argument("dataset", type=Path, help="dataset folder, e.g. data/default")
    v.add_argument("--no-channels", action="store_true", help="skip reading EXR headers for channel names")
    v.set_defaults(func=_verify)

    c = sub.add_parser("card", help="(re)write the dataset card data/NAME/README.md from dataset.json + manifest",
                       description="Writes README.md (Hugging Face card + datasheet) and updates SHA256SUMS.")
    c.add_argument("dataset", type=Path, help="dataset folder, e.g. data/default")
    c.set_defaults(func=_card)

    _add_export_parser(sub, formats=argv[:1] == ["export"])
    m = sub.add_parser("materials", help="measure the material targets (variation, relief, families, textured "
                       "room surfaces) on data/NAME", description=__doc__.split("\n\n")[0])
    m.add_argument("dataset", type=Path, help="dataset folder, e.g. data/default")
    m.set_defaults(func=_materials)

    k = sub.add_parser("compare", help="check that two builds of one definition agree in their labels (scene files, "
                       "records, label pixels exactly; beauty within a tolerance)",
                       description="Prints each difference and exits 1, or prints one line and exits 0.")
    k.add_argument("a", type=Path, help="a dataset folder, e.g. data/default")
    k.add_argument("b", type=Path, help="another build of the same definition")
    k.add_argument("--beauty-rtol", type=float, default=1e-3,
                   help="largest relative beauty difference that agrees (default: %(default)s)")
    k.set_defaults(func=_compare)

    args = ap.parse_args(argv)
    try:
        return args.func(args)
    except OSError as e:  # read-only, permission, name too long, not a folder, disk full …: one line
        print(f"python -m generator {args.command}: {os_error_line(e)}", file=sys.stderr)
        return 1
    except LockedError as e:
        print(f"python -m generator {args.command}: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
