"""One typed decoder for the generator's data: parsed JSON/TOML → frozen dataclasses, and the range checks after it.

:func:`decode` converts a parsed value to an annotated type — dataclasses (unknown keys rejected, missing keys
taken from the field's default or reported), ``tuple[X, ...]``, ``tuple[X, Y]``, ``dict[str, X]``,
``X | None``, ``int``, ``float`` (an int is accepted), ``bool`` (never an int), ``str``, and a class with a
``__decode__(value, *, where, error, path)`` classmethod (it decodes itself) — so that a structure
that decodes has the types its annotations promise. :class:`Checker` then checks values and relations
between fields. Both report errors in one format, raised as the caller's exception class::

    {where}: {field path} = {value!r}: expected {what}        (or  "{where}: {field path} is missing")

``where`` names the file or scene (``manifests/tiny.toml``, ``room_0003``), the field path is dotted with
list indices (``objects[3].parts[0].dims``). Scene specs (``generator.spec``) and dataset definitions
(``generator.definition``) are read through this module.

Example:
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Size:
    ...     width: int
    ...     height: int = 48
    >>> decode(Size, {"width": 64}, where="x.toml")
    Size(width=64, height=48)
    >>> decode(Size, {"width": 6.4}, where="x.toml")
    Traceback (most recent call last):
    ...
    ValueError: x.toml: width = 6.4: expected an integer
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, Union

__all__ = ["Checker", "decode"]

_COUNT_WORDS = {1: "one", 2: "two", 3: "three", 4: "four"}
_PLURALS = {int: "integers", float: "numbers", str: "strings", bool: "booleans"}


def decode(tp: Any, value: Any, *, where: str, error: type[Exception] = ValueError, path: str = "") -> Any:
    """Convert parsed JSON/TOML ``value`` to the annotated type ``tp``, checking every type on the way.

    Args:
        tp: a dataclass or a type annotation (see the module docstring for the forms accepted).
        value: parsed JSON or TOML (dicts, lists, numbers, strings, booleans, None).
        where: what is being read (a file, a scene id); the first word of every error message.
        error: the exception class raised (e.g. SpecError, DefinitionError); it takes one message string.
        path: the field path of ``value`` inside the whole structure ("" at the root).

    Returns:
        an instance of ``tp`` (tuples for lists, dataclass instances for objects).

    Raises:
        error: a value of the wrong type, an unknown key, or a missing key without a default.
    """
    origin = typing.get_origin(tp)
    own = getattr(tp, "__decode__", None)
    if own is not None:  # a type whose fields' types depend on its values decodes itself (generator.svbrdf)
        return own(value, where=where, error=error, path=path)
    if dataclasses.is_dataclass(tp):
        return _decode_dataclass(tp, value, where, error, path)
    if origin in (Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None:
            if type(None) in args:
                return None
            raise _error(error, where, path, value, "a value, not null")
        (inner,) = [a for a in args if a is not type(None)]
        return decode(inner, value, where=where, error=error, path=path)
    if origin is tuple:
        return _decode_tuple(tp, value, where, error, path)
    if origin is dict:
        _, vt = typing.get_args(tp)
        if not isinstance(value, dict):
            raise _error(error, where, path, value, "an object")
        return {k: decode(vt, x, where=where, error=error, path=_join(path, k)) for k, x in value.items()}
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise _error(error, where, path, value, "a finite number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _error(error, where, path, value, "an integer")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise _error(error, where, path, value, "true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise _error(error, where, path, value, "a string")
        return value
    raise TypeError(f"generator.decode: unsupported annotation {tp!r} at {path or '<root>'}")


def _decode_dataclass(tp, value, where, error, path):
    if not isinstance(value, dict):
        raise _error(error, where, path, value, f"an object ({tp.__name__})")
    hints = typing.get_type_hints(tp)
    fields = dataclasses.fields(tp)
    names = [f.name for f in fields]
    unknown = sorted(set(value) - set(names))
    if unknown:
        key = unknown[0]
        scope = "top-level fields" if not path else "fields"
        raise _error(error, where, _join(path, key), value[key], f"no such field (one of the {scope} {names})")
    kwargs = {}
    for f in fields:
        if f.name in value:
            kwargs[f.name] = decode(hints[f.name], value[f.name], where=where, error=error, path=_join(path, f.name))
        elif f.default is not dataclasses.MISSING:
            kwargs[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            kwargs[f.name] = f.default_factory()
        else:
            raise error(f"{where}: {_join(path, f.name)} is missing")
    return tp(**kwargs)


def _decode_tuple(tp, value, where, error, path):
    args = typing.get_args(tp)
    if len(args) == 2 and args[1] is Ellipsis:
        if not isinstance(value, (list, tuple)):
            raise _error(error, where, path, value, "a list")
        return tuple(decode(args[0], x, where=where, error=error, path=f"{path}[{i}]") for i, x in enumerate(value))
    if not isinstance(value, (list, tuple)) or len(value) != len(args):
        n = _COUNT_WORDS.get(len(args), str(len(args)))
        kind = _PLURALS.get(args[0], "values") if len(set(args)) == 1 else "values"
        raise _error(error, where, path, value, f"a list of {n} {kind}")
    return tuple(
        decode(a, x, where=where, error=error, path=f"{path}[{i}]")
        for i, (a, x) in enumerate(zip(args, value, strict=True))
    )


def _error(error: type[Exception], where: str, path: str, value: Any, expected: str) -> Exception:
    return error(f"{where}: {path or '<root>'} = {value!r}: expected {expected}")


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


class Checker:
    """Value and relation checks after decoding, with :func:`decode`'s error format.

    Example:
        >>> Checker("x.toml").check("render.width", 8, 16 <= 8 <= 8192, "an integer in [16, 8192]")
        Traceback (most recent call last):
        ...
        ValueError: x.toml: render.width = 8: expected an integer in [16, 8192]
    """

    def __init__(self, where: str, error: type[Exception] = ValueError):
        self.where = where
        self.error = error

    def check(self, field: str, value: Any, ok: Any, expected: str) -> None:
        """Raise ``error`` naming ``field``, ``value`` and ``expected`` unless ``ok`` is truthy."""
        if not ok:
            raise _error(self.error, self.where, field, value, expected)

    def fail(self, message: str) -> None:
        """Raise ``error`` with ``"{where}: {message}"`` (for errors about no single field)."""
        raise self.error(f"{self.where}: {message}")
