"""The two loss conventions of the material losses, in one place, behind one named switch.

Every rendering loss (L_R, L_DR, the reflection losses) and the map L1 take ``convention=`` (a name of
:data:`CONVENTIONS`); the default is :data:`DEFAULT_CONVENTION`. L_IR (eq. 22) is a closed form of the
maps and has no convention. What differs:

======================  ==========================================  ==============================================
                        ``thesis`` (eqs. 4–5, 14 as printed)         ``deschaintre`` (their published L_R code)
======================  ==========================================  ==============================================
compared quantity       the BRDF value f of eq. 14 (no cosine, no    radiance ``1.5 π · f · max(N·l, 0) / max(l̂·n_g,
                        light)                                       0.001)`` (lampIntensity 1.5, lampFactor π, the
                                                                     division by the light's cosine to the geometric
                                                                     normal n_g "compensating the cosine
                                                                     distribution"); n_g = +z for swatches, the
                                                                     point's own normal for point clouds
diffuse term of f       ``D/π`` (eq. 13)                             ``D (1 − S)/π``
comparison              plain L1 ``|x̂ − x|``                         L1 of ``log(x + 0.1)`` (epsilonRender)
L_DR's diffuse term     ``|D − D̂|/π``: independent of light and      rendered like the other terms
                        view (the thesis's note under eq. 5)
map L1 (row ``L1``)     Σ over maps of mean ``|x̂ − x|``               mean ``|N̂ − N|`` + mean ``|log(D̂+0.01) −
                                                                     log(D+0.01)|`` + 2 · mean ``|R̂ − R|`` (their
                                                                     roughness lives in [−1, 1]) + the same log form
                                                                     for S (epsilonL1 = 0.01)
mixed loss (``L_R+L1``) L_R + 0.1 · L1                               L_R + 0.1 · L1 (their ``mixed``, lossL1Factor)
======================  ==========================================  ==============================================

Facts of the published code (Deschaintre et al. 2019, multi-image network, ``renderer.py`` and
``losses.py``): ``tf_diffuse = diffuse * (1 - specular) / pi``; loss renderings use ``lampIntensity =
1.5``, ``lampFactor = lampIntensity * pi``, ``result * NdotL / max(wi_z, 0.001)``;
``l1(log(x + 0.1), log(y + 0.1))`` on the renderings; ``mixed = render + 0.1 * l1Loss`` with
``l1Loss`` = normals plain, diffuse and specular as ``log(x + 0.01)``, roughness plain in [−1, 1].
The light/view configurations are the same for both conventions (:mod:`method.material.lightview`).
The input images a network sees are a separate matter (:mod:`method.material.capture`), rendered with
the BRDF of DESIGN.md whichever loss convention trains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

COSINE_FLOOR = 1e-3
"""Floor of the light's cosine to the geometric normal in the deschaintre division (their ``max(wi_z, 0.001)``)."""


@dataclass(frozen=True)
class LossConvention:
    """One convention of the rendering losses (see the module docstring's table)."""

    name: str
    quantity: str
    """"brdf" (f of eq. 14) or "radiance" (``light_intensity · π · f · N·l``, optionally cosine-compensated)."""
    diffuse_model: str
    """"D/pi" or "D(1-S)/pi"."""
    light_intensity: float
    """Radiance scale before the factor π (deschaintre lampIntensity = 1.5); unused for "brdf"."""
    cosine_compensation: bool
    """Divide the radiance by ``max(l̂·n_g, COSINE_FLOOR)`` (deschaintre)."""
    log_eps: float | None
    """Compare ``log(x + log_eps)``; None compares x itself (plain L1)."""
    map_l1_log_eps: float | None
    """Map L1 on ``log(x + eps)`` of diffuse and specular; None: plain."""
    map_l1_roughness_scale: float
    """Weight of the roughness term of the map L1 (2: the published roughness lives in [−1, 1])."""
    mixed_l1_weight: float = 0.1
    """``L_R+L1`` = L_R + mixed_l1_weight · L1."""

    @property
    def is_log(self) -> bool:
        return self.log_eps is not None

    def transform(self, x: torch.Tensor) -> torch.Tensor:
        """The quantity as compared: ``log(x + log_eps)`` or x."""
        return torch.log(x + self.log_eps) if self.log_eps is not None else x

    def diffuse_f(self, diffuse: torch.Tensor, specular: torch.Tensor) -> torch.Tensor:
        """The diffuse part of f: ``D/π`` or ``D (1 − S)/π``, (..., 3)."""
        if self.diffuse_model == "D/pi":
            return diffuse / math.pi
        return diffuse * (1.0 - specular) / math.pi

    def scale(self, light_unit: torch.Tensor, geometric_normal: torch.Tensor | None, dim: int = -1) -> torch.Tensor:
        """The per-configuration factor c with quantity = c · f · max(N·l, 0) (radiance) or None-like 1 (brdf).

        Args:
            light_unit: unit light directions (..., 3, ...) with the vector along ``dim``.
            geometric_normal: n_g broadcastable to ``light_unit`` (None: +z, a flat swatch).
        Returns:
            c with ``dim`` of size 1; ``light_intensity · π`` (/ max(l̂·n_g, COSINE_FLOOR) when compensated).
        """
        c = self.light_intensity * math.pi
        if not self.cosine_compensation:
            return torch.full_like(light_unit.narrow(dim, 0, 1), c)
        if geometric_normal is None:
            cos = light_unit.narrow(dim, 2, 1)
        else:
            cos = (light_unit * geometric_normal).sum(dim, keepdim=True)
        return c / cos.clamp_min(COSINE_FLOOR)


CONVENTIONS = {
    "thesis": LossConvention(name="thesis", quantity="brdf", diffuse_model="D/pi", light_intensity=1.0,
                             cosine_compensation=False, log_eps=None, map_l1_log_eps=None, map_l1_roughness_scale=1.0),
    "deschaintre": LossConvention(name="deschaintre", quantity="radiance", diffuse_model="D(1-S)/pi",
                                  light_intensity=1.5, cosine_compensation=True, log_eps=0.1, map_l1_log_eps=0.01,
                                  map_l1_roughness_scale=2.0),
}
DEFAULT_CONVENTION = "deschaintre"
"""The convention of the losses when none is named (what the materials track trains with unless told)."""


def get_convention(name: str | LossConvention) -> LossConvention:
    """The :class:`LossConvention` named ``name`` (a convention object passes through)."""
    if isinstance(name, LossConvention):
        return name
    if name not in CONVENTIONS:
        raise ValueError(f"convention: expected one of {sorted(CONVENTIONS)}, got {name!r}")
    return CONVENTIONS[name]
