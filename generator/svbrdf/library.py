"""Library materials: a family, its frozen parameters, the measured entries they came from, an optional pairwise mix.

A :class:`LibraryMaterial` is plain data (JSON via ``to_dict`` / ``from_dict``, saved in scene.json); its maps are
a pure function of it and the resolution, ``generate_maps(material, n)``: every random draw of the maps comes from
``np.random.default_rng(params.seed)``, the seed itself being drawn from the scene's generator when the material is
sampled. So the scene's spec alone reproduces the maps, at any resolution (noise.py: draws do not depend on n).

Family modules (generator/svbrdf/families/) each define ``NAME``, a frozen ``Params`` dataclass (ints, floats,
strings, tuples of those; ``seed`` first), ``sample(rng) -> Params`` (ranges in the module docstring),
``sources(params)`` (the PhysicallyBased entries it reads, the main one first) and ``generate(params, n, table)``
-> maps.Layer.

Mixing (``mix_fraction`` of sampled materials): a second material of another family, weight w ~ U[0.2, 0.8]
(the weight of the second one), blended layer-wise (maps.mix_layers) before the maps are derived.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from typing import Any

import numpy as np

from generator.svbrdf.families import FAMILIES, FAMILY_NAMES
from generator.svbrdf.families._base import uniform
from generator.svbrdf.maps import SVBRDFMaps, finish, mix_layers
from generator.svbrdf.measured import load_table

__all__ = ["LibraryMaterial", "MaterialError", "Mix", "generate_maps", "sample_material"]

MIX_WEIGHT = (0.2, 0.8)
"""Range of the second material's weight in a pairwise mix."""


class MaterialError(ValueError):
    """A library material (or its dict) is invalid; the message names the field path and what was expected."""


@dataclass(frozen=True)
class Mix:
    """The second material of a pairwise mix and its weight w in [0, 1] (layer = (1 - w) first + w second)."""

    other: LibraryMaterial
    weight: float


@dataclass(frozen=True)
class LibraryMaterial:
    family: str
    """A key of FAMILIES."""
    params: Any
    """The family's frozen Params."""
    source: tuple[str, ...]
    """The PhysicallyBased entries the base values come from (family.sources(params)), main entry first."""
    mix: Mix | None = None
    """Optional pairwise mix with a material of another family (never itself mixed)."""

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-serialisable dict (tuples become lists under json)."""
        return {
            "family": self.family,
            "params": dataclasses.asdict(self.params),
            "source": list(self.source),
            "mix": None if self.mix is None else {"other": self.mix.other.to_dict(), "weight": self.mix.weight},
        }

    @classmethod
    def __decode__(cls, value: Any, *, where: str, error: type[Exception], path: str) -> LibraryMaterial:
        """generator.decode's hook: ``from_dict`` with its errors raised as ``error`` ("{where}: {path} ...")."""
        try:
            return cls.from_dict(value, where=path or "material")
        except MaterialError as e:
            raise error(f"{where}: {e}") from None

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "material") -> LibraryMaterial:
        """Parse and validate a dict written by ``to_dict``; errors name the field path (``where`` prefixes it)."""
        _keys(d, {"family", "params", "source", "mix"}, where)
        fam = d["family"]
        if fam not in FAMILIES:
            raise MaterialError(f"{where}.family = {fam!r}: expected one of {', '.join(FAMILY_NAMES)}")
        params = _params(FAMILIES[fam].Params, d["params"], f"{where}.params")
        source = tuple(d["source"]) if isinstance(d["source"], list | tuple) else None
        if source != FAMILIES[fam].sources(params):
            raise MaterialError(
                f"{where}.source = {d['source']!r}: expected {list(FAMILIES[fam].sources(params))!r} "
                "(the entries the family's parameters name)"
            )
        mix = None
        if d["mix"] is not None:
            _keys(d["mix"], {"other", "weight"}, f"{where}.mix")
            other = cls.from_dict(d["mix"]["other"], f"{where}.mix.other")
            w = d["mix"]["weight"]
            if other.mix is not None:
                raise MaterialError(f"{where}.mix.other.mix: a mixed material's partner must not itself be mixed")
            if isinstance(w, bool) or not isinstance(w, int | float) or not 0.0 <= w <= 1.0:
                raise MaterialError(f"{where}.mix.weight = {w!r}: expected a number in [0, 1]")
            mix = Mix(other=other, weight=float(w))
        return cls(family=fam, params=params, source=source, mix=mix)


def _keys(d, expected: set[str], where: str) -> None:
    if not isinstance(d, dict):
        raise MaterialError(f"{where} = {d!r}: expected an object with keys {sorted(expected)}")
    if set(d) != expected:
        missing, unknown = sorted(expected - set(d)), sorted(set(d) - expected)
        raise MaterialError(f"{where}: missing keys {missing}, unknown keys {unknown}")


def _value(tp, v, where: str):
    origin = typing.get_origin(tp)
    if origin is tuple:
        (elem, _ellipsis) = typing.get_args(tp)
        if not isinstance(v, list | tuple):
            raise MaterialError(f"{where} = {v!r}: expected a list")
        return tuple(_value(elem, x, f"{where}[{i}]") for i, x in enumerate(v))
    if tp is int and isinstance(v, int) and not isinstance(v, bool):
        return v
    if tp is float and isinstance(v, int | float) and not isinstance(v, bool):
        return float(v)
    if tp is str and isinstance(v, str):
        return v
    raise MaterialError(f"{where} = {v!r}: expected {tp.__name__}")


def _params(cls, d, where: str):
    fields = {f.name: f for f in dataclasses.fields(cls)}
    _keys(d, set(fields), where)
    hints = typing.get_type_hints(cls)
    return cls(**{k: _value(hints[k], d[k], f"{where}.{k}") for k in fields})


def _sample_one(rng: np.random.Generator, family: str) -> LibraryMaterial:
    fam = FAMILIES[family]
    params = fam.sample(rng)
    return LibraryMaterial(family=family, params=params, source=fam.sources(params))


def sample_material(
    rng: np.random.Generator,
    *,
    family: str | None = None,
    families: tuple[str, ...] = FAMILY_NAMES,
    mix_fraction: float = 0.0,
) -> LibraryMaterial:
    """Sample a library material from the scene's generator.

    Args:
        rng: the scene's generator (draws: the family unless given, its parameters, then one U[0,1) for the mix
            decision, and, when mixed, the partner's family, parameters and weight).
        family: force this family; otherwise uniform over ``families``.
        mix_fraction: probability of a pairwise mix with a material of another family of ``families``.

    Example:
        >>> m = sample_material(np.random.default_rng(0), family="brick")
        >>> m.family, m.source[0] in ("Brick", "Terracotta"), m.mix is None
        ('brick', True, True)
    """
    if family is None:
        family = families[int(rng.integers(len(families)))]
    if family not in FAMILIES:
        raise MaterialError(f"family = {family!r}: expected one of {', '.join(FAMILY_NAMES)}")
    m = _sample_one(rng, family)
    if rng.uniform() < mix_fraction:
        others = tuple(f for f in families if f != family) or FAMILY_NAMES
        partner = _sample_one(rng, others[int(rng.integers(len(others)))])
        m = dataclasses.replace(m, mix=Mix(other=partner, weight=uniform(rng, *MIX_WEIGHT)))
    return m


def generate_maps(material: LibraryMaterial, n: int, *, table=None) -> SVBRDFMaps:
    """The material's maps at n x n texels (float32; maps.SVBRDFMaps).

    Args:
        material: the material; n: texels per side (>= 8).
        table: the measured table (default: measured.load_table(), the installed PhysicallyBased JSON).
    """
    if n < 8:
        raise MaterialError(f"map resolution n = {n}: expected >= 8 texels per side")
    table = load_table() if table is None else table
    lay = FAMILIES[material.family].generate(material.params, n, table)
    if material.mix is not None:
        other = material.mix.other
        lay = mix_layers(lay, FAMILIES[other.family].generate(other.params, n, table), material.mix.weight)
    return finish(lay)
