"""``python -m generator export {hf,tum,webdataset} DIR --out OUT``: the dataset in the formats users' tools read.

- :func:`export_hf` — Parquet shards + a card that ``datasets.load_dataset(OUT, "room" | "flat")`` reads;
- :func:`export_tum` — a TUM RGB-D folder per room (PNG, depth at 5000 per metre, groundtruth, intrinsics);
- :func:`export_webdataset` — tar shards, one sample per frame, that ``webdataset`` streams.

Each reads the dataset through :mod:`dataformat` (:mod:`generator.export.source`: everything checked before
anything is written), writes into a temporary sibling of OUT that it renames into place when done, and
resumes a killed run from its finished units (:mod:`generator.export.staging`). docs/dataset.md
("Exports") shows how to load each.
"""

from generator.export.common import DEFAULT_SHARD_MB, ExportResult
from generator.export.hf import export_hf
from generator.export.source import DatasetSource, ExportError
from generator.export.tum import export_tum
from generator.export.webdataset import export_webdataset

__all__ = ["DEFAULT_SHARD_MB", "DatasetSource", "ExportError", "ExportResult", "export_hf", "export_tum",
           "export_webdataset"]
