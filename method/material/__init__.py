"""Material recovery (thesis ch. 4–5): the BRDF of eq. 14, flat and point renderers, and the losses.

Clamps, epsilons and conventions live in :mod:`method.material.numerics`.
"""

from method.material.brdf import brdf, radiance
from method.material.capture import CaptureConfig, CaptureSetup, capture
from method.material.conventions import CONVENTIONS, DEFAULT_CONVENTION, LossConvention, get_convention
from method.material.direct import DirectConfig, DirectResult, optimise_maps, render_error
from method.material.estimators import MCEstimate, monte_carlo_expectation
from method.material.landscape import loss_per_swatch, regional_minima, specular_roughness_landscape
from method.material.lightview import LightView, sample_flat_lightview, sample_point_lightview
from method.material.losses import (
    disentangled_reflection_loss,
    disentangled_rendering_loss,
    integrated_reflection_loss,
    integrated_rendering_loss,
    map_l1_loss,
    mixed_rendering_loss,
    reflection_loss,
    rendering_loss,
)
from method.material.numerics import extreme_grid
from method.material.render_flat import render_flat
from method.material.render_points import render_points

__all__ = [
    "CaptureConfig",
    "CaptureSetup",
    "capture",
    "CONVENTIONS",
    "DEFAULT_CONVENTION",
    "LossConvention",
    "get_convention",
    "DirectConfig",
    "DirectResult",
    "optimise_maps",
    "render_error",
    "loss_per_swatch",
    "regional_minima",
    "specular_roughness_landscape",
    "mixed_rendering_loss",
    "LightView",
    "MCEstimate",
    "brdf",
    "disentangled_reflection_loss",
    "disentangled_rendering_loss",
    "extreme_grid",
    "integrated_reflection_loss",
    "integrated_rendering_loss",
    "map_l1_loss",
    "monte_carlo_expectation",
    "radiance",
    "reflection_loss",
    "render_flat",
    "render_points",
    "rendering_loss",
    "sample_flat_lightview",
    "sample_point_lightview",
]
