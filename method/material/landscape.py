"""Loss landscapes over specular × roughness (thesis §4.3, Fig. 27) and the regional minima of a sampled grid.

A homogeneous material (one normal, diffuse, grey specular S* and roughness R*, the same at every pixel of a small
swatch) is the truth; the prediction keeps its normal and diffuse and takes every (S, R) of a grid. Each grid point
is one batch element, scored by :func:`loss_per_swatch` under one fixed set of light/view configurations shared by
the whole grid (for L_R and L_DR; L_IR is a closed form without configurations). :func:`regional_minima` then finds
the grid's local minima.

**Regional minimum** (the rule :func:`regional_minima` counts): a connected set (8-neighbourhood) of grid cells of
equal value whose neighbours outside the set are all strictly greater; cells on the grid's border compare with the
neighbours they have (a minimum on the border of the searched box counts). A plateau counts once. Values are compared
exactly (float64): the count is that of the sampled grid, at its resolution.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from method.material.conventions import DEFAULT_CONVENTION, get_convention
from method.material.lightview import LightView

Maps = dict[str, torch.Tensor]
LANDSCAPE_LOSSES = ("L_R", "L_DR", "L_IR")


def loss_per_swatch(loss: str, pred: Maps, target: Maps, lightview: LightView | None = None, *,
                    convention: str = DEFAULT_CONVENTION) -> torch.Tensor:
    """The value of ``loss`` for each batch element on its own (no gradient).

    The same terms and means as :func:`method.material.losses.rendering_loss` (``"L_R"``),
    :func:`~method.material.losses.disentangled_rendering_loss` (``"L_DR"``, its autograd path) and
    :func:`~method.material.losses.integrated_rendering_loss` (``"L_IR"``), each mean taken per element instead of
    over the batch: element b's value is the scalar loss of the batch ``{k: v[b:b+1]}``.

    Args:
        loss: one of LANDSCAPE_LOSSES.
        pred, target: maps {map: (B, C, H, W)} (target: all four for L_R and L_DR).
        lightview: configurations (B, n, H, W, 3) of L_R and L_DR (may be an expanded view); unused by L_IR.
        convention: loss convention of L_R and L_DR.
    Returns:
        (B,) float in the maps' dtype.
    """
    from method.material import losses as L
    from method.material.render_flat import MAP_KEYS, check_maps

    if loss not in LANDSCAPE_LOSSES:
        raise ValueError(f"loss: expected one of {LANDSCAPE_LOSSES}, got {loss!r}")
    with torch.no_grad():
        if loss == "L_IR":
            check_maps(pred, "pred")
            check_maps(target, "target")
            keys = tuple(k for k in MAP_KEYS if k in target or k in pred)
            present, full_pred, _ = L._resolve(pred, target, keys)
            return L._integrated_terms(full_pred, target, present, lambda t: t.flatten(1).mean(1))
        if lightview is None:
            raise ValueError(f"lightview: {loss} needs the configurations")
        conv = get_convention(convention)
        present, p, g, hv = L._flat_setup(pred, target, lightview.n, None, "published", lightview)
        if loss == "L_R":
            ref = conv.transform(L._render(g, hv, conv, None))
            return L._compare(L._render(p, hv, conv, None), ref, conv).flatten(1).mean(1)  # (B,)
        terms = L._disentangled_terms_autograd(p, g, hv, present, conv, None)  # key -> (B, n, H, W, C)
        return sum(t.flatten(1).mean(1) for t in terms.values())


def specular_roughness_landscape(loss: str, truth: dict[str, torch.Tensor], specular: torch.Tensor,
                                 roughness: torch.Tensor, lightview: LightView | None, *, size: int = 4,
                                 convention: str = DEFAULT_CONVENTION) -> torch.Tensor:
    """``loss`` of a homogeneous prediction (truth's normal and diffuse, grey specular S, roughness R) against the
    homogeneous truth, over the grid ``specular`` × ``roughness``.

    Args:
        loss: one of LANDSCAPE_LOSSES.
        truth: per-channel values {"normal": (3,), "diffuse": (3,), "roughness": (1,), "specular": (3,)}.
        specular: (G_s,) grey specular values of the grid; roughness: (G_r,) roughness values.
        lightview: configurations (1, n, size, size, 3) shared by the whole grid (None for L_IR).
        size: side (px) of the swatch (the swatch spans [−1, 1]² whatever its size).
        convention: loss convention of L_R and L_DR.
    Returns:
        (G_s, G_r) loss values, in ``specular``'s dtype.
    """
    Gs, Gr = specular.shape[0], roughness.shape[0]
    B = Gs * Gr
    dt = dict(dtype=specular.dtype, device=specular.device)

    def full(v: torch.Tensor) -> torch.Tensor:
        return v.to(**dt).view(1, -1, 1, 1).expand(B, -1, size, size)  # (B, C, size, size)

    target = {k: full(v) for k, v in truth.items()}
    s = specular.to(**dt)[:, None].expand(Gs, Gr).reshape(B)  # (B,) row-major over (S, R)
    r = roughness.to(**dt)[None, :].expand(Gs, Gr).reshape(B)
    pred = {"normal": target["normal"], "diffuse": target["diffuse"],
            "specular": s.view(B, 1, 1, 1).expand(B, 3, size, size),
            "roughness": r.view(B, 1, 1, 1).expand(B, 1, size, size)}
    lv = None
    if lightview is not None:
        lv = LightView(lightview.light.to(**dt).expand(B, -1, -1, -1, -1),
                       lightview.view.to(**dt).expand(B, -1, -1, -1, -1))  # (B, n, size, size, 3)
    return loss_per_swatch(loss, pred, target, lv, convention=convention).view(Gs, Gr)


def regional_minima(values) -> list[tuple[int, int]]:
    """The regional minima of a 2-D grid (module docstring's rule), one cell each (the first in row-major order).

    Args:
        values: (G1, G2) array-like of finite values.
    Returns:
        [(i, j)] sorted by value (the global minimum first).

    Example:
        >>> v = np.array([[3.0, 2.0, 3.0, 3.0], [2.0, 1.0, 2.0, 0.5], [3.0, 2.0, 3.0, 3.0]])
        >>> regional_minima(v)  # the interior 1.0 and the 0.5 on the border
        [(1, 3), (1, 1)]
    """
    from scipy import ndimage
    from skimage.morphology import local_minima

    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or not np.isfinite(v).all():
        raise ValueError(f"values: expected a finite 2-D grid, got shape {v.shape}")
    mask = local_minima(v, connectivity=2, allow_borders=True)
    labels, n = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    cells = []
    for lab in range(1, n + 1):
        idx = np.argwhere(labels == lab)[0]  # row-major first cell of the component
        cells.append((int(idx[0]), int(idx[1])))
    return sorted(cells, key=lambda c: (v[c], c))


class GridMinima(NamedTuple):
    """The regional minima of a landscape and where its global minimum lies relative to the truth."""

    n_minima: int
    global_specular: float
    global_roughness: float
    distance: float
    """Euclidean distance in (S, R) from the global minimum's grid point to the truth (S*, R*)."""


def landscape_minima(values: torch.Tensor, specular: torch.Tensor, roughness: torch.Tensor, truth_specular: float,
                     truth_roughness: float) -> GridMinima:
    """:func:`regional_minima` of ``values`` (G_s, G_r) on the grid ``specular`` (G_s,) × ``roughness`` (G_r,), the
    global minimum (the lowest cell; ties: the first in row-major order) and its distance to the truth."""
    v = values.detach().double().cpu().numpy()
    minima = regional_minima(v)
    i, j = np.unravel_index(int(np.argmin(v)), v.shape)
    gs, gr = float(specular[i]), float(roughness[j])
    return GridMinima(len(minima), gs, gr, float(np.hypot(gs - truth_specular, gr - truth_roughness)))


__all__ = ["GridMinima", "LANDSCAPE_LOSSES", "landscape_minima", "loss_per_swatch", "regional_minima",
           "specular_roughness_landscape"]
