"""What every sampled scene gets: its render settings and its planned passes (``generator.spec.passes``)."""

from __future__ import annotations

import dataclasses

from generator.spec import RenderSpec, SceneSpec
from generator.spec.passes import plan_passes

__all__ = ["render_spec", "with_passes"]


def render_spec(settings, seed: int, width: int, height: int) -> RenderSpec:
    """RenderSpec from the definition's render settings; ``cycles_seed`` = seed mod (2**31 - 1)."""
    return RenderSpec(
        width=width,
        height=height,
        samples=settings.samples,
        denoise=settings.denoise,
        max_bounces=settings.max_bounces,
        label_samples=settings.label_samples,
        cycles_seed=seed % (2**31 - 1),
    )


def with_passes(spec: SceneSpec) -> SceneSpec:
    """The spec with ``passes`` and ``implied`` filled in by the pass planner."""
    plan = plan_passes(spec)
    return dataclasses.replace(spec, passes=tuple(plan.passes), implied=plan.implied)
