"""The oracle_constant predictor (method.train.flat.oracle_constant_maps) against a per-swatch mean written here."""

from __future__ import annotations

import numpy as np
import torch

from method.train.flat import oracle_constant_maps, synthetic_swatches


def test_oracle_constant_is_each_swatch_mean():
    sw = synthetic_swatches(3, 10, torch.Generator().manual_seed(5))
    got = oracle_constant_maps(sw)
    for k, v in sw.items():
        x = v.double().numpy()
        assert got[k].shape == v.shape and got[k].dtype == v.dtype
        for s in range(x.shape[0]):
            want = np.array([x[s, c].sum() / x[s, c].size for c in range(x.shape[1])])  # loop mean per channel
            if k == "normal":
                want = want / np.sqrt((want**2).sum())
            for c in range(x.shape[1]):
                assert np.allclose(got[k][s, c].double().numpy(), want[c], atol=1e-6), (k, s, c)


def test_a_zero_mean_normal_gives_the_flat_normal():
    n = torch.zeros(1, 3, 2, 2)
    n[0, 0, 0, :] = 1.0  # +x in the top row, −x in the bottom row: the mean is 0
    n[0, 0, 1, :] = -1.0
    sw = {"normal": n, "diffuse": torch.rand(1, 3, 2, 2)}
    assert oracle_constant_maps(sw)["normal"][0, :, 0, 0].tolist() == [0.0, 0.0, 1.0]
