"""``python -m generator build``: definition → scene specs → worker shards → records (resumable).

Order of work (each step atomic, so ``kill -9`` at any moment leaves a folder a re-run completes):

1. Load and validate the definition and make every scene spec **before anything is written**; a bad
   definition raises ``DefinitionError`` naming file, field and value, and leaves no trace.
2. Write ``scenes/<id>/scene.json`` (= ``spec.to_json()``, byte-stable) and its sidecar ``meta.json``
   (scene_id, family, index, split, seed, spec sha256) — only where the bytes change.
3. Plan: a frame is done when its manifest line's file exists, its sha256 (and its preview's) matches and
   the line was made from the current scene.json (``spec_sha256``). Everything else is rendered.
4. Run the shards (one fresh worker process each; flat swatches FLAT_BATCH to a process) locally or on Ray;
   for every FRAME line, hash the file and append one manifest line (whole line, fsync).
5. When every frame is done: compact the manifest (one line per frame, sorted), write frames.csv,
   dataset.json, the dataset card README.md, and last SHA256SUMS over every file.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import json
import os
import subprocess
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from dataformat import (
    EXPOSURE_ATTRIBUTE,
    PASS_CHANNELS,
    checksums,
    layout,
    read_exr,
    read_exr_header,
    write_exr,
)
from dataformat.cameras import EXR_CAMERA_ATTRIBUTES
from dataformat.record import FrameRecord
from dataformat.splits import SPLITS, assign_splits
from dataformat.writer import DatasetWriter
from generator import __version__
from generator.definition import load_definition, scene_ids
from generator.pipeline.card import write_card
from generator.pipeline.executors import WORKER_MODULE, LocalExecutor, RayExecutor, Shard
from generator.pipeline.worker import cameras_json
from generator.sampling import make_scene_spec

_REPO = Path(__file__).resolve().parents[2]


class BuildError(RuntimeError):
    """A build that cannot go on (foreign scenes in the output folder, shards that kept failing)."""


@dataclasses.dataclass(frozen=True)
class ScenePlan:
    """What the definition asks for one scene (everything the build and verify need)."""

    family: str
    index: int
    scene_id: str
    split: str
    seed: int
    spec_json: str
    """``spec.to_json()``: the bytes of scene.json."""
    passes: tuple[str, ...]
    implied: dict[str, Any]
    frames: tuple[int, ...]
    width: int
    height: int

    @property
    def spec_sha256(self) -> str:
        return hashlib.sha256(self.spec_json.encode("utf-8")).hexdigest()

    def meta(self) -> dict[str, Any]:
        """The scene.json sidecar (meta.json): what is not part of the spec itself."""
        return {
            "scene_id": self.scene_id,
            "family": self.family,
            "index": self.index,
            "split": self.split,
            "seed": self.seed,
            "spec_sha256": self.spec_sha256,
            "frames": len(self.frames),
        }


@dataclasses.dataclass(frozen=True)
class BuildResult:
    out_dir: Path
    frames_total: int
    frames_rendered: int
    frames_skipped: int
    wall_s: float


# ---------------------------------------------------------------------------------------------- planning


def plan_scenes(defn: Any) -> list[ScenePlan]:
    """Make every scene spec of a validated definition (pure Python, no bpy) and assign splits."""
    d = defn.to_dict()
    ids = scene_ids(defn)
    splits = assign_splits([(fam, sid) for fam, _, sid in ids], d["splits"], int(d["seed"]))
    plans = []
    for family, index, sid in ids:
        spec = make_scene_spec(defn, family, index)
        plans.append(
            ScenePlan(
                family=family,
                index=int(index),
                scene_id=sid,
                split=splits[sid],
                seed=int(spec.seed),
                spec_json=spec.to_json(),
                passes=tuple(spec.passes),
                implied=dict(spec.implied),
                frames=tuple(range(spec.num_frames if family == "room" else 1)),  # a swatch is one "frame"
                width=int(spec.render.width),
                height=int(spec.render.height),
            )
        )
    return plans


def load_plan(definition_path: str | os.PathLike) -> tuple[Any, list[ScenePlan]]:
    """Load + validate the definition TOML and plan its scenes. Raises DefinitionError (a ValueError)."""
    defn = load_definition(definition_path)
    return defn, plan_scenes(defn)


# ---------------------------------------------------------------------------------------------- build


def _frame_ok(root: Path, r: FrameRecord, plan: ScenePlan) -> bool:
    """True when a manifest line still describes a complete, current frame on disk."""
    if r.spec_sha256 != plan.spec_sha256:
        return False
    f = root / r.file
    if not f.is_file() or checksums.sha256_file(f) != r.sha256:
        return False
    if r.preview:
        p = root / r.preview
        if not p.is_file() or checksums.sha256_file(p) != r.preview_sha256:
            return False
    if plan.family == "room":  # a frame written before the EXR header carried the camera is re-rendered,
        _, attrs = read_exr_header(f)  # and so is one whose exposure is not a float (an early string attribute)
        if any(k not in attrs for k in EXR_CAMERA_ATTRIBUTES):
            return False
        if "rgb" in r.passes and not isinstance(attrs.get(EXPOSURE_ATTRIBUTE), float):
            return False
    return True


def cameras_ok(root: Path, plan: ScenePlan) -> bool:
    """A room's cameras.json exists and holds what the worker exports from its scene.json (always True for
    swatches, which have none). Not covered by the manifest, so checked on its own."""
    if plan.family != "room":
        return True
    path = root / layout.cameras_file(plan.scene_id)
    try:
        return json.loads(path.read_text()) == json.loads(json.dumps(cameras_json(json.loads(plan.spec_json))))
    except (OSError, json.JSONDecodeError):
        return False


def _write_scene(writer: DatasetWriter, plan: ScenePlan) -> None:
    meta = json.dumps(plan.meta(), sort_keys=True, indent=2) + "\n"
    writer.write_text_if_changed(layout.scene_file(plan.scene_id), plan.spec_json)
    writer.write_text_if_changed(layout.meta_file(plan.scene_id), meta)


def _make_record(root: Path, plan: ScenePlan, frame: dict[str, Any]) -> FrameRecord:
    """The manifest record of one FRAME line of a worker: hashes its files, measures its ranges."""
    f = int(frame["frame"])
    file_rel = layout.frame_file(plan.scene_id, f)  # where the worker writes (layout.frame_name in its scene folder)
    preview_rel = layout.preview_file(plan.scene_id, f)
    has_preview = (root / preview_rel).is_file()
    return FrameRecord(
        scene_id=plan.scene_id,
        family=plan.family,
        split=plan.split,
        index=plan.index,
        frame=f,
        file=file_rel,
        sha256=checksums.sha256_file(root / file_rel),
        bytes=(root / file_rel).stat().st_size,
        preview=preview_rel if has_preview else None,
        preview_sha256=checksums.sha256_file(root / preview_rel) if has_preview else None,
        passes=tuple(frame["passes"]),
        implied=plan.implied,
        seconds={k: float(v) for k, v in frame["seconds"].items()},
        cpu_seconds={k: float(v) for k, v in frame.get("cpu_seconds", {}).items()},
        seed=plan.seed,
        ranges=_ranges(root / file_rel),
        spec_sha256=plan.spec_sha256,
        width=plan.width,
        height=plan.height,
    )


def _ranges(path: Path) -> dict[str, list[float]]:
    """{pass: [min, max]} over the finite values of a frame EXR's channels (for the card's value ranges)."""
    out: dict[str, list[float]] = {}
    for name, px in read_exr(path).items():
        p = name.split(".")[0] if "." in name else "rgb"  # "R G B" are the beauty pass
        finite = px[np.isfinite(px)]
        if finite.size:
            lo, hi = float(finite.min()), float(finite.max())
            cur = out.get(p)
            out[p] = [lo, hi] if cur is None else [min(cur[0], lo), max(cur[1], hi)]
    return out


class BuildProgress:
    """What a person reads on a long build: frames done/total, frames per minute, time left, frames per node.

    The rate counts the frames of this run only (frames kept from an earlier run are done, not rendered now);
    the nodes are shown where a frame names its node (Ray) and there are several.

    Example:
        >>> p = BuildProgress(total=10, done=4, clock=iter([0.0, 30.0]).__next__)
        >>> p.frame("a1"); p.frame("b2")
        >>> p.text()
        '6/10 frames (60 %), 4.0 frames/min, 1 min left; nodes a1 1 · b2 1'
    """

    def __init__(self, *, total: int, done: int, clock=time.monotonic) -> None:
        self.total, self.done, self.clock = total, done, clock
        self.start, self.rendered = clock(), 0
        self.nodes: Counter = Counter()

    def frame(self, node: str | None = None) -> None:
        self.rendered += 1
        self.done += 1
        if node:
            self.nodes[node] += 1

    def text(self) -> str:
        minutes = max(self.clock() - self.start, 1e-9) / 60
        rate = self.rendered / minutes
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        out = f"{self.done}/{self.total} frames ({100 * self.done / max(self.total, 1):.0f} %), {rate:.1f} frames/min, "
        out += f"{left:.0f} min left" if left < 600 else f"{left / 60:.1f} h left"
        if len(self.nodes) > 1:
            out += "; nodes " + " · ".join(f"{n} {c}" for n, c in sorted(self.nodes.items()))
        return out


FLAT_BATCH = 24
"""Flat swatches per worker process: the process start (Python, ``import bpy``) costs more than rendering a
swatch's labels at 256² (their seconds: ``python -m generator.pipeline.cost data/default``), so one process renders
this many in turn (each in a fresh factory-settings scene); the default set's 192 swatches take 8 processes."""


def batch_flats(shards: list[Shard], family: dict[str, str], size: int = FLAT_BATCH) -> list[Shard]:
    """Rooms' shards unchanged, flat swatches' shards joined ``size`` at a time (``Shard.batch``), order kept."""
    out, flats = [], []
    for s in shards:
        (flats if family[s.scene_id] == "flat" else out).append(s)
    for i in range(0, len(flats), size):
        head, rest = flats[i], flats[i + 1 : i + size]
        out.append(dataclasses.replace(head, batch=tuple((s.scene_id, s.scene_dir) for s in rest)))
    return out


def build(
    definition_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    *,
    workers: int | None = None,
    executor: str = "local",
    address: str | None = None,
    device: str = "cpu",
    max_retries: int = 2,
    shard_frames: int = 0,
    progress: bool = True,
    worker_module: str = WORKER_MODULE,
) -> BuildResult:
    """Build (or resume) the dataset of a definition into ``out_dir``.

    Args:
        definition_path: the dataset definition TOML (manifests/<name>.toml).
        out_dir: data/<name>/ (created).
        workers: local worker processes at once (default: number of CPU cores).
        executor: "local" or "ray".
        address: Ray cluster address (default: $RAY_ADDRESS).
        device: "cpu" or "gpu", passed to the worker.
        max_retries: retries per failed shard.
        shard_frames: frames per shard (0: one shard per scene; smaller shards spread one long scene over
            several processes at the cost of one scene build each).
        progress: show a tqdm bar per frame.

    Returns:
        BuildResult. Raises DefinitionError for a bad definition (nothing written) and BuildError when
        shards keep failing (finished frames stay recorded; a re-run resumes).
    """
    t0 = time.perf_counter()
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    defn, plans = load_plan(definition_path)  # raises before anything is written
    if executor not in ("local", "ray"):
        raise ValueError(f"--executor must be 'local' or 'ray', got {executor!r}")
    if device not in ("cpu", "gpu"):
        raise ValueError(f"--device must be 'cpu' or 'gpu', got {device!r}")
    if max_retries < 0:
        raise ValueError(f"--max-retries must be ≥ 0, got {max_retries}")
    if shard_frames < 0:
        raise ValueError(f"--shard-frames must be ≥ 0 (0: one shard per scene), got {shard_frames}")
    if executor == "ray":
        runner: LocalExecutor | RayExecutor = RayExecutor(
            address=address, device=device, max_retries=max_retries, worker_module=worker_module
        )
    else:
        runner = LocalExecutor(
            workers=workers if workers is not None else os.cpu_count() or 1, device=device, max_retries=max_retries,
            worker_module=worker_module,
        )

    writer = DatasetWriter(out_dir, name=str(defn.to_dict()["name"]), definition=definition_path)
    root = writer.root
    # refuses a folder that is not this definition's dataset, locks it (by inode) and marks it unsealed
    with writer.open(started=started, scene_ids=[p.scene_id for p in plans]):
        for plan in plans:
            _write_scene(writer, plan)

        existing = writer.read_records()
        shards, skipped = [], 0
        by_id = {p.scene_id: p for p in plans}
        for plan in plans:
            # a room without a valid cameras.json is rendered again (the worker writes it with the frames)
            cams = cameras_ok(root, plan)
            todo = [
                f for f in plan.frames
                if not (cams and (r := existing.get((plan.scene_id, f))) and _frame_ok(root, r, plan))
            ]
            skipped += len(plan.frames) - len(todo)
            step = shard_frames if shard_frames > 0 else max(len(todo), 1)
            for i in range(0, len(todo), step):
                sdir = str((root / layout.scene_dir(plan.scene_id)).resolve())
                shards.append(Shard(plan.scene_id, sdir, tuple(todo[i : i + step])))
        shards = batch_flats(shards, {p.scene_id: p.family for p in plans}, FLAT_BATCH)

        total = sum(len(p.frames) for p in plans)
        rendered = 0
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=total, initial=skipped, desc=f"{root.name}", dynamic_ncols=True,
                       bar_format="{desc}: {n_fmt}/{total_fmt} frames |{bar}| {postfix}")
        progress_line = BuildProgress(total=total, done=skipped)

        def on_frame(shard: Shard, frame: dict[str, Any]) -> None:
            nonlocal rendered
            writer.append_record(_make_record(root, by_id[shard.scene_id], frame))
            rendered += 1
            progress_line.frame(frame.get("node"))
            if bar is not None:
                bar.update(1)
                bar.set_postfix_str(progress_line.text(), refresh=False)

        try:
            failures = runner.run(shards, on_frame) if shards else []
        finally:
            if bar is not None:
                bar.close()
        if failures:
            raise BuildError(
                f"{len(failures)} shard(s) failed after retries; {rendered} frames rendered this run are kept, "
                "re-run to resume:\n" + "\n".join(f.error for f in failures)
            )
        wall = time.perf_counter() - t0
        finalize(writer, defn, plans, last_build={
            "started": started, "wall_s": wall, "frames_rendered": rendered, "frames_skipped": skipped,
            "executor": executor, "workers": getattr(runner, "workers", None), "device": device,
        })
    return BuildResult(root, total, rendered, skipped, time.perf_counter() - t0)


# ---------------------------------------------------------------------------------------------- records


def generator_version() -> str:
    """``git describe --always --dirty`` of the generator's checkout, else the package version."""
    try:
        out = subprocess.run(
            ["git", "describe", "--always", "--dirty"], cwd=_REPO, capture_output=True, text=True, timeout=10
        )
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return __version__


def bpy_version() -> str | None:
    """The installed bpy distribution's version (read from package metadata: no bpy import)."""
    from importlib import metadata

    try:
        return metadata.version("bpy")
    except metadata.PackageNotFoundError:
        return None


def _all_passes() -> dict[str, int]:
    """{pass: channel count} for every pass of DESIGN.md (dataformat's channel table)."""
    return {p: len(ch) for p, ch in PASS_CHANNELS.items()}


def pass_summary(plans: list[ScenePlan]) -> dict[str, Any]:
    """Per family: passes present (union, and in how many scenes), left out, implied values."""
    everything = list(_all_passes())
    out: dict[str, Any] = {}
    for family in sorted({p.family for p in plans}):
        fam = [p for p in plans if p.family == family]
        n_with = Counter(x for p in fam for x in p.passes)
        implied: dict[str, list] = defaultdict(list)
        for p in fam:
            for k, v in sorted(p.implied.items()):
                if v not in implied[k]:
                    implied[k].append(v)
        out[family] = {
            "present": [x for x in everything if n_with[x]] + sorted(set(n_with) - set(everything)),
            "scenes_with": {x: n_with[x] for x in everything if n_with[x]},
            "left_out": [x for x in everything if n_with[x] < len(fam)],
            "implied": dict(implied),
            "scenes": len(fam),
        }
    return out


PLANNING_SAMPLE_FRAMES = 4
"""Frames per family rewritten with their left-out constant passes to measure the bytes planning saved."""


def _bytes_with_constants(root: Path, file: str, constants: dict[str, float]) -> int:
    """Bytes of frame ``file`` rewritten (to a temporary file) with the left-out passes ``constants``
    ({pass: implied value}) filled in: what the frame would weigh without planning."""
    channels = read_exr(root / file)
    shape = next(iter(channels.values())).shape
    for p, v in constants.items():
        for c in PASS_CHANNELS[p]:
            channels[c] = np.full(shape, v, np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "frame.exr"
        write_exr(path, channels)
        return path.stat().st_size


def pass_planning_estimate(root: Path, records: list[FrameRecord]) -> dict[str, Any]:
    """Render time and disk the pass planning saved, *estimated* from this build's own files and timings.

    Without planning every frame would hold every pass of DESIGN.md. What is left out is of two kinds:

    - passes with an implied constant (ior, emitter in rooms without glass/emitters; ior, emitter, instance
      in swatches). Disk: :data:`PLANNING_SAMPLE_FRAMES` frames per family are rewritten with those
      constants filled in and the size difference is scaled to the family's frames (a constant channel
      ZIP-compresses to almost nothing, so this is small). Time: none counted — these are Shader AOVs of
      the one 1-spp label render, and bench/tracks/render.py measures no difference within its noise.
    - passes with no defined value (the beauty and depth of flat swatches): the render they would need is
      estimated from the rooms' beauty seconds per pixel at the definition's samples (none when there are
      no rooms); their bytes cannot be known without rendering them and are not counted (a lower bound).
    """
    beauty_px = [
        r.seconds.get("beauty", 0.0) / (r.width * r.height) for r in records if "rgb" in r.passes
    ]
    beauty_per_px = sum(beauty_px) / len(beauty_px) if beauty_px else None

    def estimate(rs: list[FrameRecord]) -> dict[str, Any]:
        def constants(r: FrameRecord) -> dict[str, float]:
            return {k: v for k, v in r.implied.items() if v is not None}

        eligible = [r for r in rs if constants(r)]
        sample = eligible[:: max(1, len(eligible) // PLANNING_SAMPLE_FRAMES)][:PLANNING_SAMPLE_FRAMES]
        deltas = [_bytes_with_constants(root, r.file, constants(r)) - r.bytes for r in sample]
        saved_b = sum(deltas) / len(deltas) * len(eligible) if deltas else 0.0
        saved_s, unknown = 0.0, 0
        for r in rs:
            if "rgb" not in r.passes:
                if beauty_per_px is None:
                    unknown += 1
                else:
                    saved_s += beauty_per_px * r.width * r.height
        total_s = sum(sum(r.seconds.values()) for r in rs)
        total_b = sum(r.bytes for r in rs)
        return {
            "seconds_saved": saved_s,
            "bytes_saved": int(saved_b),
            "seconds_share": saved_s / (total_s + saved_s) if total_s + saved_s > 0 else 0.0,
            "bytes_share": saved_b / (total_b + saved_b) if total_b + saved_b > 0 else 0.0,
            "frames_with_constant_passes_left_out": len(eligible),
            "frames_sampled_for_bytes": len(deltas),
            "frames_without_beauty_estimate": unknown,
        }

    by_family = {f: estimate([r for r in records if r.family == f]) for f in sorted({r.family for r in records})}
    total_s = sum(sum(r.seconds.values()) for r in records)
    total_b = sum(r.bytes for r in records)
    saved_s = sum(e["seconds_saved"] for e in by_family.values())
    saved_b = sum(e["bytes_saved"] for e in by_family.values())
    return {
        "kind": "estimated",
        "method": "constants rewritten into sampled frames for bytes; skipped beauty renders from the rooms' "
        "seconds per pixel (see generator.pipeline.build.pass_planning_estimate)",
        "seconds_saved": saved_s,
        "bytes_saved": saved_b,
        "seconds_share": saved_s / (total_s + saved_s) if total_s + saved_s > 0 else 0.0,
        "bytes_share": saved_b / (total_b + saved_b) if total_b + saved_b > 0 else 0.0,
        "by_family": by_family,
    }


def _seconds_by_group(records: list[FrameRecord], cpu: bool = False) -> dict[str, float]:
    """Sum over frames of the seconds per pass group: wall seconds, or with ``cpu`` the CPU seconds."""
    out: dict[str, float] = defaultdict(float)
    for r in records:
        for g, s in (r.cpu_seconds if cpu else r.seconds).items():
            out[g] += float(s)
    return dict(sorted(out.items()))


def _per_frame(records: list[FrameRecord]) -> dict[str, dict[str, dict[str, float]]]:
    """{family: {pass group: {"mean", "min", "max", "frames"}}} of the CPU seconds of one frame (every render thread
    of its worker process), over the frames that recorded them: what a frame of this definition costs."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for family in sorted({r.family for r in records}):
        groups: dict[str, list[float]] = defaultdict(list)
        for r in records:
            if r.family == family:
                for g, v in r.cpu_seconds.items():
                    groups[g].append(float(v))
        out[family] = {g: {"mean": sum(v) / len(v), "min": min(v), "max": max(v), "frames": len(v)}
                       for g, v in sorted(groups.items())}
    return out


def dataset_info(root: Path, defn: Any, plans: list[ScenePlan], records: list[FrameRecord], **extra: Any) -> dict:
    """The content of dataset.json (everything the card needs besides the manifest)."""
    d = defn.to_dict()
    families = sorted({p.family for p in plans})
    old = root / layout.DATASET_JSON
    created = json.loads(old.read_text()).get("created") if old.is_file() else None
    now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return {
        "name": d.get("name", root.name),
        "definition": d,
        "generator_version": generator_version(),
        "bpy_version": bpy_version(),
        "created": created or now,
        "updated": now,
        "totals": {
            "scenes": len(plans),
            "frames": len(records),
            "frame_bytes": int(sum(r.bytes for r in records)),
            "render_seconds": float(sum(sum(r.seconds.values()) for r in records)),
            "by_family": {
                f: {
                    "scenes": sum(p.family == f for p in plans),
                    "frames": sum(r.family == f for r in records),
                    "frame_bytes": int(sum(r.bytes for r in records if r.family == f)),
                    "render_seconds": float(sum(sum(r.seconds.values()) for r in records if r.family == f)),
                }
                for f in families
            },
        },
        "seconds_per_pass_group": _seconds_by_group(records),
        "cpu_seconds_per_pass_group": _seconds_by_group(records, cpu=True),
        "cpu_seconds_per_frame": _per_frame(records),
        "seconds_per_pass_group_by_family": {
            f: _seconds_by_group([r for r in records if r.family == f]) for f in families
        },
        "passes": pass_summary(plans),
        "pass_planning": pass_planning_estimate(root, records),
        "splits": {s: sorted(p.scene_id for p in plans if p.split == s) for s in SPLITS},
        "scenes": [
            {"scene_id": p.scene_id, "family": p.family, "index": p.index, "split": p.split, "seed": p.seed,
             "frames": len(p.frames), "passes": list(p.passes), "implied": p.implied, "width": p.width,
             "height": p.height}
            for p in plans
        ],
        **extra,
    }


def finalize(writer: DatasetWriter, defn: Any, plans: list[ScenePlan], **extra: Any) -> None:
    """Compact the manifest, write frames.csv, and seal: dataset.json, README.md (card), SHA256SUMS (last)."""
    root = writer.root
    latest = writer.read_records()
    # A frame kept from an earlier build keeps its pixels, but its split is the current definition's: splits
    # are not part of the scene spec, so changed fractions re-assign scenes without re-rendering them.
    records = [dataclasses.replace(latest[(p.scene_id, f)], split=p.split) for p in plans for f in p.frames]
    writer.seal(records, dataset_info(root, defn, plans, records, **extra), before_sums=write_card)
