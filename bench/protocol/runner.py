"""One measurement in a fresh process: write the job's JSON spec, run a measurement script on it, read back.

The script (:mod:`bench.protocol.measure` or :mod:`bench.protocol.measure_seq`) writes ``spec["output"]`` (JSON)
and the map points and poses beside it (the same name with ``.npz``). Every process runs with
``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` set to the job's thread count (Open3D honours the former; torch's
intra-op threads are the spec's ``options["threads"]``).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["Outcome", "REPO", "run_spec"]

REPO = Path(__file__).resolve().parents[2]
"""The repository root: the processes' working directory (``python -m bench.protocol...`` resolves there)."""
ERROR_CHARS = 300
"""Longest error message kept in a status."""


@dataclasses.dataclass(frozen=True)
class Outcome:
    """What one process measured.

    ``status`` is ``"ok"``, ``"timeout after <s> s"`` or ``"error: <the last line of stderr naming an Error>"``;
    ``result`` the script's JSON and ``arrays`` its npz (``points`` (N, 3) float32 m world, ``poses``
    (L, 4, 4) float64 T_world_cam), both None unless the status is ok.
    """

    status: str
    result: dict | None = None
    arrays: dict[str, np.ndarray] | None = None


def _error_line(stderr: str) -> str:
    """The last stderr line that names an Error (else the last line, else "?"), colour codes removed."""
    lines = [re.sub(r"\x1b\[[0-9;]*m", "", ln).strip() for ln in stderr.splitlines()]
    lines = [ln for ln in lines if ln] or ["?"]
    return next((ln for ln in reversed(lines) if "Error" in ln), lines[-1])[:ERROR_CHARS]


def run_spec(module: str, spec: dict, spec_path: Path, *, python: str, timeout_s: float, threads: int) -> Outcome:
    """Run ``python -m module spec_path`` in a fresh process after writing ``spec`` (JSON) to ``spec_path``.

    Args:
        module: the measurement script, e.g. ``"bench.protocol.measure"``.
        spec: the job; ``spec["output"]`` is the JSON path the script writes (arrays: the same name, ``.npz``).
        spec_path: where the spec is written (kept beside the output, so a run can be repeated by hand).
        python: the interpreter (the repo's, or a baseline venv's).
        timeout_s: wall seconds before the process is killed (status ``timeout after <s> s``).
        threads: ``OMP_NUM_THREADS`` and ``MKL_NUM_THREADS`` of the process.
    """
    spec_path = Path(spec_path)
    spec_path.write_text(json.dumps(spec))
    env = os.environ | {"OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    try:
        proc = subprocess.run([python, "-m", module, str(spec_path)], cwd=REPO, env=env, capture_output=True,
                              text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return Outcome(f"timeout after {timeout_s} s")
    if proc.returncode != 0:
        return Outcome(f"error: {_error_line(proc.stderr)}")
    out = str(spec["output"])
    with np.load(out[:-5] + ".npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    return Outcome("ok", json.loads(Path(out).read_text()), arrays)
