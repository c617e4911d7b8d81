"""Direct optimisation of flat-swatch maps (method.material.direct): the truth is reached where the loss's only
minimum is the truth (L1, L_IR), the convergence rule stops where stated, and the scores against analytic cases."""

from __future__ import annotations

import math

import pytest
import torch

from method.material.direct import (
    ROUGHNESS_LOW,
    SPECULAR_LOW,
    DirectConfig,
    _normal,
    _slopes,
    downsample_maps,
    optimise_maps,
    render_error,
)
from method.material.lightview import LightView
from method.material.losses import rendering_loss
from method.metrics.maps import normal_angle_deg as angular_error_deg
from method.train.flat import synthetic_swatches


def _flat_start(gt):
    """Constant 0.5 maps with the flat normal (0, 0, 1), shaped like ``gt``."""
    out = {k: torch.full_like(v, 0.5) for k, v in gt.items()}
    out["normal"] = torch.zeros_like(gt["normal"])
    out["normal"][:, 2] = 1.0
    return out


@pytest.fixture
def gt():
    return synthetic_swatches(2, 8, torch.Generator().manual_seed(3))


@pytest.mark.parametrize("loss", ["L1", "L_IR"])
def test_losses_whose_only_minimum_is_the_truth_reach_it(gt, loss):
    # map L1 (deschaintre: plain on N, log on D and S, 2|R̂ − R|) and L_IR (eq. 22) vanish only at the truth, and the
    # synthetic swatch lies inside the bounds (roughness 0.2–0.8, specular 0.04–0.34)
    res = optimise_maps(_flat_start(gt), gt, DirectConfig(loss=loss, lr=0.02, window=25, max_steps=4000))
    assert res.converged
    for k in gt:
        err = (res.maps[k] - gt[k]).abs().max().item()
        assert err < 2e-3, (loss, k, err)
    assert res.losses[-1] < 1e-2 * res.losses[0]


def test_rendering_loss_fits_its_fixed_render(gt):
    # one fixed configuration: the optimised maps reproduce that render (the loss falls by 10x) whatever the maps
    g = torch.Generator().manual_seed(0)
    res = optimise_maps(_flat_start(gt), gt, DirectConfig(loss="L_R", n_renders=1, window=20, max_steps=600), g)
    assert res.losses[-1] < 0.1 * res.losses[0]
    assert res.steps == len(res.losses) <= 600


def test_the_rule_stops_after_the_stated_plateaus(gt):
    # start = truth with the flat normal (slopes exactly 0): the L1 loss is 0 at every step and so is its gradient,
    # so every comparison is a plateau (0 − 0 <= rtol · 0). The first is seen after 2 windows, each later one 2
    # windows after the previous: decays + 1 plateaus take 2 w (decays + 1) steps
    flat = {**gt, "normal": _flat_start(gt)["normal"]}
    for decays, window in ((0, 5), (2, 7)):
        res = optimise_maps(flat, flat, DirectConfig(loss="L1", window=window, decays=decays, max_steps=1000))
        assert res.losses.abs().max() == 0
        assert res.converged and res.steps == 2 * window * (decays + 1)
    res = optimise_maps(_flat_start(gt), gt, DirectConfig(loss="L1", window=50, max_steps=30))
    assert not res.converged and res.steps == 30


def test_bounds_are_kept(gt):
    start = _flat_start(gt)
    start["specular"] = torch.zeros_like(start["specular"])  # below the bound: projected first
    start["roughness"] = torch.full_like(start["roughness"], 2.0)
    target = {**gt, "specular": torch.zeros_like(gt["specular"]), "roughness": torch.zeros_like(gt["roughness"])}
    res = optimise_maps(start, target, DirectConfig(loss="L1", window=10, max_steps=200))
    assert res.maps["specular"].min() >= SPECULAR_LOW and res.maps["roughness"].min() >= ROUGHNESS_LOW
    assert res.maps["roughness"].max() <= 1 and res.maps["diffuse"].min() >= 0 and res.maps["diffuse"].max() <= 1
    # the bound is where the projection holds a value that the truth lies under
    assert res.maps["specular"].max().item() == pytest.approx(SPECULAR_LOW, abs=1e-6)


def test_normal_parametrisation_round_trip():
    n = torch.randn(3, 3, 4, 5, dtype=torch.float64)
    n[:, 2] = n[:, 2].abs() + 0.05
    n = n / n.norm(dim=1, keepdim=True)
    assert torch.allclose(_normal(_slopes(n)), n, atol=1e-12)


def test_render_error_of_a_diffuse_difference():
    # l = v = +z at every pixel: the renders differ by π·(ΔD/π)·N·l = ΔD (the specular part is the same for both),
    # and both stay under the clip at 1: RMSE = |ΔD| = 0.1
    H = W = 4
    up = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64)
    maps = {"normal": up.view(1, 3, 1, 1).expand(1, 3, H, W),
            "diffuse": torch.full((1, 3, H, W), 0.2, dtype=torch.float64),
            "roughness": torch.ones(1, 1, H, W, dtype=torch.float64),
            "specular": torch.full((1, 3, H, W), 0.04, dtype=torch.float64)}
    other = {**maps, "diffuse": maps["diffuse"] + 0.1}
    lv = LightView(up.expand(1, 1, H, W, 3), up.expand(1, 1, H, W, 3))
    assert render_error(maps, other, lv).item() == pytest.approx(0.1, abs=1e-12)
    assert render_error(maps, maps, lv).item() == 0.0


def test_angular_error_of_a_known_tilt():
    t = math.radians(30)
    a = torch.tensor([0.0, 0.0, 1.0]).view(1, 3, 1, 1).expand(2, 3, 3, 3)
    b = torch.tensor([math.sin(t), 0.0, math.cos(t)]).view(1, 3, 1, 1).expand(2, 3, 3, 3)
    assert angular_error_deg(a, b).tolist() == pytest.approx([30.0, 30.0], abs=1e-3)
    assert angular_error_deg(a, 2 * a).tolist() == pytest.approx([0.0, 0.0], abs=1e-2)  # lengths do not matter


def test_downsample_is_the_block_mean(gt):
    small = downsample_maps(gt, 4)
    assert small["diffuse"].shape == (2, 3, 4, 4)
    want = gt["diffuse"][:, :, :2, :2].mean(dim=(2, 3))  # the first 2×2 block
    assert torch.allclose(small["diffuse"][:, :, 0, 0], want)
    assert torch.allclose(small["normal"].norm(dim=1), torch.ones(2, 4, 4))
    assert downsample_maps(gt, 8)["diffuse"] is gt["diffuse"]
    with pytest.raises(ValueError, match="divisor"):
        downsample_maps(gt, 3)


def test_rendering_loss_at_the_truth_is_zero(gt):
    # the reference the direct L_R relies on: the truth is a minimum of any fixed set of renders
    assert rendering_loss(gt, gt, 3, torch.Generator().manual_seed(0)).item() == 0.0


def test_unknown_loss_is_refused():
    with pytest.raises(ValueError, match="loss: expected one of"):
        DirectConfig(loss="L2")
