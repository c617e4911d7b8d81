"""Where published numbers come from: the code version of the checkout that ran a track or renders tables.

``code_version`` is ``git describe --always --dirty`` of the repository holding ``bench`` (None where
there is no git checkout, e.g. an unpacked archive). A version ending in ``-dirty`` means tracked files
had uncommitted changes: numbers made there cannot be reproduced from a commit, so ``bench tables``
refuses to publish them unless told ``--allow-dirty`` (and then says so in the tables).
"""

from __future__ import annotations

import subprocess
from pathlib import Path

__all__ = ["REPO", "code_version", "is_publishable"]

REPO = Path(__file__).resolve().parents[1]
"""The checkout that holds bench/, method/, generator/."""


def code_version(repo: Path = REPO) -> str | None:
    """``git describe --always --dirty`` of ``repo``, or None without git or a repository there."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=repo, capture_output=True, text=True,
                             timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def is_publishable(version: str | None) -> bool:
    """True for a known, clean version (a commit); False for None or ``…-dirty``.

    Example:
        >>> is_publishable("1a2b3c4"), is_publishable("1a2b3c4-dirty"), is_publishable(None)
        (True, False, False)
    """
    return bool(version) and not version.endswith("-dirty")
