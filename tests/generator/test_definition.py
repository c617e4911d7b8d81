"""Dataset definitions: the checked-in manifests load; bad definitions fail with a message naming the file,
the field path, the bad value and what was expected."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from generator.definition import (
    DatasetDefinition,
    DefinitionError,
    definition_from_dict,
    load_definition,
    scene_ids,
)

REPO = Path(__file__).resolve().parents[2]

GOOD = """\
name = "t"
seed = 3
[render]
width = 64
height = 48
samples = 8
[rooms]
count = 2
frames = 3
objects = [3, 5]
[flat]
count = 4
resolution = 32
"""


def _write(tmp_path, text: str) -> Path:
    p = tmp_path / "def.toml"
    p.write_text(text)
    return p


class TestManifests:
    @pytest.mark.parametrize("name", ["tiny", "default", "full"])
    def test_loads_and_round_trips(self, name):
        defn = load_definition(REPO / "manifests" / f"{name}.toml")
        assert defn.name == name
        assert defn.render.label_samples == 1
        d = defn.to_dict()
        assert definition_from_dict(d) == defn  # the resolved dict is a valid definition again
        assert abs(sum(d["splits"].values()) - 1.0) < 1e-9

    def test_sizes_as_documented(self):
        tiny = load_definition(REPO / "manifests" / "tiny.toml")
        assert (tiny.rooms.count, tiny.rooms.frames, tiny.render.width, tiny.render.height) == (2, 3, 64, 48)
        assert tiny.flat.count == 3 and tiny.flat.resolution == 64
        default = load_definition(REPO / "manifests" / "default.toml")
        assert (default.rooms.count, default.rooms.frames, default.render.width) == (6, 12, 160)
        # 192 swatches: the 0.167 test fraction holds 32 (the materials benchmark needs >= 32 held-out swatches)
        assert default.flat.count == 192 and default.flat.resolution == 256 and default.flat.crop == 0
        full = load_definition(REPO / "manifests" / "full.toml")
        assert full.rooms.count >= 100 and full.rooms.frames == 100 and full.render.width == 640
        assert (full.flat.resolution, full.flat.crop) == (288, 256)  # the thesis: random 256^2 crops of 288^2

    def test_flat_crop_and_mix_checked(self, tmp_path):
        bad = GOOD.replace("resolution = 32", "resolution = 32\ncrop = 48")
        with pytest.raises(DefinitionError, match=r"flat\.crop = 48: expected 0 \(no crop\) or a side <= .* = 32"):
            load_definition(_write(tmp_path, bad))
        bad = GOOD.replace("resolution = 32", "resolution = 32\nmix_fraction = 1.5")
        with pytest.raises(DefinitionError, match=r"flat\.mix_fraction = 1\.5"):
            load_definition(_write(tmp_path, bad))
        ok = load_definition(_write(tmp_path, GOOD))
        assert (ok.flat.mix_fraction, ok.flat.crop) == (0.3, 0)


class TestLoad:
    def test_defaults_filled(self, tmp_path):
        defn = load_definition(_write(tmp_path, GOOD))
        assert defn.render.denoise is True and defn.render.max_bounces == 4 and defn.render.label_samples == 1
        assert defn.splits.train == 0.8 and defn.rooms.objects == (3, 5)
        assert defn.to_dict()["rooms"]["objects"] == [3, 5]

    def test_frozen(self, tmp_path):
        defn = load_definition(_write(tmp_path, GOOD))
        with pytest.raises(dataclasses.FrozenInstanceError):
            defn.seed = 4  # type: ignore[misc]
        with pytest.raises(dataclasses.FrozenInstanceError):
            defn.render.width = 4  # type: ignore[misc]

    def test_absent_family(self, tmp_path):
        text = GOOD.split("[flat]")[0]
        defn = load_definition(_write(tmp_path, text))
        assert defn.flat is None and "flat" not in defn.to_dict()

    @pytest.mark.parametrize(
        "old, new, field, value, expected",
        [
            ("width = 64", "widht = 64", "render.widht", "64", "one of the fields"),  # unknown field
            ("width = 64", "width = 8", "render.width", "8", "[16, 8192]"),  # out of range
            ("frames = 3", 'frames = "3"', "rooms.frames", "'3'", "an integer"),  # wrong type
            ("samples = 8", "samples = true", "render.samples", "True", "an integer"),  # bool is no int
            ("objects = [3, 5]", "objects = [5, 3]", "rooms.objects", "[5, 3]", "min <= max"),
            ("objects = [3, 5]", "objects = [3]", "rooms.objects", "[3]", "two integers"),
            ("objects = [3, 5]", "objects = [1, 5]", "rooms.objects", "[1, 5]", "2 <= min <= 24"),  # 1 object
            ("objects = [3, 5]", "objects = [25, 30]", "rooms.objects", "[25, 30]", "what bedroom rooms hold"),
            ("frames = 3", "frames = 1802", "rooms.frames = 1802", "stride = 1", "at most 60 s"),  # 60.03 s at 30 Hz
            ("seed = 3", "seed = -1", "seed", "-1", "2**63"),
            ('name = "t"', 'name = "a b"', "name", "'a b'", "letters"),
            ("resolution = 32", "resolution = 32.0", "flat.resolution", "32.0", "an integer"),
            ("samples = 8", "samples = 8\nlabel_samples = 4", "render.label_samples", "4", "1 spp"),
            ('name = "t"', 'name = "t"\ncolour = 1', "colour", "1", "top-level"),
        ],
    )
    def test_bad_field(self, tmp_path, old, new, field, value, expected):
        path = _write(tmp_path, GOOD.replace(old, new))
        with pytest.raises(DefinitionError) as info:
            load_definition(path)
        msg = str(info.value)
        assert str(path) in msg and field in msg and value in msg and expected in msg, msg

    def test_bad_splits(self, tmp_path):
        path = _write(tmp_path, GOOD + "[splits]\ntrain = 0.5\nval = 0.2\ntest = 0.2\n")
        with pytest.raises(DefinitionError, match=r"splits.*sum"):
            load_definition(path)
        path = _write(tmp_path, GOOD + "[splits]\ntrain = 1.5\nval = -0.25\ntest = -0.25\n")
        with pytest.raises(DefinitionError, match=r"splits\.train = 1\.5"):
            load_definition(path)

    def test_missing_and_malformed(self, tmp_path):
        with pytest.raises(DefinitionError, match=r"render\.samples is missing"):
            load_definition(_write(tmp_path, GOOD.replace("samples = 8\n", "")))
        with pytest.raises(DefinitionError, match="not valid TOML"):
            load_definition(_write(tmp_path, GOOD + "[render\n"))
        with pytest.raises(DefinitionError, match="cannot read"):
            load_definition(tmp_path / "nope.toml")
        with pytest.raises(DefinitionError, match="at least one scene family"):
            load_definition(_write(tmp_path, GOOD.split("[rooms]")[0]))


class TestSceneIds:
    def test_order_and_names(self, tmp_path):
        defn = load_definition(_write(tmp_path, GOOD))
        ids = scene_ids(defn)
        # expected list built by hand: rooms first, then flat swatches, zero-padded to 4 digits
        assert ids == [
            ("room", 0, "room_0000"),
            ("room", 1, "room_0001"),
            ("flat", 0, "flat_0000"),
            ("flat", 1, "flat_0001"),
            ("flat", 2, "flat_0002"),
            ("flat", 3, "flat_0003"),
        ]

    def test_empty_family(self):
        base = {"name": "x", "seed": 0, "render": {"width": 16, "height": 16, "samples": 1},
                "rooms": {"count": 0, "frames": 1}}
        defn = definition_from_dict({**base, "flat": {"count": 1, "resolution": 16}})
        assert isinstance(defn, DatasetDefinition) and scene_ids(defn) == [("flat", 0, "flat_0000")]
        with pytest.raises(DefinitionError, match="rooms.count and flat.count are both 0: expected at least one"):
            definition_from_dict(base)  # a definition with no scene at all
