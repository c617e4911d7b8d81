"""Scene specs: byte-stable determinism, validation errors, the glass/emitter schedule (room geometry:
test_sampling_rooms.py)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from generator.definition import definition_from_dict, load_definition, scene_ids
from generator.sampling import make_scene_spec
from generator.spec import FlatSceneSpec, SceneSpec, SpecError, scene_seed
from generator.svbrdf import FAMILY_NAMES

REPO = Path(__file__).resolve().parents[3]
TINY = load_definition(REPO / "manifests" / "tiny.toml")
DEFAULT = load_definition(REPO / "manifests" / "default.toml")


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

    def test_new_part_and_camera_fields_named(self):
        d = self._room_dict()
        i = next(k for k, o in enumerate(d["objects"]) if any(p["shape"] == "lathe" for p in o["parts"]))
        j = next(k for k, p in enumerate(d["objects"][i]["parts"]) if p["shape"] == "lathe")
        d["objects"][i]["parts"][j]["profile"][0][0] = -0.1
        with pytest.raises(SpecError, match=rf"objects\[{i}\]\.parts\[{j}\]\.profile = .*expected r >= 0"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        i = next(k for k, o in enumerate(d["objects"]) if any(p["shape"] == "rbox" for p in o["parts"]))
        j = next(k for k, p in enumerate(d["objects"][i]["parts"]) if p["shape"] == "rbox")
        d["objects"][i]["parts"][j]["dims"][3] = 10.0
        with pytest.raises(SpecError, match=rf"objects\[{i}\]\.parts\[{j}\]\.dims = .*bevel radius"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["objects"][7]["parts"][0]["material"] = "nope"
        with pytest.raises(SpecError, match=r"objects\[7\]\.parts\[0\]\.material = 'nope'"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["camera"]["stride"] = 0
        with pytest.raises(SpecError, match=r"camera\.stride = 0: expected an integer >= 1"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["room"]["type"] = "garage"
        with pytest.raises(SpecError, match=r"room\.type = 'garage'"):
            SceneSpec.from_dict(d)
        d = self._room_dict()
        d["world"]["sky"]["sun_elevation"] = -0.1
        with pytest.raises(SpecError, match=r"world\.sky\.sun_elevation = -0\.1"):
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
            keys = {p.material or o.material for o in spec.objects for p in o.parts}
            used = [spec.materials[k] for k in keys if k in spec.materials]
            assert any(m.transmission > 0 for m in used) == want
            assert any(m.emission_strength > 0 for m in used) == want
            assert ("ior" in spec.passes) == want and ("emitter" in spec.passes) == want
            # every other surface is a library material
            assert all(k in spec.surfaces for k in keys if k not in spec.materials)
        assert r1.implied == {"ior": None, "emitter": 0.0}  # library surfaces: IOR per texel

    def test_default_covers_all_combinations(self, room_specs):
        combos = {("ior" in s.passes, "emitter" in s.passes) for s in room_specs["default"]}
        assert combos == {(True, True), (False, False), (True, False), (False, True)}


class TestFlatSpec:
    def test_flat(self):
        for i in range(TINY.flat.count):
            s = make_scene_spec(TINY, "flat", i)
            assert isinstance(s, FlatSceneSpec)
            assert list(s.passes) == ["normal", "diffuse", "specular", "roughness"]
            assert s.render.width == s.render.height == s.resolution == 64
            assert s.material.family == FAMILY_NAMES[i % len(FAMILY_NAMES)] and s.implied["emitter"] == 0.0
        # families in turn: 14 consecutive swatches of the default definition cover every family once
        fams = [make_scene_spec(DEFAULT, "flat", i).material.family for i in range(len(FAMILY_NAMES))]
        assert sorted(fams) == sorted(FAMILY_NAMES)

    def test_library_material_round_trip_and_errors(self):
        s = make_scene_spec(DEFAULT, "flat", 5)
        assert SceneSpec.from_json(s.to_json()) == s
        d = json.loads(s.to_json())
        d["material"]["params"]["seed"] = "x"
        with pytest.raises(SpecError, match=re.escape("flat_0005: material.params.seed = 'x': expected int")):
            SceneSpec.from_dict(d)
        d = json.loads(s.to_json())
        d["material"]["family"] = "glass"
        with pytest.raises(SpecError, match=re.escape("flat_0005: material.family = 'glass'")):
            SceneSpec.from_dict(d)
        bad = dataclasses.replace(s, material=dataclasses.replace(s.material, source=("Gold",)))
        with pytest.raises(SpecError, match=re.escape("flat_0005: material.source = ('Gold',)")):
            bad.validate()

    def test_frozen(self):
        s = make_scene_spec(TINY, "flat", 0)
        with pytest.raises(dataclasses.FrozenInstanceError):
            s.size_m = 3.0  # type: ignore[misc]
