"""The passes of a frame and their EXR channels (DESIGN.md "Passes"): the one copy of that table.

Room frames hold any of :data:`ALL_PASSES` (a scene leaves out what it does not need, and records the
value implied); flat swatches hold the four material maps :data:`MAP_NAMES`, with their normal in the
swatch frame (x along image columns, y along image rows, z out of the surface).
"""

from __future__ import annotations

__all__ = ["ALL_PASSES", "INTEGER_PASSES", "MAP_CHANNELS", "MAP_NAMES", "PASS_CHANNELS", "PASS_VALUE_RANGES",
           "ZERO_WHERE_NO_HIT", "pass_of_channel"]

PASS_CHANNELS: dict[str, tuple[str, ...]] = {
    "rgb": ("R", "G", "B"),
    "depth": ("depth.Z",),
    "normal": ("normal.X", "normal.Y", "normal.Z"),
    "diffuse": ("diffuse.R", "diffuse.G", "diffuse.B"),
    "specular": ("specular.R", "specular.G", "specular.B"),
    "roughness": ("roughness.Y",),
    "ior": ("ior.Y",),
    "emitter": ("emitter.Y",),
    "instance": ("instance.Y",),
}
"""EXR channel names of every pass, in channel order.

rgb: beauty, linear, 32-bit float (half overflows at 65504 near emitters); depth: z along the optical
axis in metres, 0 = no hit; normal: unit shading normal in the OpenCV camera frame (swatch frame for
flat swatches); diffuse: diffuse albedo D; specular: F0; roughness: R of the BRDF (GGX α = R²); ior;
emitter: 1 where the first hit emits, else 0; instance: object index, 0 = background.
"""

PASS_VALUE_RANGES: dict[str, tuple[float, float]] = {
    "rgb": (0.0, float("inf")),
    "depth": (0.0, float("inf")),
    "normal": (-1.001, 1.001),
    "diffuse": (0.0, 1.0),
    "specular": (0.0, 1.0),
    "roughness": (0.0, 1.0),
    "ior": (1.0, 4.0),
    "emitter": (0.0, 1.0),
    "instance": (0.0, float(2**24)),
}
"""The values a stored pass may take, inclusive (``generator verify`` checks every pixel; all must also be finite).

Radiance and depth are non-negative (depth 0 = no hit); normal components are those of a unit vector, with
1e-3 for float32 rounding of the renderer's normalisation; albedos, roughness and the emitter mask lie in
[0, 1]; an index of refraction in [1, 4] (dielectrics of interiors: 1.33 water to 2.42 diamond), or 0 where the
ray hits nothing (:data:`ZERO_WHERE_NO_HIT`); instance indices are integers below 2²⁴ (exact in float32)."""

ZERO_WHERE_NO_HIT: tuple[str, ...] = ("ior",)
"""Passes that hold 0, outside their range, where the ray hits nothing (a window to the sky): like depth's 0."""

INTEGER_PASSES: tuple[str, ...] = ("instance",)
"""Passes whose values are integers (stored as float32)."""

ALL_PASSES: tuple[str, ...] = tuple(PASS_CHANNELS)
"""Every pass, in channel order."""

MAP_NAMES: tuple[str, ...] = ("normal", "diffuse", "roughness", "specular")
"""The four SVBRDF maps of a flat swatch (and of the material losses), in this order."""

MAP_CHANNELS: dict[str, int] = {name: len(PASS_CHANNELS[name]) for name in MAP_NAMES}
"""Channels per map: normal 3, diffuse 3, roughness 1, specular 3."""


def pass_of_channel(channel: str) -> str:
    """The pass a channel belongs to ("R" → "rgb", "depth.Z" → "depth").

    Example:
        >>> pass_of_channel("G"), pass_of_channel("roughness.Y")
        ('rgb', 'roughness')
    """
    for name, chans in PASS_CHANNELS.items():
        if channel in chans:
            return name
    raise ValueError(f"channel {channel!r}: not a channel of any pass (known: {sorted(PASS_CHANNELS)})")
