"""One manifest line: :class:`FrameRecord`, built and checked here once, written and read as JSON.

A record describes one finished frame of a dataset (DESIGN.md "Dataset layout": at least scene_id, frame,
file, sha256, passes, render seconds per pass group, seed). Paths are relative to the dataset folder and
confined (:func:`dataformat.layout.check_scene_id`, :func:`dataformat.layout.check_relpath`). The field names
below are the manifest's keys; nothing else spells them.

Fields:

- ``scene_id``, ``family`` (``"room"`` | ``"flat"``), ``split`` (``dataformat.SPLITS``), ``index`` (the scene's
  index in its family), ``frame`` (an integer ≥ 0);
- ``file`` (``scenes/<id>/frames/<frame:06d>.exr``), ``sha256`` and ``bytes`` of it; ``preview``
  (``scenes/<id>/preview/<frame:06d>.png``) and ``preview_sha256``;
- ``passes`` (the passes present, of ``dataformat.ALL_PASSES``), ``implied`` ({pass: the value a left-out pass
  has, or null where it is not defined});
- ``seconds`` ({stage: wall seconds}: ``build`` on a shard's first frame, ``beauty``, ``labels``, ``write``),
  ``cpu_seconds`` ({stage: CPU seconds of the worker process});
- ``seed`` (the scene seed), ``width`` and ``height`` (pixels), ``ranges`` ({pass: [min, max]} over the finite
  values of the frame, background included), ``spec_sha256`` (sha256 of the scene.json it was rendered from).

The required fields are those of :data:`REQUIRED`; an optional field that is None is left out of the JSON.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from dataformat.channels import ALL_PASSES
from dataformat.layout import check_relpath, check_scene_id

__all__ = ["REQUIRED", "FrameRecord", "validate_record"]

REQUIRED = ("scene_id", "family", "split", "frame", "file", "sha256", "passes", "implied", "seconds", "seed")
"""Keys every manifest line holds."""


@dataclasses.dataclass(frozen=True)
class FrameRecord:
    """One finished frame (module docstring). Build it with the constructor or :meth:`from_json`; both check it.

    Example:
        >>> r = FrameRecord(scene_id="room_0000", family="room", split="train", frame=3,
        ...                 file="scenes/room_0000/frames/000003.exr", sha256="0" * 64, passes=("rgb", "depth"),
        ...                 implied={"ior": 1.5}, seconds={"labels": 0.25}, seed=7)
        >>> FrameRecord.from_json(r.to_json()) == r
        True
        >>> sorted(r.to_json())[:4]
        ['cpu_seconds', 'family', 'file', 'frame']
        >>> FrameRecord.from_json({**r.to_json(), "frame": -1})
        Traceback (most recent call last):
        ...
        ValueError: manifest record room_0000/-1: frame = -1: expected an integer >= 0
    """

    scene_id: str
    family: str
    split: str
    frame: int
    file: str
    sha256: str
    passes: tuple[str, ...]
    implied: Mapping[str, Any]
    seconds: Mapping[str, float]
    """Wall seconds per stage."""
    seed: int
    index: int | None = None
    bytes: int | None = None
    preview: str | None = None
    preview_sha256: str | None = None
    cpu_seconds: Mapping[str, float] = dataclasses.field(default_factory=dict)
    """CPU seconds per stage (every render thread of the worker process)."""
    ranges: Mapping[str, list[float]] | None = None
    spec_sha256: str | None = None
    width: int | None = None
    height: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "passes", tuple(self.passes))
        problems = _problems(self)
        if problems:
            raise ValueError(f"manifest record {self.scene_id}/{self.frame}: " + "; ".join(problems))

    @property
    def key(self) -> tuple[str, int]:
        """``(scene_id, frame)``: what a later record of the same frame replaces."""
        return self.scene_id, self.frame

    def __getitem__(self, key: str) -> Any:
        """Refused, naming the field: a record is read by attribute (``rec.scene_id``), not as a manifest dict.

        Example:
            >>> FrameRecord.__getitem__(None, "split")
            Traceback (most recent call last):
            ...
            TypeError: FrameRecord['split']: a record is not a dict; read the field as .split (or use .to_json())
        """
        raise TypeError(f"FrameRecord[{key!r}]: a record is not a dict; read the field as .{key} (or use .to_json())")

    __iter__ = None  # not a sequence either: without it, iter() would fall back on __getitem__

    def to_json(self) -> dict[str, Any]:
        """The manifest line as a JSON-ready dict (``passes`` a list; optional fields that are None left out)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["passes"] = list(self.passes)
        for k in ("implied", "seconds", "cpu_seconds", "ranges"):
            if out[k] is not None:
                out[k] = dict(out[k])
        return {k: v for k, v in out.items() if v is not None or k in REQUIRED}

    @classmethod
    def from_json(cls, obj: Any) -> FrameRecord:
        """A parsed manifest line as a record; ``ValueError`` naming every problem (:func:`validate_record`)."""
        problems = validate_record(obj)
        if problems:
            where = f"{obj.get('scene_id')}/{obj.get('frame')}" if isinstance(obj, dict) else "line"
            raise ValueError(f"manifest record {where}: " + "; ".join(problems))
        return cls(**obj)


_FIELDS = {f.name for f in dataclasses.fields(FrameRecord)}


def validate_record(obj: Any) -> list[str]:
    """What is wrong with one parsed manifest line (empty list: nothing).

    Checks that it is an object with the :data:`REQUIRED` keys and no key :class:`FrameRecord` lacks, then the
    fields (``frame`` an integer ≥ 0, ``passes`` a list of known passes, ``implied``/``seconds`` objects,
    ``family``/``split`` strings, ``scene_id`` a plain name, ``file`` and ``preview`` confined relative paths).
    """
    if not isinstance(obj, dict):
        return [f"expected a JSON object, got {type(obj).__name__}"]
    problems = [f"lacks {k!r}" for k in REQUIRED if k not in obj]
    problems += [f"unknown key {k!r} (expected those of dataformat.FrameRecord)" for k in sorted(set(obj) - _FIELDS)]
    if problems:
        return problems
    if not isinstance(obj["passes"], list):
        return [f"passes = {obj['passes']!r}: expected a list of {list(ALL_PASSES)}"]
    return _problems(obj)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _problems(r: Any) -> list[str]:
    """The field checks of :func:`validate_record` on a record or a dict holding every required key."""
    get = (lambda k: r.get(k)) if isinstance(r, dict) else (lambda k: getattr(r, k))
    problems = []
    frame = get("frame")
    if not _is_int(frame) or frame < 0:
        problems.append(f"frame = {frame!r}: expected an integer >= 0")
    passes = get("passes")
    if any(p not in ALL_PASSES for p in passes):
        problems.append(f"passes = {list(passes)!r}: expected a list of {list(ALL_PASSES)}")
    for key in ("implied", "seconds"):
        if not isinstance(get(key), Mapping):
            problems.append(f"{key} = {get(key)!r}: expected an object")
    for key in ("cpu_seconds", "ranges"):
        if get(key) is not None and not isinstance(get(key), Mapping):
            problems.append(f"{key} = {get(key)!r}: expected an object")
    for key in ("family", "split", "sha256"):
        if not isinstance(get(key), str):
            problems.append(f"{key} = {get(key)!r}: expected a string")
    for key in ("seed",):
        if not _is_int(get(key)):
            problems.append(f"{key} = {get(key)!r}: expected an integer")
    for key in ("index", "bytes", "width", "height"):
        v = get(key)
        if v is not None and (not _is_int(v) or v < 0):
            problems.append(f"{key} = {v!r}: expected an integer >= 0")
    for key in ("seconds", "cpu_seconds"):
        v = get(key)
        if isinstance(v, Mapping) and not all(isinstance(s, int | float) and math.isfinite(s) for s in v.values()):
            problems.append(f"{key} = {v!r}: expected finite numbers of seconds")
    checks = [(check_scene_id, "scene_id"), (check_relpath, "file")]
    if get("preview") is not None:
        checks.append((check_relpath, "preview"))
    for check, key in checks:
        try:
            check(get(key), key)
        except ValueError as e:
            problems.append(str(e))
    return problems
