"""The dataset format, in one small package (numpy + OpenEXR; no torch, no bpy).

What a dataset folder holds and how to read and write it, for the generator (which writes through it),
``method.io`` (which reads through it), the benchmark and the tests. DESIGN.md's "Dataset layout" is its
documentation:

- :mod:`dataformat.channels` — the passes and their EXR channel names, the four map names;
- :mod:`dataformat.exr` — EXR read / write (atomic);
- :mod:`dataformat.beauty` — the stored (exposed) beauty and the scene-linear radiance behind it;
- :mod:`dataformat.layout` — the paths of a dataset folder;
- :mod:`dataformat.record` — :class:`FrameRecord`, one manifest line (its fields and checks);
- :mod:`dataformat.manifest` — manifest.jsonl (schema, reader, writer, repair), frames.csv, dataset.json;
- :mod:`dataformat.cameras` — cameras.json;
- :mod:`dataformat.splits` — scene-level train / val / test splits;
- :mod:`dataformat.checksums` — sha256 and SHA256SUMS;
- :mod:`dataformat.atomic` — atomic writes (temp file, then rename), used by every writer of the project, and
  the ``.s2m-`` prefix of every bookkeeping name (the only names a cleanup removes);
- :mod:`dataformat.lock` — folder locks by inode;
- :mod:`dataformat.seal` — the seal a build sets last and every reader checks;
- :mod:`dataformat.writer` — :class:`DatasetWriter`, the one way a build writes a folder;
- :mod:`dataformat.reader` — :class:`DatasetReader`, the one way into a sealed dataset.
"""

from dataformat.atomic import (
    atomic_path,
    atomic_write_bytes,
    atomic_write_json,
    atomic_write_text,
    is_own_name,
    is_temp_name,
    remove_temp_files,
    temp_name,
)
from dataformat.beauty import EXPOSURE_ATTRIBUTE, exposure_of, read_radiance, scene_radiance
from dataformat.cameras import Cameras, read_cameras, write_cameras
from dataformat.channels import ALL_PASSES, MAP_CHANNELS, MAP_NAMES, PASS_CHANNELS
from dataformat.checksums import list_files, read_sha256sums, sha256_file, write_sha256sums
from dataformat.exr import read_exr, read_exr_header, write_exr
from dataformat.lock import LockedError, folder_lock
from dataformat.manifest import latest_records, read_manifest
from dataformat.reader import DatasetReader
from dataformat.record import FrameRecord
from dataformat.seal import UnsealedError, check_seal
from dataformat.splits import SPLITS, assign_splits
from dataformat.writer import DatasetFolderError, DatasetWriter

__all__ = [
    "ALL_PASSES",
    "EXPOSURE_ATTRIBUTE",
    "MAP_CHANNELS",
    "MAP_NAMES",
    "PASS_CHANNELS",
    "SPLITS",
    "Cameras",
    "DatasetFolderError",
    "DatasetReader",
    "DatasetWriter",
    "FrameRecord",
    "LockedError",
    "UnsealedError",
    "assign_splits",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "check_seal",
    "exposure_of",
    "folder_lock",
    "is_own_name",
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
    "temp_name",
    "write_cameras",
    "write_exr",
    "write_sha256sums",
]
