"""method.material.landscape: regional minima against analytic grids and a brute-force reference; per-swatch loss
values against the public losses on one swatch at a time; the truth is the zero of every landscape."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from method.material import losses
from method.material.landscape import (
    landscape_minima,
    loss_per_swatch,
    regional_minima,
    specular_roughness_landscape,
)
from method.material.lightview import sample_flat_lightview
from method.train.flat import synthetic_swatches


def _strict_minima_naive(v: np.ndarray) -> set[tuple[int, int]]:
    """Cells strictly below each of their (up to 8) neighbours: the regional minima when no two values tie."""
    out = set()
    G1, G2 = v.shape
    for i in range(G1):
        for j in range(G2):
            nb = [v[a, b] for a in range(max(i - 1, 0), min(i + 2, G1)) for b in range(max(j - 1, 0), min(j + 2, G2))
                  if (a, b) != (i, j)]
            if all(v[i, j] < x for x in nb):
                out.add((i, j))
    return out


class TestRegionalMinima:
    def test_analytic_minima(self):
        # f = sin x sin y on x_k = 2πk/40, k = 1..39 (index k − 1): interior minima −1 at (π/2, 3π/2) and (3π/2, π/2)
        # (k = 10, 30). Borders count: at the corners (x_1, x_1) and (x_39, x_39) f ≈ +xy (resp. (2π−x)(2π−y)) rises
        # inwards, so both are minima of the box; at the other two corners f ≈ −x(2π−y) falls inwards (no minimum),
        # and along the edges f falls towards an interior minimum or a minimum corner
        x = 2 * math.pi * np.arange(1, 40) / 40
        v = np.sin(x)[:, None] * np.sin(x)[None, :]
        assert sorted(regional_minima(v)) == [(0, 0), (9, 29), (29, 9), (38, 38)]
        assert set(regional_minima(v)[:2]) == {(9, 29), (29, 9)}  # the two −1 first

    def test_against_brute_force_on_random_grids(self):
        rng = np.random.default_rng(0)
        for _ in range(20):
            v = rng.normal(size=(7, 9))  # continuous values: no ties
            assert set(regional_minima(v)) == _strict_minima_naive(v)

    def test_a_plateau_counts_once_and_a_shoulder_not_at_all(self):
        v = np.full((5, 6), 5.0)
        v[1:3, 1:3] = 1.0  # a 2×2 plateau, strictly lower than its surroundings: one minimum
        v[4, 5] = 4.0  # a border corner lower than its three neighbours: a minimum
        assert regional_minima(v) == [(1, 1), (4, 5)]  # sorted by value
        w = np.full((4, 4), 2.0)
        w[0, 0] = 1.0  # the rest is a plateau with a lower neighbour: not a minimum
        assert regional_minima(w) == [(0, 0)]

    def test_refuses_non_finite(self):
        with pytest.raises(ValueError, match="finite 2-D grid"):
            regional_minima(np.array([[0.0, np.nan]]))


@pytest.mark.parametrize("loss", ["L_R", "L_DR", "L_IR"])
def test_per_swatch_values_are_the_loss_of_each_swatch(loss):
    g = torch.Generator().manual_seed(0)
    gt = {k: v.double() for k, v in synthetic_swatches(3, 6, g).items()}
    pred = {k: v.double() for k, v in synthetic_swatches(3, 6, g).items()}
    lv = sample_flat_lightview(3, 6, 6, 4, g, dtype=torch.float64)
    got = loss_per_swatch(loss, pred, gt, lv)
    for b in range(3):
        p = {k: v[b:b + 1] for k, v in pred.items()}
        t = {k: v[b:b + 1] for k, v in gt.items()}
        one = type(lv)(lv.light[b:b + 1], lv.view[b:b + 1])
        if loss == "L_R":
            want = losses.rendering_loss(p, t, lightview=one)
        elif loss == "L_DR":
            want = losses.disentangled_rendering_loss(p, t, lightview=one)  # closed form: an independent path
        else:
            want = losses.integrated_rendering_loss(p, t)
        assert got[b].item() == pytest.approx(want.item(), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("loss", ["L_R", "L_DR", "L_IR"])
def test_the_truth_on_the_grid_is_a_zero_and_the_global_minimum(loss):
    truth = {"normal": torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64),
             "diffuse": torch.tensor([0.4, 0.3, 0.2], dtype=torch.float64),
             "roughness": torch.tensor([0.4], dtype=torch.float64),
             "specular": torch.full((3,), 0.3, dtype=torch.float64)}
    S = torch.linspace(0.0, 1.0, 11, dtype=torch.float64)[1:]  # 0.1 … 1: 0.3 is index 2
    R = torch.linspace(0.0, 1.0, 11, dtype=torch.float64)[1:]  # 0.4 is index 3
    lv = sample_flat_lightview(1, 2, 2, 9, torch.Generator().manual_seed(1), dtype=torch.float64)
    v = specular_roughness_landscape(loss, truth, S, R, None if loss == "L_IR" else lv, size=2)
    assert v.shape == (10, 10)
    assert v[2, 3].item() == pytest.approx(0.0, abs=1e-12) and v.min().item() >= 0
    m = landscape_minima(v, S, R, 0.3, 0.4)
    assert m.distance == pytest.approx(0.0, abs=1e-12) and m.n_minima >= 1
