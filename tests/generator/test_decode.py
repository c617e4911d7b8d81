"""The one typed decoder (generator.decode) behind scene specs and dataset definitions: what it builds, and
errors that name the place (file or scene), the field path, the value and what was expected."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from generator.decode import Checker, decode
from generator.definition import DefinitionError, definition_from_dict, load_definition
from generator.sampling import make_scene_spec
from generator.spec import SceneSpec, SpecError

REPO = Path(__file__).resolve().parents[2]
TINY = load_definition(REPO / "manifests" / "tiny.toml")


class Oops(ValueError):
    pass


@dataclass(frozen=True)
class Leaf:
    shape: str
    dims: tuple[float, ...]
    pose: tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True)
class Root:
    name: str
    count: int
    on: bool
    leaves: tuple[Leaf, ...]
    table: dict[str, float]
    maybe: Leaf | None
    pair: tuple[int, int] = (1, 2)
    tags: tuple[str, ...] = field(default_factory=tuple)


GOOD = {
    "name": "r",
    "count": 3,
    "on": False,
    "leaves": [{"shape": "box", "dims": [1, 2.5], "pose": [[1, 0], [0, 1]]}],
    "table": {"a": 1, "b": 0.5},
    "maybe": None,
}


class TestBuilds:
    def test_nested_value(self):
        got = decode(Root, GOOD, where="w")
        # written out by hand: lists become tuples, ints in float fields become floats, defaults filled in
        want = Root(
            name="r",
            count=3,
            on=False,
            leaves=(Leaf(shape="box", dims=(1.0, 2.5), pose=((1.0, 0.0), (0.0, 1.0))),),
            table={"a": 1.0, "b": 0.5},
            maybe=None,
            pair=(1, 2),
            tags=(),
        )
        assert got == want
        assert type(got.leaves[0].dims[0]) is float and type(got.table["a"]) is float
        assert isinstance(got.leaves, tuple) and isinstance(got.leaves[0].pose[0], tuple)

    def test_optional_present(self):
        got = decode(Root, {**GOOD, "maybe": GOOD["leaves"][0], "pair": [4, 5]}, where="w")
        assert got.maybe == Leaf("box", (1.0, 2.5), ((1.0, 0.0), (0.0, 1.0))) and got.pair == (4, 5)

    def test_specs_round_trip(self):
        # every scene of the tiny definition: JSON -> decoder -> dataclasses equals the sampled spec
        for family, count in (("room", TINY.rooms.count), ("flat", TINY.flat.count)):
            for i in range(count):
                spec = make_scene_spec(TINY, family, i)
                back = SceneSpec.from_json(spec.to_json())
                assert back == spec and type(back) is type(spec)
                assert back.to_json() == spec.to_json()


class TestErrors:
    @pytest.mark.parametrize(
        "edit, message",
        [
            (lambda d: d.update(count=True), "w: count = True: expected an integer"),  # bool is not an int
            (lambda d: d.update(count=2.0), "w: count = 2.0: expected an integer"),
            (lambda d: d.update(on=0), "w: on = 0: expected true or false"),
            (lambda d: d.update(name=1), "w: name = 1: expected a string"),
            (lambda d: d["leaves"][0]["dims"].__setitem__(1, "x"), "w: leaves[0].dims[1] = 'x': expected a finite"),
            (lambda d: d["leaves"][0]["dims"].__setitem__(0, math.nan), "w: leaves[0].dims[0] = nan: expected a fin"),
            (lambda d: d["leaves"][0]["pose"].pop(), "w: leaves[0].pose = [[1, 0]]: expected a list of two values"),
            (lambda d: d.update(pair=[1]), "w: pair = [1]: expected a list of two integers"),
            (lambda d: d["table"].update(c="hi"), "w: table.c = 'hi': expected a finite number"),
            (lambda d: d.update(leaves={"shape": "box"}), "w: leaves = {'shape': 'box'}: expected a list"),
            (lambda d: d.update(leaves=[3]), "w: leaves[0] = 3: expected an object (Leaf)"),
            (lambda d: d["leaves"][0].update(colour=1), "w: leaves[0].colour = 1: expected no such field"),
            (lambda d: d.update(colour=1), "one of the top-level fields ['name', 'count'"),
            (lambda d: d["leaves"][0].pop("shape"), "w: leaves[0].shape is missing"),
            (lambda d: d.pop("maybe"), "w: maybe is missing"),  # no default: optional is not the same as absent
        ],
    )
    def test_names_field_value_expected(self, edit, message):
        d = json.loads(json.dumps(GOOD))
        edit(d)
        with pytest.raises(Oops) as info:
            decode(Root, d, where="w", error=Oops)
        assert message in str(info.value), str(info.value)

    def test_root_not_an_object(self):
        with pytest.raises(Oops, match=r"w: <root> = \[1\]: expected an object \(Root\)"):
            decode(Root, [1], where="w", error=Oops)

    def test_checker(self):
        v = Checker("room_0001", Oops)
        v.check("render.width", 64, True, "16..8192")  # passes silently
        with pytest.raises(Oops, match=r"^room_0001: render\.width = 8: expected 16\.\.8192$"):
            v.check("render.width", 8, False, "16..8192")
        with pytest.raises(Oops, match="^room_0001: no family$"):
            v.fail("no family")


class TestBothUsers:
    def test_definition_errors_come_from_the_decoder(self):
        d = TINY.to_dict()
        d["render"]["width"] = True
        with pytest.raises(DefinitionError, match=r"^m\.toml: render\.width = True: expected an integer$"):
            definition_from_dict(d, source="m.toml")
        d = TINY.to_dict()
        d["rooms"]["objects"] = [1, "2"]
        with pytest.raises(DefinitionError, match=r"^m\.toml: rooms\.objects\[1\] = '2': expected an integer$"):
            definition_from_dict(d, source="m.toml")

    def test_spec_errors_come_from_the_decoder(self):
        d = json.loads(make_scene_spec(TINY, "room", 0).to_json())
        d["objects"][2]["parts"][0]["dims"][1] = "x"
        where = r"^room_0000: objects\[2\]\.parts\[0\]\.dims\[1\] = 'x': expected a finite"
        with pytest.raises(SpecError, match=where):
            SceneSpec.from_dict(d)
        d = json.loads(make_scene_spec(TINY, "room", 0).to_json())
        key = min(d["materials"])
        d["materials"][key]["texture"] = 5
        with pytest.raises(SpecError, match=rf"^room_0000: materials\.{key}\.texture = 5: expected an object"):
            SceneSpec.from_dict(d)
