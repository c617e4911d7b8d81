"""method.metrics.maps (re-exported by bench.metrics.maps): RMSE with masks and per-map SSIM, against naive
loops and skimage."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from skimage.metrics import structural_similarity

import bench.metrics.maps
from method.metrics.maps import map_ssim, rmse


def _naive_rmse(p, t, m):
    out = []
    for b in range(p.shape[0]):
        acc, n = 0.0, 0
        for c in range(p.shape[1]):
            for i in range(p.shape[2]):
                for j in range(p.shape[3]):
                    if m is None or m[b, i, j]:
                        acc += float(p[b, c, i, j] - t[b, c, i, j]) ** 2
                        n += 1
        out.append(math.sqrt(acc / n) if n else math.nan)
    return out


class TestRMSE:
    def test_matches_naive_loop(self, device, dtype):
        g = torch.Generator().manual_seed(0)
        p = torch.rand(2, 3, 5, 4, generator=g, dtype=torch.float64)
        t = torch.rand(2, 3, 5, 4, generator=g, dtype=torch.float64)
        m = torch.rand(2, 5, 4, generator=g) > 0.4
        for mask in (None, m):
            got = rmse(p.to(device, dtype), t.to(device, dtype), None if mask is None else mask.to(device))
            assert got.dtype == dtype
            assert np.allclose(got.cpu().double().numpy(), _naive_rmse(p, t, mask), rtol=1e-5)

    def test_known_offset(self):
        # A constant offset of 0.3 on half the channels: RMSE = sqrt(0.3² / 2).
        p = torch.zeros(1, 2, 3, 3, dtype=torch.float64)
        t = p.clone()
        t[:, 0] = 0.3
        assert rmse(p, t).item() == pytest.approx(0.3 / math.sqrt(2), abs=1e-12)

    def test_empty_mask_is_nan(self):
        p = torch.zeros(1, 1, 2, 2)
        assert torch.isnan(rmse(p, p, torch.zeros(1, 2, 2, dtype=torch.bool))).all()

    def test_rejects_bad_input(self):
        p = torch.zeros(1, 3, 4, 4)
        with pytest.raises(ValueError, match="target: expected the shape of pred"):
            rmse(p, torch.zeros(1, 3, 4, 5))
        with pytest.raises(ValueError, match="mask: expected shape"):
            rmse(p, p, torch.ones(1, 4, 5, dtype=torch.bool))
        with pytest.raises(ValueError, match="mask: expected dtype torch.bool"):
            rmse(p, p, torch.ones(1, 4, 4))


class TestMapSSIM:
    def test_matches_skimage_per_map(self):
        rng = np.random.default_rng(0)
        H = W = 16
        n = rng.standard_normal((1, 3, H, W))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        target = {"normal": n, "diffuse": rng.random((1, 3, H, W)), "roughness": rng.random((1, 1, H, W))}
        pred = {k: np.clip(v + 0.05 * rng.standard_normal(v.shape), -1 if k == "normal" else 0, 1)
                for k, v in target.items()}
        got = map_ssim({k: torch.from_numpy(v) for k, v in pred.items()},
                       {k: torch.from_numpy(v) for k, v in target.items()})
        assert set(got) == {"normal", "diffuse", "roughness", "mean"}  # specular absent ⇒ not scored
        want = {}
        for k in target:
            a, b = pred[k][0], target[k][0]
            if k == "normal":
                a, b = (a + 1) / 2, (b + 1) / 2
            want[k] = structural_similarity(np.clip(a, 0, 1), b, gaussian_weights=True, sigma=1.5,
                                            use_sample_covariance=False, data_range=1.0, channel_axis=0)
            assert abs(got[k].item() - want[k]) < 1e-6
        assert abs(got["mean"].item() - np.mean(list(want.values()))) < 1e-6

    def test_rejects_missing_pred_and_bad_target(self):
        t = {"diffuse": torch.rand(1, 3, 12, 12)}
        with pytest.raises(ValueError, match="pred: missing map 'diffuse'"):
            map_ssim({}, t)
        with pytest.raises(ValueError, match="target: expected at least one of"):
            map_ssim(t, {"rgb": t["diffuse"]})
        with pytest.raises(ValueError, match=r"target\['diffuse'\]: expected values in \[0, 1\]"):
            map_ssim(t, {"diffuse": t["diffuse"] + 2})
        with pytest.raises(ValueError, match=r"target\['normal'\]: expected values in \[0, 1\]"):
            map_ssim({"normal": torch.zeros(1, 3, 12, 12)}, {"normal": torch.full((1, 3, 12, 12), 1.5)})

    def test_rule_clips_prediction_only(self):
        # One rule: a prediction outside [0, 1] is clipped (SSIM of the clipped map against the target), a target
        # within RANGE_TOL of the range is accepted; bench.metrics.maps re-exports the same function.
        assert bench.metrics.maps.map_ssim is map_ssim
        g = torch.Generator().manual_seed(0)
        t = {"roughness": torch.rand(1, 1, 16, 16, generator=g, dtype=torch.float64)}
        p = {"roughness": t["roughness"] * 3 - 1}
        got = map_ssim(p, t)["roughness"]
        want = map_ssim({"roughness": p["roughness"].clamp(0, 1)}, t)["roughness"]
        assert got.item() == want.item()
        edge = {"roughness": t["roughness"].clone()}
        edge["roughness"][0, 0, 0, 0] = 1 + 5e-7  # rounding of a stored 1.0
        assert torch.isfinite(map_ssim(edge, edge)["roughness"]).all()


def test_map_errors_reuses_a_given_map_ssim():
    """map_errors(..., ssim_linear=map_ssim(...)) gives exactly the values it computes itself; and the given values
    are the ones reported (a stand-in of 0.25 comes back as the albedos' ssim_linear)."""
    from method.metrics.maps import map_errors
    from method.train.flat import synthetic_swatches

    g = torch.Generator().manual_seed(0)
    target, pred = synthetic_swatches(2, 16, g), synthetic_swatches(2, 16, g)
    own = map_errors(pred, target)
    given = map_errors(pred, target, ssim_linear=map_ssim(pred, target))
    assert own.keys() == given.keys()
    for k in own:
        torch.testing.assert_close(own[k], given[k], rtol=0, atol=0)
    fake = {k: torch.full((2,), 0.25) for k in ("normal", "diffuse", "roughness", "specular")}
    assert float(map_errors(pred, target, ssim_linear=fake)[("diffuse", "ssim_linear")][0]) == 0.25
