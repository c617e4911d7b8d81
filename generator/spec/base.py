"""The vocabulary every scene-spec module shares: vector and matrix types, :class:`SpecError`, and
:class:`Validator`, the range checker of a spec (pure Python)."""

from __future__ import annotations

from generator.decode import Checker

__all__ = ["Mat4", "SpecError", "Validator", "Vec3"]

Vec3 = tuple[float, float, float]
Mat4 = tuple[tuple[float, ...], ...]


class SpecError(ValueError):
    """A scene spec is invalid; the message names the scene, the field path, the value and what was expected."""


class Validator(Checker):
    """generator.decode's Checker raising SpecError, with the spec's colour and rigid-transform checks."""

    def __init__(self, where: str):
        super().__init__(where, SpecError)

    def unit_rgb(self, field: str, rgb: tuple) -> None:
        self.check(field, rgb, len(rgb) == 3 and all(0.0 <= c <= 1.0 for c in rgb), "3 values in [0, 1]")

    def rigid(self, field: str, T: Mat4) -> None:
        ok = len(T) == 4 and all(len(row) == 4 for row in T)
        self.check(field, T, ok, "a 4x4 matrix")
        R = [row[:3] for row in T[:3]]
        ortho = all(
            abs(sum(R[k][i] * R[k][j] for k in range(3)) - (1.0 if i == j else 0.0)) < 1e-6
            for i in range(3)
            for j in range(3)
        )
        det = (
            R[0][0] * (R[1][1] * R[2][2] - R[1][2] * R[2][1])
            - R[0][1] * (R[1][0] * R[2][2] - R[1][2] * R[2][0])
            + R[0][2] * (R[1][0] * R[2][1] - R[1][1] * R[2][0])
        )
        self.check(
            field,
            T,
            ortho and det > 0 and list(T[3]) == [0.0, 0.0, 0.0, 1.0],
            "a rigid transform (R orthonormal, det +1, last row 0 0 0 1)",
        )
