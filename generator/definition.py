"""Dataset definition: the TOML in manifests/, validated before anything renders.

A definition names the dataset, its seed, the render settings and the scene families::

    name = "default"
    seed = 7
    [render]   width = 160, height = 120, samples = 16, denoise = true, max_bounces = 4, label_samples = 1
    [rooms]    count = 6, frames = 12, objects = [3, 12]       # absent section => no room scenes
    [flat]     count = 64, resolution = 256                    # absent section => no flat swatches
    [splits]   train = 0.8, val = 0.1, test = 0.1              # scene-level fractions, sum 1

``load_definition(path)`` returns a frozen :class:`DatasetDefinition`; any unknown key, wrong type or
out-of-range value raises :class:`DefinitionError` naming the file, the field path (``render.width``),
the bad value and what was expected. ``DatasetDefinition.to_dict()`` is the resolved definition (defaults
filled in) that PIPELINE stores in dataset.json; ``definition_from_dict(d)`` accepts the same dict back.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = [
    "DatasetDefinition",
    "DefinitionError",
    "FlatSettings",
    "RenderSettings",
    "RoomSettings",
    "SplitSettings",
    "definition_from_dict",
    "load_definition",
    "scene_ids",
]


class DefinitionError(ValueError):
    """A dataset definition is invalid; the message names the file, the field, the value and what was expected."""


@dataclass(frozen=True)
class RenderSettings:
    width: int
    """Image width in pixels (16..8192)."""
    height: int
    """Image height in pixels (16..8192)."""
    samples: int
    """Cycles samples per pixel of the beauty (rgb) render (1..65536)."""
    denoise: bool = True
    """OpenImageDenoise on the beauty render (never on label passes)."""
    max_bounces: int = 4
    """Cycles max_bounces of the beauty render (0..128)."""
    label_samples: int = 1
    """Samples of the label pass render; must be 1: material/instance/depth labels are exact only at 1 spp."""


@dataclass(frozen=True)
class RoomSettings:
    count: int
    """Number of room scenes (>= 0)."""
    frames: int
    """Frames per room (camera poses along the path), 1..10000."""
    objects: tuple[int, int] = (3, 12)
    """[min, max] number of furniture/items per room (room shell not counted), 1 <= min <= max <= 64."""
    path_rate_hz: float = 30.0
    """Sampling rate (Hz) of the handheld camera path, in (0, 1000]."""
    stride: int = 1
    """The dataset stores every stride-th pose of the path (1..1000): frame i is at i * stride / path_rate_hz s."""


@dataclass(frozen=True)
class FlatSettings:
    count: int
    """Number of flat swatches (>= 0)."""
    resolution: int
    """Swatch maps are resolution x resolution pixels (16..8192)."""


@dataclass(frozen=True)
class SplitSettings:
    train: float = 0.8
    """Fraction of scenes (per family) in the train split."""
    val: float = 0.1
    """Fraction in val."""
    test: float = 0.1
    """Fraction in test. The three fractions lie in [0, 1] and sum to 1 (within 1e-9)."""


@dataclass(frozen=True)
class DatasetDefinition:
    name: str
    """Dataset name: [A-Za-z0-9_-]+ (it becomes the folder data/<name>)."""
    seed: int
    """Dataset seed, 0 <= seed < 2**63. Scene seeds derive from it (generator.spec.scene_seed)."""
    render: RenderSettings
    rooms: RoomSettings | None = None
    """None: no room family."""
    flat: FlatSettings | None = None
    """None: no flat family."""
    splits: SplitSettings = SplitSettings()

    def to_dict(self) -> dict[str, Any]:
        """The resolved definition as plain JSON/TOML types; absent families are left out."""
        d = dataclasses.asdict(self)
        if d["rooms"] is None:
            del d["rooms"]
        else:
            d["rooms"]["objects"] = list(d["rooms"]["objects"])
        if d["flat"] is None:
            del d["flat"]
        return d


# ---------------------------------------------------------------------------------------------- validation
# One table: section -> field -> (kind, check, expected-text). kind is the Python type accepted after TOML.
_INT_MAX = 2**63


def _int_range(lo, hi):
    return (lambda v: lo <= v <= hi), f"an integer in [{lo}, {hi}]"


_SCHEMA: dict[str, dict[str, tuple]] = {
    "render": {
        "width": ("int", *_int_range(16, 8192)),
        "height": ("int", *_int_range(16, 8192)),
        "samples": ("int", *_int_range(1, 65536)),
        "denoise": ("bool", lambda v: True, "true or false"),
        "max_bounces": ("int", *_int_range(0, 128)),
        "label_samples": ("int", lambda v: v == 1, "1 (material, depth and instance labels are exact only at 1 spp)"),
    },
    "rooms": {
        "count": ("int", *_int_range(0, 1_000_000)),
        "frames": ("int", *_int_range(1, 10_000)),
        "objects": (
            "pair",
            lambda v: 1 <= v[0] <= v[1] <= 64,
            "[min, max] integers with 1 <= min <= max <= 64",
        ),
        "path_rate_hz": ("float", lambda v: 0 < v <= 1000, "a rate in (0, 1000] Hz"),
        "stride": ("int", *_int_range(1, 1000)),
    },
    "flat": {
        "count": ("int", *_int_range(0, 1_000_000)),
        "resolution": ("int", *_int_range(16, 8192)),
    },
    "splits": {
        "train": ("float", lambda v: 0.0 <= v <= 1.0, "a fraction in [0, 1]"),
        "val": ("float", lambda v: 0.0 <= v <= 1.0, "a fraction in [0, 1]"),
        "test": ("float", lambda v: 0.0 <= v <= 1.0, "a fraction in [0, 1]"),
    },
}
_SECTION_CLASS = {"render": RenderSettings, "rooms": RoomSettings, "flat": FlatSettings, "splits": SplitSettings}
_NAME_RE = re.compile(r"^[A-Za-z0-9_\-]+$")


def _fail(source: str, field: str, value: Any, expected: str) -> DefinitionError:
    return DefinitionError(f"{source}: {field} = {value!r}: expected {expected}")


def _coerce(source: str, field: str, kind: str, value: Any) -> Any:
    """Type check one value (TOML types); bool is not an int, an int is accepted as a float."""
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(source, field, value, "an integer")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise _fail(source, field, value, "true or false")
        return value
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise _fail(source, field, value, "a finite number")
        return float(value)
    if kind == "pair":
        if (
            not isinstance(value, (list, tuple))
            or len(value) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in value)
        ):
            raise _fail(source, field, value, "a list of two integers [min, max]")
        return tuple(value)
    raise AssertionError(kind)


def _section(source: str, name: str, table: Any):
    if not isinstance(table, dict):
        raise _fail(source, name, table, f"a table [{name}]")
    schema = _SCHEMA[name]
    cls = _SECTION_CLASS[name]
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise _fail(source, f"{name}.{unknown[0]}", table[unknown[0]], f"one of the fields {sorted(schema)}")
    defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}
    values = {}
    for key, (kind, check, expected) in schema.items():
        field = f"{name}.{key}"
        if key not in table:
            if key not in defaults:
                raise DefinitionError(f"{source}: {field} is missing: expected {expected}")
            values[key] = defaults[key]
            continue
        v = _coerce(source, field, kind, table[key])
        if not check(v):
            raise _fail(source, field, table[key], expected)
        values[key] = v
    return cls(**values)


def definition_from_dict(data: dict[str, Any], source: str = "<definition>") -> DatasetDefinition:
    """Validate a parsed definition (TOML dict or ``to_dict()`` output); ``source`` names it in errors.

    Raises:
        DefinitionError: unknown key, missing required key, wrong type or out-of-range value.
    """
    allowed = {"name", "seed", "render", "rooms", "flat", "splits"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise _fail(source, unknown[0], data[unknown[0]], f"one of the top-level fields {sorted(allowed)}")
    for key in ("name", "seed", "render"):
        if key not in data:
            raise DefinitionError(f"{source}: {key} is missing")
    name = data["name"]
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise _fail(source, "name", name, "a non-empty string of letters, digits, '_' or '-'")
    seed = _coerce(source, "seed", "int", data["seed"])
    if not 0 <= seed < _INT_MAX:
        raise _fail(source, "seed", seed, "an integer in [0, 2**63)")
    render = _section(source, "render", data["render"])
    rooms = _section(source, "rooms", data["rooms"]) if "rooms" in data else None
    flat = _section(source, "flat", data["flat"]) if "flat" in data else None
    splits = _section(source, "splits", data.get("splits", {}))
    total = splits.train + splits.val + splits.test
    if abs(total - 1.0) > 1e-9:
        raise _fail(source, "splits", dataclasses.asdict(splits), f"fractions summing to 1 (they sum to {total!r})")
    if rooms is None and flat is None:
        raise DefinitionError(f"{source}: neither [rooms] nor [flat] is given: expected at least one scene family")
    return DatasetDefinition(name=name, seed=seed, render=render, rooms=rooms, flat=flat, splits=splits)


def load_definition(path: str | Path) -> DatasetDefinition:
    """Read and validate a definition TOML.

    Raises:
        DefinitionError: the file is missing, is not valid TOML, or a field is invalid (the message names
            the file, the field path, the value and what was expected).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as e:
        raise DefinitionError(f"{path}: cannot read the definition: {e}") from e
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise DefinitionError(f"{path}: not valid TOML: {e}") from e
    return definition_from_dict(data, source=str(path))


def scene_ids(defn: DatasetDefinition) -> list[tuple[str, int, str]]:
    """All scenes of a definition in build order: rooms first, then flat swatches.

    Returns:
        list of (family, index, scene_id), e.g. ("room", 0, "room_0000"), ("flat", 2, "flat_0002").

    Example:
        >>> d = definition_from_dict({"name": "x", "seed": 0, "render": {"width": 16, "height": 16, "samples": 1},
        ...                           "rooms": {"count": 1, "frames": 2}, "flat": {"count": 2, "resolution": 16}})
        >>> scene_ids(d)
        [('room', 0, 'room_0000'), ('flat', 0, 'flat_0000'), ('flat', 1, 'flat_0001')]
    """
    out: list[tuple[str, int, str]] = []
    if defn.rooms is not None:
        out += [("room", i, f"room_{i:04d}") for i in range(defn.rooms.count)]
    if defn.flat is not None:
        out += [("flat", i, f"flat_{i:04d}") for i in range(defn.flat.count)]
    return out
