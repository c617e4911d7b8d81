"""Run the benchmark tracks on one dataset: ``python -m bench run DATA_DIR --profile P --out results/NAME``.

For every track of :data:`bench.tracks.TRACKS` (or the ``--tracks`` subset) the runner

1. imports it; if ``skip_reason(ctx)`` names a reason, records it in ``OUT/skipped.json`` and moves on;
2. computes the track's key = sha256(dataset SHA256SUMS, the track's source files, profile, seed);
   a track whose ``OUT/<track>/.stamp.json`` holds that key with status "done" is current and skipped;
   one whose stamp holds that key with status "running" was interrupted or failed and is resumed in
   place (the track's own resume logic sees its partial files); anything else (new key, ``--force``,
   unknown folder) starts from an empty folder;
3. runs it, catching any exception: a failed track is recorded with its traceback, the others still
   run, and the exit code is non-zero at the end.

``OUT/run.json`` holds the settings, the SSIM call, package versions, the machine, the seed and, per track,
its wall seconds (``wall_s``) and a fixed CPU calibration timed just before and just after it
(``calibration``: :func:`cpu_calibration`), so that runs on a loaded or drifting machine can be compared
(a track's seconds over its calibration seconds); it is written before the first track and after each one
(atomically).
"""

from __future__ import annotations

import ast
import dataclasses
import datetime as _dt
import hashlib
import importlib
import importlib.metadata
import importlib.util
import json
import os
import platform
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from bench import provenance
from bench.io import write_json
from bench.tracks import TRACKS
from bench.tracks.base import Track, TrackContext
from dataformat import check_seal, layout

PROFILES = ("quick", "default", "paper", "full")
STAMP = ".stamp.json"
SSIM_CALL = (
    "bench.ssim(x, y, data_range=1.0) ≡ skimage.metrics.structural_similarity(x, y, gaussian_weights=True, "
    "sigma=1.5, use_sample_covariance=False, data_range=1.0, channel_axis=0): 11×11 Gaussian window (σ = 1.5, "
    "truncate 3.5), K1 = 0.01, K2 = 0.03, population (co)variances, mean over the valid region (5 px border "
    "cropped), then over channels; normals scored as (n+1)/2"
)
VERSIONED = ("torch", "bpy", "numpy", "open3d", "scipy", "scikit-image", "pandas")
_FIRST_PARTY = ("bench", "method", "generator")
"""Top-level packages whose sources are hashed into a track's key."""
_NOT_RESULTS = {"bench.runner", "bench.__main__", "bench.tables", "bench.report", "bench.tracks", "bench.io",
                "bench.plots", "bench.provenance"}
"""Harness modules that do not decide a track's numbers (running, CLI, Markdown formatting, the track
registry): not hashed, so that adding a track or editing a report's layout does not re-run the others."""
REPO = Path(__file__).resolve().parents[1]


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """One invocation of ``python -m bench run``."""

    dataset_dir: Path
    """data/<name>/ with dataset.json (and SHA256SUMS once the build finished)."""
    out_dir: Path
    """results/<name>/; each track writes into out_dir/<track>/."""
    profile: str = "default"
    """"quick" | "default" | "full" (see TrackContext.profile)."""
    seed: int = 0
    """Base seed handed to every track."""
    device: str = "cpu"
    """"cpu" or "cuda"."""
    tracks: tuple[str, ...] | None = None
    """Subset of TRACKS to run; None = all."""
    force: bool = False
    """Re-run tracks even when their results are current."""

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["dataset_dir"], d["out_dir"] = str(self.dataset_dir), str(self.out_dir)
        return d


@dataclasses.dataclass(frozen=True)
class TrackOutcome:
    name: str
    status: str
    """"done" (ran now), "current" (results up to date, not re-run), "skipped" (dataset lacks what it
    needs), or "failed"."""
    wall_s: float
    key: str | None = None
    reason: str | None = None
    """Skip reason, or the traceback of a failure."""


Registry = Mapping[str, "str | Callable[[], Track]"]
"""Track name -> "module:Class" (as bench.tracks.TRACKS) or a zero-argument factory (test doubles)."""


def load_track(name: str, registry: Registry | None = None) -> Track:
    """Instantiate registry[name] (default registry: bench.tracks.TRACKS)."""
    registry = TRACKS if registry is None else registry
    if name not in registry:
        raise ValueError(f"--tracks: unknown track {name!r}; known: {', '.join(registry)}")
    entry = registry[name]
    if callable(entry):
        return entry()
    module, cls = entry.split(":")
    return getattr(importlib.import_module(module), cls)()


def _module_file(name: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(name)
    except (ModuleNotFoundError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin).resolve()


def _imported_names(path: Path, module: str) -> set[str]:
    """First-party modules named by the import statements of ``path`` (anywhere: lazy imports too)."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names)  # `from pkg import submodule`
    return {n for n in names if n.split(".")[0] in _FIRST_PARTY}


def track_sources(track: Track) -> list[Path]:
    """The source files whose content decides the track's results: its module and, transitively, every
    first-party module (bench/method/generator) that any of them imports — found by reading the import
    statements (``ast``), so imports inside functions count. A track may name more with a
    ``sources: tuple[str, ...]`` attribute (e.g. modules reached through ``method.__getattr__``).
    Modules that do not exist (yet) are left out; :func:`track_key` records them as missing.
    """
    todo = [type(track).__module__, *getattr(track, "sources", ())]
    seen, files = set(), set()
    while todo:
        name = todo.pop()
        if name in seen or name in _NOT_RESULTS:
            continue
        seen.add(name)
        path = _module_file(name)
        if path is None:
            continue
        files.add(path)
        # a module's parent packages run first (their __init__ may hold code the module relies on)
        parent = name.rpartition(".")[0]
        todo += [n for n in _imported_names(path, name) | ({parent} if parent else set()) if n not in seen]
    return sorted(files)


def dataset_fingerprint(dataset_dir: Path) -> str:
    """sha256 of the dataset's SHA256SUMS (every file's sha256), else of dataset.json + manifest.jsonl."""
    h = hashlib.sha256()
    sums = dataset_dir / layout.SHA256SUMS
    files = [sums] if sums.exists() else [dataset_dir / layout.DATASET_JSON, dataset_dir / layout.MANIFEST]
    for f in files:
        if f.exists():
            h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


def _module_exists(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False


def track_key(track: Track, dataset_dir: Path, profile: str, seed: int) -> str:
    """sha256 over (dataset fingerprint, the track's source files, profile, seed)."""
    h = hashlib.sha256()
    h.update(dataset_fingerprint(dataset_dir).encode())
    for f in track_sources(track):
        rel = f.relative_to(REPO) if f.is_relative_to(REPO) else f
        h.update(str(rel).encode() + b"\0" + f.read_bytes())
    for n in sorted(getattr(track, "sources", ())):
        if not _module_exists(n):
            h.update(f"missing:{n}".encode())
    h.update(f"profile={profile}\0seed={seed}".encode())
    return h.hexdigest()


def read_stamp(track_dir: Path) -> dict[str, Any] | None:
    try:
        return json.loads((track_dir / STAMP).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def _version(pkg: str) -> str | None:
    try:
        return importlib.metadata.version(pkg)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_info(device: str) -> dict[str, Any]:
    """CPU model, core count, OS, Python, and the GPU when the device is cuda."""
    cpu = platform.processor() or None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = {"cpu": cpu, "cores": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()}
    if device.startswith("cuda"):
        import torch

        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def default_device() -> str:
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


CALIBRATION_MATMUL_N = 192
"""Side (float64) of the calibration's matrix product (:func:`cpu_calibration`)."""
CALIBRATION_REPEATS = 80
"""Matrix products per calibration try; the Python loop runs ``CALIBRATION_LOOP`` iterations."""
CALIBRATION_LOOP = 800_000
"""Iterations of the calibration's pure-Python loop (a short workload: every run records its seconds)."""


def cpu_calibration() -> dict[str, float]:
    """A short fixed CPU workload, timed (three tries of two short workloads).

    Returns:
        {"matmul_s": wall seconds of ``CALIBRATION_REPEATS`` single-threaded float64 products of
        ``CALIBRATION_MATMUL_N``² matrices (torch; the thread count is restored), "python_loop_s": wall seconds of
        a ``CALIBRATION_LOOP``-iteration pure-Python loop}. Fixed inputs, so only the machine's speed and load
        change them; the smallest of three tries of each is kept (the machine's available speed, not a scheduling
        hiccup).
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        a = torch.linspace(-1.0, 1.0, CALIBRATION_MATMUL_N**2, dtype=torch.float64).reshape(CALIBRATION_MATMUL_N, -1)
        mm, loop = [], []
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(CALIBRATION_REPEATS):
                b = a @ a
            mm.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            acc = 0
            for i in range(CALIBRATION_LOOP):
                acc += i & 7
            loop.append(time.perf_counter() - t0)
        del b, acc
    finally:
        torch.set_num_threads(threads)
    return {"matmul_s": round(min(mm), 5), "python_loop_s": round(min(loop), 5)}


def _run_one(name: str, settings: RunSettings, log, registry: Registry | None) -> TrackOutcome:
    t0 = time.perf_counter()
    track_dir = settings.out_dir / name
    try:
        track = load_track(name, registry)
        ctx = TrackContext(settings.dataset_dir, track_dir, settings.profile, settings.seed, settings.device)
        reason = track.skip_reason(ctx)
        if reason:
            return TrackOutcome(name, "skipped", time.perf_counter() - t0, reason=str(reason))
        key = track_key(track, settings.dataset_dir, settings.profile, settings.seed)
        stamp = read_stamp(track_dir)
        if stamp and stamp.get("key") == key and stamp.get("status") == "done" and not settings.force:
            return TrackOutcome(name, "current", float(stamp.get("wall_s", 0.0)), key=key)
        resume = stamp is not None and stamp.get("key") == key and stamp.get("status") == "running"
        if track_dir.exists() and (settings.force or not resume):
            shutil.rmtree(track_dir)
        track_dir.mkdir(parents=True, exist_ok=True)
        started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        write_json(track_dir / STAMP, {"key": key, "status": "running", "started": started})
        log(f"{name}: {'resuming' if resume and not settings.force else 'running'} (profile {settings.profile})")
        track.run(ctx)
        wall = time.perf_counter() - t0
        write_json(track_dir / STAMP, {"key": key, "status": "done", "started": started, "wall_s": wall})
        return TrackOutcome(name, "done", wall, key=key)
    except Exception:  # noqa: BLE001 - a failing track must not stop the others
        return TrackOutcome(name, "failed", time.perf_counter() - t0, reason=traceback.format_exc())


def run(settings: RunSettings, progress: bool = True, registry: Registry | None = None) -> list[TrackOutcome]:
    """Run the tracks of ``settings``; returns one outcome per track (see module docstring).

    Args:
        settings: what to run where.
        progress: show a tqdm bar over the tracks (stderr).
        registry: the tracks (default bench.tracks.TRACKS).
    """
    registry = TRACKS if registry is None else registry
    from tqdm import tqdm

    if settings.profile not in PROFILES:
        raise ValueError(f"--profile: expected one of {PROFILES}, got {settings.profile!r}")
    check_seal(settings.dataset_dir)  # an unsealed, half-built or changed dataset is refused (one line)
    names = list(settings.tracks) if settings.tracks is not None else list(registry)
    for n in names:
        if n not in registry:
            raise ValueError(f"--tracks: unknown track {n!r}; known: {', '.join(registry)}")
    settings.out_dir.mkdir(parents=True, exist_ok=True)
    record = _run_record(settings)
    write_json(settings.out_dir / "run.json", record)
    outcomes = []
    bar = tqdm(names, desc="tracks", unit="track", disable=not progress, file=sys.stderr)
    for name in bar:
        bar.set_postfix_str(name)
        before = cpu_calibration()
        out = _run_one(name, settings, bar.write if progress else lambda s: None, registry)
        outcomes.append(out)
        _record_outcome(settings.out_dir, record, out, {"before": before, "after": cpu_calibration()})
        if progress:
            bar.write(f"{name}: {out.status} ({out.wall_s:.1f} s)" + (f" — {out.reason.strip().splitlines()[-1]}"
                                                                     if out.reason else ""))
    bar.close()
    record["finished"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    write_json(settings.out_dir / "run.json", record)
    return outcomes


def _run_record(settings: RunSettings) -> dict[str, Any]:
    prev = {}
    try:
        prev = json.loads((settings.out_dir / "run.json").read_text()).get("tracks", {})
    except (FileNotFoundError, json.JSONDecodeError):
        pass
    try:
        dataset = json.loads((settings.dataset_dir / layout.DATASET_JSON).read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{settings.dataset_dir / layout.DATASET_JSON}: not valid JSON ({e})") from e
    return {
        "settings": settings.to_dict(),
        "command": " ".join([Path(sys.executable).name, "-m", "bench", *sys.argv[1:]]) if sys.argv[0] else None,
        "seeds": {"base": settings.seed},
        "ssim_call": SSIM_CALL,
        "versions": {p: _version(p) for p in VERSIONED},
        "machine": machine_info(settings.device),
        "dataset": {k: dataset.get(k) for k in ("name", "generator_version", "bpy_version", "created", "totals")},
        "dataset_fingerprint": dataset_fingerprint(settings.dataset_dir),
        "started": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "code_version": provenance.code_version(),
        "tracks": prev,
    }


def _record_outcome(out_dir: Path, record: dict[str, Any], out: TrackOutcome,
                    calibration: dict[str, dict[str, float]] | None = None) -> None:
    entry = {"status": out.status, "wall_s": round(out.wall_s, 3), "key": out.key,
             "code_version": record.get("code_version"), "calibration": calibration}
    if out.status == "current" and out.name in record["tracks"]:
        # the seconds and calibration of the run that made the results; this run's calibration beside them
        entry = {**record["tracks"][out.name], "status": "current", "key": out.key,
                 "calibration_now": calibration}
    if out.status == "failed":
        entry["traceback"] = out.reason
    record["tracks"][out.name] = entry
    skipped_path = out_dir / "skipped.json"
    try:
        skipped = json.loads(skipped_path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        skipped = {}
    if out.status == "skipped":
        entry["reason"] = out.reason
        skipped[out.name] = out.reason
    else:
        skipped.pop(out.name, None)
    write_json(skipped_path, skipped)
    write_json(out_dir / "run.json", record)
