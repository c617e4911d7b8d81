"""gradslam 0.1.0, the geometry baselines' reference, in a throwaway venv of its own (never the repo's .venv).

``bash bench/protocol/gradslam_env.sh [VENV_DIR]`` builds it (its header says how and why); :func:`gradslam_env`
finds it, or builds it when asked, and says which.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

__all__ = ["BUILD_TIMEOUT_S", "ENV_SCRIPT", "GRADSLAM_VENV", "gradslam_env"]

REPO = Path(__file__).resolve().parents[2]
GRADSLAM_VENV = REPO / "results" / ".baselines" / "gradslam-venv"
"""Where the venv lives (under results/, whose dot-folders publishing skips)."""
ENV_SCRIPT = Path(__file__).with_name("gradslam_env.sh")
"""The script that builds the venv."""
BUILD_TIMEOUT_S = 1800
"""Longest build (s) before it is reported as timed out."""


def gradslam_env(build: bool, log_path: Path) -> tuple[str | None, str]:
    """(python of the gradslam venv or None, status: "ready", "built", or why not).

    Args:
        build: build the venv where it is missing or broken (the build's output goes to ``log_path``).
        log_path: the build log.
    """
    py = GRADSLAM_VENV / "bin" / "python"
    ok = lambda: py.exists() and subprocess.run([str(py), "-c", "import gradslam, chamferdist"],  # noqa: E731
                                                capture_output=True, cwd=REPO).returncode == 0
    if ok():
        return str(py), "ready"
    if not build:
        return None, f"not built ({GRADSLAM_VENV}); run bash {ENV_SCRIPT.relative_to(REPO)}"
    with open(log_path, "w") as log:
        try:
            rc = subprocess.run(["bash", str(ENV_SCRIPT), str(GRADSLAM_VENV)], stdout=log, stderr=subprocess.STDOUT,
                                cwd=REPO, timeout=BUILD_TIMEOUT_S).returncode
        except subprocess.TimeoutExpired:
            return None, f"build timed out after {BUILD_TIMEOUT_S} s"
    return (str(py), "built") if ok() else (None, f"build failed (exit {rc}), see {log_path.name}")
