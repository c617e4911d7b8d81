"""Scene-level train/val/test splits: whole scenes go to one split, never frames.

Per family, the scene ids are shuffled by a ``np.random.Generator`` seeded from a stable hash of
(dataset seed, "splits", family) — not Python's salted ``hash`` — and cut into consecutive blocks whose
sizes follow the fractions:

1. every split with a fraction > 0 gets one scene first, as long as there are enough scenes for all of
   them (so a 6-scene family with 0.8/0.1/0.1 gives 4/1/1, not 5/1/0);
2. the rest go one at a time to the split furthest below its target ``fraction·n`` (ties: train, val, test).

The result depends only on (seed, family, the list of scene ids, fractions): the same definition always
gives the same splits, and adding scenes to a family reshuffles only that family.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["SPLITS", "assign_splits", "split_counts"]

SPLITS = ("train", "val", "test")
"""The splits, in this order."""


def _stable_seed(*parts: object) -> int:
    digest = hashlib.sha256("/".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:8], "little")


def split_counts(n: int, fractions: Mapping[str, float]) -> dict[str, int]:
    """How many of ``n`` scenes each split gets (rules in the module docstring).

    Args:
        n: number of scenes in the family (≥ 0).
        fractions: ``{"train": f, "val": f, "test": f}``, each in [0, 1], summing to 1 (±1e-6).

    Returns:
        ``{split: count}`` summing to ``n``.

    Example:
        >>> split_counts(6, {"train": 0.8, "val": 0.1, "test": 0.1})
        {'train': 4, 'val': 1, 'test': 1}
    """
    if set(fractions) != set(SPLITS):
        raise ValueError(f"splits: expected fractions for {list(SPLITS)}, got {sorted(fractions)}")
    bad = {k: v for k, v in fractions.items() if not 0.0 <= float(v) <= 1.0}
    if bad or abs(sum(fractions.values()) - 1.0) > 1e-6:
        raise ValueError(f"splits: fractions must lie in [0, 1] and sum to 1, got {dict(fractions)}")
    active = [s for s in SPLITS if fractions[s] > 0]
    counts = {s: 0 for s in SPLITS}
    if n >= len(active):
        for s in active:
            counts[s] = 1
    # One scene at a time to the split furthest below its target fraction·n (ties: SPLITS order).
    for _ in range(n - sum(counts.values())):
        s = max(active, key=lambda s: (fractions[s] * n - counts[s], -SPLITS.index(s)))
        counts[s] += 1
    return counts


def assign_splits(
    scenes: Sequence[tuple[str, str]], fractions: Mapping[str, float], seed: int
) -> dict[str, str]:
    """Assign every scene to exactly one split.

    Args:
        scenes: ``[(family, scene_id), ...]`` (any order; ids unique).
        fractions: ``{"train", "val", "test"}`` fractions (see :func:`split_counts`).
        seed: the dataset seed.

    Returns:
        ``{scene_id: "train" | "val" | "test"}``.
    """
    ids = [sid for _, sid in scenes]
    if len(set(ids)) != len(ids):
        raise ValueError("assign_splits: scene ids are not unique")
    by_family: dict[str, list[str]] = {}
    for family, sid in scenes:
        by_family.setdefault(family, []).append(sid)
    out = {}
    for family, fam_ids in sorted(by_family.items()):
        rng = np.random.default_rng(_stable_seed(seed, "splits", family))
        order = [sorted(fam_ids)[i] for i in rng.permutation(len(fam_ids))]
        counts = split_counts(len(order), fractions)
        start = 0
        for split in SPLITS:
            for sid in order[start : start + counts[split]]:
                out[sid] = split
            start += counts[split]
    return out
