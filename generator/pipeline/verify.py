"""``python -m generator verify data/<name>``: is this dataset complete, intact and what its definition says?

Checks, each problem reported as one line naming the file (and what was expected):

1. dataset.json, manifest.jsonl and SHA256SUMS exist and parse (a torn last manifest line = a killed build).
2. Every manifest frame's file (and preview) exists and has the recorded sha256.
3. Every SHA256SUMS entry exists with that sha256, and every file in the folder is listed.
4. The manifest agrees with the definition stored in dataset.json, re-validated and re-planned by this
   generator: the same scenes and frames (no missing, no extra, no duplicates), each line's passes,
   split and family as the definition gives them, passes, implied values and seed as the scene's
   scene.json plans them, scene.json equal to the one the frames were rendered from (``spec_sha256``) and
   — when the generator version is the clean one that built the data — byte for byte to a fresh spec;
   each room's cameras.json (not in the manifest) exists and holds the cameras of its scene.json.
5. Each frame EXR's channel names are exactly those of its passes, and a room frame's header carries its
   camera — ``worldToCamera``, ``worldToNDC`` and ``intrinsics`` equal (to float32) to those made from its
   scene's cameras.json (:func:`dataformat.cameras.exr_camera_problems`), and one with a beauty its exposure —
   ``exposure_stops``, a float equal to its scene's exposure.json.
6. **Content**: every pixel of every frame decodes (:func:`dataformat.read_exr`), each channel is 32-bit float
   at the manifest's width × height, every value is finite and inside its pass's range
   (:data:`dataformat.channels.PASS_VALUE_RANGES`; instance indices integral), and each pass spans exactly the
   [min, max] its manifest line recorded.
7. dataset.json's totals equal the manifest's, and **the seal** (:mod:`dataformat.seal`): no unsealed marker,
   a seal whose manifest sha256 and small-file sha256s are those on disk.
"""

from __future__ import annotations

import hashlib
import json
from collections import Counter
from pathlib import Path

import numpy as np

from dataformat import (
    EXPOSURE_ATTRIBUTE,
    PASS_CHANNELS,
    FrameRecord,
    checksums,
    exposure_of,
    layout,
    manifest,
    read_cameras,
    read_exr,
    read_exr_header,
)
from dataformat.cameras import exr_camera_problems
from dataformat.channels import INTEGER_PASSES, PASS_VALUE_RANGES, ZERO_WHERE_NO_HIT
from dataformat.seal import SEAL_KEY, unsealed_marker
from dataformat.splits import assign_splits
from generator.definition import definition_from_dict, scene_ids
from generator.pipeline.build import generator_version, plan_scenes
from generator.pipeline.worker import cameras_json


def expected_channels(passes: list[str]) -> list[str]:
    """Sorted EXR channel names of a frame holding ``passes`` (DESIGN.md table: dataformat.PASS_CHANNELS)."""
    return sorted(c for p in passes for c in PASS_CHANNELS[p])


def verify(root: str | Path, *, check_channels: bool = True) -> list[str]:
    """All problems found in a dataset folder (empty list: OK). See the module docstring."""
    root = Path(root)
    problems: list[str] = []
    if not root.is_dir():
        return [f"{root}: no such dataset folder"]
    info_path, man_path, sums_path = root / layout.DATASET_JSON, root / layout.MANIFEST, root / layout.SHA256SUMS
    for p in (info_path, man_path, sums_path):
        if not p.is_file():
            problems.append(f"{p}: missing (the build did not complete; re-run `python -m generator build`)")
    if problems:
        return problems
    try:
        info = json.loads(info_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        return [f"{info_path}: not JSON ({e})"]
    if not isinstance(info, dict):
        return [f"{info_path}: expected a JSON object, got {type(info).__name__}"]
    marker = unsealed_marker(root)
    if marker is not None:
        problems.append(f"{root}: unsealed (a build started {marker.get('started', 'at an unknown time')} is running "
                        "or was stopped); re-run the build to finish and seal it")

    data = man_path.read_bytes()
    if data and not data.endswith(b"\n"):
        problems.append(f"{man_path}: last line is torn (a killed build); re-run the build to repair it")
    try:
        records = manifest.read_manifest(man_path, strict=True)
    except ValueError as e:
        return problems + [str(e)]

    hashes: dict[Path, str] = {}

    def sha(f: Path) -> str:  # each file hashed once
        if f not in hashes:
            hashes[f] = checksums.sha256_file(f)
        return hashes[f]

    # 2. frame files and previews
    seen = Counter(r.key for r in records)
    for key, n in sorted(seen.items()):
        if n > 1:
            problems.append(f"{man_path}: {key[0]} frame {key[1]} appears {n} times")
    for r in records:
        for k_file, k_sha in (("file", "sha256"), ("preview", "preview_sha256")):
            if not getattr(r, k_file):
                continue
            try:
                f = layout.resolve(root, getattr(r, k_file))
            except ValueError as e:
                problems.append(str(e))
                continue
            if not f.is_file():
                problems.append(f"{f}: missing (manifest: {r.scene_id} frame {r.frame})")
            elif sha(f) != getattr(r, k_sha):
                problems.append(f"{f}: sha256 differs from the manifest (corrupt or changed)")

    # 3. SHA256SUMS
    try:
        sums = checksums.read_sha256sums(sums_path)
    except ValueError as e:
        problems.append(str(e))
        sums = {}
    on_disk = set(checksums.list_files(root)) - {layout.SHA256SUMS}
    for relpath, h in sorted(sums.items()):
        try:
            f = layout.resolve(root, relpath)
        except ValueError as e:
            problems.append(f"{sums_path}: {e}")
            continue
        if relpath not in on_disk:
            problems.append(f"{f}: listed in SHA256SUMS but missing")
        elif sha(f) != h:
            problems.append(f"{f}: sha256 differs from SHA256SUMS")
    for relpath in sorted(on_disk - set(sums)):
        problems.append(f"{root / relpath}: not listed in SHA256SUMS")

    # 4. agreement with the definition
    problems += _check_against_definition(root, info, records)

    # 5. channels and the header camera
    if check_channels:
        cameras: dict[str, object] = {}  # scene_id -> Cameras, or None where cameras.json is unreadable
        exposures: dict[str, object] = {}  # scene_id -> the stops of exposure.json, or a problem (str)
        for r in records:
            try:
                f = layout.resolve(root, r.file)
            except ValueError:
                continue  # reported above
            if not f.is_file():
                continue
            try:
                got, attrs = read_exr_header(f)
                stored = read_exr(f, as_stored=True)
            except ValueError as e:  # truncated, corrupt or non-EXR file
                problems.append(f"{f}: not a readable EXR ({e})")
                continue
            problems += content_problems(f, r, stored)
            if r.family == "room":
                problems += _header_camera_problems(root, f, r, attrs, cameras)
                if "rgb" in r.passes:
                    problems += _exposure_problems(root, f, r, attrs, exposures)
            try:
                want = expected_channels(list(r.passes))
            except KeyError as e:
                problems.append(f"{man_path}: {r.scene_id} frame {r.frame} lists an unknown pass {e}")
                continue
            if got != want:
                problems.append(f"{f}: channels {got}, expected {want} for passes {list(r.passes)}")

    # 7. totals and the seal
    totals = info.get("totals", {})
    if not isinstance(totals, dict) or totals.get("frames") != len(records):
        got = totals.get("frames") if isinstance(totals, dict) else totals
        problems.append(f"{info_path}: totals.frames = {got}, manifest has {len(records)} frames")
    problems += _seal_problems(root, info, sha)
    return problems


def _seal_problems(root: Path, info: dict, sha) -> list[str]:
    """dataset.json's seal against the files on disk (module docstring, 7)."""
    info_path = root / layout.DATASET_JSON
    sealed = info.get(SEAL_KEY)
    if not isinstance(sealed, dict) or not isinstance(sealed.get("manifest_sha256"), str):
        return [f"{info_path}: has no seal (built by an older generator, or not finished); re-run the build to seal it"]
    problems = []
    if sha(root / layout.MANIFEST) != sealed["manifest_sha256"]:
        problems.append(f"{root / layout.MANIFEST}: sha256 differs from the seal in dataset.json (changed since the "
                        "build)")
    files = sealed.get("files") if isinstance(sealed.get("files"), dict) else {}
    for rel, h in sorted(files.items()):
        try:
            f = layout.resolve(root, rel)
        except ValueError as e:
            problems.append(f"{info_path}: seal: {e}")
            continue
        if not f.is_file():
            problems.append(f"{f}: sealed but missing")
        elif sha(f) != h:
            problems.append(f"{f}: sha256 differs from the seal in dataset.json")
    return problems


def content_problems(f: Path, r: FrameRecord, stored: dict[str, np.ndarray]) -> list[str]:
    """Pixel checks of one frame (module docstring, 6): ``stored`` is :func:`dataformat.read_exr` ``as_stored``."""
    problems = []
    size = (r.height, r.width)
    for name, px in sorted(stored.items()):
        if px.dtype != np.float32:
            problems.append(f"{f}: channel {name!r} is stored as {px.dtype}, expected 32-bit float")
        if all(isinstance(v, int) for v in size) and px.shape != size:
            problems.append(f"{f}: channel {name!r} is {px.shape[1]}x{px.shape[0]}, the manifest says "
                            f"{size[1]}x{size[0]}")
            break
    ranges = r.ranges if isinstance(r.ranges, dict) else {}
    for p in r.passes:
        chans = [stored[c] for c in PASS_CHANNELS.get(p, ()) if c in stored]
        if not chans:
            continue
        v = np.stack([c.astype(np.float32) for c in chans])
        finite = np.isfinite(v)
        if not finite.all():
            problems.append(f"{f}: pass {p!r} has {int((~finite).sum())} non-finite values (NaN or infinity)")
            continue
        lo, hi = float(v.min()), float(v.max())
        want_lo, want_hi = PASS_VALUE_RANGES[p]
        hit = v[v != 0] if p in ZERO_WHERE_NO_HIT else v  # 0 = the ray hit nothing, like depth's 0
        if hit.size and (float(hit.min()) < want_lo or float(hit.max()) > want_hi):
            where = ", besides 0 where nothing is hit" if p in ZERO_WHERE_NO_HIT else ""
            problems.append(f"{f}: pass {p!r} has values in [{float(hit.min()):g}, {float(hit.max()):g}]{where}, "
                            f"outside its range [{want_lo:g}, {want_hi:g}]")
        if p in INTEGER_PASSES and not np.array_equal(v, np.round(v)):
            problems.append(f"{f}: pass {p!r} has non-integer values (it holds indices)")
        rec = ranges.get(p)
        if isinstance(rec, list) and len(rec) == 2 and [lo, hi] != [float(rec[0]), float(rec[1])]:
            problems.append(f"{f}: pass {p!r} spans [{lo:g}, {hi:g}], its manifest line recorded [{rec[0]:g}, "
                            f"{rec[1]:g}]")
    return problems


def _header_camera_problems(root: Path, f: Path, r: FrameRecord, attrs: dict, cameras: dict) -> list[str]:
    """A room frame's header camera against its cameras.json (read once per scene; problems with the file
    itself are reported by the definition check)."""
    sid = r.scene_id
    if sid not in cameras:
        try:
            cameras[sid] = read_cameras(root / layout.cameras_file(sid))
        except (FileNotFoundError, ValueError):
            cameras[sid] = None
    cams = cameras[sid]
    if cams is None:
        return []
    i = r.frame
    if i >= cams.num_frames:
        return [f"{root / layout.cameras_file(sid)}: has {cams.num_frames} poses, the manifest has frame {i}"]
    found = exr_camera_problems(attrs, cams.K, cams.T_world_cam[i], cams.width, cams.height)
    return [f"{f}: {p}" for p in found]


def _exposure_problems(root: Path, f: Path, r: FrameRecord, attrs: dict, exposures: dict) -> list[str]:
    """A room frame's ``exposure_stops``: a float header attribute, equal to its scene's exposure.json (read once per
    scene; a missing or unreadable record is reported once)."""
    sid = r.scene_id
    try:
        stops = exposure_of(attrs, where=str(f)) if EXPOSURE_ATTRIBUTE in attrs else None
    except ValueError as e:
        return [str(e)]
    if stops is None:
        return [f"{f}: no {EXPOSURE_ATTRIBUTE} in the header (the beauty's exposure; re-run the build)"]
    if sid not in exposures:
        path = root / layout.exposure_file(sid)
        try:
            rec = json.loads(path.read_text())
            if EXPOSURE_ATTRIBUTE not in rec:
                raise ValueError(f"no {EXPOSURE_ATTRIBUTE}")
            exposures[sid] = exposure_of(rec, where=str(path))
        except (OSError, ValueError, TypeError) as e:
            exposures[sid] = None
            return [f"{path}: missing or unreadable ({e})"]
    want = exposures[sid]
    if want is None or stops == want:
        return []
    return [f"{f}: {EXPOSURE_ATTRIBUTE} = {stops}, its scene's exposure.json says {want}"]


def _check_against_definition(root: Path, info: dict, records: list[FrameRecord]) -> list[str]:
    """Scenes, frames and splits from the definition; passes, implied and seed from each scene.json."""
    problems = []
    info_path = root / layout.DATASET_JSON
    try:
        defn = definition_from_dict(info["definition"], source=f"{info_path}: definition")
    except (KeyError, ValueError) as e:
        return [f"{info_path}: its definition does not load ({e})"]
    d = defn.to_dict()
    ids = scene_ids(defn)
    splits = assign_splits([(fam, sid) for fam, _, sid in ids], d["splits"], int(d["seed"]))
    n_frames = {"room": d.get("rooms", {}).get("frames", 0), "flat": 1}
    want = {(sid, f) for fam, _, sid in ids for f in range(n_frames[fam])}
    have = {r.key for r in records}
    for sid, f in sorted(want - have):
        problems.append(f"{root / layout.MANIFEST}: {sid} frame {f} is missing (the definition has it)")
    for sid, f in sorted(have - want):
        problems.append(f"{root / layout.MANIFEST}: {sid} frame {f} is not in the definition")

    specs = {}
    for _, _, sid in ids:
        sj = root / layout.scene_file(sid)
        if not sj.is_file():
            problems.append(f"{sj}: missing")
            continue
        text = sj.read_bytes()
        try:
            specs[sid] = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            problems.append(f"{sj}: not JSON ({e})")
            continue
        recorded = {r.spec_sha256 for r in records if r.scene_id == sid}
        if recorded and recorded != {hashlib.sha256(text).hexdigest()}:
            problems.append(f"{sj}: differs from the scene.json its frames were rendered from")
    # A fresh spec must match byte for byte only for the same, clean generator version (a "-dirty" tree may
    # have changed the sampler since the build).
    version = generator_version()
    if info.get("generator_version") == version and not version.endswith("-dirty"):
        for p in plan_scenes(defn):
            if p.scene_id in specs and (root / layout.scene_file(p.scene_id)).read_text() != p.spec_json:
                problems.append(f"{root / layout.scene_file(p.scene_id)}: differs from the spec this "
                                "generator makes from the definition")
    for fam, _, sid in ids:
        cams = root / layout.cameras_file(sid)
        if fam != "room" or sid not in specs:
            continue
        if not cams.is_file():
            problems.append(f"{cams}: missing (a room needs its cameras)")
            continue
        try:
            have = json.loads(cams.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            problems.append(f"{cams}: not JSON ({e})")
            continue
        try:
            ok = have == json.loads(json.dumps(cameras_json(specs[sid])))
        except (ValueError, TypeError, KeyError, AttributeError) as e:  # a scene.json that is no scene spec
            problems.append(f"{root / layout.scene_file(sid)}: not a scene spec this generator reads ({e})")
            continue
        if not ok:
            problems.append(f"{cams}: differs from the cameras of its scene.json (K or T_world_cam)")
    fam_of = {sid: fam for fam, _, sid in ids}
    for r in records:
        if r.scene_id not in fam_of:
            continue
        where = f"{root / layout.MANIFEST}: {r.scene_id} frame {r.frame}"
        spec = specs.get(r.scene_id, {})
        planned = {"split": splits[r.scene_id], "family": fam_of[r.scene_id]}
        if isinstance(spec, dict) and spec:
            planned |= {k: spec.get(k) for k in ("passes", "implied", "seed")}
        line = r.to_json()  # compared as JSON with the spec's values (passes a list)
        for key, value in planned.items():
            if line[key] != value:
                problems.append(f"{where}: {key} {line[key]!r}, the definition gives {value!r}")
    return problems
