"""Dataset definition: the TOML in manifests/, validated before anything renders.

A definition names the dataset, its seed, the render settings and the scene families::

    name = "default"
    seed = 7
    [render]   width = 160, height = 120, samples = 16, denoise = true, max_bounces = 4, label_samples = 1
    [rooms]    count = 6, frames = 12, objects = [3, 12]       # absent section => no room scenes
    [flat]     count = 64, resolution = 256                    # absent section => no flat swatches
    [splits]   train = 0.8, val = 0.1, test = 0.1              # scene-level fractions, sum 1

``load_definition(path)`` returns a frozen :class:`DatasetDefinition`, decoded by ``generator.decode`` (the
decoder scene specs use too) and then range-checked; any unknown key, wrong type or out-of-range value raises
:class:`DefinitionError` naming the file, the field path (``render.width``), the bad value and what was
expected. ``DatasetDefinition.to_dict()`` is the resolved definition (defaults filled in) that the build stores
in dataset.json; ``definition_from_dict(d)`` accepts the same dict back.
"""

from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from generator.decode import Checker, decode
from generator.spec import ROOM_TYPES

__all__ = [
    "MAX_PATH_POSES",
    "MAX_MIN_OBJECTS",
    "MAX_PATH_S",
    "ROOM_OBJECTS_MIN",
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
    """[min, max] number of furniture/items per room (room shell not counted): ``ROOM_OBJECTS_MIN`` <= min <=
    ``MAX_MIN_OBJECTS`` of the definition's room types, min <= max <= 64 (a room holds fewer than max where no more
    fit, never fewer than min)."""
    path_rate_hz: float = 30.0
    """Sampling rate (Hz) of the handheld camera path, in (0, 1000]."""
    stride: int = 1
    """The dataset stores every stride-th pose of the path (1..1000): frame i is at i * stride / path_rate_hz s.
    The path, (frames - 1) * stride / path_rate_hz seconds and (frames - 1) * stride + 1 poses, is at most
    ``MAX_PATH_S`` long and has at most ``MAX_PATH_POSES`` poses."""


@dataclass(frozen=True)
class FlatSettings:
    count: int
    """Number of flat swatches (>= 0)."""
    resolution: int
    """Swatch maps are resolution x resolution pixels (16..8192)."""
    mix_fraction: float = 0.3
    """Share of swatches whose material is a pairwise mix of two families (generator.svbrdf), in [0, 1]."""
    crop: int = 0
    """Side (pixels) of the random square crop a trainer takes from each swatch (the thesis trains on 256^2 crops
    of larger maps); 0 = the whole swatch. Recorded for the consumers, the generator renders whole swatches."""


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
ROOM_OBJECTS_MIN = 2
"""The smallest ``rooms.objects[0]``: a room of one object (its window) often cannot keep it in every frame's
view."""
MAX_MIN_OBJECTS = {"bedroom": 24, "living_room": 32, "office": 30, "kitchen": 30, "bathroom": 16}
"""The largest ``rooms.objects[0]`` per room type (room i is of type ``generator.spec.ROOM_TYPES[i % 5]``): what
that type is sure to hold (the sampler retries and relaxes a room that falls short, generator.sampling.attempts).
A definition's bound is the least over the types its rooms have: 16 from 5 rooms on (bathrooms, 7-11 m^2, run out
of room for small items). tests/generator/sampling/test_sampling_sweep.py plans every type at its bound."""
MAX_PATH_S = 60.0
"""Longest camera path (s) that the sweep's tests plan: every stored frame of a long path must see its objects
(at 120 s, rooms of few objects needed the last relaxation step, one object in view: generator.sampling.attempts)."""
MAX_PATH_POSES = 6_000
"""Most poses of a camera path ((frames - 1) * stride + 1): its checks hold every pose in memory and take time in
proportion (60 s at 100 Hz)."""

_NAME_RE = re.compile(r"[A-Za-z0-9_\-]{1,128}")
"""Matched whole (``fullmatch``: ``$`` would let a trailing newline through)."""


def _int_range(v: Checker, field: str, value: int, lo: int, hi: int) -> None:
    v.check(field, value, lo <= value <= hi, f"an integer in [{lo}, {hi}]")


def _validate(defn: DatasetDefinition, v: Checker) -> None:
    """Ranges and relations of a decoded definition (types are already checked by generator.decode)."""
    v.check("name", defn.name, _NAME_RE.fullmatch(defn.name), "a non-empty string of letters, digits, '_' or '-'")
    v.check("seed", defn.seed, 0 <= defn.seed < 2**63, "an integer in [0, 2**63)")
    r = defn.render
    _int_range(v, "render.width", r.width, 16, 8192)
    _int_range(v, "render.height", r.height, 16, 8192)
    _int_range(v, "render.samples", r.samples, 1, 65536)
    _int_range(v, "render.max_bounces", r.max_bounces, 0, 128)
    v.check(
        "render.label_samples",
        r.label_samples,
        r.label_samples == 1,
        "1 (material, depth and instance labels are exact only at 1 spp)",
    )
    if defn.rooms is not None:
        _int_range(v, "rooms.count", defn.rooms.count, 0, 1_000_000)
        _int_range(v, "rooms.frames", defn.rooms.frames, 1, 10_000)
        lo, hi = defn.rooms.objects
        types = [ROOM_TYPES[i] for i in range(min(defn.rooms.count, len(ROOM_TYPES)))] or list(ROOM_TYPES)
        tight = min(types, key=lambda t: MAX_MIN_OBJECTS[t])
        b = MAX_MIN_OBJECTS[tight]
        expected = f"[min, max] with {ROOM_OBJECTS_MIN} <= min <= {b} (what {tight} rooms hold) and min <= max <= 64"
        v.check("rooms.objects", list(defn.rooms.objects), ROOM_OBJECTS_MIN <= lo <= b and lo <= hi <= 64, expected)
        rate = defn.rooms.path_rate_hz
        v.check("rooms.path_rate_hz", rate, 0 < rate <= 1000, "a rate in (0, 1000] Hz")
        _int_range(v, "rooms.stride", defn.rooms.stride, 1, 1000)
        steps = (defn.rooms.frames - 1) * defn.rooms.stride
        if 0 < rate <= 1000 and steps / rate > MAX_PATH_S:
            v.fail(
                f"rooms.frames = {defn.rooms.frames}, rooms.stride = {defn.rooms.stride}, rooms.path_rate_hz = {rate}: "
                f"a camera path of {steps / rate:g} s; expected at most {MAX_PATH_S:g} s of "
                "(frames - 1) * stride / path_rate_hz (fewer frames or a smaller stride)"
            )
        elif steps + 1 > MAX_PATH_POSES:
            v.fail(
                f"rooms.frames = {defn.rooms.frames}, rooms.stride = {defn.rooms.stride}: a camera path of {steps + 1} "
                f"poses; expected at most {MAX_PATH_POSES} of (frames - 1) * stride + 1 (a smaller stride or a lower "
                "rooms.path_rate_hz)"
            )
    if defn.flat is not None:
        _int_range(v, "flat.count", defn.flat.count, 0, 1_000_000)
        _int_range(v, "flat.resolution", defn.flat.resolution, 16, 8192)
        f = defn.flat
        v.check("flat.mix_fraction", f.mix_fraction, 0.0 <= f.mix_fraction <= 1.0, "a fraction in [0, 1]")
        crop_ok = 0 <= f.crop <= f.resolution
        v.check("flat.crop", f.crop, crop_ok, f"0 (no crop) or a side <= flat.resolution = {f.resolution}")
    fractions = dataclasses.asdict(defn.splits)
    for name, x in fractions.items():
        v.check(f"splits.{name}", x, 0.0 <= x <= 1.0, "a fraction in [0, 1]")
    total = sum(fractions.values())
    v.check("splits", fractions, abs(total - 1.0) <= 1e-9, f"fractions summing to 1 (they sum to {total!r})")
    if defn.rooms is None and defn.flat is None:
        v.fail("neither [rooms] nor [flat] is given: expected at least one scene family")
    elif (defn.rooms.count if defn.rooms else 0) + (defn.flat.count if defn.flat else 0) == 0:
        v.fail("rooms.count and flat.count are both 0: expected at least one scene")


def definition_from_dict(data: dict[str, Any], source: str = "<definition>") -> DatasetDefinition:
    """Decode and validate a parsed definition (TOML dict or ``to_dict()`` output); ``source`` names it in errors.

    Raises:
        DefinitionError: unknown key, missing required key, wrong type or out-of-range value.
    """
    defn = decode(DatasetDefinition, data, where=source, error=DefinitionError)
    _validate(defn, Checker(source, DefinitionError))
    return defn


def load_definition(path: str | Path) -> DatasetDefinition:
    """Read and validate a definition TOML.

    Raises:
        DefinitionError: the file is missing, is not valid TOML, or a field is invalid (the message names
            the file, the field path, the value and what was expected).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise DefinitionError(f"{path}: cannot read the definition: {e.strerror or e}") from e
    except UnicodeDecodeError as e:
        raise DefinitionError(f"{path}: not UTF-8 text (byte {e.start}); a definition is a TOML file") from e
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise DefinitionError(f"{path}: not valid TOML: {e}") from e
    except RecursionError:
        raise DefinitionError(f"{path}: not valid TOML for a definition: tables nested too deeply") from None
    try:
        return definition_from_dict(data, source=str(path))
    except RecursionError:
        raise DefinitionError(f"{path}: tables nested too deeply for a definition") from None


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
