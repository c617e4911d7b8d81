"""Every clamp, epsilon and rendering convention of method.material, in one place, with its reason.

The BRDF (thesis eq. 14), the renderers and the losses import these names; nothing in
method.material writes a bare epsilon elsewhere (the loss conventions keep theirs in
:mod:`method.material.conventions`). Each constant states why it has its value and what
it guards against; tests/method/material/test_numerics_extremes.py exercises all of them over
:func:`extreme_grid`.

Conventions of the BRDF and of the input renderers (the losses' conventions, which differ between the
thesis and the published code, live in :mod:`method.material.conventions`):

- **Diffuse term** of the BRDF ``D / π`` (thesis eq. 13/14, DESIGN.md; :data:`DIFFUSE_MODEL`).
- **Rendering of one light** (:func:`method.material.brdf.radiance`, :mod:`method.material.render_flat`):
  radiance ``= LIGHT_INTENSITY · f · max(N·l, 0)``, no distance falloff, with ``LIGHT_INTENSITY = π`` so
  that a white Lambertian surface lit head-on renders 1. Capture-like inputs with 1/d² falloff:
  :mod:`method.material.capture`.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import torch

from dataformat.channels import MAP_NAMES

DIFFUSE_MODEL = "D/pi"
"""Diffuse term of the BRDF: ``D/π`` (thesis eq. 13). (The deschaintre loss convention renders ``D(1−S)/π``.)"""

LIGHT_INTENSITY = math.pi
"""Radiance scale of one light: ``L = π · f · max(N·l, 0)``; white Lambertian lit head-on renders 1."""

NORM_EPS = 1e-8
"""Floor on a vector's length when normalising. ``l = −v`` makes ``h = l + v = 0`` (0/0) and
a zero normal is possible in predictions; below the floor the vector is divided by 1e-8 instead,
so h = 0 stays 0 and the normalisation's gradient is bounded by 1/NORM_EPS = 1e8 (finite in
float32). Implemented on the squared norm (``sqrt(max(|x|², NORM_EPS²))``) so that the gradient of
the norm at 0 is 0, not 0/0. Any real direction (unit, or a light position metres away) is ≫ 1e-8."""

ROUGHNESS_MIN = 1e-3
"""Roughness floor inside the BRDF (published renderer: ``max(R, 0.001)``). At R = 0 the GGX is
0/0 at N·h = 1 and the Smith terms are 1/0 at grazing angles. At R = 1e-3 the peak
1/(πR⁴) = 3.2e11 and the worst value 0.25·D/k² ≈ 3e23 stay finite in float32 (max 3.4e38),
and R⁸ = 1e-24 stays a normal float32 (min 1.2e-38). Roughness below the floor renders as the floor."""

IR_ROUGHNESS_MIN = 1e-2
"""Roughness floor of L_IR's ``2|1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴|`` (eq. 22), applied to prediction
and ground truth alike. ``1/R²`` is a loss *value* that goes straight to the optimiser, and its
gradient is ``4/R³`` (DESIGN.md): the floor caps them at 1e4 and 4e6 per pixel (at 1e-3 they would
be 1e6 and 4e9, and a single near-zero pixel would dominate a batch mean). Differences below
R = 0.01 (near-mirror) are not seen by this term."""

SPECULAR_MIN = 1e-3
"""Floor of S inside L_IR's ``|log S − log Ŝ|`` (prediction and ground truth): log 0 = −∞ and
``d log S/dS = 1/S`` is 1e45 = inf in float32 at S = 1e-45. 1e-3 is below any dielectric's F0
(water 0.02, common dielectrics 0.04), and bounds the gradient at 1e3."""

DOT_MIN = 0.0
"""Dot products N·l, N·v, N·h and v·h are clamped at 0 before the simplified (Smith-Schlick) form,
which has a pole at ``N·l = −k/(1−k)`` for back-facing directions."""

DIRECTION_Z_MIN = 0.001
"""Published direction sampler (Deschaintre et al. 2018): ``r1 ~ U(0.001, 0.95)``, r = √r1,
z = √(1 − r1); the 0.95 bound keeps z ≥ 0.22 (no grazing renders), 0.001 avoids the pole."""

DIRECTION_R1_MAX = 0.95
"""Upper bound of r1 in the published direction sampler (see :data:`DIRECTION_Z_MIN`)."""


def safe_norm(x: torch.Tensor, dim: int = -1, keepdim: bool = True) -> torch.Tensor:
    """Euclidean norm with a floor: ``sqrt(max(|x|², NORM_EPS²))``; finite gradient at x = 0 (it is 0).

    Args:
        x: vectors (..., 3).
    Returns:
        (..., 1) with keepdim.
    """
    sq = (x * x).sum(dim=dim, keepdim=keepdim)
    return torch.sqrt(sq.clamp_min(NORM_EPS * NORM_EPS))


def safe_normalize(x: torch.Tensor, dim: int = -1) -> torch.Tensor:
    """``x / max(|x|, NORM_EPS)``: unit vectors; a zero vector stays zero (see :data:`NORM_EPS`).

    Example:
        >>> safe_normalize(torch.tensor([[3.0, 0.0, 4.0], [0.0, 0.0, 0.0]]))
        tensor([[0.6000, 0.0000, 0.8000],
                [0.0000, 0.0000, 0.0000]])
    """
    return x / safe_norm(x, dim=dim, keepdim=True)


def clamped_dot(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``max(a·b, DOT_MIN)`` over the last dim, broadcasting: (..., 3), (..., 3) -> (..., 1)."""
    return (a * b).sum(dim=-1, keepdim=True).clamp_min(DOT_MIN)


def sin2_between(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``1 − (a·b)²`` for unit vectors, formed stably as ``|a × b|²`` (..., 1).

    ``1 − (N·h)²`` by subtraction loses every digit near the GGX peak (N·h → 1): in float32 the
    result is 0 or a multiple of 6e-8 while ``R⁴`` is 1e-12 at R = 1e-3 (DESIGN.md numerics). The
    cross product's components are formed without that cancellation. Clamped to ≤ 1 (rounding).
    """
    ax, ay, az = a.unbind(-1)
    bx, by, bz = b.unbind(-1)
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return (cx * cx + cy * cy + cz * cz).unsqueeze(-1).clamp_max(1.0)


# --------------------------------------------------------------------------------------------
# The stiff/extreme grid (tests and the stability benchmark track count non-finite values over it)

EXTREME_ROUGHNESS = (0.0, 1e-7, 1e-3, 0.013, 0.1, 1.0)
EXTREME_SPECULAR = (0.0, 1e-45, 0.04, 1.0)
EXTREME_N_DOT_L = (-1e-3, 0.0, 1e-7, 1.0)
EXTREME_N_DOT_V = (0.0, 0.5)
EXTREME_NORMAL_SCALE = (1.0, 1e-3, 7.0)
"""Normal lengths: unit, short and long (normals are normalised inside the BRDF)."""
HALF_VECTOR_MIN = 1e-4
"""Smallest ``|l̂ + v̂|`` of a grid row marked ``defined``. Below it the row is ``l = −v`` to float32
precision: rounding the unit directions to float32 moves ``l̂ + v̂`` by about
:data:`method.material.float32_error.FLOAT32_COS_ERR` (2.4e-7), which turns ``h = (l̂ + v̂)/|l̂ + v̂|`` by up to
2.4e-7/|l̂ + v̂| rad; at the floor that is 2.4e-3 rad
(and the h term of :func:`method.material.float32_error.value_rtol` is 2.4e-3). At ``|l̂ + v̂| = 1e-7`` (N·l = 1e-7,
N·v = 0 on opposite azimuths) it would be 2.4 rad: h is not determined by the float32 inputs."""


@dataclass(frozen=True)
class ExtremeGrid:
    """BRDF inputs at the extremes, one row per case (M rows); vectors point away from the surface.

    Fields: ``normal`` (M,3) (non-unit lengths included), ``diffuse`` (M,3), ``roughness`` (M,1),
    ``specular`` (M,3), ``light`` (M,3), ``view`` (M,3), ``labels`` (M strings naming the case),
    ``defined`` (M,) bool: False where the BRDF is not defined as a function of its inputs
    (``l = −v``: h = 0/0; a zero normal) or not determined by them in float32
    (``|l̂ + v̂| < HALF_VECTOR_MIN``, see :data:`HALF_VECTOR_MIN`); R below :data:`ROUGHNESS_MIN`
    is defined, it renders as the floor. Every defined row has ``|l̂ + v̂| ≥ HALF_VECTOR_MIN``.
    """

    normal: torch.Tensor
    diffuse: torch.Tensor
    roughness: torch.Tensor
    specular: torch.Tensor
    light: torch.Tensor
    view: torch.Tensor
    labels: tuple[str, ...]
    defined: torch.Tensor

    def __len__(self) -> int:
        return len(self.labels)

    def as_maps(self) -> dict[str, torch.Tensor]:
        """The material as flat maps {"normal": (1,3,1,M), "diffuse", "roughness" (1,1,1,M), "specular"}."""
        return {
            k: getattr(self, k).t().reshape(1, -1, 1, len(self))  # (1, C, 1, M)
            for k in MAP_NAMES
        }


def _direction(cos_to_z: float, azimuth: float) -> tuple[float, float, float]:
    c = max(-1.0, min(1.0, cos_to_z))
    s = math.sqrt(max(0.0, 1.0 - c * c))
    return (s * math.cos(azimuth), s * math.sin(azimuth), c)


def _half_vector_ok(l: tuple[float, ...], v: tuple[float, ...]) -> bool:
    """``|l̂ + v̂| ≥ HALF_VECTOR_MIN`` for unit l, v (float64): h is determined (see :data:`HALF_VECTOR_MIN`)."""
    return math.dist(l, tuple(-x for x in v)) >= HALF_VECTOR_MIN


def extreme_grid(dtype: torch.dtype = torch.float32, device: torch.device | str = "cpu") -> ExtremeGrid:
    """The stiff/extreme grid, built in float64 and cast to ``dtype``.

    The product of roughness ∈ {0, 1e-7, 1e-3, 0.013, 0.1, 1}, specular ∈ {0, 1e-45, 0.04, 1},
    N·l ∈ {−1e-3, 0, 1e-7, 1}, N·v ∈ {0, 0.5}, view azimuth ∈ {mirror side (π), π/2} and normal
    length ∈ {1, 1e-3, 7}, with the normal along +z (tilted by 0.3 rad for odd rows so that the
    frame is not axis-aligned), plus special rows for every roughness and specular: ``l = −v``
    (grazing, head-on with the light below, and oblique with N·l = −0.5), light below the horizon
    (N·l = −0.5, N·v = 0.5, azimuths π/2 apart: |l̂ + v̂| = √1.5, not antiparallel), the GGX peak
    (l = v = N, and mirror pair N·l = N·v = 0.5) and a zero-length normal. Diffuse alternates 0 and 1.
    Rows with ``l = −v`` exactly, or to float32 precision (``|l̂ + v̂| < HALF_VECTOR_MIN``, e.g.
    N·l = 1e-7, N·v = 0 on opposite azimuths), and zero normals are marked undefined.
    Note that 1e-45 is a float32 subnormal (and 0 in formats without subnormals).

    Returns:
        :class:`ExtremeGrid` with M rows on ``device`` in ``dtype``.
    """
    rows: list[tuple] = []
    labels: list[str] = []
    defined: list[bool] = []
    idx = 0
    for r, s, nl, nv, az, scale in itertools.product(
        EXTREME_ROUGHNESS, EXTREME_SPECULAR, EXTREME_N_DOT_L, EXTREME_N_DOT_V, (math.pi, math.pi / 2),
        EXTREME_NORMAL_SCALE,
    ):
        lv, vv = _direction(nl, 0.0), _direction(nv, az)
        rows.append((scale, r, s, lv, vv, idx % 2))
        labels.append(f"R={r:g} S={s:g} N.l={nl:g} N.v={nv:g} az={az:.3g} |N|={scale:g}")
        # nl = nv = 0 on opposite azimuths is l = -v exactly (h = 0/0); nl = 1e-7 there is l = -v to float32
        defined.append(_half_vector_ok(lv, vv))
        idx += 1
    specials = {
        "l=-v grazing": ((1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
        "l=-v head-on (light below)": ((0.0, 0.0, -1.0), (0.0, 0.0, 1.0)),
        "l=-v oblique (light below, N.l=-0.5)": (_direction(-0.5, 0.0), _direction(0.5, math.pi)),
        "light below horizon": (_direction(-0.5, 0.0), _direction(0.5, math.pi / 2)),
        "peak l=v=N": ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),
        "peak mirror N.l=N.v=0.5": (_direction(0.5, 0.0), _direction(0.5, math.pi)),
    }
    for r, s in itertools.product(EXTREME_ROUGHNESS, EXTREME_SPECULAR):
        for name, (lv, vv) in specials.items():
            rows.append((1.0, r, s, lv, vv, idx % 2))
            labels.append(f"R={r:g} S={s:g} {name}")
            defined.append(_half_vector_ok(lv, vv))
            idx += 1
        rows.append((0.0, r, s, _direction(0.5, 0.0), _direction(0.5, math.pi), idx % 2))
        labels.append(f"R={r:g} S={s:g} zero normal")
        defined.append(False)
        idx += 1

    f64 = dict(dtype=torch.float64)
    scale = torch.tensor([row[0] for row in rows], **f64)[:, None]
    # tilt the frame of odd rows about the x axis by 0.3 rad (normal, light and view together)
    tilt = torch.tensor([0.3 if i % 2 else 0.0 for i in range(len(rows))], **f64)
    c, sn = torch.cos(tilt), torch.sin(tilt)
    zeros, ones = torch.zeros_like(c), torch.ones_like(c)
    rot = torch.stack(
        [torch.stack([ones, zeros, zeros], -1), torch.stack([zeros, c, -sn], -1), torch.stack([zeros, sn, c], -1)],
        dim=-2,
    )  # (M, 3, 3)
    z = torch.tensor([0.0, 0.0, 1.0], **f64).expand(len(rows), 3)
    light = torch.tensor([row[3] for row in rows], **f64)
    view = torch.tensor([row[4] for row in rows], **f64)
    normal = torch.einsum("mij,mj->mi", rot, z) * scale
    light = torch.einsum("mij,mj->mi", rot, light)
    view = torch.einsum("mij,mj->mi", rot, view)
    diffuse = torch.tensor([float(row[5]) for row in rows], **f64)[:, None].expand(-1, 3) * torch.tensor(
        [1.0, 0.5, 0.25], **f64
    )
    roughness = torch.tensor([row[1] for row in rows], **f64)[:, None]
    specular = torch.tensor([row[2] for row in rows], **f64)[:, None].expand(-1, 3)
    out = dict(dtype=dtype, device=device)
    return ExtremeGrid(
        normal=normal.to(**out),
        diffuse=diffuse.to(**out).contiguous(),
        roughness=roughness.to(**out),
        specular=specular.to(**out).contiguous(),
        light=light.to(**out),
        view=view.to(**out),
        labels=tuple(labels),
        defined=torch.tensor(defined, device=device),
    )
