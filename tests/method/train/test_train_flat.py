"""Flat-network training task: sampling, capture inputs, every loss, a short run lowers the loss, evaluation and
the trivial predictors."""

from __future__ import annotations

import pytest
import torch

from method.metrics.maps import map_ssim
from method.nets.flat_net import FlatNetConfig
from method.train.flat import (
    FLAT_LOSSES,
    FlatTask,
    FlatTaskConfig,
    constant_maps,
    evaluate_flat,
    evaluate_flat_swatches,
    evaluation_inputs,
    train_mean_maps,
)
from method.train.flat import synthetic_swatches as _synthetic
from method.train.loop import LoopConfig, step_generator, train

NET = FlatNetConfig(widths=(8, 16), global_width=8, features=8, head_width=8)


def synthetic_swatches(S: int, H: int, seed: int = 0) -> dict[str, torch.Tensor]:
    return _synthetic(S, H, torch.Generator().manual_seed(seed))


def test_sample_crops_and_is_seeded():
    task = FlatTask(FlatTaskConfig(batch=3, crop=8, net=NET), synthetic_swatches(2, 20))
    a = task.sample(step_generator(0, 3), torch.device("cpu"))
    b = task.sample(step_generator(0, 3), torch.device("cpu"))
    assert {k: tuple(v.shape) for k, v in a.items()} == {"normal": (3, 3, 8, 8), "diffuse": (3, 3, 8, 8),
                                                        "roughness": (3, 1, 8, 8), "specular": (3, 3, 8, 8)}
    for k in a:
        assert torch.equal(a[k], b[k])


def test_window_crops_carry_their_place_in_the_full_swatch():
    """crop_geometry="window": the surface is the full swatch's pixel centres of the crop (spacing 2/W, inside
    [−1, 1]); "whole": none (the crop spans [−1, 1]² itself); the maps drawn are the same either way."""
    from method.material.lightview import flat_positions

    sw = synthetic_swatches(2, 20)
    g = lambda: step_generator(0, 5)  # noqa: E731
    cpu = torch.device("cpu")
    maps, surface = FlatTask(FlatTaskConfig(batch=3, crop=8, net=NET), sw).sample_with_surface(g(), cpu)
    whole, none = FlatTask(FlatTaskConfig(batch=3, crop=8, crop_geometry="whole", net=NET), sw
                           ).sample_with_surface(g(), cpu)
    assert none is None and surface.shape == (3, 8, 8, 3)
    for k in maps:
        assert torch.equal(maps[k], whole[k])
    full = flat_positions(20, 20, torch.float32, "cpu")
    for b in range(3):  # each window is a block of the full grid: find its corner, compare the block
        r = int(((surface[b, 0, 0, 1] + 1) * 20 - 1) / 2 + 0.5)
        c = int(((surface[b, 0, 0, 0] + 1) * 20 - 1) / 2 + 0.5)
        torch.testing.assert_close(surface[b], full[r:r + 8, c:c + 8])
        # and the maps of that sample are that block of one of the swatches: the surface is where they lie
        assert any(torch.equal(maps["diffuse"][b], sw["diffuse"][i, :, r:r + 8, c:c + 8]) for i in range(2))


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="crop_geometry"):
        FlatTaskConfig(crop_geometry="tile")
    with pytest.raises(ValueError, match="loss"):
        FlatTaskConfig(loss="l2")
    with pytest.raises(ValueError, match="min_views"):
        FlatTaskConfig(min_views=0)
    with pytest.raises(ValueError, match="crop"):
        FlatTask(FlatTaskConfig(crop=64), synthetic_swatches(1, 16))


@pytest.mark.slow
def test_short_l1_run_reduces_loss(tmp_path):
    # 60 Adam steps (lr 2e-3) on 4 smooth swatches: the mean L1 of the last 10 steps falls below 80 % of the
    # first 10 (measured here, first/last 5 steps: 0.88 -> 0.56, 64 %; a frozen network stays at 100 %). Started
    # at the sigmoid's 0.5, not at the mean maps (from there, 60 steps move the loss by ~1 %).
    task = FlatTask(FlatTaskConfig(loss="l1", crop=16, net=NET, start_at_mean=False), synthetic_swatches(4, 32))
    res = train(task, LoopConfig(steps=60, lr=2e-3, device="cpu", checkpoint_every=0), tmp_path)
    loss = res.losses["loss"]
    assert loss.tail(10).mean() < 0.8 * loss.head(10).mean()


@pytest.mark.parametrize("convention", ("thesis", "deschaintre"))
def test_every_loss_gives_finite_gradients(convention):
    for name in FLAT_LOSSES:
        task = FlatTask(FlatTaskConfig(loss=name, crop=8, net=NET, convention=convention), synthetic_swatches(2, 12))
        torch.manual_seed(0)
        model = task.build_model()
        loss = task.loss(model, step_generator(0, 0), torch.device("cpu"))
        loss.backward()
        assert torch.isfinite(loss) and loss > 0, name
        grads = [p.grad for p in model.parameters() if p.grad is not None]
        assert grads and all(torch.isfinite(gr).all() for gr in grads), name


def test_ssim_of_ground_truth_is_one_and_evaluation_is_seeded():
    sw = synthetic_swatches(2, 16)
    perfect = map_ssim(sw, sw)
    for v in perfect.values():
        torch.testing.assert_close(v, torch.ones_like(v))
    torch.manual_seed(0)
    model = FlatTask(FlatTaskConfig(net=NET, crop=None), sw).build_model()
    a, b = evaluate_flat(model, sw, views=3), evaluate_flat(model, sw, views=3)
    assert a == b and set(a) == {"normal", "diffuse", "roughness", "specular", "mean"}
    assert all(-1 <= v <= 1 for v in a.values()) and a["mean"] < 0.99
    # per swatch: the inputs of swatch i depend on (seed, i) only, so a subset scores as in the whole set
    per = evaluate_flat_swatches(model, sw, views=3)
    sub = evaluate_flat_swatches(model, sw, views=3, indices=[1])
    for k in per:
        assert per[k].shape == (2,) and torch.equal(sub[k], per[k][1:])
    assert torch.equal(evaluation_inputs(sw, 1, views=3, seed=0, config=model_cfg_capture()),
                       evaluation_inputs(sw, 1, views=3, seed=0, config=model_cfg_capture()))
    assert not torch.equal(evaluation_inputs(sw, 1, views=3, seed=0, config=model_cfg_capture()),
                           evaluation_inputs(sw, 1, views=3, seed=1, config=model_cfg_capture()))


def model_cfg_capture():
    return FlatTaskConfig().capture


def test_trivial_predictors():
    sw = synthetic_swatches(3, 16)
    const = constant_maps(sw)
    assert torch.equal(const["normal"][:, 2], torch.ones(3, 16, 16)) and (const["normal"][:, :2] == 0).all()
    assert all((const[k] == 0.5).all() for k in ("diffuse", "roughness", "specular"))
    mean = train_mean_maps(sw, {k: v[:2] for k, v in sw.items()})
    for k in ("diffuse", "roughness", "specular"):
        want = sw[k].double().mean(dim=(0, 2, 3))  # per channel over every training pixel
        torch.testing.assert_close(mean[k][1, :, 5, 7].double(), want.to(torch.float32).double())
        assert mean[k].shape == (2, *sw[k].shape[1:])
    # SSIM of a constant map against the target is the luminance term only where the target is constant too:
    # a constant target 0.25 against the 0.5 prediction: (2·0.25·0.5 + C1)/(0.25² + 0.5² + C1), C1 = 1e-4
    flat = {k: torch.full_like(v[:1], 0.25) for k, v in sw.items() if k != "normal"}
    s = map_ssim(constant_maps(flat | {"normal": sw["normal"][:1]}), flat)
    assert s["diffuse"].item() == pytest.approx((2 * 0.25 * 0.5 + 1e-4) / (0.25**2 + 0.5**2 + 1e-4), rel=1e-5)


def test_flat_resume_equals_uninterrupted(tmp_path):
    # 2 steps, stop, resume to 4 == 4 steps straight: the on-the-fly renders and views depend only on (seed, step)
    sw = synthetic_swatches(3, 16)
    cfg = FlatTaskConfig(loss="rendering", crop=8, net=NET)
    full = train(FlatTask(cfg, sw), LoopConfig(seed=3, steps=4, device="cpu"), tmp_path / "full")
    train(FlatTask(cfg, sw), LoopConfig(seed=3, steps=2, device="cpu"), tmp_path / "r")
    resumed = train(FlatTask(cfg, sw), LoopConfig(seed=3, steps=4, device="cpu"), tmp_path / "r")
    for (k, a), b in zip(full.model.state_dict().items(), resumed.model.state_dict().values()):
        assert torch.equal(a, b), k
    assert full.losses["loss"].tolist() == resumed.losses["loss"].tolist()


def test_training_starts_at_train_mean():
    """A FlatTask's model starts at map_means of its swatches (start_at_mean, the default), and off it starts at
    the sigmoid's 0.5 (a zero bias)."""
    from method.train.flat import map_means

    sw = synthetic_swatches(4, 16, seed=3)
    torch.manual_seed(0)
    model = FlatTask(FlatTaskConfig(crop=8, net=NET), sw).build_model()
    bias = model.head[-1].bias.detach().double()
    m = map_means(sw)
    torch.testing.assert_close(torch.sigmoid(bias[2:5]), m["diffuse"], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(torch.sigmoid(bias[6:9]), m["specular"], rtol=1e-5, atol=1e-6)
    off = FlatTask(FlatTaskConfig(crop=8, net=NET, start_at_mean=False), sw).build_model()
    assert torch.sigmoid(off.head[-1].bias[2:9]).sub(0.5).abs().max() < 0.3  # PyTorch's uniform bias init
