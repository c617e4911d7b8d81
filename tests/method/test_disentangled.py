"""L_DR's closed-form per-pixel gradients (method.material.disentangled) against autograd through naive renders.

References: each term rendered with ``render_flat`` / ``render_points`` (one predicted map, ground
truth for the rest) and differentiated by autograd; the autograd path of the loss
(``closed_form=False``); finite differences (float64 ``gradcheck`` per term, also at the identity).
"""

from __future__ import annotations

import pytest
import torch

from method.material import extreme_grid
from method.material.disentangled import disentangled_pixel_sums
from method.material.lightview import sample_flat_lightview, sample_point_lightview
from method.material.losses import disentangled_reflection_loss, disentangled_rendering_loss
from method.material.render_flat import render_flat
from method.material.render_points import render_points

KEYS = ("normal", "diffuse", "roughness", "specular")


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
    """Autograd through render_flat: gradient of eq. 5's term for ``key`` (mean log-L1) w.r.t. pred[key]."""
    B, _, H, W = target["normal"].shape
    lv = sample_flat_lightview(B, H, W, n, torch.Generator().manual_seed(seed), dtype=pred[key].dtype)
    x = pred[key].detach().clone().requires_grad_()
    gt = render_flat(target, lv)
    term = (torch.log(render_flat({**target, key: x}, lv) + 0.01) - torch.log(gt + 0.01)).abs().mean()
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
    gt = render_points(normals, target["diffuse"], target["roughness"], target["specular"], lv)
    for k in target:
        x = pred[k].detach().clone().requires_grad_()
        vals = {**target, k: x}
        r = render_points(normals, vals["diffuse"], vals["roughness"], vals["specular"], lv)
        per_point = (torch.log(r + 0.01) - torch.log(gt + 0.01)).abs().mean(dim=(1, 3))  # (B, N)
        (per_point[mask].sum() / mask.sum()).backward()
        torch.testing.assert_close(pred[k].grad, x.grad, rtol=1e-9, atol=1e-13, msg=k)
        assert torch.equal(pred[k].grad[~mask], torch.zeros_like(pred[k].grad[~mask]))


def _pixel_sums(key, x, target, seed, n=5):
    """The term's per-pixel sums as a function of the predicted map x (B, C, H, W)."""
    B, _, H, W = target["normal"].shape
    lv = sample_flat_lightview(B, H, W, n, torch.Generator().manual_seed(seed), dtype=x.dtype)
    p = {k: v[:, None] for k, v in {**target, key: x}.items()}
    g = {k: v[:, None] for k, v in target.items()}
    return disentangled_pixel_sums(p, g, lv.light.movedim(-1, 2), lv.view.movedim(-1, 2), [key])[key]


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
        maps = extreme_grid(dtype, "cpu").as_maps()  # (1, C, 1, M): every stiff value of the issue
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
                    scale = b.abs().amax().clamp_min(1.0)
                    torch.testing.assert_close(a / scale, b / scale, rtol=0, atol=1e-9, msg=k)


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
