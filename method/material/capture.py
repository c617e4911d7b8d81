"""Capture-like input images of a flat swatch (Deschaintre et al. 2019, the multi-image inputs the thesis adopts).

A capture of V views of one swatch (maps of DESIGN.md, the swatch spanning [−1, 1]² on z = 0, x along
columns, y along rows; :mod:`method.material.lightview`):

- **view 0 — the flash shot**: a near-frontal camera at ``(u, ·)`` with u ~ U(−flash_jitter, flash_jitter)²
  and height ``view_distance``, and a point light *beside* it: the camera's position plus ``flash_offset`` in
  the xy-plane at a uniform azimuth (a phone's flash next to its lens);
- **views 1 … V−1**: a camera on the hemisphere at ``view_distance`` and its own point light on the
  hemisphere at ``light_distance``, directions independent, from the published direction sampler
  (``r1 ~ U(0.001, direction_r1_max)``, ``z = √(1 − r1)``);
- each pixel is shaded with the BRDF of DESIGN.md (thesis eq. 14; :func:`method.material.brdf.brdf`) with its
  own vectors towards the camera and the light, and **1/d² falloff** from the light:
  ``L = I · f · max(N·l, 0) / d²``, ``I = π · view_distance² · exposure`` (so a white Lambertian swatch lit head-on
  from the camera's distance renders ``exposure``), times a **white balance** gain per channel;
- **exposure** per view ~ exp(N(log exposure_median, exposure_log_sd)), **white balance** per view and channel ~
  |N(1, white_balance_sd)|, **sensor noise** N(0, σ²) per pixel with σ ~ exp(N(log noise_median, noise_log_sd))
  per capture (published: σ = exp(N(log 0.005, 0.3)), white balance sd 0.03, auto-exposure log-sd 0.4);
- then, in this order: **clip** to [0, 1], **gamma** ``x^(1/gamma)`` (2.2), **quantise** to ``bits`` (8):
  ``round(x · 255) / 255``.

The images are rendered in the swatch's own pixel grid (the material frame, as the published renderer does:
no perspective warp; the view direction of each pixel is what changes). All randomness comes from the one
``torch.Generator`` passed in (drawn in float64 on its device, as :mod:`method.material.lightview`). The
:class:`CaptureConfig` is frozen, shared by training and scoring and recorded with the results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from method.material import numerics as nm
from method.material.brdf import brdf
from method.material.lightview import flat_positions
from method.material.render_flat import MAP_KEYS, channels_last, check_maps


@dataclass(frozen=True)
class CaptureConfig:
    """How captures are simulated (module docstring). Defaults follow the published code where it has a value."""

    view_distance: float = 2.75
    """Camera distance to the swatch centre (swatch half-width 1; published viewDistance, ≈ 40° field of view)."""
    light_distance: float = 2.197
    """Distance of the hemisphere lights of views 1 … V−1 (published lightDistance)."""
    flash_jitter: float = 0.05
    """Half-width of the uniform xy offset of the flash shot's camera above the centre."""
    flash_offset: float = 0.1
    """Distance in the xy-plane between the flash and the camera of view 0."""
    direction_r1_max: float = 0.98
    """Published direction sampler for views 1 … V−1: r1 ~ U(0.001, 0.98), z = √(1 − r1) ≥ 0.14 (maxEps 0.02)."""
    exposure_median: float = 0.6
    """Median linear value of a white Lambertian lit head-on from the camera's distance."""
    exposure_log_sd: float = 0.4
    """Log-normal spread of the exposure per view (published auto-exposure: 0.4)."""
    white_balance_sd: float = 0.03
    """White balance gain per view and channel ~ |N(1, sd)| (published: 0.03)."""
    noise_median: float = 0.005
    """Median standard deviation of the additive Gaussian sensor noise (linear, before clipping)."""
    noise_log_sd: float = 0.3
    """Log-normal spread of the noise level per capture (published: 0.3)."""
    gamma: float = 2.2
    """Encoding gamma: x ↦ x^(1/gamma) after clipping."""
    bits: int = 8
    """Quantisation: round(x · (2^bits − 1)) / (2^bits − 1) after the gamma."""

    def __post_init__(self):
        if not (self.view_distance > 1 and self.light_distance > 1):
            raise ValueError(f"view_distance, light_distance: expected > 1 (outside the swatch), got "
                             f"{self.view_distance}, {self.light_distance}")
        if not (0 < self.direction_r1_max < 1) or self.bits < 1 or self.gamma <= 0:
            raise ValueError(f"direction_r1_max in (0, 1), bits ≥ 1, gamma > 0 expected, got {self.direction_r1_max}, "
                             f"{self.bits}, {self.gamma}")


@dataclass(frozen=True)
class CaptureSetup:
    """The random draws of B captures of V views (float64, on the generator's device)."""

    camera: torch.Tensor
    """(B, V, 3) camera positions (swatch frame)."""
    light: torch.Tensor
    """(B, V, 3) point-light positions."""
    exposure: torch.Tensor
    """(B, V, 1) exposure per view."""
    white_balance: torch.Tensor
    """(B, V, 3) white-balance gain per view and channel."""
    noise_sd: torch.Tensor
    """(B, 1) sensor-noise standard deviation per capture."""

    @property
    def views(self) -> int:
        return self.camera.shape[1]


def _rand(shape, generator):
    device = generator.device if generator is not None else torch.device("cpu")
    return torch.rand(shape, generator=generator, dtype=torch.float64, device=device)


def _randn(shape, generator):
    device = generator.device if generator is not None else torch.device("cpu")
    return torch.randn(shape, generator=generator, dtype=torch.float64, device=device)


def sample_setup(batch: int, views: int, generator: torch.Generator, config: CaptureConfig = CaptureConfig()
                 ) -> CaptureSetup:
    """Draw cameras, lights, exposures, white balances and noise levels of ``batch`` captures of ``views`` views.

    View 0 is the flash shot, views 1 … V−1 lie on the hemisphere (module docstring).
    """
    if views < 1:
        raise ValueError(f"views: expected at least 1, got {views}")
    c = config
    jitter = (2 * _rand((batch, 1, 2), generator) - 1) * c.flash_jitter
    cam0 = torch.cat([jitter, torch.full_like(jitter[..., :1], c.view_distance)], dim=-1)  # (B, 1, 3)
    phi = 2 * math.pi * _rand((batch, 1), generator)
    side = torch.stack([torch.cos(phi), torch.sin(phi), torch.zeros_like(phi)], dim=-1) * c.flash_offset
    light0 = cam0 + side
    r1_range = (nm.DIRECTION_Z_MIN, c.direction_r1_max)
    cams = _hemisphere(batch, views - 1, generator, r1_range) * c.view_distance  # (B, V−1, 3)
    lights = _hemisphere(batch, views - 1, generator, r1_range) * c.light_distance
    exposure = torch.exp(math.log(c.exposure_median) + c.exposure_log_sd * _randn((batch, views, 1), generator))
    wb = (1 + c.white_balance_sd * _randn((batch, views, 3), generator)).abs()
    noise = torch.exp(math.log(c.noise_median) + c.noise_log_sd * _randn((batch, 1), generator))
    return CaptureSetup(torch.cat([cam0, cams], 1), torch.cat([light0, lights], 1), exposure, wb, noise)


def _hemisphere(batch: int, n: int, generator, r1_range: tuple[float, float]) -> torch.Tensor:
    """The published direction sampler with r1 ~ U(r1_range): r = √r1, φ ~ U(0, 2π), z = √(1 − r1); (B, n, 3)."""
    lo, hi = r1_range
    u = _rand((batch, n, 2), generator)
    r1 = lo + (hi - lo) * u[..., 0]
    r, phi = torch.sqrt(r1), 2 * math.pi * u[..., 1]
    return torch.stack([r * torch.cos(phi), r * torch.sin(phi), torch.sqrt(1.0 - r1)], dim=-1)


def render_linear(maps: dict[str, torch.Tensor], setup: CaptureSetup, config: CaptureConfig = CaptureConfig(),
                  surface: torch.Tensor | None = None) -> torch.Tensor:
    """Linear images ``I · f · max(N·l, 0) / d² · white_balance`` of the maps (B, C, H, W): (B, V, 3, H, W).

    Before noise, clipping, gamma and quantisation (:func:`encode`); in the maps' dtype and device. ``surface``:
    the pixels' positions, (H, W, 3) or per sample (B, H, W, 3) (e.g. a crop's
    :func:`method.material.lightview.window_positions`); None: the maps span [−1, 1]² (:func:`flat_positions`).
    """
    check_maps(maps, "maps")
    missing = [k for k in MAP_KEYS if k not in maps]
    if missing:
        raise ValueError(f"maps: a capture renders all of {MAP_KEYS}; missing {missing}")
    x = maps["diffuse"]
    B, _, H, W = x.shape
    if setup.camera.shape[0] != B:
        raise ValueError(f"setup: drawn for {setup.camera.shape[0]} captures, maps hold {B}")
    out = dict(dtype=x.dtype, device=x.device)
    if surface is None:
        surface = flat_positions(H, W, **out)  # (H, W, 3)
    surface = surface.to(**out)
    surface = surface[:, None] if surface.dim() == 4 else surface  # (B, 1, H, W, 3) or (H, W, 3)
    cam = setup.camera.to(**out)[:, :, None, None]  # (B, V, 1, 1, 3)
    lpos = setup.light.to(**out)[:, :, None, None]
    to_light = lpos - surface  # (B, V, H, W, 3)
    view = cam - surface
    d2 = (to_light * to_light).sum(-1, keepdim=True)  # (B, V, H, W, 1), ≥ (distance − 1)² > 0
    m = {k: channels_last(maps[k]) for k in MAP_KEYS}  # (B, 1, H, W, C)
    f = brdf(m["normal"], m["diffuse"], m["roughness"], m["specular"], to_light, view)  # (B, V, H, W, 3)
    cos = nm.clamped_dot(nm.safe_normalize(m["normal"]), nm.safe_normalize(to_light))
    intensity = math.pi * config.view_distance**2 * setup.exposure.to(**out)  # (B, V, 1)
    gain = (intensity * setup.white_balance.to(**out))[:, :, None, None]  # (B, V, 1, 1, 3)
    return (gain * f * cos / d2).permute(0, 1, 4, 2, 3)  # (B, V, 3, H, W)


def encode(linear: torch.Tensor, setup: CaptureSetup, generator: torch.Generator,
           config: CaptureConfig = CaptureConfig()) -> torch.Tensor:
    """Sensor noise, then clip to [0, 1], gamma ``x^(1/gamma)``, quantise to ``bits``: (B, V, 3, H, W) → same.

    The noise is drawn from ``generator`` (float64, cast to ``linear``'s dtype).
    """
    levels = 2**config.bits - 1
    device = generator.device if generator is not None else torch.device("cpu")
    noise = torch.randn(linear.shape, generator=generator, dtype=torch.float64, device=device)
    noise = (noise * setup.noise_sd.view(-1, *([1] * (linear.dim() - 1)))).to(linear)
    x = (linear + noise).clamp(0.0, 1.0)
    return torch.round(x ** (1.0 / config.gamma) * levels) / levels


def capture(maps: dict[str, torch.Tensor], views: int, generator: torch.Generator,
            config: CaptureConfig = CaptureConfig(), surface: torch.Tensor | None = None) -> torch.Tensor:
    """``views`` capture-like images of each swatch: (B, views, 3, H, W), 8-bit levels in [0, 1] (gamma-encoded).
    ``surface``: the pixels' positions (:func:`render_linear`; None: the maps span [−1, 1]²).

    Example:
        >>> maps = {"normal": torch.tensor([0.0, 0.0, 1.0]).view(1, 3, 1, 1).expand(1, 3, 4, 4),
        ...         "diffuse": torch.full((1, 3, 4, 4), 0.5), "roughness": torch.full((1, 1, 4, 4), 0.5),
        ...         "specular": torch.full((1, 3, 4, 4), 0.04)}
        >>> img = capture(maps, 3, torch.Generator().manual_seed(0))
        >>> img.shape, bool(((img * 255).round() == img * 255).all())
        (torch.Size([1, 3, 3, 4, 4]), True)
    """
    B = maps["diffuse"].shape[0]
    setup = sample_setup(B, views, generator, config)
    return encode(render_linear(maps, setup, config, surface), setup, generator, config)
