"""Peak memory of one call (a training step): the most bytes its tensors held at once, above what was held before.

On CUDA this is the caching allocator's own count (``torch.cuda.max_memory_allocated`` minus
``memory_allocated`` before the call). On the CPU torch keeps no such counter, so the call runs under
``torch.profiler`` with ``profile_memory=True`` and the peak is read from its allocation events, in memory
(no trace file is written): each ``[memory]`` event is one allocation (+bytes) or free (−bytes), and the
running sum, in time order, peaks at the answer. Both count tensor storage only (not the interpreter, the
CUDA context or allocator slack), so a CPU figure projects the GPU one of the same step (same tensors, same
sizes); the thesis names GPU memory as what limits the sequence length.

    >>> import torch
    >>> x = torch.ones(1000)
    >>> b = peak_bytes(lambda: (x * 2) + 1, torch.device("cpu"))  # two float32 temporaries of 1000: 8000 bytes
    >>> 8000 <= b < 8100  # (+ a few bytes of scalar bookkeeping)
    True
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

__all__ = ["peak_bytes"]


def peak_bytes(fn: Callable[[], Any], device: torch.device) -> int:
    """Bytes of tensor storage ``fn()`` held at its peak beyond what was allocated before it (module docstring).

    Args:
        fn: the call to measure (e.g. forward and backward of one step); its result is dropped before the
            measurement ends on CUDA (its memory counts at the peak, like any temporary).
        device: where ``fn`` allocates: "cuda" (allocator statistics) or "cpu" (profiler events).

    Returns:
        int bytes ≥ 0.
    """
    if device.type == "cuda":
        torch.cuda.synchronize(device)
        base = torch.cuda.memory_allocated(device)
        torch.cuda.reset_peak_memory_stats(device)
        fn()
        torch.cuda.synchronize(device)
        return int(torch.cuda.max_memory_allocated(device) - base)
    if device.type != "cpu":
        raise ValueError(f"peak_bytes: device must be cpu or cuda, got {device}")
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], profile_memory=True) as prof:
        fn()
    # the allocation events straight from the profiler's results (no trace file written anywhere); a CPU event
    # has device_type 0 (c10::DeviceType::CPU)
    mem = sorted((e.start_ns(), int(e.nbytes())) for e in prof.profiler.kineto_results.events()
                 if e.name() == "[memory]" and int(e.device_type()) == 0)
    cur = peak = 0
    for _, b in mem:
        cur += b
        peak = max(peak, cur)
    return peak
