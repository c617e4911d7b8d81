"""method.io.tum on a hand-made TUM folder: association, depth scale, intrinsics, poses, quaternions."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from method.io.tum import TUM_INTRINSICS, load_tum, matrix_to_quaternion, quaternion_to_matrix, read_tum_trajectory

FIX = Path(__file__).resolve().parents[2] / "fixtures" / "tum" / "rgbd_dataset_freiburg1_tiny"


def test_association_depth_colour_and_poses():
    seq = load_tum(FIX, dtype=torch.float64)
    # depth 1.3 s has no colour frame within 0.02 s: three frames remain
    assert seq.timestamps.tolist() == [1.0, 1.1, 1.2]
    assert [f[0] for f in seq.files] == ["rgb/0.990000.png", "rgb/1.085000.png", "rgb/1.215000.png"]
    B, L, H, W = seq.rgbd.shape
    assert (B, L, H, W) == (1, 3, 6, 8)
    d = seq.rgbd.depth[0, ..., 0]
    for i in range(3):
        assert d[i, 0, 0].item() == pytest.approx(1.0 + 0.2 * i, abs=1e-12)  # PNG 5000 + 1000 i over 5000
        assert d[i, 4, 6].item() == pytest.approx((5000 + 1000 * i + 7) / 5000, abs=1e-12)
        assert d[i, 2, 3].item() == 0.0  # hole stays a hole
    red = (seq.rgbd.rgb[0, :, 0, 0, 0] * 255).round().tolist()
    assert red == [10.0, 20.0, 40.0]  # the 4th colour frame (1.215 s) pairs with depth 1.2 s
    assert seq.rgbd.rgb[0, 0, 3, 5, 1].item() == pytest.approx(150 / 255)  # green = 30·col
    assert seq.rgbd.rgb[0, 0, 3, 5, 2].item() == pytest.approx(120 / 255)  # blue = 40·row
    fx, fy, cx, cy = TUM_INTRINSICS["freiburg1"]
    assert torch.equal(seq.K, torch.tensor([[fx, 0, cx], [0, fy, cy], [0, 0, 1]], dtype=torch.float64))
    # poses: gt at 0.995 + 0.05 k; nearest to 1.0, 1.1, 1.2 are k = 0, 2, 4 (rotation 0.1 k about z)
    for i, k in enumerate([0, 2, 4]):
        T = seq.T_world_cam[i].numpy()
        assert np.allclose(T[:3, 3], [0.5 + 0.01 * k, -0.2, 1.3])
        assert np.allclose(T[:3, :3], Rotation.from_euler("z", 0.1 * k).as_matrix(), atol=1e-6)
    assert torch.equal(seq.rgbd.poses[0], seq.T_world_cam)


def test_frame_selection_and_errors(tmp_path):
    seq = load_tum(FIX, frames=[2])
    assert seq.timestamps.tolist() == [1.2]
    with pytest.raises(ValueError, match=r"frames: expected indices in \[0, 3\)"):
        load_tum(FIX, frames=[3])
    with pytest.raises(FileNotFoundError, match="depth.txt"):
        load_tum(tmp_path)
    (tmp_path / "depth.txt").write_text("1.0\n")
    (tmp_path / "rgb.txt").write_text("1.0 rgb/x.png\n")
    with pytest.raises(ValueError, match=r"depth.txt:1: expected 2 fields"):
        load_tum(tmp_path)


def test_quaternions_against_scipy():
    g = np.random.default_rng(0)
    q = g.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    R = quaternion_to_matrix(q)
    assert np.allclose(R, Rotation.from_quat(q).as_matrix(), atol=1e-12)  # scipy: (x, y, z, w) too
    back = matrix_to_quaternion(R)
    q_canon = np.where(q[:, 3:] < 0, -q, q)
    assert np.abs(back - q_canon).max() < 1e-12
    # the branches of Shepperd's method: half-turns about each axis (trace −1) and the identity
    for axis in np.eye(3):
        Rh = Rotation.from_rotvec(math.pi * axis).as_matrix()
        assert np.allclose(quaternion_to_matrix(matrix_to_quaternion(Rh)), Rh, atol=1e-12)
    assert np.allclose(matrix_to_quaternion(np.eye(3)), [0, 0, 0, 1])


def test_read_trajectory_skips_comments():
    t, T = read_tum_trajectory(FIX / "groundtruth.txt")
    assert len(t) == 7 and T.shape == (7, 4, 4) and np.allclose(T[:, 3], [0, 0, 0, 1])
