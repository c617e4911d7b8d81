"""The terms of L_DR (thesis eq. 5) with their gradients in closed form, pixel by pixel.

Each term of L_DR renders **one** predicted map with the ground truth for the other three, under
configurations that no map changes. So at every pixel (or point) a term is a function of that
pixel's predicted value alone: its gradient is pixel-local, a vector of the map's C channels per
pixel. This module evaluates each term's per-pixel sum over configurations and channels together
with that gradient in one pass without autograd's graph (nothing of size n is kept for backward,
only the gradient, the size of the map), and hands the gradient to autograd through
:class:`_PixelLocal`. It is first-order only (``once_differentiable``); the autograd path of
:func:`method.material.losses.disentangled_rendering_loss` (``closed_form=False``) gives higher
derivatives. An independent autograd reference lives in tests/method/material/test_disentangled.py, and
float64 ``gradcheck`` checks the gradients.

**Layout: planar.** Maps are (B, 1, C, *S), configurations (B, n, 3, *S), scalars per
configuration (B, n, 1, *S) (*S = H, W for swatches, N for points): the channel dimension is an outer
one, so every elementwise operation runs over contiguous pixels (channels-last (..., 3) tensors
broadcasting against (..., 1) ones run an inner loop of length 1 or 3).

Notation, per configuration: n̂ = N/max(|N|, NORM_EPS), a = max(n̂·l, 0), b = max(n̂·v, 0),
c = max(n̂·h, 0), s² = min(|n̂ × h|², 1) (1 where n̂·h ≤ 0), and for roughness R
(r = max(R, ROUGHNESS_MIN), α = r², k = α/2):

    q = c²α² + s²,   lobe = 0.25 · (α/q)² / π / (g_l g_v),   g_l = a(1−k)+k,   g_v = b(1−k)+k,
    ∂ln lobe/∂r = 4/r − 8 r α c²/q − r(1−a)/g_l − r(1−b)/g_v,
    ∂ln lobe/∂a = −(1−k)/g_l,   ∂ln lobe/∂b = −(1−k)/g_v,   ∂ln lobe/∂q = −2/q,   ∂q/∂c = 2cα²,
    ∂s²/∂n̂ = 2(|h|² n̂ − (n̂·h) h).

Renders (a log convention of :mod:`method.material.conventions`): R = c (f_d + F · lobe) · a with
F = S + (1 − S) w(v·h) (as method.material.brdf), f_d = D/π or D(1 − S)/π, and c ≥ 0 a factor per
configuration that no map changes (deschaintre: 1.5 π / max(l̂·n_g, 0.001)); compared as
|log(R + ε) − log(R_gt + ε)| (ε = the convention's ``log_eps``). Where the render is affine in the
map (diffuse, specular) or only the lobe changes (roughness), R − R_gt = Δ · w with a ground-truth
weight w, and the term is ``|log1p(Δ · w / (R_gt + ε))|`` (the same value). w ≥ 0 for diffuse and
roughness; for specular under f_d = D(1 − S)/π, w = c a ((1 − w_F) lobe − D/π) takes either sign.

Clamps follow torch's gradient conventions (``clamp_min``/``clamp_max`` pass the gradient at the
bound, ``abs`` and ``sign`` give 0 at 0), and prediction and ground truth are evaluated by the same
functions, so a map equal to the ground truth gets a gradient of exactly zero.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import torch

from method.material import numerics as nm
from method.material.brdf import fresnel_weight
from method.material.conventions import LossConvention

Maps = dict[str, torch.Tensor]
CH = 2
"""The channel dimension of the planar layout."""


class Configurations(NamedTuple):
    """Unit light, view and half vectors (B, n, 3, *S), |h|², v·h and the convention's factor c (B, n, 1, *S);
    no map changes them."""

    light: torch.Tensor
    view: torch.Tensor
    half: torch.Tensor
    half2: torch.Tensor
    v_dot_h: torch.Tensor
    scale: torch.Tensor


class _Dots(NamedTuple):
    """Cosines of one normal with the configurations, (B, n, 1, *S) each (``*_raw``: before the clamps)."""

    a: torch.Tensor
    b: torch.Tensor
    c: torch.Tensor
    c2: torch.Tensor
    s2: torch.Tensor
    a_raw: torch.Tensor
    b_raw: torch.Tensor
    c_raw: torch.Tensor
    cross2: torch.Tensor


class _Lobe(NamedTuple):
    """The specular lobe (B, n, 1, *S) and what its derivatives need."""

    lobe: torch.Tensor
    r: torch.Tensor
    alpha: torch.Tensor
    k: torch.Tensor
    q: torch.Tensor
    g_l: torch.Tensor
    g_v: torch.Tensor


def _c(x: torch.Tensor, i: int) -> torch.Tensor:
    return x.narrow(CH, i, 1)


def _dot(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """x·y over the channel dimension, keeping it: (..., 3, *S) -> (..., 1, *S)."""
    out = _c(x, 0) * _c(y, 0)
    out.addcmul_(_c(x, 1), _c(y, 1))
    return out.addcmul_(_c(x, 2), _c(y, 2))


def _normalize(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(x / m, m, |x|²) with m = sqrt(max(|x|², NORM_EPS²)) (numerics.safe_normalize)."""
    sq = _dot(x, x)
    m = torch.sqrt(sq.clamp_min(nm.NORM_EPS * nm.NORM_EPS))
    return x / m, m, sq


@torch.no_grad()
def configurations(light: torch.Tensor, view: torch.Tensor, conv: LossConvention,
                   geometric: torch.Tensor | None = None) -> Configurations:
    """Normalise l, v (B, n, 3, *S) (any length, any strides), form h = (l̂ + v̂)/|l̂ + v̂| and c
    (``conv.scale``; ``geometric``: planar geometric normals (B, 1, 3, *S), None: +z).

    The inputs are copied to planar memory order first: a ``movedim`` view of channels-last vectors keeps
    channel stride 1, and elementwise results inherit that order (every later channel slice would be strided).
    """
    l = nm.safe_normalize(light.contiguous(), dim=CH)
    v = nm.safe_normalize(view.contiguous(), dim=CH)
    h = nm.safe_normalize(l + v, dim=CH)
    return Configurations(l, v, h, _dot(h, h), _dot(v, h).clamp_min_(nm.DOT_MIN), conv.scale(l, geometric, dim=CH))


def _dots(n_unit: torch.Tensor, cf: Configurations) -> _Dots:
    """Clamped cosines as method.material.brdf.normal_dots forms them (same clamps, same s² rule)."""
    a_raw, b_raw, c_raw = _dot(n_unit, cf.light), _dot(n_unit, cf.view), _dot(n_unit, cf.half)
    nx, ny, nz = (_c(n_unit, i) for i in range(3))
    hx, hy, hz = (_c(cf.half, i) for i in range(3))
    cross2 = (ny * hz).addcmul_(nz, hy, value=-1.0).square_()
    cross2 += (nz * hx).addcmul_(nx, hz, value=-1.0).square_()
    cross2 += (nx * hy).addcmul_(ny, hx, value=-1.0).square_()
    s2 = torch.where(c_raw > 0, cross2.clamp_max(1.0), 1.0)
    c = c_raw.clamp_min(nm.DOT_MIN)
    return _Dots(a_raw.clamp_min(nm.DOT_MIN), b_raw.clamp_min(nm.DOT_MIN), c, c * c, s2, a_raw, b_raw, c_raw, cross2)


def _lobe(d: _Dots, roughness: torch.Tensor) -> _Lobe:
    """``0.25 · D_ggx / (g_l g_v)`` (method.material.brdf.specular_lobe) and its pieces."""
    r = roughness.clamp_min(nm.ROUGHNESS_MIN)
    alpha = r * r
    k = 0.5 * alpha
    q = torch.addcmul(d.s2, d.c2, alpha * alpha)
    one_minus_k = 1.0 - k
    g_l = torch.addcmul(k, d.a, one_minus_k)
    g_v = torch.addcmul(k, d.b, one_minus_k)
    lobe = (alpha / q).square_().mul_(0.25 / math.pi).div_(g_l * g_v)
    return _Lobe(lobe, r, alpha, k, q, g_l, g_v)


def _radiance_eps(t: torch.Tensor, a: torch.Tensor, cf: Configurations, eps: float) -> torch.Tensor:
    """``c · t · a + ε`` (B, n, 3, *S) from ``t = f_d + F · lobe``: the one form used for prediction and ground
    truth (a map equal to the ground truth must render bit for bit the same)."""
    return (t * (cf.scale * a)).add_(eps)


class GroundTruth(NamedTuple):
    """What every term needs of the ground truth under the configurations (no gradient)."""

    dots: _Dots
    lobe: torch.Tensor
    """The ground truth's lobe (B, n, 1, *S)."""
    fw: torch.Tensor
    """Fresnel weight 2^(−5.55473 (v·h)² − 6.98316 (v·h)) (B, n, 1, *S)."""
    fres: torch.Tensor
    """F (B, n, 3, *S)."""
    fd: torch.Tensor
    """f_d: D/π or D(1 − S)/π (B, 1, 3, *S)."""
    d_pi: torch.Tensor | None
    """D/π (B, 1, 3, *S) where f_d = D(1 − S)/π (the specular weight needs it), else None."""
    log_gt: torch.Tensor | None
    """log(R_gt + ε) (B, n, 3, *S) (only where the normal term is evaluated)."""
    inv: torch.Tensor
    """1 / (R_gt + ε) (B, n, 3, *S)."""


@torch.no_grad()
def ground_truth(g: Maps, cf: Configurations, conv: LossConvention, with_log: bool) -> GroundTruth:
    """The ground truth's pieces. ``g``: planar maps (B, 1, C, *S), all four keys."""
    n_unit, _, _ = _normalize(g["normal"])
    dots = _dots(n_unit, cf)
    lobe = _lobe(dots, g["roughness"]).lobe
    fw = fresnel_weight(cf.v_dot_h)
    spec = g["specular"]
    fres = torch.addcmul(spec, 1.0 - spec, fw)  # S + (1 − S) w
    fd = conv.diffuse_f(g["diffuse"], spec)
    d_pi = g["diffuse"] / math.pi if conv.diffuse_model != "D/pi" else None
    e = _radiance_eps(torch.addcmul(fd, fres, lobe), dots.a, cf, conv.log_eps)
    log_gt = torch.log(e) if with_log else None
    return GroundTruth(dots, lobe, fw, fres, fd, d_pi, log_gt, e.reciprocal_())


# ---------------------------------------------------------------------------------------- terms
def _affine_term(delta: torch.Tensor, w: torch.Tensor, need_grad: bool, nonnegative: bool):
    """Σ over configurations and channels of |log1p(Δ w)|, Δ (B, 1, C, *S), w (B, n, C, *S).

    With w ≥ 0 (``nonnegative``) log1p(Δ w) has the sign of Δ for every configuration, so Σ_n |·| = |Σ_n ·|
    and the gradient is sign(Δ) Σ_n w / (1 + Δ w); otherwise Σ_n |·| and Σ_n sign(Δ w) w / (1 + Δ w).
    ``w`` is overwritten.
    """
    x = w * delta
    if nonnegative:
        value = torch.log1p(x).sum(1).abs_().sum(1)  # (B, *S)
    else:
        value = torch.log1p(x).abs_().sum((1, CH))
    if not need_grad:
        return value, None
    if nonnegative:
        return value, w.div_(x + 1.0).sum(1, keepdim=True).mul_(torch.sign(delta))
    return value, w.div_(x + 1.0).mul_(torch.sign(x)).sum(1, keepdim=True)


def _diffuse_term(p: torch.Tensor, g: Maps, gt: GroundTruth, cf: Configurations, need_grad: bool):
    """w = c a (1 − S)/π / (R_gt + ε) (f_d = D(1 − S)/π) or c a / π / (R_gt + ε) (f_d = D/π): ≥ 0."""
    kd = (1.0 - g["specular"]) / math.pi if gt.d_pi is not None else 1.0 / math.pi
    return _affine_term(p - g["diffuse"], (cf.scale * gt.dots.a) * kd * gt.inv, need_grad, True)


def _specular_term(p: torch.Tensor, g: Maps, gt: GroundTruth, cf: Configurations, need_grad: bool):
    """w = c a ((1 − w_F) lobe [− D/π]) / (R_gt + ε): the bracket is ∂(f_d + F lobe)/∂S."""
    w = (1.0 - gt.fw) * gt.lobe  # (B, n, 1, *S)
    if gt.d_pi is not None:
        w = w - gt.d_pi  # (B, n, 3, *S)
    w = w * (cf.scale * gt.dots.a) * gt.inv
    return _affine_term(p - g["specular"], w, need_grad, gt.d_pi is None)


def _roughness_term(p: torch.Tensor, g: Maps, gt: GroundTruth, cf: Configurations, need_grad: bool):
    """Σ_{n,c} |log1p(Δlobe · w_c)|, w = c a F / (R_gt + ε); the sign of Δlobe is shared by the channels."""
    d = gt.dots
    lp = _lobe(d, p)
    delta = lp.lobe - gt.lobe  # (B, n, 1, *S)
    w = gt.fres * (cf.scale * d.a)
    w.mul_(gt.inv)
    x = w * delta
    value = torch.log1p(x).sum(CH).abs_().sum(1)  # (B, *S)
    if not need_grad:
        return value, None
    # dV/d ln lobe = sign(Δ) Σ_c w_c / (1 + x_c) · lobe
    gl = w.div_(x.add_(1.0)).sum(CH, keepdim=True).mul_(torch.sign(delta)).mul_(lp.lobe)
    r = lp.r
    dlog = (8.0 * r * lp.alpha) * d.c2
    dlog.div_(lp.q).neg_().add_(4.0 / r)
    dlog -= torch.div(r * (1.0 - d.a), lp.g_l)
    dlog -= torch.div(r * (1.0 - d.b), lp.g_v)
    grad = gl.mul_(dlog).sum(1, keepdim=True).mul_(p >= nm.ROUGHNESS_MIN)
    return value, grad


def _normal_term(p: torch.Tensor, g: Maps, gt: GroundTruth, cf: Configurations, eps: float, need_grad: bool):
    """Σ_{n,c} |log(R(N̂) + ε) − log(R_gt + ε)| with the ground truth's D, R, S; gradient through n̂ (c does not
    depend on the predicted normal: it uses the geometric one)."""
    n_unit, m, sq = _normalize(p)
    d = _dots(n_unit, cf)
    lp = _lobe(d, g["roughness"])
    t = torch.addcmul(gt.fd, gt.fres, lp.lobe)  # f_d + F lobe (B, n, 3, *S)
    e = _radiance_eps(t, d.a, cf, eps)  # R + ε
    y = torch.log(e).sub_(gt.log_gt)
    value = y.abs().sum((1, CH))  # (B, *S)
    if not need_grad:
        return value, None
    gr = torch.sign(y).div_(e)  # dV/dR (B, n, 3, *S)
    direct = (gr * t).sum(CH, keepdim=True).mul_(cf.scale)  # dV/da through R's factor a
    gl = (gr.mul_(gt.fres)).sum(CH, keepdim=True).mul_(cf.scale * d.a).mul_(lp.lobe)  # dV/d ln lobe
    one_minus_k = 1.0 - lp.k
    ga = direct.sub_(gl * one_minus_k / lp.g_l).mul_(d.a_raw >= nm.DOT_MIN)
    gb = (gl * one_minus_k / lp.g_v).neg_().mul_(d.b_raw >= nm.DOT_MIN)
    gq = (gl / lp.q).mul_(-2.0)  # dV/dq
    gc = (gq * d.c).mul_(2.0 * lp.alpha * lp.alpha).mul_(d.c_raw >= nm.DOT_MIN)
    gs = gq.mul_((d.c_raw > 0) & (d.cross2 <= 1.0))  # dV/ds²
    # dV/dn̂ = Σ_n ga l + gb v + (gc − 2 gs (n̂·h)) h + 2 gs |h|² n̂
    gh = gc.addcmul_(gs, d.c_raw, value=-2.0)
    gn = (ga * cf.light).addcmul_(gb, cf.view).addcmul_(gh, cf.half).sum(1, keepdim=True)
    gn.addcmul_(n_unit, gs.mul_(cf.half2).sum(1, keepdim=True), value=2.0)
    # through n̂ = N̂ / max(|N̂|, NORM_EPS): (gn − n̂ (n̂·gn) [|N̂|² ≥ NORM_EPS²]) / m
    radial = _dot(n_unit, gn).mul_(sq >= nm.NORM_EPS * nm.NORM_EPS)
    return value, gn.addcmul_(n_unit, radial, value=-1.0).div_(m)


# ---------------------------------------------------------------------------------------- autograd
class _PixelLocal(torch.autograd.Function):
    """Per-pixel sums ``value`` (B, *S) of a function of ``x`` (B, 1, C, *S) whose gradient is pixel-local.

    ``evaluate(x, need_grad) -> (value, grad)`` runs in the forward pass; backward is grad_out · grad.
    """

    @staticmethod
    def forward(ctx, x, evaluate, need_grad):
        value, grad = evaluate(x, need_grad)
        if need_grad:
            ctx.save_for_backward(grad)
        return value

    @staticmethod
    @torch.autograd.function.once_differentiable
    def backward(ctx, grad_out):
        (grad,) = ctx.saved_tensors
        return grad_out.unsqueeze(1).unsqueeze(1) * grad, None, None


def disentangled_pixel_sums(
    p: Maps, g: Maps, light: torch.Tensor, view: torch.Tensor, present: list[str], conv: LossConvention,
    geometric: torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """For each key k of ``present``: Σ over configurations and the 3 render channels of
    |log(R_k + ε) − log(R_gt + ε)|, R_k rendering p[k] with g's other maps; (B, *S) per pixel/point.

    Args:
        p, g: planar maps (B, 1, C, *S) (normal, diffuse, roughness, specular); only p[k] for k in
            ``present`` receives gradient (g is detached).
        light, view: (B, n, 3, *S) directions from the surface towards light and camera (any length).
        present: the terms to evaluate.
        conv: a log convention (``conv.is_log``) of :mod:`method.material.conventions`.
        geometric: planar geometric normals (B, 1, 3, *S) for the convention's factor c (None: +z).
    Returns:
        dict key -> (B, *S); divide by 3n for the per-element mean of eq. 5's term.
    """
    if not conv.is_log:
        raise ValueError(f"conv: the closed form needs a log convention, got {conv.name!r} (use the autograd path)")
    g = {k: v.detach() for k, v in g.items()}  # callers may pass tensors that require grad
    cf = configurations(light, view, conv, geometric)
    gt = ground_truth(g, cf, conv, with_log="normal" in present)
    evaluators: dict[str, Callable] = {
        "normal": lambda x, ng: _normal_term(x, g, gt, cf, conv.log_eps, ng),
        "diffuse": lambda x, ng: _diffuse_term(x, g, gt, cf, ng),
        "roughness": lambda x, ng: _roughness_term(x, g, gt, cf, ng),
        "specular": lambda x, ng: _specular_term(x, g, gt, cf, ng),
    }
    out = {}
    for k in present:
        x = p[k]
        out[k] = _PixelLocal.apply(x, evaluators[k], torch.is_grad_enabled() and x.requires_grad)
    return out
