"""The dataset format, in one small package (numpy + OpenEXR; no torch, no bpy).

What a dataset folder holds and how to read and write it, for the generator (which writes through it),
``method.io`` (which reads through it), the benchmark and the tests. DESIGN.md's "Dataset layout" is its
documentation:

- :mod:`dataformat.channels` — the passes and their EXR channel names, the four map names;
- :mod:`dataformat.exr` — EXR read / write (atomic);
- :mod:`dataformat.beauty` — the stored (exposed) beauty and the scene-linear radiance behind it;
- :mod:`dataformat.layout` — the paths of a dataset folder;
- :mod:`dataformat.manifest` — manifest.jsonl (schema, reader, writer, repair), frames.csv, dataset.json;
- :mod:`dataformat.cameras` — cameras.json;
- :mod:`dataformat.splits` — scene-level train / val / test splits;
- :mod:`dataformat.checksums` — sha256 and SHA256SUMS;
- :mod:`dataformat.atomic` — atomic writes (temp file, then rename), used by every writer of the project.
"""

from dataformat.atomic import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    is_temp_name,
    remove_temp_files,
)
from dataformat.beauty import EXPOSURE_ATTRIBUTE, exposure_of, read_radiance, scene_radiance
from dataformat.cameras import Cameras, read_cameras, write_cameras
from dataformat.channels import ALL_PASSES, MAP_CHANNELS, MAP_NAMES, PASS_CHANNELS
from dataformat.checksums import list_files, read_sha256sums, sha256_file, write_sha256sums
from dataformat.exr import read_exr, read_exr_header, write_exr
from dataformat.manifest import latest_records, read_manifest
from dataformat.splits import SPLITS, assign_splits

__all__ = [
    "ALL_PASSES",
    "EXPOSURE_ATTRIBUTE",
    "MAP_CHANNELS",
    "MAP_NAMES",
    "PASS_CHANNELS",
    "SPLITS",
    "Cameras",
    "assign_splits",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "exposure_of",
    "is_temp_name",
    "latest_records",
    "list_files",
    "read_cameras",
    "read_exr",
    "read_exr_header",
    "read_manifest",
    "read_radiance",
    "read_sha256sums",
    "remove_temp_files",
    "scene_radiance",
    "sha256_file",
    "write_cameras",
    "write_exr",
    "write_sha256sums",
]
