"""Render flat swatches (maps on the plane z = 0) under n light/view configurations.

Maps follow DESIGN.md: ``{"normal": (B,3,H,W), "diffuse": (B,3,H,W), "roughness": (B,1,H,W),
"specular": (B,3,H,W)}``, normals in the swatch frame (x along columns, y along rows, z out of the
surface). Configurations come from :func:`method.material.lightview.sample_flat_lightview`.
Convention (method.material.numerics): radiance = π · f · max(N·l, 0), no distance falloff.
"""

from __future__ import annotations

import torch

from dataformat.channels import MAP_CHANNELS, MAP_NAMES
from method._check import check_shape
from method.material.brdf import radiance
from method.material.lightview import LightView

MAP_KEYS = MAP_NAMES
"""The four SVBRDF maps of a flat swatch (dataformat.channels, the one place), with MAP_CHANNELS their channel
counts (losses, renderers, networks)."""


def channels_last(x: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) -> (B, 1, H, W, C) view (the 1 broadcasts over the n configurations)."""
    return x.permute(0, 2, 3, 1)[:, None]


def check_maps(maps: dict[str, torch.Tensor], name: str) -> None:
    """One shape check per map of a flat-swatch dict (keys of MAP_KEYS only)."""
    for key, x in maps.items():
        if key not in MAP_CHANNELS:
            raise ValueError(f"{name}: unknown map {key!r}; expected keys among {MAP_KEYS}")
        check_shape(x, f"B {MAP_CHANNELS[key]} H W", f"{name}[{key!r}]")


def render_flat(maps: dict[str, torch.Tensor], lightview: LightView) -> torch.Tensor:
    """Radiance of the swatch under each configuration.

    Args:
        maps: all four maps (B, C, H, W) (see module docstring).
        lightview: ``light``, ``view`` (B, n, H, W, 3), e.g. from ``sample_flat_lightview``.

    Returns:
        (B, n, 3, H, W) linear radiance, ≥ 0.

    Example:
        >>> from method.material.lightview import sample_flat_lightview
        >>> maps = {"normal": torch.tensor([0.0, 0.0, 1.0]).view(1, 3, 1, 1).expand(1, 3, 4, 4),
        ...         "diffuse": torch.ones(1, 3, 4, 4), "roughness": torch.ones(1, 1, 4, 4),
        ...         "specular": torch.zeros(1, 3, 4, 4)}
        >>> lv = sample_flat_lightview(1, 4, 4, n=9, generator=torch.Generator().manual_seed(0))
        >>> render_flat(maps, lv).shape
        torch.Size([1, 9, 3, 4, 4])
    """
    missing = [k for k in MAP_KEYS if k not in maps]
    if missing:
        raise ValueError(f"maps: rendering needs all of {MAP_KEYS}; missing {missing}")
    check_maps(maps, "maps")
    m = {k: channels_last(maps[k]) for k in MAP_KEYS}  # (B, 1, H, W, C)
    out = radiance(m["normal"], m["diffuse"], m["roughness"], m["specular"], lightview.light, lightview.view)
    return out.permute(0, 1, 4, 2, 3)  # (B, n, 3, H, W)
