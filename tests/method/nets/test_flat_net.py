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


class TestDeschaintreBackbone:
    """The published 8-level network (the ``full`` profile's), built at a tiny width: shapes, a training step on
    CPU, view-order invariance, and the published layer widths."""

    CFG = FlatNetConfig(backbone="deschaintre", ngf=2, levels=8, dropout=0.0, features=4, head_width=4)

    def test_one_training_step_on_cpu(self):
        from method.material.losses import map_l1_loss

        torch.manual_seed(0)
        net = FlatMultiViewNet(self.CFG)
        images = torch.rand(2, 3, 3, 32, 24)  # padded to 256 inside (2**8), cropped back
        target = {k: v.detach() for k, v in FlatMultiViewNet(self.CFG)(images).items()}
        out = net(images)
        assert {k: tuple(v.shape) for k, v in out.items()} == {"normal": (2, 3, 32, 24), "diffuse": (2, 3, 32, 24),
                                                              "roughness": (2, 1, 32, 24), "specular": (2, 3, 32, 24)}
        opt = torch.optim.Adam(net.parameters(), lr=2e-5)  # the thesis's learning rate
        before = [p.detach().clone() for p in net.parameters()]
        loss = map_l1_loss(out, target)
        loss.backward()
        assert all(torch.isfinite(p.grad).all() for p in net.parameters() if p.grad is not None)
        opt.step()
        assert any(not torch.equal(a, p) for a, p in zip(before, net.parameters()))

    def test_view_order_invariance_and_instance_norms(self):
        torch.manual_seed(0)
        net = FlatMultiViewNet(self.CFG).eval()
        images = torch.rand(1, 4, 3, 16, 16)
        a, b = net(images), net(images.flip(1))
        for k in a:
            torch.testing.assert_close(a[k], b[k])
        norms = [m for m in net.modules() if isinstance(m, torch.nn.InstanceNorm2d)]
        assert len(norms) == 6 + 7 + 2  # encoder levels 2–7, decoder levels 8…2, the two hidden head layers

    def test_published_widths(self):
        from method.nets.deschaintre import DeschaintreUNet

        net = DeschaintreUNet(3, 64, ngf=64, levels=8)
        assert [c.out_channels for c in net.enc] == [64, 128, 256, 512, 512, 512, 512, 512]
        assert [c.out_channels for c in net.dec] == [512, 512, 512, 512, 256, 128, 64, 64]  # decoder_8 … decoder_1
        assert [d.p for d in net.dropout] == [0.5, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]


def test_start_at_means():
    """start_at: with the last layer's weights zeroed, every output is exactly the given means (and the normal flat);
    with its weights as built, the outputs' spatial means stay near them. Extreme means (0 and 1, a metal's diffuse)
    are clamped to PRIOR_EPS, so their logits stay finite; a wrong channel count names the map."""
    from method.nets.flat_net import PRIOR_EPS

    means = {"diffuse": torch.tensor([0.0, 0.3, 1.0]), "roughness": torch.tensor([0.6]),
             "specular": torch.tensor([0.04, 0.04, 0.05])}
    net = _net()
    net.start_at(means)
    images = torch.rand(2, 3, 3, 12, 10)
    loose = net(images)
    with torch.no_grad():
        net.head[-1].weight.zero_()
    exact = net(images)
    want = {k: v.clamp(PRIOR_EPS, 1 - PRIOR_EPS) for k, v in means.items()}
    for k, m in want.items():
        torch.testing.assert_close(exact[k], m.view(1, -1, 1, 1).expand_as(exact[k]), rtol=1e-5, atol=1e-6)
        assert (loose[k].mean(dim=(0, 2, 3)) - m).abs().max() < 0.15, k
    torch.testing.assert_close(exact["normal"][:, :2], torch.zeros_like(exact["normal"][:, :2]))
    with pytest.raises(ValueError, match=r"means\['roughness'\]: expected 1 channels"):
        net.start_at({**means, "roughness": torch.tensor([0.5, 0.5])})


def test_linear_input_transform_linearises_before_the_unit_map():
    """input_transform="linear" is the published pow(x, 2.2) then 2x − 1: the same weights fed x^2.2 under "unit"
    give the same maps."""
    torch.manual_seed(0)
    lin = FlatMultiViewNet(FlatNetConfig(**{**SMALL.__dict__, "input_transform": "linear"}))
    unit = FlatMultiViewNet(SMALL)
    unit.load_state_dict(lin.state_dict())
    x = torch.rand(2, 3, 3, 8, 8, generator=torch.Generator().manual_seed(3))
    a, b = lin(x), unit(x ** 2.2)
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)
    assert (lin(x)["diffuse"] - unit(x)["diffuse"]).abs().max() > 1e-4  # and it is not the identity
