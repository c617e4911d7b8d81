"""Measurement slots: how many single-threaded measurement processes run at once.

Every measurement of the geometry and long-sequence tracks is one single-threaded process
(:func:`bench.protocol.runner.run_spec`). Run one after another, most of a track's wall time was process start
(importing torch and Open3D: ~2.5 s of a 2–6 s job at 120×160 on an idle 2-core machine) while the second core
idled. :func:`measure_all` runs up to ``slots`` of them at once, each on its own core, and hands the rows back in
the order the jobs were given, so a track writes the same files in the same order whatever the slots.

What it costs: a measurement then shares the memory bus and the last-level cache with its neighbour's.
``SLOTS`` is one slot per core up to 2; the tracks record it (``env.json``: ``slots``), and
``BENCH_SLOTS=1`` in the environment measures one at a time.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor

__all__ = ["SLOTS", "measure_all"]

MAX_SLOTS = 2
"""At most this many measurements at once (more would share cores: the measurements are single-threaded)."""


def _slots() -> int:
    raw = os.environ.get("BENCH_SLOTS")
    if raw is None:
        return max(1, min(MAX_SLOTS, os.cpu_count() or 1))
    if not raw.isdigit() or int(raw) < 1:
        raise ValueError(f"BENCH_SLOTS: expected a positive integer, got {raw!r}")
    return int(raw)


SLOTS = _slots()
"""Measurement processes at once: ``BENCH_SLOTS`` if set, else min(2, cores)."""


def measure_all(jobs: Iterable, measure: Callable, slots: int = SLOTS) -> Iterator[tuple[object, object]]:
    """Yield (job, measure(job)) for every job, in the jobs' order, with up to ``slots`` measurements running
    at once (threads that each wait on one process). ``measure`` must be thread-safe; a job's exception is
    raised when its turn to be yielded comes."""
    jobs = list(jobs)
    if slots <= 1:
        for job in jobs:
            yield job, measure(job)
        return
    with ThreadPoolExecutor(max_workers=slots) as pool:
        futures = [pool.submit(measure, job) for job in jobs]
        for job, fut in zip(jobs, futures):
            yield job, fut.result()
