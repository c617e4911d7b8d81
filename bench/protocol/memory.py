"""Memory of the current process, read from /proc (Linux): the protocol's **peak RSS growth**.

A measurement reads :func:`rss_bytes` just before the measured call (inputs loaded, libraries imported) and
:func:`peak_bytes` after it; peak growth = peak − RSS before. tracemalloc does not see torch's allocator, and
getrusage's ru_maxrss keeps the forking parent's peak across exec, so neither is used.
"""

from __future__ import annotations

import os

__all__ = ["peak_bytes", "rss_bytes"]


def rss_bytes() -> int:
    """Resident set size now (bytes): ``/proc/self/statm``'s second field × the page size."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def peak_bytes() -> int:
    """VmHWM (bytes): this address space's RSS high-water mark (reset at exec, unlike getrusage's ru_maxrss,
    which keeps the forking parent's peak)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("VmHWM missing from /proc/self/status")
