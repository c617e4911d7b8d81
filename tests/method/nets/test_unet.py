"""U-Net: shapes for any image size, the global track carries information across the whole image."""

from __future__ import annotations

import pytest
import torch

from method.nets.unet import UNet


@pytest.mark.parametrize("hw", [(1, 1), (7, 5), (16, 16), (13, 30)])
def test_output_has_input_size(hw, device, dtype):
    net = UNet(5, 6, widths=(4, 8, 8), global_width=3).to(device, dtype)
    y, g = net(torch.rand(2, 5, *hw, device=device, dtype=dtype))
    assert y.shape == (2, 6, *hw) and g.shape == (2, 3)
    assert y.dtype == dtype and y.device.type == device.type


def _receptive_change(net, H=32):
    """How much output pixel (0, 0) changes when only the far corner of the input changes."""
    x = torch.rand(1, 3, H, H, generator=torch.Generator().manual_seed(0))
    x2 = x.clone()
    x2[..., -4:, -4:] += 5.0
    return (net(x)[0][..., 0, 0] - net(x2)[0][..., 0, 0]).abs().max().item()


def test_global_track_reaches_far_pixels():
    # Two levels of 3x3 double convolutions see at most ~±18 px; the far corner of a 32×32 image is out of
    # reach without the global track and within reach with it.
    torch.manual_seed(0)
    local = UNet(3, 2, widths=(4, 4), global_width=0)
    torch.manual_seed(0)
    with_global = UNet(3, 2, widths=(4, 4), global_width=4)
    assert _receptive_change(local) == 0.0
    assert _receptive_change(with_global) > 1e-6


def test_samples_are_independent_of_batch():
    net = UNet(3, 2, widths=(4, 8), global_width=4)
    x = torch.rand(3, 3, 8, 8)
    torch.testing.assert_close(net(x)[0][1:2], net(x[1:2])[0])


def test_rejects_wrong_channels():
    with pytest.raises(ValueError, match="x: expected shape"):
        UNet(5, 2, widths=(4,))(torch.zeros(1, 3, 4, 4))
