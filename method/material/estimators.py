"""Monte-Carlo estimates of a rendering loss's expectation over light/view configurations.

L_R and L_DR with n renders are n-sample Monte-Carlo estimates of E_{l,v}[L(l, v)] (thesis §4.3).
:func:`monte_carlo_expectation` evaluates a loss in chunks of configurations and reports the mean
and its standard error by batch means (the chunks are independent, identically distributed), so
tests and the loss_estimators benchmark can compare L_IR's closed form against E[L_DR].
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class MCEstimate:
    """Mean of ``n`` samples and its standard error (batch means over ``chunks`` chunks)."""

    mean: float
    stderr: float
    n: int
    chunks: int


def monte_carlo_expectation(
    loss_fn: Callable[..., torch.Tensor],
    pred: dict[str, torch.Tensor],
    target: dict[str, torch.Tensor],
    n: int,
    generator: torch.Generator,
    *,
    chunk: int = 16,
    scheme: str = "hemisphere",
) -> MCEstimate:
    """Estimate E_{l,v}[loss] with ``n`` configurations drawn in chunks of ``chunk`` (no gradient).

    Args:
        loss_fn: ``rendering_loss`` or ``disentangled_rendering_loss`` (called as
            ``loss_fn(pred, target, n_renders=chunk, generator=generator, scheme=scheme)``).
        pred, target: dicts of maps (B, C, H, W).
        n: total configurations, rounded up to a multiple of ``chunk``; at least 2 chunks.
        generator: seeded source of the configurations.
        scheme: "hemisphere" (light and view uniform over the hemisphere, the expectation of
            thesis eq. 16) or "published".
    Returns:
        :class:`MCEstimate`.
    """
    chunks = max(2, math.ceil(n / chunk))
    with torch.no_grad():
        values = torch.stack(
            [loss_fn(pred, target, n_renders=chunk, generator=generator, scheme=scheme).double() for _ in range(chunks)]
        )
    return MCEstimate(
        mean=values.mean().item(),
        stderr=(values.std(unbiased=True) / math.sqrt(chunks)).item(),
        n=chunks * chunk,
        chunks=chunks,
    )
