"""Material losses: L1 on maps, L_R (eq. 4), L_DR (eq. 5), L_IR (eq. 6/22) and the reflection losses (§5.3).

Flat swatches (thesis ch. 4): ``pred``/``target`` are dicts of maps ``{"normal": (B,3,H,W),
"diffuse": (B,3,H,W), "roughness": (B,1,H,W), "specular": (B,3,H,W)}`` (DESIGN.md). Point clouds
(§5.3): dicts of per-point values ``{"diffuse": (B,N,3), "roughness": (B,N,1), "specular": (B,N,3)}``
with the (ground-truth) ``normals`` (B,N,3) passed separately, and an optional validity ``mask``
(B,N) for padded clouds (padded entries must still be finite).

Absent maps: **a key absent from ``target`` drops its term**. In the losses that render, the
absent map is needed by both renders; it is then taken from ``pred``, detached, and shared by the
two renders, so it contributes no difference and receives no gradient (nothing is fabricated).
``pred`` must hold every key that ``target`` holds. No gradient flows into ``target``.

Conventions (method.material.numerics, one place): renders are radiance π·f·max(N·l, 0), compared
as L1 of ``log(x + 0.01)``; each term is a mean over its elements (pixels/points, configurations,
channels) and the terms of one loss are summed. All return a scalar tensor.

.. note:: Predictions are expected in the DESIGN.md ranges (albedos and roughness in [0, 1]): a
   negative albedo can make a render negative and ``log(x + 0.01)`` NaN. Networks should bound
   their outputs (e.g. a sigmoid); the losses do not clamp predictions, so that no gradient is
   silently cut.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from method._check import check_shape
from method.material import numerics as nm
from method.material.brdf import (
    HalfVectors,
    diffuse_term,
    fresnel,
    fresnel_weight,
    half_vectors,
    normal_dots,
    radiance_from_parts,
    specular_lobe,
)
from method.material.disentangled import disentangled_pixel_sums
from method.material.lightview import sample_flat_lightview, sample_point_lightview
from method.material.render_flat import MAP_CHANNELS, MAP_KEYS, channels_last, check_maps

POINT_KEYS = ("diffuse", "roughness", "specular")

Maps = dict[str, torch.Tensor]


# ------------------------------------------------------------------------------------------ helpers
def _resolve(pred: Maps, target: Maps, keys: tuple[str, ...]) -> tuple[list[str], Maps, Maps]:
    """Present keys, and pred/ground-truth dicts completed over ``keys`` (absent: pred, detached)."""
    present = [k for k in keys if k in target]
    if not present:
        raise ValueError(f"target: holds none of the maps {keys}; got keys {sorted(target)}")
    full_pred: Maps = {}
    full_gt: Maps = {}
    for k in keys:
        if k in target:
            if k not in pred:
                raise ValueError(f"pred: missing {k!r}, which target holds")
            if pred[k].shape != target[k].shape:
                raise ValueError(f"pred[{k!r}]: expected the shape of target[{k!r}] {tuple(target[k].shape)}, "
                                 f"got {tuple(pred[k].shape)}")
            full_pred[k] = pred[k]
            full_gt[k] = target[k].detach()
        elif k in pred:
            full_pred[k] = full_gt[k] = pred[k].detach()  # shared by both renders: no term, no gradient
        else:
            raise ValueError(f"pred, target: neither holds {k!r}, which rendering needs")
    return present, full_pred, full_gt


def _log_l1(x: torch.Tensor, log_ref: torch.Tensor) -> torch.Tensor:
    return (nm.log_transform(x) - log_ref).abs()


def _masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Mean of (B, N) values over the valid points."""
    if mask is None:
        return x.mean()
    check_shape(mask, f"{x.shape[0]} {x.shape[1]}", "mask")
    m = mask.to(x.dtype)
    return (torch.where(mask, x, torch.zeros_like(x))).sum() / m.sum().clamp_min(1.0)


def _integrated_terms(
    pred: Maps, target: Maps, keys: list[str], reduce: Callable[[torch.Tensor], torch.Tensor]
) -> torch.Tensor:
    """Sum over ``keys`` of eq. 22's terms, each reduced by ``reduce`` (a mean)."""
    total = 0
    for k in keys:
        p, t = pred[k], target[k].detach()
        if k == "normal":
            term = (p - t).abs()
        elif k == "diffuse":
            term = (p - t).abs() / math.pi
        elif k == "roughness":
            rp = p.clamp_min(nm.IR_ROUGHNESS_MIN)
            rt = t.clamp_min(nm.IR_ROUGHNESS_MIN)
            rp2, rt2 = rp * rp, rt * rt
            term = 2.0 * (1.0 / rt2 - 1.0 / rp2).abs() + (2.0 / 3.0) * (rt2 * rt2 - rp2 * rp2).abs()
        else:  # specular
            term = (torch.log(p.clamp_min(nm.SPECULAR_MIN)) - torch.log(t.clamp_min(nm.SPECULAR_MIN))).abs()
        total = total + reduce(term)
    return total


def _radiance(m: Maps, hv: HalfVectors) -> torch.Tensor:
    """π · f · max(N·l, 0) of channels-last maps ``m`` (normal, diffuse, roughness, specular)."""
    dots = normal_dots(m["normal"], hv)
    lobe = specular_lobe(dots, m["roughness"])
    return radiance_from_parts(diffuse_term(m["diffuse"]), fresnel(m["specular"], dots.v_dot_h), lobe, dots.n_dot_l)


def _disentangled_terms_autograd(p: Maps, g: Maps, hv: HalfVectors, present: list[str]) -> dict[str, torch.Tensor]:
    """Per-element |log(R_k + ε) − log(R_gt + ε)| for each key k, R_k rendering only p[k] with g's other maps.

    The ground truth's pieces are computed once. Where the render is affine in the map (diffuse,
    specular) or only the lobe changes (roughness), R_k − R_gt = Δ · w with a ground-truth weight w, and
    the term is evaluated as ``|log1p(Δ · w / (R_gt + ε))|`` (the same value as the log difference;
    cheaper, and only Δ carries gradient):
    diffuse Δ = D − D̂, w = N·l (π · D/π · N·l); specular Δ = S − Ŝ, w = π (1 − F_w) lobe N·l
    (F = F_w + S (1 − F_w)); roughness Δ = lobe(R) − lobe(R̂), w = π F N·l. The normal re-renders.
    Channels last: p, g values (..., C) broadcasting against ``hv`` (..., 3).
    """
    out: dict[str, torch.Tensor] = {}
    with torch.no_grad():
        dots = normal_dots(g["normal"], hv)
        lobe = specular_lobe(dots, g["roughness"])
        fres = fresnel(g["specular"], dots.v_dot_h)  # v·h does not depend on N
        fd = diffuse_term(g["diffuse"])
        rad_gt = radiance_from_parts(fd, fres, lobe, dots.n_dot_l)
        inv = 1.0 / (rad_gt + nm.LOG_EPS)
    for k in present:
        if k == "normal":
            with torch.no_grad():
                log_gt = torch.log(rad_gt + nm.LOG_EPS)
            d = normal_dots(p["normal"], hv)
            rad = radiance_from_parts(fd, fres, specular_lobe(d, g["roughness"]), d.n_dot_l)
            out[k] = _log_l1(rad, log_gt)
            continue
        with torch.no_grad():
            if k == "diffuse":
                w = dots.n_dot_l * inv
            elif k == "roughness":
                w = (nm.LIGHT_INTENSITY * dots.n_dot_l) * fres * inv
            else:
                w = (nm.LIGHT_INTENSITY * (1.0 - fresnel_weight(dots.v_dot_h)) * lobe * dots.n_dot_l) * inv
        delta = specular_lobe(dots, p["roughness"]) - lobe if k == "roughness" else p[k] - g[k]
        out[k] = torch.log1p(delta * w).abs()
    return out


def _flat_sample(pred: Maps, target: Maps, n_renders: int, generator, scheme: str):
    """Checks, completes the maps (B, C, H, W), samples the configurations: (present, pred, gt, LightView)."""
    check_maps(pred, "pred")
    check_maps(target, "target")
    present, full_pred, full_gt = _resolve(pred, target, MAP_KEYS)
    x = full_gt["normal"]
    B, _, H, W = x.shape
    lv = sample_flat_lightview(B, H, W, n_renders, generator, scheme=scheme, dtype=x.dtype, device=x.device)
    return present, full_pred, full_gt, lv


def _flat_setup(pred: Maps, target: Maps, n_renders: int, generator, scheme: str):
    """:func:`_flat_sample`, then channels last: (present keys, pred, gt, half vectors).

    pred/gt maps come back channels last (B, 1, H, W, C); the half vectors (B, n, H, W, 3), no grad.
    """
    present, full_pred, full_gt, lv = _flat_sample(pred, target, n_renders, generator, scheme)
    p = {k: channels_last(v) for k, v in full_pred.items()}  # (B, 1, H, W, C)
    g = {k: channels_last(v) for k, v in full_gt.items()}
    with torch.no_grad():
        hv = half_vectors(lv.light, lv.view)  # (B, n, H, W, 3): shared by every render
    return present, p, g, hv


# ------------------------------------------------------------------------------------------ flat
def map_l1_loss(pred: Maps, target: Maps) -> torch.Tensor:
    """L1 on the maps: sum over the maps present in ``target`` of mean |pred − target|.

    Args:
        pred, target: dicts of maps (B, C, H, W) (module docstring).
    Returns:
        scalar tensor.
    """
    check_maps(pred, "pred")
    check_maps(target, "target")
    present, full_pred, _ = _resolve(pred, target, tuple(k for k in MAP_KEYS if k in target or k in pred))
    return sum((full_pred[k] - target[k].detach()).abs().mean() for k in present)


def rendering_loss(
    pred: Maps, target: Maps, n_renders: int = 9, generator: torch.Generator | None = None, *,
    scheme: str = "published",
) -> torch.Tensor:
    """L_R (eq. 4) averaged over ``n_renders`` configurations: mean |log(R_pred + 0.01) − log(R_gt + 0.01)|.

    Args:
        pred, target: dicts of maps (B, C, H, W); see the module docstring for absent keys.
        n_renders: configurations per sample (default 9 = 3 directional + 6 mirrored point).
        generator: seeded source of the configurations.
        scheme: "published" (Deschaintre et al. 2018) or "hemisphere" (uniform directional pairs);
            see :func:`method.material.lightview.sample_flat_lightview`.
    Returns:
        scalar tensor.
    """
    _, p, g, hv = _flat_setup(pred, target, n_renders, generator, scheme)
    with torch.no_grad():
        log_gt = nm.log_transform(_radiance(g, hv))
    return _log_l1(_radiance(p, hv), log_gt).mean()


def disentangled_rendering_loss(
    pred: Maps, target: Maps, n_renders: int = 9, generator: torch.Generator | None = None, *,
    scheme: str = "published", closed_form: bool = True,
) -> torch.Tensor:
    """L_DR (eq. 5): one term per map present in ``target``, each rendering that predicted map with
    the ground truth for the other three, against the ground-truth render, over the same
    ``n_renders`` configurations (log(x + 0.01) L1, mean per term, terms summed).

    Only the map that differs from the ground truth enters its term, so a correct map gets exactly
    zero gradient. The ground truth's BRDF pieces are computed once and re-used; each term
    re-evaluates only what its map changes (normal: the cosines and lobe; roughness: the lobe;
    diffuse and specular: nothing, the render is affine in them), and since a term depends at each
    pixel on that pixel's predicted value only, its gradient is formed in closed form in the same
    pass (:mod:`method.material.disentangled`; no autograd graph over the n renders).

    Args: as :func:`rendering_loss`, and
        closed_form: True (default): the closed-form per-pixel gradients, first-order only (the
            result cannot be differentiated twice). False: plain autograd through the renders (same
            value and gradient; slower; supports higher derivatives).
    Returns:
        scalar tensor.
    """
    if not closed_form:
        present, p, g, hv = _flat_setup(pred, target, n_renders, generator, scheme)
        return sum(t.mean() for t in _disentangled_terms_autograd(p, g, hv, present).values())
    present, full_pred, full_gt, lv = _flat_sample(pred, target, n_renders, generator, scheme)
    planar = {k: v[:, None] for k, v in full_pred.items()}  # (B, 1, C, H, W)
    planar_gt = {k: v[:, None] for k, v in full_gt.items()}
    sums = disentangled_pixel_sums(planar, planar_gt, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), present)
    return sum(s.mean() for s in sums.values()) / (3 * n_renders)  # each: mean over (B, n, H, W, 3)


def integrated_rendering_loss(pred: Maps, target: Maps) -> torch.Tensor:
    """L_IR (eq. 22), closed form: |N − N̂| + |D − D̂|/π + 2|1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴| + |log S − log Ŝ|.

    Each term is a mean over its elements (pixels and channels) and the terms present in
    ``target`` are summed. R is clamped at ``numerics.IR_ROUGHNESS_MIN`` = 0.01 and S at
    ``numerics.SPECULAR_MIN`` = 1e-3, prediction and ground truth alike.

    Args:
        pred, target: dicts of maps (B, C, H, W).
    Returns:
        scalar tensor.
    """
    check_maps(pred, "pred")
    check_maps(target, "target")
    present, full_pred, _ = _resolve(pred, target, tuple(k for k in MAP_KEYS if k in target or k in pred))
    return _integrated_terms(full_pred, target, present, torch.mean)


# ------------------------------------------------------------------------------------------ points
def _check_points(pred: Maps, target: Maps, batch: int, n_points: int) -> None:
    for name, d in (("pred", pred), ("target", target)):
        for k, x in d.items():
            if k not in POINT_KEYS:
                raise ValueError(f"{name}: unknown per-point value {k!r}; expected keys among {POINT_KEYS}")
            check_shape(x, f"{batch} {n_points} {MAP_CHANNELS[k]}", f"{name}[{k!r}]")


def reflection_loss(
    pred: Maps, target: Maps, normals: torch.Tensor, n_samples: int = 9,
    generator: torch.Generator | None = None, *, mask: torch.Tensor | None = None,
) -> torch.Tensor:
    """Reflection loss (§5.3): per point, n light/view samples uniform over the hemisphere about the
    normal; L1 between the log(x + 0.01) of the radiance with the predicted and the ground-truth
    material, mean over samples, channels and valid points.

    The thesis writes |f̂_r − f_r| on BRDF values summed over points; we compare the same renders as
    L_R (radiance π·f·(N·l), log transform) for the same reason (the GGX peak's dynamic range) and
    take the mean over points (independent of the cloud's size).

    Args:
        pred, target: per-point dicts {"diffuse": (B,N,3), "roughness": (B,N,1), "specular": (B,N,3)}.
        normals: (B, N, 3) normals of the points (shared by both renders).
        n_samples: light/view pairs per point.
        generator: seeded source of the directions.
        mask: (B, N) bool, valid points (None: all).
    Returns:
        scalar tensor.
    """
    check_shape(normals, "B N 3", "normals")
    _check_points(pred, target, *normals.shape[:2])
    _, full_pred, full_gt = _resolve(pred, target, POINT_KEYS)
    lv = sample_point_lightview(normals, n_samples, generator)
    nrm = normals.detach()[:, None]  # (B, 1, N, 3)
    p = {"normal": nrm, **{k: v[:, None] for k, v in full_pred.items()}}  # (B, 1, N, C)
    g = {"normal": nrm, **{k: v[:, None] for k, v in full_gt.items()}}
    with torch.no_grad():
        hv = half_vectors(lv.light, lv.view)  # (B, n, N, 3): shared by both renders
        log_gt = nm.log_transform(_radiance(g, hv))
    per_point = _log_l1(_radiance(p, hv), log_gt).mean(dim=(1, 3))  # (B, N)
    return _masked_mean(per_point, mask)


def disentangled_reflection_loss(
    pred: Maps, target: Maps, normals: torch.Tensor, n_samples: int = 9,
    generator: torch.Generator | None = None, *, mask: torch.Tensor | None = None, closed_form: bool = True,
) -> torch.Tensor:
    """Disentangled reflection loss: eq. 5 per point (one predicted value, ground truth for the rest).

    One term per value present in ``target`` (diffuse, roughness, specular), each the reflection
    loss of :func:`reflection_loss` with only that value predicted; terms summed. Args as there;
    ``closed_form`` as in :func:`disentangled_rendering_loss`.
    """
    check_shape(normals, "B N 3", "normals")
    _check_points(pred, target, *normals.shape[:2])
    present, full_pred, full_gt = _resolve(pred, target, POINT_KEYS)
    lv = sample_point_lightview(normals, n_samples, generator)
    if not closed_form:
        p = {k: v[:, None] for k, v in full_pred.items()}  # (B, 1, N, C)
        g = {k: v[:, None] for k, v in full_gt.items()}
        g["normal"] = normals.detach()[:, None]
        with torch.no_grad():
            hv = half_vectors(lv.light, lv.view)  # (B, n, N, 3)
        terms = _disentangled_terms_autograd(p, g, hv, present)
        return sum(_masked_mean(t.mean(dim=(1, 3)), mask) for t in terms.values())
    planar = {k: v.transpose(1, 2)[:, None] for k, v in full_pred.items()}  # (B, 1, C, N)
    planar_gt = {k: v.transpose(1, 2)[:, None] for k, v in full_gt.items()}
    planar_gt["normal"] = normals.detach().transpose(1, 2)[:, None]
    sums = disentangled_pixel_sums(planar, planar_gt, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), present)
    return sum(_masked_mean(s / (3 * n_samples), mask) for s in sums.values())  # s: (B, N)


def integrated_reflection_loss(
    pred: Maps, target: Maps, normals: torch.Tensor | None = None, *, mask: torch.Tensor | None = None
) -> torch.Tensor:
    """Integrated reflection loss: eq. 22 per point without the normal term (normals are not predicted):
    |D − D̂|/π + 2|1/R̂² − 1/R²| + 2/3|R̂⁴ − R⁴| + |log S − log Ŝ|, clamps as
    :func:`integrated_rendering_loss`; each term a mean over channels and valid points.

    Args:
        pred, target: per-point dicts (B, N, C). normals: unused (accepted for a uniform signature).
        mask: (B, N) bool, valid points.
    """
    if not target:
        raise ValueError(f"target: holds none of the values {POINT_KEYS}")
    _check_points(pred, target, *next(iter(target.values())).shape[:2])
    present, full_pred, _ = _resolve(pred, target, tuple(k for k in POINT_KEYS if k in target or k in pred))
    return _integrated_terms(full_pred, target, present, lambda t: _masked_mean(t.mean(-1), mask))
