"""evo (the trajectory tool SLAM users run) reads our TUM trajectories and agrees with bench's ATE."""

import numpy as np
import pytest
import torch

from bench.metrics.trajectory import ate_rmse
from method.geometry.se3 import se3_exp
from method.io.export import load_trajectory_tum, save_trajectory_tum

evo = pytest.importorskip("evo")  # in the `export` extras that make setup installs


def _noisy_pair(N: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    xi_gt = torch.cat([torch.cumsum(0.05 * torch.randn(N, 3, generator=g, dtype=torch.float64), 0),
                       torch.cumsum(0.03 * torch.randn(N, 3, generator=g, dtype=torch.float64), 0)], 1)
    T_gt = se3_exp(xi_gt)
    noise = se3_exp(torch.cat([0.01 * torch.randn(N, 3, generator=g, dtype=torch.float64),
                               0.005 * torch.randn(N, 3, generator=g, dtype=torch.float64)], 1))
    offset = se3_exp(torch.tensor([[0.4, -1.0, 0.2, 0.3, 0.1, -0.2]], dtype=torch.float64))[0]
    return offset @ T_gt @ noise, T_gt  # estimate: noisy, in another world frame


@pytest.mark.parametrize("sim3", [False, True])
def test_evo_ape_equals_our_ate(tmp_path, sim3):
    from evo.core import metrics, sync
    from evo.tools import file_interface

    T_est, T_gt = _noisy_pair(40, seed=3)
    save_trajectory_tum(tmp_path / "est.txt", T_est)
    save_trajectory_tum(tmp_path / "gt.txt", T_gt)
    est = file_interface.read_tum_trajectory_file(str(tmp_path / "est.txt"))
    gt = file_interface.read_tum_trajectory_file(str(tmp_path / "gt.txt"))
    gt, est = sync.associate_trajectories(gt, est)
    _, T_est_file = load_trajectory_tum(tmp_path / "est.txt")  # what both tools read: the poses as written
    _, T_gt_file = load_trajectory_tum(tmp_path / "gt.txt")
    assert np.allclose(est.poses_se3, T_est_file, rtol=0, atol=1e-15)  # evo reads the same poses we do
    assert np.allclose(T_est_file, T_est.numpy(), atol=1e-8)  # and they are ours, to the file's precision
    est.align(gt, correct_scale=sim3)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((gt, est))
    ours = ate_rmse(torch.from_numpy(T_est_file), torch.from_numpy(T_gt_file), sim3=sim3)
    assert ape.get_statistic(metrics.StatisticsType.rmse) == pytest.approx(ours, rel=1e-12, abs=1e-16)
    assert ours > 1e-3  # the noise is there: the comparison is not between two zeros
