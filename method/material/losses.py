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

Conventions (:mod:`method.material.conventions`, one place, switched by name with ``convention=``):
``"deschaintre"`` (default: their radiance, L1 of ``log(x + 0.1)``) or ``"thesis"`` (BRDF values, plain
L1). Each term is a mean over its elements (pixels/points, configurations, channels) and the terms of
one loss are summed. All return a scalar tensor.

.. note:: Predictions are expected in the DESIGN.md ranges (albedos and roughness in [0, 1]): a
   negative albedo can make a render negative and ``log(x + 0.1)`` NaN. Networks should bound
   their outputs (e.g. a sigmoid); the losses do not clamp predictions, so that no gradient is
   silently cut.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch

from method._check import check_shape
from method.material import numerics as nm
from method.material.brdf import HalfVectors, fresnel, half_vectors, normal_dots, specular_lobe
from method.material.conventions import DEFAULT_CONVENTION, LossConvention, get_convention
from method.material.disentangled import disentangled_pixel_sums
from method.material.lightview import LightView, sample_flat_lightview, sample_point_lightview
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


def _compare(x: torch.Tensor, ref: torch.Tensor, conv: LossConvention) -> torch.Tensor:
    """Per-element |T(x) − ref|, ``ref`` = T(ground truth) (T: the convention's transform)."""
    return (conv.transform(x) - ref).abs()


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


def _render(m: Maps, hv: HalfVectors, conv: LossConvention, geometric: torch.Tensor | None) -> torch.Tensor:
    """The compared quantity of channels-last maps ``m`` (all four keys) under ``hv``: f (thesis) or
    ``c · f · max(N·l, 0)`` (radiance, c from :meth:`LossConvention.scale`); (..., 3)."""
    dots = normal_dots(m["normal"], hv)
    f = conv.diffuse_f(m["diffuse"], m["specular"]) + fresnel(m["specular"], dots.v_dot_h) * specular_lobe(
        dots, m["roughness"])
    if conv.quantity == "brdf":
        return f
    return conv.scale(hv.light, geometric) * f * dots.n_dot_l


def _disentangled_terms_autograd(p: Maps, g: Maps, hv: HalfVectors, present: list[str], conv: LossConvention,
                                 geometric: torch.Tensor | None) -> dict[str, torch.Tensor]:
    """Per-element |T(R_k) − T(R_gt)| for each key k, R_k rendering only p[k] with g's other maps (plain
    autograd through :func:`_render`; the reference path). Channels last: values (..., C) broadcasting
    against ``hv`` (..., 3); ``g`` holds all four keys (and, for points, the normal)."""
    with torch.no_grad():
        ref = conv.transform(_render(g, hv, conv, geometric))
    return {k: _compare(_render({**g, k: p[k]}, hv, conv, geometric), ref, conv) for k in present}


def _flat_sample(pred: Maps, target: Maps, n_renders: int, generator, scheme: str, lightview: LightView | None):
    """Checks, completes the maps (B, C, H, W), samples the configurations (or takes ``lightview``):
    (present, pred, gt, LightView)."""
    check_maps(pred, "pred")
    check_maps(target, "target")
    present, full_pred, full_gt = _resolve(pred, target, MAP_KEYS)
    x = full_gt["normal"]
    B, _, H, W = x.shape
    if lightview is not None:
        check_shape(lightview.light, f"{B} K {H} {W} 3", "lightview.light")
        check_shape(lightview.view, f"{B} {lightview.n} {H} {W} 3", "lightview.view")
        return present, full_pred, full_gt, lightview
    lv = sample_flat_lightview(B, H, W, n_renders, generator, scheme=scheme, dtype=x.dtype, device=x.device)
    return present, full_pred, full_gt, lv


def _flat_setup(pred: Maps, target: Maps, n_renders: int, generator, scheme: str, lightview: LightView | None):
    """:func:`_flat_sample`, then channels last: (present keys, pred, gt, half vectors).

    pred/gt maps come back channels last (B, 1, H, W, C); the half vectors (B, n, H, W, 3), no grad.
    """
    present, full_pred, full_gt, lv = _flat_sample(pred, target, n_renders, generator, scheme, lightview)
    p = {k: channels_last(v) for k, v in full_pred.items()}  # (B, 1, H, W, C)
    g = {k: channels_last(v) for k, v in full_gt.items()}
    with torch.no_grad():
        hv = half_vectors(lv.light, lv.view)  # (B, n, H, W, 3): shared by every render
    return present, p, g, hv


# ------------------------------------------------------------------------------------------ flat
def map_l1_loss(pred: Maps, target: Maps, *, convention: str | LossConvention = DEFAULT_CONVENTION) -> torch.Tensor:
    """L1 on the maps present in ``target``, in the convention's form (module docstring of
    :mod:`method.material.conventions`): thesis Σ_maps mean |x̂ − x|; deschaintre mean |N̂ − N| +
    mean |log(D̂ + 0.01) − log(D + 0.01)| + 2 · mean |R̂ − R| + mean |log(Ŝ + 0.01) − log(S + 0.01)|.

    Args:
        pred, target: dicts of maps (B, C, H, W) (module docstring).
        convention: a name of ``conventions.CONVENTIONS``.
    Returns:
        scalar tensor.
    """
    conv = get_convention(convention)
    check_maps(pred, "pred")
    check_maps(target, "target")
    present, full_pred, _ = _resolve(pred, target, tuple(k for k in MAP_KEYS if k in target or k in pred))
    total = 0
    for k in present:
        p, t = full_pred[k], target[k].detach()
        if conv.map_l1_log_eps is not None and k in ("diffuse", "specular"):
            p, t = torch.log(p + conv.map_l1_log_eps), torch.log(t + conv.map_l1_log_eps)
        w = conv.map_l1_roughness_scale if k == "roughness" else 1.0
        total = total + w * (p - t).abs().mean()
    return total


def rendering_loss(
    pred: Maps, target: Maps, n_renders: int = 9, generator: torch.Generator | None = None, *,
    scheme: str = "published", convention: str | LossConvention = DEFAULT_CONVENTION,
    lightview: LightView | None = None,
) -> torch.Tensor:
    """L_R (eq. 4) averaged over ``n_renders`` configurations: mean |T(R_pred) − T(R_gt)| in the convention's
    quantity R and transform T (deschaintre: radiance, log(x + 0.1); thesis: f, identity).

    Args:
        pred, target: dicts of maps (B, C, H, W); see the module docstring for absent keys.
        n_renders: configurations per sample (default 9 = 3 directional + 6 mirrored point).
        generator: seeded source of the configurations.
        scheme: "published" (Deschaintre et al. 2018) or "hemisphere" (uniform directional pairs);
            see :func:`method.material.lightview.sample_flat_lightview`.
        convention: a name of ``conventions.CONVENTIONS``.
        lightview: fixed configurations (B, n, H, W, 3) to use instead of sampling (``n_renders``,
            ``generator`` and ``scheme`` are then ignored).
    Returns:
        scalar tensor.
    """
    conv = get_convention(convention)
    _, p, g, hv = _flat_setup(pred, target, n_renders, generator, scheme, lightview)
    with torch.no_grad():
        ref = conv.transform(_render(g, hv, conv, None))
    return _compare(_render(p, hv, conv, None), ref, conv).mean()


def mixed_rendering_loss(
    pred: Maps, target: Maps, n_renders: int = 9, generator: torch.Generator | None = None, *,
    scheme: str = "published", convention: str | LossConvention = DEFAULT_CONVENTION,
    lightview: LightView | None = None,
) -> torch.Tensor:
    """``L_R + w · L1`` (Deschaintre's mixed loss, w = ``mixed_l1_weight`` = 0.1): :func:`rendering_loss` plus
    :func:`map_l1_loss`, both in ``convention``. Args as :func:`rendering_loss`."""
    conv = get_convention(convention)
    lr = rendering_loss(pred, target, n_renders, generator, scheme=scheme, convention=conv, lightview=lightview)
    return lr + conv.mixed_l1_weight * map_l1_loss(pred, target, convention=conv)


def disentangled_rendering_loss(
    pred: Maps, target: Maps, n_renders: int = 9, generator: torch.Generator | None = None, *,
    scheme: str = "published", closed_form: bool = True, convention: str | LossConvention = DEFAULT_CONVENTION,
    lightview: LightView | None = None,
) -> torch.Tensor:
    """L_DR (eq. 5): one term per map present in ``target``, each rendering that predicted map with
    the ground truth for the other three, against the ground-truth render, over the same
    ``n_renders`` configurations (the convention's quantity and transform, mean per term, terms summed).
    Under ``thesis`` the diffuse term is |D − D̂|/π, independent of light and view.

    Only the map that differs from the ground truth enters its term, so a correct map gets exactly
    zero gradient. Under a log convention the ground truth's BRDF pieces are computed once and re-used;
    each term re-evaluates only what its map changes (normal: the cosines and lobe; roughness: the lobe;
    diffuse and specular: nothing, the render is affine in them), and since a term depends at each
    pixel on that pixel's predicted value only, its gradient is formed in closed form in the same
    pass (:mod:`method.material.disentangled`; no autograd graph over the n renders).

    Args: as :func:`rendering_loss`, and
        closed_form: True (default): the closed-form per-pixel gradients under a log convention,
            first-order only (the result cannot be differentiated twice); the plain-L1 ``thesis``
            convention always takes the autograd path. False: plain autograd through the renders (same
            value and gradient; slower; supports higher derivatives).
    Returns:
        scalar tensor.
    """
    conv = get_convention(convention)
    if not closed_form or not conv.is_log:
        present, p, g, hv = _flat_setup(pred, target, n_renders, generator, scheme, lightview)
        return sum(t.mean() for t in _disentangled_terms_autograd(p, g, hv, present, conv, None).values())
    present, full_pred, full_gt, lv = _flat_sample(pred, target, n_renders, generator, scheme, lightview)
    planar = {k: v[:, None] for k, v in full_pred.items()}  # (B, 1, C, H, W)
    planar_gt = {k: v[:, None] for k, v in full_gt.items()}
    sums = disentangled_pixel_sums(planar, planar_gt, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), present,
                                   conv)
    return sum(s.mean() for s in sums.values()) / (3 * lv.n)  # each: mean over (B, n, H, W, 3)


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
    convention: str | LossConvention = DEFAULT_CONVENTION,
) -> torch.Tensor:
    """Reflection loss (§5.3): per point, n light/view samples uniform over the hemisphere about the
    normal; L1 between the convention's transform of the quantity (deschaintre: radiance with the point's
    normal as the geometric normal, log(x + 0.1); thesis: f, plain, as the thesis writes |f̂_r − f_r|) with
    the predicted and the ground-truth material, mean over samples, channels and valid points (the thesis
    sums over points; the mean does not depend on the cloud's size).

    Args:
        pred, target: per-point dicts {"diffuse": (B,N,3), "roughness": (B,N,1), "specular": (B,N,3)}.
        normals: (B, N, 3) normals of the points (shared by both renders).
        n_samples: light/view pairs per point.
        generator: seeded source of the directions.
        mask: (B, N) bool, valid points (None: all).
        convention: a name of ``conventions.CONVENTIONS``.
    Returns:
        scalar tensor.
    """
    conv = get_convention(convention)
    check_shape(normals, "B N 3", "normals")
    _check_points(pred, target, *normals.shape[:2])
    _, full_pred, full_gt = _resolve(pred, target, POINT_KEYS)
    lv = sample_point_lightview(normals, n_samples, generator)
    nrm = nm.safe_normalize(normals.detach())[:, None]  # (B, 1, N, 3)
    p = {"normal": nrm, **{k: v[:, None] for k, v in full_pred.items()}}  # (B, 1, N, C)
    g = {"normal": nrm, **{k: v[:, None] for k, v in full_gt.items()}}
    with torch.no_grad():
        hv = half_vectors(lv.light, lv.view)  # (B, n, N, 3): shared by both renders
        ref = conv.transform(_render(g, hv, conv, nrm))
    per_point = _compare(_render(p, hv, conv, nrm), ref, conv).mean(dim=(1, 3))  # (B, N)
    return _masked_mean(per_point, mask)


def disentangled_reflection_loss(
    pred: Maps, target: Maps, normals: torch.Tensor, n_samples: int = 9,
    generator: torch.Generator | None = None, *, mask: torch.Tensor | None = None, closed_form: bool = True,
    convention: str | LossConvention = DEFAULT_CONVENTION,
) -> torch.Tensor:
    """Disentangled reflection loss: eq. 5 per point (one predicted value, ground truth for the rest).

    One term per value present in ``target`` (diffuse, roughness, specular), each the reflection
    loss of :func:`reflection_loss` with only that value predicted; terms summed. Args as there;
    ``closed_form`` as in :func:`disentangled_rendering_loss`.
    """
    conv = get_convention(convention)
    check_shape(normals, "B N 3", "normals")
    _check_points(pred, target, *normals.shape[:2])
    present, full_pred, full_gt = _resolve(pred, target, POINT_KEYS)
    lv = sample_point_lightview(normals, n_samples, generator)
    nrm = nm.safe_normalize(normals.detach())
    if not closed_form or not conv.is_log:
        p = {k: v[:, None] for k, v in full_pred.items()}  # (B, 1, N, C)
        g = {k: v[:, None] for k, v in full_gt.items()}
        g["normal"] = nrm[:, None]
        with torch.no_grad():
            hv = half_vectors(lv.light, lv.view)  # (B, n, N, 3)
        terms = _disentangled_terms_autograd(p, g, hv, present, conv, g["normal"])
        return sum(_masked_mean(t.mean(dim=(1, 3)), mask) for t in terms.values())
    planar = {k: v.transpose(1, 2)[:, None] for k, v in full_pred.items()}  # (B, 1, C, N)
    planar_gt = {k: v.transpose(1, 2)[:, None] for k, v in full_gt.items()}
    planar_gt["normal"] = nrm.transpose(1, 2)[:, None]
    sums = disentangled_pixel_sums(planar, planar_gt, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), present,
                                   conv, geometric=planar_gt["normal"])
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
