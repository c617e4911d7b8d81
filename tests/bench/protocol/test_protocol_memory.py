"""bench.protocol.memory: the peak-RSS-growth reading every measurement reports."""

from __future__ import annotations

import subprocess
import sys

from bench.protocol.memory import peak_bytes, rss_bytes
from bench.protocol.runner import REPO


def test_peak_rss_growth_sees_an_allocation():
    # The memory method itself: touching 200 MiB in a fresh process must raise the high-water mark by about that
    # much (the interpreter's own growth after the baseline read is a few MiB: the bounds leave 10 and 60).
    code = ("from bench.protocol.memory import rss_bytes, peak_bytes; import numpy as np; r0 = rss_bytes(); "
            "a = np.ones(200 * 2**20 // 8); del a; print((peak_bytes() - r0) / 2**20)")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    growth = float(out.stdout)
    assert 190 < growth < 260, growth


def test_peak_is_at_least_the_current_rss():
    # VmHWM is a high-water mark of the resident set: never below it.
    rss = rss_bytes()
    assert 0 < rss <= peak_bytes()
