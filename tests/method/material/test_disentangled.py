"""L_DR's closed-form per-pixel gradients (method.material.disentangled) against autograd through naive renders.

References: each term rendered with ``render_flat`` / ``render_points`` (one predicted map, ground
truth for the rest), turned into the deschaintre convention's quantity by hand (:func:`deschaintre`) and
differentiated by autograd; the autograd path of the loss (``closed_form=False``); finite differences
(float64 ``gradcheck`` per term, also at the identity).
"""

from __future__ import annotations

import pytest
import torch

from method.material import extreme_grid, get_convention
from method.material.disentangled import disentangled_pixel_sums
from method.material.lightview import sample_flat_lightview, sample_point_lightview
from method.material.losses import disentangled_reflection_loss, disentangled_rendering_loss
from method.material.render_flat import render_flat
from method.material.render_points import render_points

KEYS = ("normal", "diffuse", "roughness", "specular")
DESCH = get_convention("deschaintre")


def deschaintre(radiance, diffuse, specular, light, n_dot_l, cos_geometric):
    """Their loss rendering from our physical one (π f N·l with f = D/π + F lobe): replace D/π by D(1 − S)/π
    (subtract D S N·l), scale by lampIntensity 1.5, divide by max(cos to the geometric normal, 0.001);
    compared as log(x + 0.1)."""
    return 1.5 * (radiance - diffuse * specular * n_dot_l) / cos_geometric.clamp_min(1e-3)


def _flat_desch(maps, lv):
    m = {k: v.permute(0, 2, 3, 1)[:, None] for k, v in maps.items()}  # (B, 1, H, W, C)
    l = torch.nn.functional.normalize(lv.light, dim=-1)
    a = (torch.nn.functional.normalize(m["normal"], dim=-1) * l).sum(-1, keepdim=True).clamp_min(0)
    r = render_flat(maps, lv).permute(0, 1, 3, 4, 2)  # (B, n, H, W, 3)
    return deschaintre(r, m["diffuse"], m["specular"], l, a, l[..., 2:3])


def make_maps(seed, B=2, H=5, W=4, dtype=torch.float64, normal_scale=1.0):
    g = torch.Generator().manual_seed(seed)
    n = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64).view(1, 3, 1, 1) + 0.4 * torch.randn(
        B, 3, H, W, generator=g, dtype=torch.float64)
    maps = {"normal": normal_scale * torch.nn.functional.normalize(n, dim=1),
            "diffuse": torch.rand(B, 3, H, W, generator=g, dtype=torch.float64),
            "roughness": 0.05 + 0.9 * torch.rand(B, 1, H, W, generator=g, dtype=torch.float64),
            "specular": 0.02 + 0.9 * torch.rand(B, 3, H, W, generator=g, dtype=torch.float64)}
    return {k: v.to(dtype) for k, v in maps.items()}


def naive_term_grads(pred, target, key, n, seed):
    """Autograd through render_flat: gradient of eq. 5's term for ``key`` (mean log-L1 of the deschaintre
    quantity) w.r.t. pred[key]."""
    B, _, H, W = target["normal"].shape
    lv = sample_flat_lightview(B, H, W, n, torch.Generator().manual_seed(seed), dtype=pred[key].dtype)
    x = pred[key].detach().clone().requires_grad_()
    gt = _flat_desch(target, lv)
    term = (torch.log(_flat_desch({**target, key: x}, lv) + 0.1) - torch.log(gt + 0.1)).abs().mean()
    term.backward()
    return term.detach(), x.grad


@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("normal_scale", (1.0, 0.3, 4.0))
def test_each_term_and_gradient_match_autograd_through_naive_renders(key, normal_scale):
    target = make_maps(0, normal_scale=normal_scale)
    pred = make_maps(1, normal_scale=normal_scale)
    want_value, want_grad = naive_term_grads(pred, target, key, 9, seed=3)
    x = pred[key].clone().requires_grad_()
    # the other three terms are exactly 0 (their maps equal the ground truth)
    got = disentangled_rendering_loss({**target, key: x}, target, 9, torch.Generator().manual_seed(3))
    got.backward()
    torch.testing.assert_close(got.detach(), want_value, rtol=1e-12, atol=1e-14)
    torch.testing.assert_close(x.grad, want_grad, rtol=1e-9, atol=1e-13)


@pytest.mark.parametrize("dt", (torch.float32, torch.float64), ids=str)
def test_closed_form_equals_the_autograd_path(dt):
    dtype = dt
    target, pred = make_maps(0, H=7, W=6, dtype=dtype), make_maps(1, H=7, W=6, dtype=dtype)
    out = {}
    for closed in (True, False):
        leaves = {k: v.clone().requires_grad_() for k, v in pred.items()}
        loss = disentangled_rendering_loss(leaves, target, 9, torch.Generator().manual_seed(1), closed_form=closed)
        loss.backward()
        out[closed] = (loss.detach(), {k: v.grad for k, v in leaves.items()})
    tol = dict(rtol=1e-5, atol=1e-6) if dtype == torch.float32 else dict(rtol=1e-11, atol=1e-13)
    torch.testing.assert_close(out[True][0], out[False][0], **tol)
    for k in KEYS:
        torch.testing.assert_close(out[True][1][k], out[False][1][k], **tol, msg=k)


def test_points_closed_form_equals_autograd_through_render_points():
    g = torch.Generator().manual_seed(0)
    normals = torch.nn.functional.normalize(torch.randn(2, 30, 3, generator=g, dtype=torch.float64), dim=-1)
    target = {"diffuse": torch.rand(2, 30, 3, generator=g, dtype=torch.float64),
              "roughness": 0.05 + 0.9 * torch.rand(2, 30, 1, generator=g, dtype=torch.float64),
              "specular": torch.rand(2, 30, 3, generator=g, dtype=torch.float64)}
    pred = {k: v.flip(1).clone().requires_grad_() for k, v in target.items()}
    mask = torch.rand(2, 30, generator=g) > 0.2
    disentangled_reflection_loss(pred, target, normals, 6, torch.Generator().manual_seed(4), mask=mask).backward()
    lv = sample_point_lightview(normals, 6, torch.Generator().manual_seed(4))
    a = (normals[:, None] * lv.light).sum(-1, keepdim=True).clamp_min(0)  # (B, n, N, 1): also the geometric cosine

    def quantity(v):
        r = render_points(normals, v["diffuse"], v["roughness"], v["specular"], lv)
        return deschaintre(r, v["diffuse"][:, None], v["specular"][:, None], lv.light, a, a)

    gt = quantity(target)
    for k in target:
        x = pred[k].detach().clone().requires_grad_()
        per_point = (torch.log(quantity({**target, k: x}) + 0.1) - torch.log(gt + 0.1)).abs().mean(dim=(1, 3))
        (per_point[mask].sum() / mask.sum()).backward()
        torch.testing.assert_close(pred[k].grad, x.grad, rtol=1e-9, atol=1e-13, msg=k)
        assert torch.equal(pred[k].grad[~mask], torch.zeros_like(pred[k].grad[~mask]))


def _pixel_sums(key, x, target, seed, n=5):
    """The term's per-pixel sums as a function of the predicted map x (B, C, H, W)."""
    B, _, H, W = target["normal"].shape
    lv = sample_flat_lightview(B, H, W, n, torch.Generator().manual_seed(seed), dtype=x.dtype)
    p = {k: v[:, None] for k, v in {**target, key: x}.items()}
    g = {k: v[:, None] for k, v in target.items()}
    return disentangled_pixel_sums(p, g, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), [key], DESCH)[key]


@pytest.mark.parametrize("key", KEYS)
def test_gradcheck_float64_per_term_and_at_the_identity(key):
    target = make_maps(0, B=1, H=2, W=3)
    pred = make_maps(2, B=1, H=2, W=3)
    x = pred[key].clone().requires_grad_()
    assert torch.autograd.gradcheck(lambda x: _pixel_sums(key, x, target, 6), (x,), eps=1e-6, atol=1e-6, rtol=1e-5)
    # at the identity: value and gradient exactly 0 (|·| has its kink there, torch's convention is 0)
    x0 = target[key].clone().requires_grad_()
    value = _pixel_sums(key, x0, target, 6)
    (grad,) = torch.autograd.grad(value.sum(), x0)
    assert torch.equal(value, torch.zeros_like(value)) and torch.equal(grad, torch.zeros_like(grad))
    # next to it (a 1e-3 step, ≫ gradcheck's 1e-6) the closed form still matches finite differences
    x1 = (target[key] + 1e-3).requires_grad_()
    assert torch.autograd.gradcheck(lambda x: _pixel_sums(key, x, target, 6), (x1,), eps=1e-6, atol=1e-6, rtol=1e-5)


def test_extreme_grid_closed_form_matches_autograd_path_in_float64_and_is_finite_in_float32():
    for dtype in (torch.float64, torch.float32):
        maps = extreme_grid(dtype, "cpu").as_maps()  # (1, C, 1, M): every stiff value of the grid
        target = {k: v.clone() for k, v in maps.items()}
        target["roughness"] = torch.zeros_like(target["roughness"])  # ground-truth roughness exactly 0
        target["specular"] = target["specular"].roll(7, dims=-1)
        target["normal"] = target["normal"].roll(3, dims=-1)
        for pred_src, tgt in ((maps, target), (target, maps)):
            grads = {}
            for closed in (True, False):
                leaves = {k: v.clone().requires_grad_() for k, v in pred_src.items()}
                loss = disentangled_rendering_loss(leaves, tgt, 9, torch.Generator().manual_seed(0),
                                                   closed_form=closed)
                loss.backward()
                assert torch.isfinite(loss)
                grads[closed] = {k: v.grad for k, v in leaves.items()}
                for k, v in grads[closed].items():
                    assert torch.isfinite(v).all(), (dtype, closed, k)
            if dtype == torch.float64:
                for k in KEYS:
                    a, b = grads[True][k], grads[False][k]
                    # S = 1e-45 against 0 sits on |·|'s kink: the autograd renders differ by ~1e-45 · ∂R/∂S, which
                    # rounds away (value 0, gradient 0), while the closed form keeps the sign of Δ · w (a one-sided
                    # derivative, also a subgradient). Both are right; compare elsewhere.
                    kink = (pred_src[k] - tgt[k]).abs() < 1e-30
                    kink &= pred_src[k] != tgt[k]
                    scale = b.abs().amax().clamp_min(1.0)
                    torch.testing.assert_close(torch.where(kink, 0.0, a / scale), torch.where(kink, 0.0, b / scale),
                                               rtol=0, atol=1e-9, msg=k)


def test_zero_normal_prediction_has_a_finite_gradient_matching_autograd():
    target, pred = make_maps(0), make_maps(1)
    pred["normal"][0, :, 1, 1] = 0.0  # |N̂| below NORM_EPS: n̂ = N̂ / NORM_EPS = 0
    pred["normal"][1, :, 2, 0] = 1e-9
    grads = []
    for closed in (True, False):
        x = pred["normal"].clone().requires_grad_()
        disentangled_rendering_loss({**pred, "normal": x}, target, 9, torch.Generator().manual_seed(2),
                                    closed_form=closed).backward()
        grads.append(x.grad)
    assert torch.isfinite(grads[0]).all()
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-9, atol=1e-9)


def test_closed_form_refuses_a_plain_l1_convention():
    target = make_maps(0, B=1, H=2, W=2)
    lv = sample_flat_lightview(1, 2, 2, 3, torch.Generator().manual_seed(0), dtype=torch.float64)
    p = {k: v[:, None] for k, v in target.items()}
    with pytest.raises(ValueError, match="closed form needs a log convention"):
        disentangled_pixel_sums(p, p, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), ["diffuse"],
                                get_convention("thesis"))


def test_closed_form_is_first_order_and_the_autograd_path_gives_second_derivatives():
    target, pred = make_maps(0, H=2, W=2), make_maps(1, H=2, W=2)
    x = pred["roughness"].clone().requires_grad_()
    loss = disentangled_rendering_loss({**pred, "roughness": x}, target, 3, torch.Generator().manual_seed(0),
                                       closed_form=False)
    (g,) = torch.autograd.grad(loss, x, create_graph=True)
    (h,) = torch.autograd.grad(g.sum(), x)
    assert torch.isfinite(h).all() and h.abs().sum() > 0
    loss = disentangled_rendering_loss({**pred, "roughness": x}, target, 3, torch.Generator().manual_seed(0))
    (g,) = torch.autograd.grad(loss, x, create_graph=True)
    with pytest.raises(RuntimeError, match="once_differentiable|does not require grad"):
        torch.autograd.grad(g.sum(), x)
