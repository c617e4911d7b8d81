"""Sampling never fails for an accepted definition: the seed sweep of the shipped manifests, the definitions at the
ends of what generator.definition accepts, the retries and relaxations (generator.sampling.attempts) and what a
room records of them; the scan manifest's split by room.

The sweeps plan (generator.pipeline.build.plan_scenes, pure Python) and never render. Wall times on 2 cores are printed
(``-s``); the slow ones run in ``make test`` (not ``make test-fast``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from generator.definition import (
    MAX_MIN_OBJECTS,
    MAX_PATH_POSES,
    MAX_PATH_S,
    ROOM_OBJECTS_MIN,
    DefinitionError,
    definition_from_dict,
    load_definition,
)
from generator.pipeline.build import load_plan, plan_scenes
from generator.sampling import make_scene_spec
from generator.sampling import room as room_mod
from generator.sampling.attempts import RETRIES, STEPS, SamplingFailure, sub_seed
from generator.sampling.camera_path import _clearance, _part_arrays, _too_close, view_stats, view_stats_batch
from generator.spec import ROOM_TYPES, SceneSpec, SpecError, scene_seed

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
DEFAULT = load_definition(REPO / "manifests" / "default.toml")
SHELL = {"floor", "ceiling", "wall"}


def _plan_steps(defn, seed: int) -> list:
    """Plan ``defn`` at ``seed``; the relaxation step (or "first") of each room."""
    plans = plan_scenes(dataclasses.replace(defn, seed=seed))
    rooms = [p for p in plans if p.family == "room"]
    assert len(rooms) == defn.rooms.count and all(len(p.frames) == defn.rooms.frames for p in rooms), seed
    return [json.loads(p.spec_json).get("sampling", {}).get("step", "first") for p in rooms]


def _sweep(defn, seeds) -> Counter:
    """Plan ``defn`` at every seed (on up to 2 processes: CI's cores); how many rooms each step (or "first") gave."""
    seeds = list(seeds)
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        per_seed = pool.map(_plan_steps, [defn] * len(seeds), seeds)
        return Counter(step for steps in per_seed for step in steps)


def _with_rooms(base, **rooms):
    d = base.to_dict()
    return definition_from_dict({**d, "name": "corner", "rooms": {**d["rooms"], **rooms}})


# ------------------------------------------------------------------------------------------------ sub-seeds
def test_sub_seeds():
    # the reference written out: the first 8 bytes of sha256("{seed}/attempt/{k}"), big-endian, >> 1
    ref = int.from_bytes(hashlib.sha256(b"12345/attempt/3").digest()[:8], "big") >> 1
    assert sub_seed(12345, 3) == ref
    assert sub_seed(12345, 0) == 12345  # attempt 0 is the scene seed itself
    seeds = {sub_seed(12345, k) for k in range(len(STEPS) * RETRIES)}
    assert len(seeds) == len(STEPS) * RETRIES and all(0 <= s < 2**63 for s in seeds)


# ------------------------------------------------------------------------------------------------ retries
class TestRetries:
    # tiny at seed 0: room_0001's first attempt finds no camera path (it did before retries existed)
    DEFN = dataclasses.replace(TINY, seed=0)

    def test_first_attempt_fails_and_is_recorded(self):
        seed = scene_seed(0, "room", 1)
        with pytest.raises(SamplingFailure, match="room_0001: no camera path"):
            room_mod.sample_room_scene(self.DEFN, 1, seed, np.random.Generator(np.random.PCG64(seed)))
        spec = make_scene_spec(self.DEFN, "room", 1)
        sm = spec.sampling
        assert sm is not None and sm.attempt >= 1 and sm.step == sm.attempt // RETRIES
        assert sm.sub_seed == sub_seed(seed, sm.attempt) and sm.relaxation == STEPS[sm.step].name
        assert spec.seed == seed  # the scene keeps its seed (scene.json, the Cycles seed); the attempt is beside it
        text = spec.to_json()
        assert json.loads(text)["sampling"]["attempt"] == sm.attempt
        assert SceneSpec.from_json(text) == spec
        # the record is enough to re-sample the room: the recorded generator and step give the same spec
        again = room_mod.sample_room_scene(
            self.DEFN, 1, seed, np.random.Generator(np.random.PCG64(sm.sub_seed)), STEPS[sm.step]
        )
        assert dataclasses.replace(again, sampling=sm).to_json() == text

    def test_first_attempt_leaves_no_record(self):
        spec = make_scene_spec(self.DEFN, "room", 0)
        seed = scene_seed(0, "room", 0)
        direct = room_mod.sample_room_scene(self.DEFN, 0, seed, np.random.Generator(np.random.PCG64(seed)))
        assert spec.sampling is None and "sampling" not in json.loads(spec.to_json())
        assert spec.to_json() == direct.to_json()

    def test_bounded_then_refused(self, monkeypatch):
        calls = []

        def always_fails(defn, index, seed, rng, relax=STEPS[0]):
            calls.append((relax.name, int(rng.integers(2**62))))
            raise SamplingFailure(f"room_{index:04d}: could only place 1 of 3 objects (at least 3)")

        monkeypatch.setattr("generator.sampling.sample_room_scene", always_fails)
        with pytest.raises(SpecError, match=r"room_0000: no attempt .*\(rooms\.objects = \[3, 3\]"):
            make_scene_spec(self.DEFN, "room", 0)
        assert len(calls) == len(STEPS) * RETRIES
        assert [c[0] for c in calls] == [s.name for s in STEPS for _ in range(RETRIES)]
        seed = scene_seed(0, "room", 0)
        expected = [int(np.random.Generator(np.random.PCG64(sub_seed(seed, a))).integers(2**62)) for a in range(24)]
        assert [c[1] for c in calls] == expected  # each attempt's generator is seeded by its sub-seed

    def test_other_errors_are_not_retried(self, monkeypatch):
        calls = []

        def broken(defn, index, seed, rng, relax=STEPS[0]):
            calls.append(1)
            raise SpecError("room_0000: objects[3].material = 'x': expected a key of materials")

        monkeypatch.setattr("generator.sampling.sample_room_scene", broken)
        with pytest.raises(SpecError, match="objects\\[3\\].material"):
            make_scene_spec(self.DEFN, "room", 0)
        assert len(calls) == 1  # a bug is not a bad draw: no retry hides it


# ------------------------------------------------------------------------------------------------ fast paths
def test_batched_views_and_clearance_match_the_plain_ones():
    """The batched view test equals view_stats pose by pose; _too_close equals the plain minimum of _clearance."""
    spec = make_scene_spec(DEFAULT, "room", 2)
    b = room_mod.RoomBuilder(np.random.default_rng(0), spec.room.size)
    b.objects = list(spec.objects)  # _part_arrays reads the content objects only
    parts, owners, lo, hi = _part_arrays(b)
    rng = np.random.default_rng(7)
    sx, sy, sz = spec.room.size
    T = np.tile(np.eye(4), (20, 1, 1))
    for k in range(20):
        yaw, pitch = rng.uniform(0, 2 * np.pi), rng.uniform(-0.6, 0.2)
        f = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        r = np.cross(f, [0, 0, 1.0])
        r /= np.linalg.norm(r)
        T[k, :3, :3] = np.stack([r, np.cross(f, r), f], axis=1)
        T[k, :3, 3] = rng.uniform(-0.4, 0.4, 3) * (sx, sy, 0) + (0, 0, 1.4)
    K = np.array([[88.9, 0, 79.5], [0, 88.9, 59.5], [0, 0, 1]])
    counts, depths = view_stats_batch(T, K, 160, 120, owners, lo, hi, spec.room.size)
    assert [(int(c), float(d)) for c, d in zip(counts, depths)] == [
        view_stats(t, K, 160, 120, owners, lo, hi, spec.room.size) for t in T
    ]
    assert counts.max() >= 1
    pos = rng.uniform(-0.5, 0.5, (300, 3)) * (sx, sy, 0) + (0, 0, 1.3)
    full = _clearance(parts, pos)
    for limit in (0.05, 0.25, float(np.quantile(full, 0.01)), 1.0):
        for p in (pos, pos[:1], pos[full > limit]):
            if len(p):
                assert _too_close(parts, lo, hi, p, limit) == bool(_clearance(parts, p).min() < limit)


# ------------------------------------------------------------------------------------------------ sweeps
def test_tiny_first_40_seeds():
    """Seeds 0-39 of tiny (19 of which failed before the retries) plan."""
    steps = _sweep(TINY, range(40))
    assert sum(steps.values()) == 80 and steps["first"] < 80
    print(f"tiny seeds 0-39: rooms per step {dict(steps)}")


@pytest.mark.slow
def test_tiny_every_seed():
    t = time.perf_counter()
    steps = _sweep(TINY, range(40, 200))
    print(f"tiny seeds 40-199: rooms per step {dict(steps)}, {time.perf_counter() - t:.0f} s")


@pytest.mark.slow
def test_default_every_seed():
    t = time.perf_counter()
    steps = _sweep(DEFAULT, [DEFAULT.seed, *range(200)])
    print(f"default seeds 0-199 and {DEFAULT.seed}: rooms per step {dict(steps)}, {time.perf_counter() - t:.0f} s")


def _room_summary(defn, index: int) -> tuple:
    spec = make_scene_spec(defn, "room", index)
    n = sum(o.category not in SHELL for o in spec.objects)
    return spec.num_frames, n, "first" if spec.sampling is None else spec.sampling.step


@pytest.mark.slow
def test_full_plans_every_room():
    """manifests/full.toml: all 400 rooms x 100 frames (on up to 2 processes) and its 2000 swatches plan
    (docs/dataset.md gives the time of one process's load_plan)."""
    t = time.perf_counter()
    defn = load_definition(REPO / "manifests" / "full.toml")
    with ProcessPoolExecutor(max_workers=min(2, os.cpu_count() or 1)) as pool:
        rooms = list(pool.map(_room_summary, [defn] * 400, range(400), chunksize=10))
    assert defn.rooms.count == 400 and all(frames == 100 for frames, _, _ in rooms)
    lo, _ = defn.rooms.objects
    assert all(n >= lo for _, n, _ in rooms)
    assert len([make_scene_spec(defn, "flat", i) for i in range(defn.flat.count)]) == 2000
    steps = Counter(step for _, _, step in rooms)
    print(f"full: rooms per step {dict(steps)}, {time.perf_counter() - t:.0f} s")


# ------------------------------------------------------------------------------------------------ the ends
@pytest.mark.parametrize(
    "rooms",
    [
        {"objects": [ROOM_OBJECTS_MIN, ROOM_OBJECTS_MIN], "frames": 8, "stride": 15},
        {"frames": 1, "stride": 1},
        {"frames": 2, "stride": 1, "path_rate_hz": 1000.0},
    ],
    ids=["fewest-objects", "one-frame", "1000Hz"],
)
def test_ends_plan(rooms):
    defn = _with_rooms(TINY, count=5, **rooms)  # 5 rooms: one of each type
    specs = [make_scene_spec(defn, "room", i) for i in range(5)]
    assert all(s.num_frames == defn.rooms.frames for s in specs)


@pytest.mark.slow
@pytest.mark.parametrize(
    "rooms",
    [
        {"objects": [15, 40], "frames": int(MAX_PATH_S / 2) + 1, "stride": 60, "count": 5},  # 60 s at 30 Hz
        {"objects": [15, 40], "frames": 21, "stride": 299, "path_rate_hz": 100.0, "count": 5},  # 5981 poses, 59.8 s
        {"frames": 10, "stride": 1, "path_rate_hz": 0.5, "count": 5},  # poses 2 s apart (3 objects, as tiny)
    ],
    ids=["longest-path", "most-poses", "0.5Hz"],
)
def test_ends_plan_slow(rooms):
    defn = _with_rooms(TINY, **rooms)
    t = time.perf_counter()
    specs = [make_scene_spec(defn, "room", i) for i in range(defn.rooms.count)]
    lo, _ = defn.rooms.objects
    assert all(sum(o.category not in SHELL for o in s.objects) >= lo for s in specs)
    assert all(s.num_frames == defn.rooms.frames for s in specs)
    print(f"{rooms}: attempts {[s.sampling.attempt if s.sampling else 0 for s in specs]}, "
          f"{time.perf_counter() - t:.0f} s")


@pytest.mark.slow
@pytest.mark.parametrize("rtype", ROOM_TYPES)
def test_most_objects_plan(rtype):
    """Rooms of each type at the type's MAX_MIN_OBJECTS: 4 rooms each, sampled directly (a definition's bound is
    the least over its types, so only bedrooms and bathrooms reach theirs through a definition)."""
    cap = MAX_MIN_OBJECTS[rtype]
    base = _with_rooms(TINY, count=20, frames=4, stride=15)
    defn = dataclasses.replace(base, rooms=dataclasses.replace(base.rooms, objects=(cap, 64)))  # past validation
    k = ROOM_TYPES.index(rtype)
    t = time.perf_counter()
    specs = [make_scene_spec(defn, "room", i) for i in range(k, 20, len(ROOM_TYPES))]
    assert all(s.room.type == rtype for s in specs)
    assert all(sum(o.category not in SHELL for o in s.objects) >= cap for s in specs)
    print(f"{rtype} at {cap}: attempts {[s.sampling.attempt if s.sampling else 0 for s in specs]}, "
          f"{time.perf_counter() - t:.0f} s")


def test_object_bounds_at_load():
    """A definition's object minimum is bounded by its room types: 24 while it has no bathroom, 16 from 5 rooms."""
    assert _with_rooms(TINY, count=4, objects=[24, 30]).rooms.objects == (24, 30)
    with pytest.raises(DefinitionError, match=r"rooms\.objects = \[25, 30\].*min <= 24 \(what bedroom rooms hold"):
        _with_rooms(TINY, count=4, objects=[25, 30])
    assert _with_rooms(TINY, count=5, objects=[16, 16]).rooms.objects == (16, 16)
    with pytest.raises(DefinitionError, match=r"rooms\.objects = \[17, 20\].*min <= 16 \(what bathroom rooms hold"):
        _with_rooms(TINY, count=5, objects=[17, 20])
    with pytest.raises(DefinitionError, match=r"rooms\.objects = \[1, 3\]: expected \[min, max\] with 2 <= min"):
        _with_rooms(TINY, objects=[1, 3])


def test_longest_path_and_most_poses_are_the_limits():
    """The two path limits the slow ends test sit at what generator.definition accepts, one step past is refused."""
    assert (int(MAX_PATH_S / 2) + 1 - 1) * 60 / 30.0 == MAX_PATH_S
    assert (21 - 1) * 299 + 1 <= MAX_PATH_POSES < (21 - 1) * 300 + 1
    with pytest.raises(DefinitionError, match=r"rooms\.frames = 32, rooms\.stride = 60.*62 s; expected at most 60"):
        _with_rooms(TINY, frames=32, stride=60)
    with pytest.raises(DefinitionError, match=r"rooms\.frames = 21, rooms\.stride = 300: .*6001 poses"):
        _with_rooms(TINY, frames=21, stride=300, path_rate_hz=200.0)


# ------------------------------------------------------------------------------------------------ scan
def test_scan_plans_split_by_room():
    """manifests/scan.toml: 40 furnished rooms x 8 frames at 160x120; whole rooms split 28 / 4 / 8."""
    defn, plans = load_plan(REPO / "manifests" / "scan.toml")
    assert defn.flat is None and len(plans) == 40
    assert all(p.family == "room" and len(p.frames) == 8 and (p.width, p.height) == (160, 120) for p in plans)
    counts = Counter(p.split for p in plans)
    assert (counts["train"], counts["val"], counts["test"]) == (28, 4, 8)
    for p in plans:
        spec = json.loads(p.spec_json)
        assert sum(o["category"] not in SHELL for o in spec["objects"]) >= 15, p.scene_id
        assert spec["render"]["samples"] == DEFAULT.render.samples  # the cheap render of default
    types = Counter((json.loads(p.spec_json)["room"]["type"], p.index % 4) for p in plans)
    assert len(types) == 20 and set(types.values()) == {2}  # every room type under every lighting, twice
