"""Flat multi-image network: output ranges, unit normals, any number of views, order invariance."""

from __future__ import annotations

import pytest
import torch

from method.nets.flat_net import MAP_CHANNELS, FlatMultiViewNet, FlatNetConfig

SMALL = FlatNetConfig(widths=(4, 8), global_width=4, features=6, head_width=6)


def _net(device="cpu", dtype=torch.float32):
    torch.manual_seed(0)
    return FlatMultiViewNet(SMALL).to(device, dtype)


@pytest.mark.parametrize("V", [1, 2, 5])
def test_ranges_and_unit_normals(V, device, dtype):
    net = _net(device, dtype)
    images = 3 * torch.rand(2, V, 3, 12, 10, device=device, dtype=dtype)
    maps = net(images)
    assert {k: v.shape[1] for k, v in maps.items()} == MAP_CHANNELS
    for v in maps.values():
        assert v.shape[2:] == (12, 10) and v.dtype == dtype and torch.isfinite(v).all()
    n = maps["normal"]
    torch.testing.assert_close(n.norm(dim=1), torch.ones_like(n[:, 0]), rtol=1e-5, atol=1e-5)
    assert (n[:, 2] > 0).all()  # z out of the surface
    for k in ("diffuse", "roughness", "specular"):
        assert ((maps[k] >= 0) & (maps[k] <= 1)).all()


def test_permuted_views_give_same_output():
    net = _net()
    images = torch.rand(2, 4, 3, 8, 8, generator=torch.Generator().manual_seed(1))
    a = net(images)
    b = net(images[:, [2, 0, 3, 1]])
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=0, atol=0)  # max is exactly order-invariant


def test_more_views_change_the_output():
    # the views do reach the prediction (guards against a pooling that ignores all but one view)
    net = _net()
    images = torch.rand(1, 3, 3, 8, 8, generator=torch.Generator().manual_seed(2))
    a, b = net(images[:, :1]), net(images)
    assert (a["diffuse"] - b["diffuse"]).abs().max() > 1e-6


def test_view_mask_equals_dropping_views():
    net = _net()
    images = torch.rand(2, 3, 3, 8, 8, generator=torch.Generator().manual_seed(3))
    valid = torch.tensor([[True, True, False], [True, False, False]])
    masked = net(images * 1.0, valid)
    padded = images.clone()
    padded[~valid] = 1e3  # garbage in masked slots must not leak through
    masked_garbage = net(padded, valid)
    ref0, ref1 = net(images[:1, :2]), net(images[1:, :1])
    for k in masked:
        torch.testing.assert_close(masked[k], masked_garbage[k])
        torch.testing.assert_close(masked[k][:1], ref0[k])
        torch.testing.assert_close(masked[k][1:], ref1[k])


def test_rejects_sample_without_views():
    with pytest.raises(ValueError, match="view_valid"):
        _net()(torch.rand(1, 2, 3, 4, 4), torch.zeros(1, 2, dtype=torch.bool))
