"""``python -m generator export hf DIR --out OUT``: Parquet shards + a card that ``datasets`` loads.

::

    OUT/README.md                                      card: YAML configs (one per family) + datasheet
    OUT/export.json                                    what was exported, from which frames (digest)
    OUT/data/<family>/<split>-<i:05d>-of-<n:05d>.parquet
    OUT/previews/<scene_id>.png                        each room's first stored frame (sRGB), shown by the card
    OUT/contact_sheet.png                              the flat swatches (when the export has all of them)

``datasets.load_dataset(OUT, "room")`` (or ``"flat"``) gives the dataset's own splits. One row per frame:
``scene_id``, ``frame``, ``split``, ``passes`` (the passes the frame has), ``implied`` (JSON: the values
implied for the absent ones), then one float32 array per pass of the family, named as the pass and
holding exactly the EXR channels — ``Array3D (H, W, 3)`` for rgb, normal, diffuse, specular, ``Array2D
(H, W)`` for depth, roughness, ior, emitter, instance; null where the frame lacks the pass (NaN-filled
under ``with_format("numpy")``: read ``passes``) — and for rooms ``K`` (3, 3) and ``T_world_cam``
(4, 4), float64, exactly as in cameras.json (OpenCV camera, camera-to-world). The features are stored
in each file's schema (Hugging Face's ``huggingface`` metadata), so the arrays come back with their shapes.
``datasets``' numpy and torch formats cast every float to float32 unless given a dtype
(:data:`generator.pipeline.card.HF_READS`, which the card tabulates).

The card (:func:`generator.pipeline.card.render_card`) is true for OUT: it shows the previews and the contact sheet
copied into OUT, lists OUT's files, and its commands name the dataset folder it was made from.

``--beside`` writes the same into ``DIR/parquet/`` and points DIR's own card at it (and adds the files to
SHA256SUMS), so ``load_dataset(DIR, "room")`` works on the dataset folder itself; DIR's card advertises the
configs only while the Parquet matches the frames (:func:`beside_data_files`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import PASS_CHANNELS, atomic_path, atomic_write_bytes, atomic_write_text, checksums, layout
from dataformat.checksums import sha256_file
from generator.export.common import (
    DEFAULT_SHARD_MB,
    ExportResult,
    ProgressBar,
    Shard,
    iter_loaded,
    plan_shards,
    write_summary,
)
from generator.export.source import DatasetSource, ExportError, Frame
from generator.export.staging import open_staging
from generator.pipeline.card import (
    BESIDE,
    beside_data_files,
    first_previews,
    materials_section,
    render_card,
    shown_path,
    write_card,
)

__all__ = ["BESIDE", "beside_data_files", "export_hf", "hf_features"]

ROW_GROUP_MB = 64
"""At most this many MiB of arrays per Parquet row group (what a reader holds in memory at once)."""


def _datasets():
    try:
        import datasets
        import pyarrow
    except ImportError as e:  # the optional group
        raise ExportError(f"export hf needs the optional dependencies: pip install -e '.[export]' ({e})") from e
    return datasets, pyarrow


def hf_features(source: DatasetSource, family: str):
    """The ``datasets.Features`` of a family's rows (module docstring)."""
    datasets, _ = _datasets()
    r = source.frames(family)[0]
    H, W = r.height, r.width
    feats: dict[str, Any] = {
        "scene_id": datasets.Value("string"),
        "frame": datasets.Value("int32"),
        "split": datasets.Value("string"),
        "passes": datasets.List(datasets.Value("string")),
        "implied": datasets.Value("string"),
    }
    for p in source.passes(family):
        c = len(PASS_CHANNELS[p])
        feats[p] = (datasets.Array3D(shape=(H, W, c), dtype="float32") if c > 1
                    else datasets.Array2D(shape=(H, W), dtype="float32"))
    if family == "room":
        feats["K"] = datasets.Array2D(shape=(3, 3), dtype="float64")
        feats["T_world_cam"] = datasets.Array2D(shape=(4, 4), dtype="float64")
    return datasets.Features(feats)


def _array_column(pa, ext_type, shape: tuple[int, ...], arrays: list[np.ndarray | None], dtype) -> Any:
    """An Arrow extension column of ``shape`` arrays (None = null row), built without Python lists."""
    size = int(np.prod(shape))
    flat = np.zeros(len(arrays) * size, dtype=dtype)
    for i, a in enumerate(arrays):
        if a is not None:
            flat[i * size:(i + 1) * size] = a.reshape(-1)
    col = pa.array(flat)
    n = len(flat)
    for d in reversed(shape):  # innermost dimension first: list<...list<float>>
        n //= d
        col = pa.ListArray.from_arrays(pa.array(np.arange(n + 1, dtype=np.int32) * d), col)
    nulls = np.array([a is None for a in arrays])
    if nulls.any():
        col = pa.ListArray.from_arrays(pa.array(np.arange(len(arrays) + 1, dtype=np.int32) * shape[0]),
                                       col.values, mask=pa.array(nulls))
    return pa.ExtensionArray.from_storage(ext_type, col.cast(ext_type.storage_type))


def _table(features, frames: list[Frame]):
    _, pa = _datasets()
    schema = features.arrow_schema
    cols = {
        "scene_id": pa.array([f.ref.scene_id for f in frames], pa.string()),
        "frame": pa.array([f.ref.frame for f in frames], pa.int32()),
        "split": pa.array([f.ref.split for f in frames], pa.string()),
        "passes": pa.array([list(f.ref.passes) for f in frames], schema.field("passes").type),
        "implied": pa.array([json.dumps(f.ref.implied, sort_keys=True) for f in frames], pa.string()),
    }
    for name in features:
        if name in cols:
            continue
        if name in ("K", "T_world_cam"):
            arrays, dtype = [getattr(f, name) for f in frames], np.float64
        else:
            arrays, dtype = [f.arrays.get(name) for f in frames], np.float32
        cols[name] = _array_column(pa, schema.field(name).type, tuple(features[name].shape), arrays, dtype)
    return pa.Table.from_arrays([cols[n] for n in schema.names], schema=schema)


def _shard_path(s: Shard) -> str:
    return f"data/{s.family}/{s.split}-{s.index:05d}-of-{s.count:05d}.parquet"


def _write_shard(source: DatasetSource, features, s: Shard, path: Path, bar: ProgressBar) -> None:
    import pyarrow.parquet as pq

    frames = list(iter_loaded(source, s.frames, bar))
    rows_per_group = max(1, ROW_GROUP_MB * 2**20 // source.frame_bytes(s.family))
    with atomic_path(path) as tmp:
        pq.write_table(_table(features, frames), tmp, compression="zstd", row_group_size=rows_per_group)


PREVIEWS = "previews"
"""The export's folder of room previews (``<scene_id>.png``)."""


def _export_card(source: DatasetSource, folder: Path, shards: list[Shard], command: str, whole: bool) -> None:
    """Write the export's card into ``folder`` with what it shows copied beside it: each room's first preview
    (``previews/<scene_id>.png``, checked against its manifest sha256) and, when the export holds every swatch
    (``whole``), the contact sheet and the materials part measured from the dataset."""
    from generator.pipeline.material_report import SHEET, measure, write_contact_sheet

    records = source.records()
    previews = {}
    for sid, r in first_previews(records).items():
        src = layout.resolve(source.root, r.preview)
        if not src.is_file() or (r.preview_sha256 and sha256_file(src) != r.preview_sha256):
            raise ExportError(f"{src}: missing or changed since the build (manifest: {sid} frame {r.frame}); "
                              "run `python -m generator verify`")
        rel = f"{PREVIEWS}/{sid}.png"
        atomic_write_bytes(folder / rel, src.read_bytes())
        previews[sid] = (r.frame, rel)
    materials = None
    if whole and source.scene_ids("flat"):
        sheet = write_contact_sheet(source.root, out=folder / SHEET)
        materials = materials_section(measure(source.root), sheet.name if sheet else None)
    data_files = _data_files(shards)
    files = [(layout.CARD, "this card"), ("export.json", "what was exported, from which frames (their digest)")]
    files += [(f"data/{fam}/{split}-*.parquet", f"the {fam} frames of the {split} split")
              for fam, splits in data_files.items() for split in splits]
    if previews:
        files.append((f"{PREVIEWS}/*.png", "each room's first stored frame, sRGB"))
    if materials:
        files.append((SHEET, "the contact sheet of the flat swatches"))
    atomic_write_text(folder / layout.CARD, render_card(
        source.info, records, data_files=data_files, materials=materials, source=shown_path(source.root),
        previews=previews, files=files, export={"command": command}))


def _data_files(shards: list[Shard], prefix: str = "") -> dict[str, dict[str, list[str]]]:
    """``{family: {split: [glob]}}`` of the shards (for the card's configs)."""
    out: dict[str, dict[str, list[str]]] = {}
    for s in shards:
        out.setdefault(s.family, {})[s.split] = [f"{prefix}data/{s.family}/{s.split}-*.parquet"]
    return out


def export_hf(root: str | os.PathLike, out: str | os.PathLike | None = None, *, beside: bool = False,
              scenes: list[str] | None = None, shard_mb: float = DEFAULT_SHARD_MB, overwrite: bool = False,
              progress: bool = True) -> ExportResult:
    """Write the Parquet export of a dataset (module docstring).

    Args:
        root: the dataset folder.
        out: the output folder (exclusive with ``beside``).
        beside: write ``root/parquet`` and point root's card at it.
        scenes: only these scene ids (not with ``beside``, whose card covers the whole dataset).
        shard_mb: at most this many MiB of uncompressed arrays per Parquet file.
        overwrite: replace a non-empty output folder.
        progress: show a progress bar (frames).

    Raises:
        ExportError: bad input (named), before anything is written where it can be found out up front.
    """
    if (out is None) == (not beside):
        raise ExportError("export hf: give either an output folder (--out) or --beside")
    if beside and scenes:
        raise ExportError("export hf: --beside exports the whole dataset (its card covers every scene); no --scene")
    root = Path(root)
    out = root / BESIDE if beside else Path(out)
    source = DatasetSource(root, scenes)
    _datasets()
    shards = plan_shards(source, shard_mb)
    params = {"format": "hf", "source": source.digest(), "shard_mb": shard_mb, "scenes": source.scene_ids()}
    staging = open_staging(out, params, overwrite=overwrite, source=None if beside else source.root)
    features = {f: hf_features(source, f) for f in source.families()}

    def write(s):
        _write_shard(source, features[s.family], s, staging.dir / _shard_path(s), bar)
        return {"file": _shard_path(s), "frames": len(s.frames)}

    with ProgressBar(len(source.refs), f"export hf {source.name}", progress) as bar:
        written, skipped = staging.write_shards(shards, bar, write)
    summary = {
        "format": "hf",
        "dataset": source.name,
        "source_digest": params["source"],
        "shard_mb": shard_mb,
        "scenes": source.scene_ids(),
        "frames": len(source.refs),
        "files": {s.unit: {"file": _shard_path(s), "family": s.family, "split": s.split, "frames": len(s.frames)}
                  for s in shards},
        "data_files": _data_files(shards),
    }
    write_summary(staging.dir, summary)
    # OUT, not this folder's path: the card is the same wherever the export is written (and moved to)
    command = f"python -m generator export hf {shown_path(root)} " + ("--beside" if beside else (
        "--out OUT" + "".join(f" --scene {sid}" for sid in (scenes or []))))
    _export_card(source, staging.dir, shards, command, whole=not scenes)
    staging.publish()
    if beside:  # the dataset's own card now points at parquet/, and SHA256SUMS covers it
        write_card(root)
        if (root / layout.SHA256SUMS).is_file():
            sums = checksums.read_sha256sums(root / layout.SHA256SUMS)
            checksums.write_sha256sums(root, {k: v for k, v in sums.items()
                                              if k != layout.CARD and not k.startswith(f"{BESIDE}/")})
    return ExportResult(out, written, skipped, summary)
