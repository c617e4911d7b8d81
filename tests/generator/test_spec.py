"""Scene specs: byte-stable determinism, validation errors, and room geometry checked by independent code
(AABBs from corners, slab ray tests, pinhole projection written here, not the sampler's helpers)."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from generator.definition import definition_from_dict, load_definition, scene_ids
from generator.sampling import make_scene_spec
from generator.spec import FlatSceneSpec, RoomSceneSpec, SceneSpec, SpecError, scene_seed

REPO = Path(__file__).resolve().parents[2]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
DEFAULT = load_definition(REPO / "manifests" / "default.toml")
# A crowded variant: many objects, longer paths (stresses placement and the camera sampler).
CROWDED = definition_from_dict(
    {**DEFAULT.to_dict(), "name": "crowded", "seed": 99, "rooms": {"count": 8, "frames": 40, "objects": [10, 12]}}
)
# A sparse variant: one object, 100 frames; room 61 needs the camera's sweep fallback (small room).
SPARSE = definition_from_dict(
    {
        **load_definition(REPO / "manifests" / "full.toml").to_dict(),
        "name": "sparse",
        "rooms": {"count": 62, "frames": 100, "objects": [1, 1]},
    }
)
SHELL = {"floor", "ceiling", "wall", "pane"}


def _room_specs():
    out = []
    for defn in (TINY, DEFAULT, CROWDED):
        out += [make_scene_spec(defn, f, i) for f, i, _ in scene_ids(defn) if f == "room"]
    return out + [make_scene_spec(SPARSE, "room", i) for i in (60, 61)]


ROOMS = _room_specs()
ROOMS_BY = {"tiny": ROOMS[:2], "default": ROOMS[2:8], "crowded": ROOMS[8:16], "sparse": ROOMS[16:]}


# ----------------------------------------------------------------------------------------- independent geometry
def _aabb(part) -> tuple[np.ndarray, np.ndarray]:
    """World AABB from the transformed corners of the part's local bounding box."""
    T = np.array(part.T_world_part, dtype=np.float64)
    d = part.dims
    if part.shape == "sphere":  # rotation invariant
        return T[:3, 3] - d[0], T[:3, 3] + d[0]
    if part.shape == "box":
        half = (d[0] / 2, d[1] / 2, d[2] / 2)
    elif part.shape == "cylinder":
        half = (d[0], d[0], d[1] / 2)
    else:
        half = (d[0] / 2, d[1] / 2, 0.0)
    corners = np.array(list(itertools.product(*[(-h, h) for h in half])))  # (8, 3)
    world = corners @ T[:3, :3].T + T[:3, 3]
    return world.min(0), world.max(0)


def _union(obj):
    boxes = [_aabb(p) for p in obj.parts]
    return np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0)


def _ray_box(o, d, lo, hi) -> bool:
    """Slab test: does the ray o + s d, s >= 0, meet the box?"""
    smin, smax = 0.0, np.inf
    for a in range(3):
        if abs(d[a]) < 1e-12:
            if not lo[a] <= o[a] <= hi[a]:
                return False
            continue
        s0, s1 = sorted(((lo[a] - o[a]) / d[a], (hi[a] - o[a]) / d[a]))
        smin, smax = max(smin, s0), min(smax, s1)
    return smin <= smax


def _defn(spec):
    return next(d for d in (TINY, DEFAULT, CROWDED, SPARSE) if any(s is spec for s in ROOMS_BY[d.name]))


def _content(spec):
    return [o for o in spec.objects if o.category not in SHELL]


class TestDeterminism:
    def test_same_definition_same_bytes(self):
        for f, i, _ in scene_ids(TINY):
            a, b = make_scene_spec(TINY, f, i).to_json(), make_scene_spec(TINY, f, i).to_json()
            assert a == b
            assert SceneSpec.from_json(a).to_json() == a  # round trip is byte-identical
            assert json.loads(a) == json.loads(json.dumps(json.loads(a), sort_keys=True))

    def test_seed_is_sha256(self):
        # independent re-derivation of the documented formula
        want = int.from_bytes(hashlib.sha256(b"1/room/0").digest()[:8], "big") >> 1
        assert scene_seed(1, "room", 0) == want
        spec = make_scene_spec(TINY, "room", 0)
        assert spec.seed == want and spec.render.cycles_seed == want % (2**31 - 1)
        assert len({scene_seed(1, f, i) for f in ("room", "flat") for i in range(50)}) == 100

    def test_independent_of_python_hash_seed(self):
        code = (
            "from generator.definition import load_definition as L; "
            "from generator.sampling import make_scene_spec as M;"
            "import hashlib,sys; d=L('manifests/tiny.toml');"
            "sys.stdout.write(hashlib.sha256((M(d,'room',1).to_json()+M(d,'flat',2).to_json()).encode()).hexdigest())"
        )
        digests = set()
        for hs in ("0", "12345"):
            env = {**os.environ, "PYTHONHASHSEED": hs}
            out = subprocess.run(
                [sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True, check=True
            )
            digests.add(out.stdout)
        local = hashlib.sha256(
            (make_scene_spec(TINY, "room", 1).to_json() + make_scene_spec(TINY, "flat", 2).to_json()).encode()
        ).hexdigest()
        assert digests == {local}

    def test_different_scenes_differ(self):
        a, b = make_scene_spec(TINY, "room", 0), make_scene_spec(TINY, "room", 1)
        assert a.seed != b.seed and a.room.size != b.room.size
        other = definition_from_dict({**TINY.to_dict(), "seed": 2})
        assert make_scene_spec(other, "room", 0).to_json() != a.to_json()


class TestValidation:
    def _room_dict(self):
        return json.loads(make_scene_spec(TINY, "room", 0).to_json())

    def test_bad_values_named(self):
        d = self._room_dict()
        key = min(d["materials"])
        d["materials"][key]["roughness"] = 1.5
        with pytest.raises(SpecError, match=rf"room_0000: materials\.{key}\.roughness = 1\.5: expected \[0, 1\]"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["objects"][3]["parts"][0]["dims"] = [1.0, -2.0, 1.0]
        with pytest.raises(SpecError, match=r"objects\[3\]\.parts\[0\]\.dims = \(1\.0, -2\.0, 1\.0\)"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["camera"]["T_world_cam"][1][0][0] = 2.0
        with pytest.raises(SpecError, match=r"camera\.T_world_cam\[1\].*rigid"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["objects"][7]["material"] = "nope"
        with pytest.raises(SpecError, match=r"objects\[7\]\.material = 'nope'"):
            SceneSpec.from_dict(d)

    def test_types_and_fields(self):
        d = self._room_dict()
        d["render"]["width"] = "64"
        with pytest.raises(SpecError, match=r"render\.width = '64': expected an integer"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["room"]["colour"] = 1
        with pytest.raises(SpecError, match=r"room\.colour = 1: expected no such field"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        del d["lights"]
        with pytest.raises(SpecError, match="lights is missing"):
            SceneSpec.from_dict(d)
        with pytest.raises(SpecError, match="family = 'cave'"):
            SceneSpec.from_dict({**self._room_dict(), "family": "cave"})
        with pytest.raises(SpecError, match="not valid JSON"):
            SceneSpec.from_json("{")

    def test_passes_must_match_plan(self):
        d = self._room_dict()
        d["passes"] = [p for p in d["passes"] if p != "ior"]
        with pytest.raises(SpecError, match=r"passes = .*expected the planned passes"):
            SceneSpec.from_dict(d)

    def test_family_and_index_checked(self):
        with pytest.raises(SpecError, match="index = 2"):
            make_scene_spec(TINY, "room", 2)
        no_flat = definition_from_dict({k: v for k, v in TINY.to_dict().items() if k != "flat"})
        with pytest.raises(SpecError, match="family = 'flat'"):
            make_scene_spec(no_flat, "flat", 0)


class TestGlassAndEmitterSchedule:
    def test_tiny_has_both(self):
        # documented schedule: index % 4 == 0 -> glass + emitter, 1 -> neither
        r0, r1 = make_scene_spec(TINY, "room", 0), make_scene_spec(TINY, "room", 1)
        for spec, want in ((r0, True), (r1, False)):
            used = [spec.materials[o.material] for o in spec.objects]
            assert any(m.transmission > 0 for m in used) == want
            assert any(m.emission_strength > 0 for m in used) == want
            assert ("ior" in spec.passes) == want and ("emitter" in spec.passes) == want
        assert r1.implied == {"ior": 1.5, "emitter": 0.0}

    def test_default_covers_all_combinations(self):
        combos = {("ior" in s.passes, "emitter" in s.passes) for s in ROOMS[2:8]}
        assert combos == {(True, True), (False, False), (True, False), (False, True)}


@pytest.mark.parametrize("spec", ROOMS, ids=lambda s: s.scene_id)
class TestRoomGeometry:
    def test_counts(self, spec: RoomSceneSpec):
        defn = _defn(spec)
        n = len([o for o in _content(spec) if o.category != "panel"])
        lo, hi = defn.rooms.objects
        assert lo <= n <= hi
        assert spec.num_frames == defn.rooms.frames
        assert [o.instance for o in spec.objects] == list(range(1, len(spec.objects) + 1))
        assert [o.category for o in spec.objects[:6]] == ["floor", "ceiling", "wall", "wall", "wall", "wall"]

    def test_shell_faces(self, spec):
        sx, sy, sz = spec.room.size
        floor, ceiling = _union(spec.objects[0]), _union(spec.objects[1])
        assert abs(floor[1][2]) < 1e-8 and abs(ceiling[0][2] - sz) < 1e-8
        walls = [_union(o) for o in spec.objects[2:6]]
        inner = [walls[0][1][0], walls[1][0][0], walls[2][1][1], walls[3][0][1]]
        np.testing.assert_allclose(inner, [-sx / 2, sx / 2, -sy / 2, sy / 2], atol=1e-8)

    def test_openings_are_open(self, spec):
        sx, sy, _ = spec.room.size
        for o in spec.room.openings:
            (u, v), t = o.center, spec.room.wall_thickness
            pos = {
                "x-": (-sx / 2 - t / 2, u),
                "x+": (sx / 2 + t / 2, u),
                "y-": (u, -sy / 2 - t / 2),
                "y+": (u, sy / 2 + t / 2),
            }[o.wall]
            p = np.array([*pos, v])
            for obj in spec.objects:
                if obj.category == "pane":
                    continue
                for part in obj.parts:
                    lo, hi = _aabb(part)
                    assert not np.all((p > lo) & (p < hi)), (o, obj.name)

    def test_objects_inside_and_disjoint(self, spec):
        sx, sy, sz = spec.room.size
        content = _content(spec)
        for obj in content:
            lo, hi = _union(obj)
            eps = 1e-8  # specs round to 1e-9
            assert np.all(lo >= np.array([-sx / 2, -sy / 2, 0.0]) - eps), obj.name
            assert np.all(hi <= np.array([sx / 2, sy / 2, sz]) + eps), obj.name
        for a, b in itertools.combinations(spec.objects, 2):
            for pa in a.parts:
                for pb in b.parts:
                    (la, ha), (lb, hb) = _aabb(pa), _aabb(pb)
                    depth = np.minimum(ha, hb) - np.maximum(la, lb)  # overlap per axis; < 0: apart
                    assert depth.min() <= 1e-6, (a.name, b.name, depth)

    def test_objects_rest_on_supports(self, spec):
        by_inst = {o.instance: o for o in spec.objects}
        for obj in _content(spec):
            lo, hi = _union(obj)
            sup = by_inst[obj.support]
            slo, shi = _union(sup)
            if sup.category == "floor":
                assert abs(lo[2]) < 1e-8, obj.name
            elif sup.category == "ceiling":
                assert abs(hi[2] - spec.room.size[2]) < 1e-8, obj.name
            else:
                assert sup.category in ("table", "shelf"), (obj.name, sup.category)
                # the bottom lies on the top face of one part of the support, with the footprint inside that face
                on = [
                    (plo, phi)
                    for plo, phi in map(_aabb, sup.parts)
                    if abs(lo[2] - phi[2]) < 1e-8
                    and np.all(lo[:2] >= plo[:2] - 1e-9)
                    and np.all(hi[:2] <= phi[:2] + 1e-9)
                ]
                assert on, obj.name
                assert np.all(lo[:2] >= slo[:2] - 1e-9) and np.all(hi[:2] <= shi[:2] + 1e-9), obj.name

    def test_camera_inside_and_clear(self, spec):
        sx, sy, sz = spec.room.size
        T = np.array(spec.camera.T_world_cam)
        c = T[:, :3, 3]
        assert np.all(np.abs(c[:, 0]) <= sx / 2 - 0.3 + 1e-9) and np.all(np.abs(c[:, 1]) <= sy / 2 - 0.3 + 1e-9)
        assert np.all(c[:, 2] >= 0.3) and np.all(c[:, 2] <= sz - 0.3)
        for obj in _content(spec):
            lo, hi = _union(obj)
            outside = np.any((c < lo - 0.25 + 1e-9) | (c > hi + 0.25 - 1e-9), axis=1)
            assert outside.all(), obj.name

    def test_poses_rigid_opencv_no_roll(self, spec):
        T = np.array(spec.camera.T_world_cam)
        R = T[:, :3, :3]
        np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-7)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-7)
        assert np.all(np.abs(R[:, 2, 0]) < 1e-7)  # camera x (right) is horizontal: no roll
        assert np.all(R[:, 2, 1] < 0)  # camera y (down) points downwards in the world

    def test_path_smooth_and_overlapping(self, spec):
        T = np.array(spec.camera.T_world_cam)
        c, R = T[:, :3, 3], T[:, :3, :3]
        W, H = spec.render.width, spec.render.height
        K = np.array(spec.camera.K(W, H))
        for i in range(len(T) - 1):
            assert np.linalg.norm(c[i + 1] - c[i]) <= 0.1
            angle = np.degrees(np.arccos(np.clip((np.trace(R[i].T @ R[i + 1]) - 1) / 2, -1, 1)))
            assert angle <= 8.0 + 1e-6
            # the point 2 m along frame i's optical axis projects inside frame i+1
            p_world = c[i] + 2.0 * R[i][:, 2]
            p_cam = R[i + 1].T @ (p_world - c[i + 1])
            uv = (K @ (p_cam / p_cam[2]))[:2]
            assert p_cam[2] > 0 and 0 <= uv[0] <= W - 1 and 0 <= uv[1] <= H - 1
        if len(T) >= 3:
            accel = np.linalg.norm(c[2:] - 2 * c[1:-1] + c[:-2], axis=1)
            assert accel.max() <= 0.02

    def test_content_in_view(self, spec):
        T = np.array(spec.camera.T_world_cam)
        W, H = spec.render.width, spec.render.height
        K = np.array(spec.camera.K(W, H))
        boxes = [_union(o) for o in _content(spec)]
        hits = 0
        for Ti in T:
            c, R = Ti[:3, 3], Ti[:3, :3]
            hits += any(_ray_box(c, R[:, 2], lo, hi) for lo, hi in boxes)
            seen = 0
            for lo, hi in boxes:
                p_cam = R.T @ ((lo + hi) / 2 - c)
                if p_cam[2] > 0:
                    u, v = (K @ (p_cam / p_cam[2]))[:2]
                    seen += 0 <= u <= W - 1 and 0 <= v <= H - 1
            assert seen >= 1
        assert hits / len(T) >= 0.6

    def test_lights(self, spec):
        sx, sy, sz = spec.room.size
        assert any(l.type == "area" for l in spec.lights) and not any(l.visible for l in spec.lights)
        for l in spec.lights:
            p = np.array(l.T_world_light)[:3, 3]
            if l.type != "sun":
                assert abs(p[0]) < sx / 2 and abs(p[1]) < sy / 2 and 0 < p[2] < sz
            if l.type == "sun":  # it shines down through a window
                assert any(o.kind == "window" for o in spec.room.openings)
                assert np.array(l.T_world_light)[2, 2] > 0  # local +z (towards the sun) points up


class TestFlatSpec:
    def test_flat(self):
        for i in range(TINY.flat.count):
            s = make_scene_spec(TINY, "flat", i)
            assert isinstance(s, FlatSceneSpec)
            assert list(s.passes) == ["normal", "diffuse", "specular", "roughness"]
            assert s.render.width == s.render.height == s.resolution == 64
            assert s.material.kind in ("dielectric", "metal") and s.implied["emitter"] == 0.0
        types = {make_scene_spec(DEFAULT, "flat", i).normal.type for i in range(DEFAULT.flat.count)}
        assert types == {"flat", "bumps", "tiles"}

    def test_frozen(self):
        s = make_scene_spec(TINY, "flat", 0)
        with pytest.raises(dataclasses.FrozenInstanceError):
            s.size_m = 3.0  # type: ignore[misc]
