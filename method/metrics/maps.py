"""Per-pixel map metrics: RMSE with an optional mask, and SSIM per material map.

Material maps are (B,C,H,W), channels first, as the losses of DESIGN.md take them. SSIM runs on values
in [0, 1]: normals (unit vectors in [−1, 1]) are mapped to (n+1)/2 first (DESIGN.md, Metrics).
"""

from __future__ import annotations

import torch

from method._check import check_shape
from method.material.render_flat import MAP_KEYS
from method.metrics.ssim import RANGE_TOL, ssim

MAP_NAMES = MAP_KEYS
"""The four material maps scored by SSIM, in the order of the thesis's Table 1."""


def rmse(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """Root-mean-square error per image over the masked pixels and all channels.

    Args:
        pred, target: (B,C,H,W) maps, same shape, dtype and device (any units; the result has them).
        mask: optional bool (B,H,W) — pixels to score; None scores every pixel.

    Returns:
        (B,) RMSE. An image whose mask selects no pixel gets NaN (nothing to score, not 0).

    Example:
        >>> rmse(torch.zeros(1, 3, 2, 2), torch.full((1, 3, 2, 2), 2.0))
        tensor([2.])
    """
    check_shape(pred, "B C H W", "pred")
    if target.shape != pred.shape:
        raise ValueError(f"target: expected the shape of pred {tuple(pred.shape)}, got {tuple(target.shape)}")
    B, C, H, W = pred.shape
    sq = (pred - target) ** 2  # (B,C,H,W)
    if mask is None:
        return sq.mean(dim=(1, 2, 3)).sqrt()
    check_shape(mask, f"{B} {H} {W}", "mask")
    if mask.dtype != torch.bool:
        raise ValueError(f"mask: expected dtype torch.bool, got {mask.dtype}")
    m = mask[:, None].to(sq.dtype)  # (B,1,H,W)
    total = (sq * m).sum(dim=(1, 2, 3))
    count = m.sum(dim=(1, 2, 3)) * C
    return (total / count).sqrt()  # 0/0 = NaN where the mask is empty


def to_unit_range(name: str, x: torch.Tensor) -> torch.Tensor:
    """Map a material map to [0, 1] for SSIM: normals (n+1)/2, the others unchanged.

    Args:
        name: the pass name ("normal", "diffuse", "roughness", "specular").
        x: (B,C,H,W) map.
    """
    return (x + 1) / 2 if name == "normal" else x


def map_ssim(pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """SSIM (:func:`method.metrics.ssim.ssim`) per material map and their mean, for the maps present in ``target``.

    **The rule** (the one used by every table of the harness): both sides are mapped to [0, 1] first
    (normals as (n+1)/2, the rest unchanged); the *prediction* is then clipped to [0, 1] (a network's
    value outside the range is still a prediction of a value in it); the *target* is ground truth and is
    never altered: a target outside [0, 1] (beyond ``ssim.RANGE_TOL``) is an error naming the map. The
    prediction is cast to the target's dtype.

    Args:
        pred: {name: (B,C,H,W)} — must hold every map of ``target`` that is in MAP_NAMES.
        target: {name: (B,C,H,W)} — absent maps are not scored (DESIGN.md: never fabricate).

    Returns:
        {name: (B,)} for each scored map, plus "mean": (B,) their average.

    Example:
        >>> t = {"roughness": torch.full((1, 1, 16, 16), 0.5, dtype=torch.float64)}
        >>> map_ssim({"roughness": t["roughness"] + 0.7}, t)["roughness"]  # prediction clipped to 1
        tensor([0.8000], dtype=torch.float64)
    """
    names = [n for n in MAP_NAMES if n in target]
    if not names:
        raise ValueError(f"target: expected at least one of {MAP_NAMES}, got keys {sorted(target)}")
    out = {}
    for n in names:
        if n not in pred:
            raise ValueError(f"pred: missing map {n!r} that target holds (pred keys {sorted(pred)})")
        t = to_unit_range(n, target[n])
        with torch.no_grad():
            lo, hi = t.min().item(), t.max().item()
        if not (lo >= -RANGE_TOL and hi <= 1 + RANGE_TOL):  # also catches NaN
            raise ValueError(f"target[{n!r}]: expected values in [0, 1] after the normal mapping (ground truth is "
                             f"not clipped), got min {lo}, max {hi}")
        p = to_unit_range(n, pred[n]).clamp(0, 1).to(t.dtype)
        out[n] = ssim(p, t.clamp(0, 1))  # the clamp only removes rounding within RANGE_TOL
    out["mean"] = torch.stack([out[n] for n in names]).mean(0)
    return out


def srgb_encode(x: torch.Tensor) -> torch.Tensor:
    """The sRGB transfer function (IEC 61966-2-1) of linear values, clipped to [0, 1] first:
    12.92 x for x ≤ 0.0031308, else 1.055 x^(1/2.4) − 0.055. Any shape; same dtype and device.

    Example:
        >>> srgb_encode(torch.tensor([0.0, 0.0031308, 0.5, 1.0])).round(decimals=4)
        tensor([0.0000, 0.0404, 0.7354, 1.0000])
    """
    x = x.clamp(0, 1)
    return torch.where(x <= 0.0031308, 12.92 * x, 1.055 * x.clamp_min(0.0031308) ** (1 / 2.4) - 0.055)


def normal_angle_deg(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean angle in degrees between normal maps (B, 3, H, W), per image (B,). Both are normalised first (norm floor
    1e-8) and the cosine clamped to [−1, 1] (acos is NaN outside and its gradient infinite at ±1)."""
    check_shape(pred, "B 3 H W", "pred")
    p = pred / pred.norm(dim=1, keepdim=True).clamp_min(1e-8)
    t = target / target.norm(dim=1, keepdim=True).clamp_min(1e-8)
    cos = (p * t).sum(1).clamp(-1.0, 1.0)  # (B, H, W)
    return torch.rad2deg(torch.acos(cos)).flatten(1).mean(1)


ALBEDOS = ("diffuse", "specular")
"""Maps that are colours: scored by SSIM on linear values and on sRGB-encoded ones (:func:`map_errors`)."""


def map_errors(pred: dict[str, torch.Tensor], target: dict[str, torch.Tensor], *,
               ssim_linear: dict[str, torch.Tensor] | None = None) -> dict[tuple[str, str], torch.Tensor]:
    """Per-image errors of predicted maps, for the maps present in ``target``:

    - ``(m, "rmse")`` for every map (values as stored: normals as unit vectors, the rest in [0, 1]; the prediction
      clipped as :func:`map_ssim` clips it);
    - ``("normal", "angle_deg")``: :func:`normal_angle_deg`;
    - ``(m, "ssim_linear")`` and ``(m, "ssim_srgb")`` for the albedos (diffuse, specular): SSIM of the linear maps
      (:func:`map_ssim`'s value) and of both sides sRGB-encoded (:func:`srgb_encode`) — published maps are stored
      as 8-bit sRGB images, so an SSIM computed on the stored files is the sRGB one.

    Args:
        pred, target: {map: (B, C, H, W)}.
        ssim_linear: :func:`map_ssim` of ``pred`` against ``target`` {map: (B,)} where the caller has it already
            (it is then not computed again: a 256² SSIM per map is most of this function's cost).
    Returns:
        {(map, metric): (B,)}.
    """
    lin = map_ssim(pred, target) if ssim_linear is None else ssim_linear
    out: dict[tuple[str, str], torch.Tensor] = {}
    for n in (n for n in MAP_NAMES if n in target):
        t = target[n]
        p = pred[n].to(t.dtype)
        p = p if n == "normal" else p.clamp(0, 1)
        out[(n, "rmse")] = rmse(p, t)
        if n == "normal":
            out[(n, "angle_deg")] = normal_angle_deg(p, t)
        if n in ALBEDOS:
            out[(n, "ssim_linear")] = lin[n]
            out[(n, "ssim_srgb")] = ssim(srgb_encode(p), srgb_encode(t.clamp(0, 1)))
    return out
