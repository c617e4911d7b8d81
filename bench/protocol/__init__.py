"""The measurement protocol of the benchmark: every number a track reports about time and memory comes from here.

A track plans its jobs, hands each one to this package and reports what comes back; it neither starts processes
nor builds environments itself.

- :mod:`bench.protocol.memory`: peak RSS growth of the current process (VmHWM after − RSS before).
- :mod:`bench.protocol.runner`: one job in a fresh process (:func:`run_spec`: a JSON spec in, a status, the
  script's JSON and its arrays out), single-threaded, with a timeout.
- :mod:`bench.protocol.slots`: how many of those processes run at once (one per core, up to 2).
- :mod:`bench.protocol.measure` / :mod:`bench.protocol.measure_seq`: the scripts those processes run (a whole
  sequence timed at once, or frame by frame), under the repo's venv or a baseline's.
- :mod:`bench.protocol.gradslam`: the throwaway gradslam 0.1.0 venv (``gradslam_env.sh``) and its status.

This package imports the standard library and numpy only: the measurement scripts also run under the gradslam
venv, which has neither pandas nor the dataset format's OpenEXR.
"""

from __future__ import annotations

from bench.protocol.gradslam import GRADSLAM_VENV, gradslam_env
from bench.protocol.memory import peak_bytes, rss_bytes
from bench.protocol.runner import Outcome, run_spec
from bench.protocol.slots import SLOTS, measure_all

__all__ = ["GRADSLAM_VENV", "Outcome", "SLOTS", "gradslam_env", "measure_all", "peak_bytes", "rss_bytes", "run_spec"]
