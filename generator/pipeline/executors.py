"""Run scene shards through the worker, one fresh process per shard: local processes or Ray tasks.

A *shard* is one scene and a list of its frames, or a batch of flat swatches (one frame each) that one worker
process renders in turn (``Shard.batch``: the process start costs more than a swatch). Both executors run the
same command line (interface 3 of the team brief)::

    python -m generator.pipeline.worker SCENE_DIR [MORE_FLAT_DIRS ...] --frames 0 1 2 ... --device cpu|gpu

and hand each ``FRAME {json}`` line it prints to a callback **in the calling thread**, which hashes
the file and appends the manifest line. The worker writes each frame atomically *before* printing its
FRAME line, so a reported frame is always complete on disk.

- :class:`LocalExecutor`: ``workers`` shards at a time as child processes. Children get
  ``PR_SET_PDEATHSIG = SIGKILL`` (Linux), so a ``kill -9`` of the build takes its workers with it
  instead of leaving orphans that keep writing. FRAME lines are streamed as they appear.
- :class:`RayExecutor`: each shard is a Ray task (``max_retries``, ``retry_exceptions=True``) that
  runs the worker as a subprocess (a fresh process per shard, whatever Ray's worker pool reuses) and
  returns its FRAME records; frames are reported when their shard's task returns. The scene folders
  must be on a file system every Ray node sees at the same absolute path (a shared/NFS mount; on one
  machine this always holds).

A failed shard is retried ``max_retries`` times. Locally a retry renders only the frames the failed
attempt had not reported yet. Failures that remain are returned, not raised, so that other shards'
work is kept; the caller decides.
"""

from __future__ import annotations

import ctypes
import dataclasses
import json
import os
import queue
import signal
import subprocess
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

WORKER_MODULE = "generator.pipeline.worker"
FRAME_PREFIX = "FRAME "
_REPO = Path(__file__).resolve().parents[2]


@dataclasses.dataclass(frozen=True)
class Shard:
    """One worker invocation: a scene folder (holding scene.json) and the frames to render."""

    scene_id: str
    scene_dir: str
    """Absolute path of data/<name>/scenes/<scene_id>."""
    frames: tuple[int, ...]
    batch: tuple[tuple[str, str], ...] = ()
    """More flat swatches, (scene_id, scene_dir) each, rendered (frame 0) by the same process after this one."""

    def parts(self) -> list[Shard]:
        """One single-scene shard per scene of this shard (itself alone when it is no batch)."""
        return [dataclasses.replace(self, batch=())] + [Shard(sid, d, (0,)) for sid, d in self.batch]

    def part_of(self, rec: dict[str, Any]) -> Shard:
        """The single-scene shard a FRAME record belongs to (batched workers name the scene in ``"scene"``)."""
        name = rec.get("scene")
        for p in self.parts():
            if name is None or Path(p.scene_dir).name == name:
                return p
        raise ValueError(f"worker reported a frame of scene {name!r}, which is not in its shard {self.scene_id}")


@dataclasses.dataclass(frozen=True)
class ShardFailure:
    """A shard that still failed after all retries."""

    shard: Shard
    attempts: int
    error: str
    """The worker's exit code and the tail of its stderr."""


OnFrame = Callable[[Shard, dict[str, Any]], None]


def worker_command(shard: Shard, *, device: str = "cpu", worker_module: str = WORKER_MODULE) -> list[str]:
    """The worker's command line for ``shard`` (with the running interpreter)."""
    frames = [str(f) for f in shard.frames]
    dirs = [shard.scene_dir, *(d for _, d in shard.batch)]
    return [sys.executable, "-m", worker_module, *dirs, "--frames", *frames, "--device", device]


def parse_frame_line(line: str) -> dict[str, Any] | None:
    """The JSON object of a ``FRAME {...}`` stdout line, or None for any other line.

    Raises ValueError if a FRAME line's JSON is broken or lacks "frame", "file", "passes", "seconds".
    """
    if not line.startswith(FRAME_PREFIX):
        return None
    try:
        rec = json.loads(line[len(FRAME_PREFIX) :])
    except json.JSONDecodeError as e:
        raise ValueError(f"worker printed a FRAME line that is not JSON ({e.msg}): {line[:200]!r}") from e
    missing = [k for k in ("frame", "file", "passes", "seconds") if k not in rec]
    if missing:
        raise ValueError(f"worker FRAME line lacks {missing}: {line[:200]!r}")
    return rec


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # 1 = PR_SET_PDEATHSIG
    except OSError:  # not Linux/glibc: orphans may outlive a killed build (their writes stay atomic)
        pass


def _worker_env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(_REPO), env.get("PYTHONPATH", "")) if p)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def run_worker(cmd: Sequence[str], on_line: Callable[[str], None]) -> tuple[int, str]:
    """Run one worker process, calling ``on_line`` for each stdout line as it appears.

    Returns:
        (exit code, last ~4000 characters of stderr).
    """
    proc = subprocess.Popen(
        list(cmd),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        bufsize=1,
        cwd=_REPO,
        env=_worker_env(),
        preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None,
    )
    err_chunks: list[str] = []
    t = threading.Thread(target=lambda: err_chunks.extend(proc.stderr), daemon=True)
    t.start()
    try:
        for line in proc.stdout:
            on_line(line.rstrip("\n"))
    finally:
        rc = proc.wait()
        t.join()
    return rc, "".join(err_chunks)[-4000:]


class LocalExecutor:
    """Up to ``workers`` worker processes at once on this machine."""

    def __init__(self, *, workers: int, device: str = "cpu", max_retries: int = 2, worker_module: str = WORKER_MODULE):
        if workers < 1:
            raise ValueError(f"--workers must be ≥ 1, got {workers}")
        self.workers, self.device, self.max_retries, self.worker_module = workers, device, max_retries, worker_module

    def run(self, shards: Sequence[Shard], on_frame: OnFrame) -> list[ShardFailure]:
        """Render all shards; ``on_frame(shard, frame_record)`` is called in this thread per FRAME line."""
        events: queue.Queue = queue.Queue()
        todo: queue.Queue = queue.Queue()
        for s in shards:
            todo.put(s)

        def loop() -> None:
            while True:
                try:
                    shard = todo.get_nowait()
                except queue.Empty:
                    return
                events.put(("done", self._run_one(shard, events)))

        threads = [threading.Thread(target=loop, daemon=True) for _ in range(min(self.workers, len(shards)))]
        for t in threads:
            t.start()
        failures, finished = [], 0
        while finished < len(shards):
            kind, payload = events.get()
            if kind == "frame":
                on_frame(*payload)
            else:
                finished += 1
                if payload is not None:
                    failures.append(payload)
        for t in threads:
            t.join()
        return failures

    def _run_one(self, shard: Shard, events: queue.Queue) -> ShardFailure | None:
        remaining = {p.scene_id: list(p.frames) for p in shard.parts()}
        error = ""
        for attempt in range(1, self.max_retries + 2):  # noqa: B007 - reported after the loop
            todo = [dataclasses.replace(p, frames=tuple(remaining[p.scene_id])) for p in shard.parts()]
            todo = [p for p in todo if p.frames]
            current = dataclasses.replace(todo[0], batch=tuple((p.scene_id, p.scene_dir) for p in todo[1:]))
            bad_line: list[str] = []

            def on_line(line: str, current: Shard = current, bad_line: list[str] = bad_line) -> None:
                try:
                    rec = parse_frame_line(line)
                    part = current.part_of(rec) if rec is not None else None
                except ValueError as e:
                    bad_line.append(str(e))
                    return
                if rec is not None:
                    if int(rec["frame"]) in remaining[part.scene_id]:
                        remaining[part.scene_id].remove(int(rec["frame"]))
                    events.put(("frame", (part, rec)))

            cmd = worker_command(current, device=self.device, worker_module=self.worker_module)
            rc, stderr = run_worker(cmd, on_line)
            left = {sid: f for sid, f in remaining.items() if f}
            if rc == 0 and not left and not bad_line:
                return None
            error = (
                f"{shard.scene_id}: worker exit code {rc}"
                + (f", frames {_describe(left, shard)} not reported" if left else "")
                + (f", {bad_line[0]}" if bad_line else "")
                + (f"\n{stderr.strip()}" if stderr.strip() else "")
            )
            if not left and not bad_line:  # all frames reported, non-zero exit: report it, no retry
                break
        return ShardFailure(shard, attempt, error)


def _describe(left: dict[str, list[int]], shard: Shard) -> str:
    """Unreported frames: ``[3, 4]`` for a single scene, ``{'flat_0002': [0], ...}`` for a batch."""
    return str(left[shard.scene_id]) if not shard.batch and shard.scene_id in left else str(left)


def _ray_shard_task(shard: Shard, device: str, worker_module: str) -> list[dict[str, Any]]:
    """The Ray task: run the worker as a fresh subprocess (this node's interpreter); return its FRAME records."""
    cmd = worker_command(shard, device=device, worker_module=worker_module)
    records: list[dict[str, Any]] = []

    def on_line(line: str) -> None:
        rec = parse_frame_line(line)
        if rec is not None:
            records.append(rec)

    rc, stderr = run_worker(cmd, on_line)
    if rc != 0:
        raise RuntimeError(f"worker for {shard.scene_id} exit code {rc}\n{stderr.strip()}")
    import ray

    node = ray.get_runtime_context().get_node_id()[:8]  # shown per node in the build's progress line
    return [{**rec, "node": node} for rec in records]  # the driver assigns each to its scene (Shard.part_of)


class RayExecutor:
    """Shards as Ray tasks on the cluster at ``address`` ("auto", "ray://host:port", "host:port")."""

    def __init__(
        self,
        *,
        address: str | None,
        device: str = "cpu",
        max_retries: int = 2,
        num_cpus: float = 1,
        worker_module: str = WORKER_MODULE,
    ):
        self.address = address or os.environ.get("RAY_ADDRESS")
        if not self.address:
            raise ValueError("--executor ray needs a cluster address: --address ADDR or RAY_ADDRESS=ADDR")
        self.device, self.max_retries, self.num_cpus, self.worker_module = device, max_retries, num_cpus, worker_module

    def run(self, shards: Sequence[Shard], on_frame: OnFrame) -> list[ShardFailure]:
        import ray

        started_here = not ray.is_initialized()
        if started_here:
            ray.init(address=self.address, log_to_driver=False)
        try:
            task = ray.remote(
                num_cpus=self.num_cpus,
                num_gpus=1 if self.device == "gpu" else 0,
                max_retries=self.max_retries,
                retry_exceptions=True,
            )(_ray_shard_task)
            pending = {task.remote(s, self.device, self.worker_module): s for s in shards}
            failures = []
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                shard = pending.pop(done[0])
                try:
                    records = ray.get(done[0])
                except Exception as e:  # RayTaskError wraps the worker's error text
                    failures.append(ShardFailure(shard, self.max_retries + 1, f"{shard.scene_id}: {e}"))
                    continue
                for rec in records:
                    on_frame(shard.part_of(rec), rec)
            return failures
        finally:
            if started_here:
                ray.shutdown()
