"""Scene-level splits: every scene in exactly one split, sizes follow the fractions, deterministic from the seed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dataformat.splits import SPLITS, assign_splits, split_counts

FRACTIONS = {"train": 0.8, "val": 0.1, "test": 0.1}


def _scenes(n_room: int, n_flat: int) -> list[tuple[str, str]]:
    return [("room", f"room_{i:04d}") for i in range(n_room)] + [("flat", f"flat_{i:04d}") for i in range(n_flat)]


@pytest.mark.parametrize("n", [0, 1, 2, 3, 6, 7, 64, 501])
@pytest.mark.parametrize("fractions", [
    FRACTIONS, {"train": 1.0, "val": 0.0, "test": 0.0}, {"train": 0.5, "val": 0.25, "test": 0.25},
    {"train": 0.0, "val": 0.3, "test": 0.7},
])
def test_counts_follow_the_fractions(n, fractions):
    c = split_counts(n, fractions)
    assert sum(c.values()) == n
    active = [s for s in SPLITS if fractions[s] > 0]
    assert all(c[s] == 0 for s in SPLITS if fractions[s] == 0)
    if n >= len(active):
        assert all(c[s] >= 1 for s in active)  # every requested split gets a scene when there are enough
    if all(fractions[s] * n >= 1 for s in active):
        # the one-scene minimum does not bind: greedy max-deficit = largest remainder, within one of f·n
        assert all(abs(c[s] - fractions[s] * n) <= 1.0 for s in active)


def test_paper_example():
    # 6 rooms at 0.8/0.1/0.1: 1 each first, then 3 more, each to train (4.8 − c stays largest) ⇒ 4/1/1
    assert split_counts(6, FRACTIONS) == {"train": 4, "val": 1, "test": 1}
    assert split_counts(64, FRACTIONS) == {"train": 51, "val": 7, "test": 6}


def test_bad_fractions():
    with pytest.raises(ValueError, match="sum to 1"):
        split_counts(4, {"train": 0.8, "val": 0.1, "test": 0.2})
    with pytest.raises(ValueError, match=r"expected fractions for \['train', 'val', 'test'\]"):
        split_counts(4, {"train": 1.0})


def test_each_scene_in_exactly_one_split_per_family():
    scenes = _scenes(17, 9)
    out = assign_splits(scenes, FRACTIONS, seed=3)
    assert set(out) == {sid for _, sid in scenes}
    assert set(out.values()) <= set(SPLITS)
    for family, n in (("room", 17), ("flat", 9)):
        got = {s: sum(1 for f, sid in scenes if f == family and out[sid] == s) for s in SPLITS}
        assert got == split_counts(n, FRACTIONS)


def test_deterministic_and_order_independent():
    scenes = _scenes(40, 0)
    a = assign_splits(scenes, FRACTIONS, seed=7)
    rng = np.random.default_rng(0)
    shuffled = [scenes[i] for i in rng.permutation(len(scenes))]
    assert assign_splits(shuffled, FRACTIONS, seed=7) == a
    assert assign_splits(scenes, FRACTIONS, seed=8) != a  # 40 scenes: another seed reshuffles
    # not simply the first ids in train: the seed shuffles
    assert [a[f"room_{i:04d}"] for i in range(32)] != ["train"] * 32


def test_duplicate_ids_rejected():
    with pytest.raises(ValueError, match="not unique"):
        assign_splits([("room", "room_0000"), ("flat", "room_0000")], FRACTIONS, seed=0)


@pytest.mark.blender
def test_built_dataset_records_splits_consistently(tiny_dataset):
    info = json.loads((tiny_dataset / "dataset.json").read_text())
    lines = [json.loads(s) for s in (tiny_dataset / "manifest.jsonl").read_text().splitlines()]
    split_of: dict[str, set] = {}
    for r in lines:
        split_of.setdefault(r["scene_id"], set()).add(r["split"])
    assert all(len(s) == 1 for s in split_of.values())  # no scene in two splits
    listed = [sid for s in SPLITS for sid in info["splits"][s]]
    assert len(listed) == len(set(listed)) == len(split_of)
    for s in SPLITS:
        for sid in info["splits"][s]:
            assert split_of[sid] == {s}
            meta = json.loads((tiny_dataset / "scenes" / sid / "meta.json").read_text())
            assert meta["split"] == s
    d = info["definition"]
    expected = assign_splits(sorted({(r["family"], r["scene_id"]) for r in lines}), d["splits"], d["seed"])
    assert {sid: next(iter(s)) for sid, s in split_of.items()} == expected


@pytest.mark.blender
def test_changed_fractions_reassign_recorded_splits(tiny_dataset, tmp_path):
    # Splits are not part of the scene specs, so a build with new fractions keeps every frame (nothing to
    # render) — but every record must move to the new split: manifest, frames.csv, meta.json, dataset.json.
    import shutil

    import pandas as pd
    import tomli_w

    from generator.pipeline.build import build
    from generator.pipeline.verify import verify

    out = tmp_path / "copy"
    shutil.copytree(tiny_dataset, out)
    d = json.loads((out / "dataset.json").read_text())["definition"]
    old = assign_splits(sorted({(r["family"], r["scene_id"]) for r in _manifest(out)}), d["splits"], d["seed"])
    definition = tmp_path / "resplit.toml"
    definition.write_text(tomli_w.dumps(d))
    build(definition, out, workers=1, progress=False)  # a no-op unless the tiny dataset predates the generator
    d["splits"] = {"train": 0.0, "val": 0.0, "test": 1.0}
    definition.write_text(tomli_w.dumps(d))
    res = build(definition, out, workers=1, progress=False)
    assert (res.frames_rendered, res.frames_skipped) == (0, res.frames_total)
    lines = _manifest(out)
    assert set(old.values()) != {"test"} and {r["split"] for r in lines} == {"test"}
    assert set(pd.read_csv(out / "frames.csv")["split"]) == {"test"}
    info = json.loads((out / "dataset.json").read_text())
    assert sorted(info["splits"]["test"]) == sorted(old) and info["splits"]["train"] == info["splits"]["val"] == []
    assert all(json.loads((out / "scenes" / sid / "meta.json").read_text())["split"] == "test" for sid in old)
    assert verify(out) == []


def _manifest(root):
    return [json.loads(s) for s in (root / "manifest.jsonl").read_text().splitlines()]
