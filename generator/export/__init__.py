"""``python -m generator export {hf,tum,webdataset} DIR --out OUT``: the dataset in the formats users' tools read.

- :func:`export_hf` — Parquet shards + a card that ``datasets.load_dataset(OUT, "room" | "flat")`` reads;
- :func:`export_tum` — a TUM RGB-D folder per room (PNG, depth at 5000 per metre, groundtruth, intrinsics);
- :func:`export_webdataset` — tar shards, one sample per frame, that ``webdataset`` streams.

Each reads the dataset through :mod:`dataformat` (:mod:`generator.export.source`: everything checked before
anything is written), writes into a temporary sibling of OUT that it renames into place when done, and
resumes a killed run from its finished units (:mod:`generator.export.staging`). docs/usage.md ("Use it
with …") shows how to load each with the tools users have.
"""

import importlib

# Lazy (PEP 562): ``import generator.export.source`` — what the card needs — loads no exporter, and the build
# (which writes the card) never imports one.
_NAMES = {
    "DEFAULT_MIN_SHARDS": "common", "DEFAULT_SHARD_MB": "common", "ExportResult": "common",
    "DatasetSource": "source", "ExportError": "source",
    "export_hf": "hf", "export_tum": "tum", "export_webdataset": "webdataset",
}

__all__ = sorted(_NAMES)


def __getattr__(name: str):
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{_NAMES[name]}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
