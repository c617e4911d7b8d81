"""Light in a room: its lights (:class:`LightSpec`, Blender's light frame) and the world behind the windows
(:class:`WorldSpec`: a uniform background or a daylight :class:`SkySpec`).

Area lights are squares of side ``size`` emitting along local -z; point lights are spheres of radius ``size``;
the sun shines along its local -z, ``size`` = angular diameter (rad), ``power`` = irradiance (W/m^2); area/point
``power`` in W.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from generator.spec.base import Mat4, Validator, Vec3
from generator.spec.kinds import Kind

__all__ = ["LIGHT_TYPES", "AreaLight", "LightSpec", "PointLight", "SkySpec", "SunLight", "WorldSpec"]


@dataclass(frozen=True)
class LightSpec(Kind, tag_field="type", fields=("T_world_light", "size", "power", "color", "visible"),
                what="light type"):
    """A light (Blender's light frame ``T_world_light``): :class:`AreaLight`, :class:`PointLight` or
    :class:`SunLight`, each with ``size`` and ``power`` in its own meaning, a linear RGB ``color`` and
    ``visible`` (false: camera rays do not see it, so it is no emitter in the ``emitter`` pass)."""

    type: ClassVar[str]
    T_world_light: Mat4
    size: float
    power: float
    color: Vec3
    visible: bool

    def validate(self, v: Validator) -> None:
        v.rigid("T_world_light", self.T_world_light)
        v.check("size", self.size, self.size > 0, "> 0")
        v.check("power", self.power, self.power > 0, "> 0")
        v.unit_rgb("color", self.color)


@dataclass(frozen=True)
class AreaLight(LightSpec, tag="area"):
    """A square of side ``size`` (m) emitting along its local -z, ``power`` in W."""


@dataclass(frozen=True)
class PointLight(LightSpec, tag="point"):
    """A sphere of radius ``size`` (m), ``power`` in W."""


@dataclass(frozen=True)
class SunLight(LightSpec, tag="sun"):
    """Parallel light along its local -z: ``size`` = angular diameter (rad), ``power`` = irradiance (W/m^2)."""


LIGHT_TYPES = LightSpec.REGISTRY
"""Light type -> its class (Blender's light frame; ``size`` and ``power`` in the module docstring)."""


@dataclass(frozen=True)
class SkySpec:
    """Daylight: Blender's physical sky texture (sky type ``MULTIPLE_SCATTERING``, Blender 5.0) without its sun
    disc; the sun is a separate sun light of the scene shining from the same direction."""

    time_of_day: float
    """Local solar time (hours), the seeded quantity the sun position follows from."""
    latitude_deg: float
    day_of_year: int
    north_azimuth: float
    """Direction of north in the world x-y plane (rad, counter-clockwise from +x)."""
    sun_elevation: float
    """Sun elevation above the horizon (rad) at that time, latitude and day (generator.sampling.lights.sun_position)."""
    sun_azimuth: float
    """Direction towards the sun in the world x-y plane (rad, counter-clockwise from +x)."""
    air_density: float
    aerosol_density: float
    ozone_density: float
    strength: float
    """Multiplier of the sky's radiance (Background strength)."""


@dataclass(frozen=True)
class WorldSpec:
    color: Vec3
    """Background (world) emission colour, linear RGB, where there is no sky (night, or a windowless room)."""
    strength: float
    sky: SkySpec | None = None
    """Daylight sky (replaces color/strength as the background); None: the uniform background."""
