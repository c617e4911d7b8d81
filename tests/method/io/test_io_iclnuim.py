"""method.io.iclnuim on a hand-made TUM-compatible ICL-NUIM folder."""

from pathlib import Path

import numpy as np
import pytest
import torch

from method.io.iclnuim import ICL_INTRINSICS, load_iclnuim

FIX = Path(__file__).resolve().parents[2] / "fixtures" / "iclnuim" / "living_room_traj0_frei_png_tiny"


def test_load_frames_and_poses():
    seq = load_iclnuim(FIX, dtype=torch.float64)
    assert seq.rgbd.shape == (1, 3, 6, 8)
    d = seq.rgbd.depth[0, ..., 0]
    assert torch.allclose(d[:, 3, 3], torch.tensor([2.0, 2.1, 2.2], dtype=torch.float64), atol=1e-12)
    assert (d[:, 0, 0] == 0).all()
    assert (seq.rgbd.rgb[0, :, 1, 1, 0] * 255).round().tolist() == [50.0, 100.0, 150.0]
    fx, fy, cx, cy = ICL_INTRINSICS
    assert seq.K[0, 0] == fx and seq.K[1, 1] == fy > 0 and seq.K[0, 2] == cx and seq.K[1, 2] == cy
    assert np.allclose(seq.T_world_cam[:, :3, 3].numpy(), [[0, 0, -2.25], [0.1, 0, -2.25], [0.2, 0, -2.25]])
    assert torch.allclose(seq.T_world_cam[:, :3, :3], torch.eye(3, dtype=torch.float64).expand(3, 3, 3))


def test_subset_and_errors(tmp_path):
    seq = load_iclnuim(FIX, frames=[1, 2])
    assert seq.files == (("rgb/1.png", "depth/1.png"), ("rgb/2.png", "depth/2.png"))
    with pytest.raises(ValueError, match=r"frames: expected indices in \[0, 3\)"):
        load_iclnuim(FIX, frames=[5])
    with pytest.raises(FileNotFoundError, match="associations.txt"):
        load_iclnuim(tmp_path)
