"""The benchmark's pass/fail targets, read from ``bench/targets.toml`` (the one place their numbers live).

Each target is a frozen :class:`Target`; :func:`load_targets` validates the file strictly (every key known,
every field of the right type, one error naming the table and key) and :data:`TARGETS` holds the file's targets
by ``"<track>.<name>"``. Tracks take their bounds and labels from here and apply :meth:`Target.met` and
:meth:`Target.ratio`, so a target's number and its arithmetic are written once.
"""

from __future__ import annotations

import dataclasses
import math
import operator
import tomllib
from pathlib import Path

__all__ = ["TARGETS", "TARGETS_FILE", "Target", "TargetsError", "load_targets", "target"]

TARGETS_FILE = Path(__file__).with_name("targets.toml")
KINDS = ("absolute", "relative", "inverse")
OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt}
_FIELDS = {"label": str, "op": str, "bound": float, "kind": str, "slack": float}
_REQUIRED = ("label", "op", "bound", "kind")


class TargetsError(ValueError):
    """The targets file is malformed (the message names the file, the table and the key)."""


@dataclasses.dataclass(frozen=True)
class Target:
    """One pass/fail target of a track (the fields are those of ``bench/targets.toml``; see its header).

    Example:
        >>> t = Target("geometry.map_size", "map ≤ {bound:g}× gradslam's points", "<=", 0.5, "relative")
        >>> t.text, t.met(40.0, 100.0), t.ratio(40.0, 100.0)
        ("map ≤ 0.5× gradslam's points", True, 0.4)
    """

    key: str
    """``"<track>.<name>"``."""
    label: str
    """The label template; :attr:`text` is it with the bound filled in."""
    op: str
    """``"<="``, ``">="`` or ``"<"``."""
    bound: float
    kind: str
    """``"absolute"``, ``"relative"`` or ``"inverse"``."""
    slack: float = 0.0
    """Absolute allowance of a relative target: met when ``measured op bound × reference + slack``."""

    @property
    def text(self) -> str:
        """The target as the tables name it (the label with its bound)."""
        return self.label.format(bound=self.bound, bound_mm=1e3 * self.bound)

    def met(self, measured: float, reference: float | None = None) -> bool:
        """Whether ``measured`` meets the target (against ``reference`` unless absolute); NaN never meets it."""
        cmp = OPS[self.op]
        if self.kind == "absolute":
            return bool(cmp(measured, self.bound))
        if self.kind == "inverse":
            return bool(cmp(reference / measured, self.bound))
        return bool(cmp(measured, self.bound * reference + self.slack))

    def ratio(self, measured: float, reference: float | None = None) -> float:
        """measured / reference (absolute: / bound; inverse: reference / measured), the column beside a target."""
        if self.kind == "absolute":
            return measured / self.bound
        return reference / measured if self.kind == "inverse" else measured / reference


def _check(where: str, key: str, value, kind: type):
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kind) or (kind is float and not math.isfinite(value)):
        raise TargetsError(f"{where}: {key} must be a finite number" if kind is float
                           else f"{where}: {key} must be a {kind.__name__}, got {value!r}")
    return value


def load_targets(path: Path = TARGETS_FILE) -> dict[str, Target]:
    """Every target of ``path`` by ``"<track>.<name>"``; raises :class:`TargetsError` naming the bad key."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    out = {}
    for track, table in data.items():
        if not isinstance(table, dict) or not all(isinstance(v, dict) for v in table.values()):
            raise TargetsError(f"{path}: [{track}] must hold one table per target ([{track}.<name>])")
        for name, fields in table.items():
            where = f"{path}: [{track}.{name}]"
            unknown = sorted(set(fields) - set(_FIELDS))
            if unknown:
                raise TargetsError(f"{where}: unknown key {unknown[0]!r} (expected {', '.join(_FIELDS)})")
            missing = [k for k in _REQUIRED if k not in fields]
            if missing:
                raise TargetsError(f"{where}: missing key {missing[0]!r}")
            vals = {k: _check(where, k, v, _FIELDS[k]) for k, v in fields.items()}
            if vals["op"] not in OPS:
                raise TargetsError(f"{where}: op must be one of {', '.join(OPS)}, got {vals['op']!r}")
            if vals["kind"] not in KINDS:
                raise TargetsError(f"{where}: kind must be one of {', '.join(KINDS)}, got {vals['kind']!r}")
            if "slack" in vals and vals["kind"] != "relative":
                raise TargetsError(f"{where}: slack applies to relative targets only")
            t = Target(f"{track}.{name}", **vals)
            try:
                t.text  # noqa: B018 - the label must format with its bound
            except (KeyError, IndexError, ValueError) as e:
                raise TargetsError(f"{where}: label {vals['label']!r} does not format: {e}") from None
            out[t.key] = t
    return out


TARGETS: dict[str, Target] = load_targets()
"""The targets of ``bench/targets.toml``."""


def target(key: str) -> Target:
    """The target ``"<track>.<name>"`` (KeyError naming the file where it is absent)."""
    try:
        return TARGETS[key]
    except KeyError:
        raise KeyError(f"{key!r} is not a target of {TARGETS_FILE}") from None
