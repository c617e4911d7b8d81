"""Spec families dispatched on type: one frozen dataclass per kind, a registry from the JSON tag to the class,
and the JSON of a kind (pure Python).

A family (parts, lights, materials, textures) is a base class naming its tag field (``shape``, ``type``, ``kind``)
and the fields of its JSON object; each kind is a frozen dataclass subclass registered under its tag
(``class BoxPart(PartSpec, tag="box")``). A kind carries only the fields it uses: a JSON field it does not use is
a class constant (``BoxPart.profile == ()``) that is written as it always was and must hold that value when read,
so ``scene.json`` keeps its bytes. The tag itself is a class constant too (``BoxPart.shape == "box"``).

Kinds check their own fields in ``__post_init__`` (:class:`FieldCheck`: ``"dims = (1.0,): expected ..."``);
reading a scene prefixes the scene and the field path (``"room_0003: objects[2].parts[0].dims = ..."``).

Example:
    >>> from generator.spec import BoxPart, PartSpec
    >>> I4 = tuple(tuple(float(i == j) for j in range(4)) for i in range(4))
    >>> part = PartSpec.from_json({"shape": "box", "T_world_part": I4, "dims": [1, 2, 3], "profile": [],
    ...                            "material": ""})
    >>> type(part).__name__, part.dims, sorted(part.to_json())
    ('BoxPart', (1.0, 2.0, 3.0), ['T_world_part', 'dims', 'material', 'profile', 'shape'])
    >>> BoxPart(I4, (1.0, 2.0))
    Traceback (most recent call last):
    ...
    generator.spec.base.SpecError: dims = (1.0, 2.0): expected 3 positive numbers for a box
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, ClassVar

from generator.decode import decode
from generator.spec.base import SpecError, Validator

__all__ = ["FieldCheck", "Kind", "to_plain"]


class FieldCheck(Validator):
    """The Validator of one kind's ``__post_init__``: errors name the field, the value and what was expected
    (the scene and the path are added where a scene is read)."""

    def __init__(self):
        super().__init__("")

    def check(self, field: str, value: Any, ok: Any, expected: str) -> None:
        if not ok:
            raise SpecError(f"{field} = {value!r}: expected {expected}")


class Kind:
    """Base of a spec family: ``class Family(Kind, tag_field="type", fields=(...), what="light type")``;
    its kinds: ``@dataclass(frozen=True) class SunLight(Family, tag="sun")``."""

    TAG_FIELD: ClassVar[str]
    """The JSON key naming the kind ("shape", "type", "kind"); each kind has it as a class constant."""
    FIELDS: ClassVar[tuple[str, ...]]
    """Every JSON field of the family but the tag; a kind has each as a dataclass field or a class constant."""
    WHAT: ClassVar[str]
    """The family in error messages ("part shape")."""
    REGISTRY: ClassVar[dict[str, type]]
    """Tag -> kind class."""
    FAMILY: ClassVar[type]
    """The family's base class (PartSpec, LightSpec, ...)."""

    def __init_subclass__(cls, *, tag: str | None = None, tag_field: str | None = None, fields=(), what="", **kw):
        super().__init_subclass__(**kw)
        if tag_field is not None:
            cls.TAG_FIELD, cls.FIELDS, cls.WHAT, cls.REGISTRY, cls.FAMILY = tag_field, tuple(fields), what, {}, cls
        if tag is not None:
            setattr(cls, cls.TAG_FIELD, tag)
            cls.REGISTRY[tag] = cls

    @property
    def tag(self) -> str:
        return getattr(self, self.TAG_FIELD)

    def __post_init__(self) -> None:
        if self.REGISTRY.get(getattr(type(self), self.TAG_FIELD, None)) is not type(self):
            raise TypeError(f"{type(self).__name__} is a {self.WHAT} family, not a kind: use one of {self.REGISTRY}")
        self.validate(FieldCheck())

    def validate(self, v: Validator) -> None:
        """Check this kind's fields (``v.check(field, value, ok, expected)``); called by ``__post_init__``."""

    def to_json(self) -> dict[str, Any]:
        """The JSON object of this part / light / ...: its tag and every field of the family (sorted by json)."""
        return {self.TAG_FIELD: self.tag, **{name: to_plain(getattr(self, name)) for name in self.FIELDS}}

    @classmethod
    def of(cls, tag: str, **values: Any) -> Kind:
        """The kind of ``tag`` built from values of the family's fields; a value for one of its constants must
        equal it (``PartSpec.of("lathe", T_world_part=T, dims=(), profile=p)``, from a tag held as data)."""
        kind = cls.REGISTRY.get(tag)
        if kind is None or not issubclass(kind, cls):
            raise SpecError(f"{cls.TAG_FIELD} = {tag!r}: expected one of {sorted(cls.REGISTRY)}")
        own = {f.name for f in dataclasses.fields(kind)}
        for name in set(values) - own:
            constant = getattr(kind, name, dataclasses.MISSING)
            if name not in cls.FIELDS or _lists(values[name]) != _lists(constant):
                raise SpecError(f"{name} = {values[name]!r}: expected {constant!r} for a {tag} {cls.WHAT}")
        return kind(**{k: v for k, v in values.items() if k in own})

    def as_kind(self, tag: str, **changes: Any) -> Kind:
        """This one's values as the kind of ``tag``, with ``changes`` (``dataclasses.replace`` across kinds)."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return self.FAMILY.of(tag, **{**values, **changes})

    @classmethod
    def from_json(cls, value: Any, *, where: str = "spec", path: str = "") -> Kind:
        """The kind named by ``value[TAG_FIELD]``, built from a JSON object written by ``to_json``."""
        return cls.__decode__(value, where=where, error=SpecError, path=path)

    @classmethod
    def __decode__(cls, value: Any, *, where: str, error: type[Exception], path: str) -> Kind:
        """generator.decode's hook: pick the kind by its tag, check the constants, decode and validate the rest."""
        at = f"{path}." if path else ""
        if not isinstance(value, dict):
            raise error(f"{where}: {path or '<root>'} = {value!r}: expected an object ({cls.WHAT})")
        tag = value.get(cls.TAG_FIELD)
        kind = cls.REGISTRY.get(tag) if isinstance(tag, str) else None
        if kind is None or not issubclass(kind, cls):
            raise error(f"{where}: {at}{cls.TAG_FIELD} = {tag!r}: expected one of {sorted(cls.REGISTRY)}")
        own = {f.name: f for f in dataclasses.fields(kind)}
        unknown = sorted(set(value) - set(cls.FIELDS) - {cls.TAG_FIELD})
        if unknown:
            key = unknown[0]
            expected = f"no such field (one of the fields {[cls.TAG_FIELD, *cls.FIELDS]})"
            raise error(f"{where}: {at}{key} = {value[key]!r}: expected {expected}")
        hints = typing.get_type_hints(kind)
        kwargs = {}
        for name in cls.FIELDS:
            if name not in own:  # a constant of this kind: written for every kind, read back unchanged
                constant = to_plain(getattr(kind, name))
                if name in value and _lists(value[name]) != _lists(constant):
                    raise error(f"{where}: {at}{name} = {value[name]!r}: expected {constant!r} for a {tag} {cls.WHAT}")
            elif name in value:
                kwargs[name] = decode(hints[name], value[name], where=where, error=error, path=f"{at}{name}")
            elif own[name].default is dataclasses.MISSING:
                raise error(f"{where}: {at}{name} is missing")
        try:
            return kind(**kwargs)
        except SpecError as e:
            raise error(f"{where}: {at}{e}") from None


def to_plain(x: Any) -> Any:
    """``dataclasses.asdict`` that writes a :class:`Kind` as its ``to_json`` (tuples stay tuples, lists lists)."""
    if isinstance(x, Kind):
        return x.to_json()
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        return {f.name: to_plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, (list, tuple)):
        return type(x)(to_plain(v) for v in x)
    if isinstance(x, dict):
        return {to_plain(k): to_plain(v) for k, v in x.items()}
    return x


def _lists(x: Any) -> Any:
    """``x`` with its tuples as lists (JSON's view: a list read equals the tuple constant it was written from)."""
    if isinstance(x, (list, tuple)):
        return [_lists(v) for v in x]
    return x
