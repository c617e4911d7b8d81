"""method.io.export: PLY read back by Open3D (legacy and tensor API), TUM trajectory round trip."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from method import Pointclouds
from method.io.export import load_trajectory_tum, save_ply, save_trajectory_tum


def _cloud():
    g = torch.Generator().manual_seed(2)
    n = [5, 7]
    pts = [torch.randn(k, 3, generator=g) for k in n]
    nrm = [torch.nn.functional.normalize(torch.randn(k, 3, generator=g), dim=-1) for k in n]
    col = [torch.rand(k, 3, generator=g) * 1.2 - 0.1 for k in n]  # some out of [0, 1]: clipped
    conf = [torch.rand(k, generator=g) for k in n]
    rad = [torch.rand(k, generator=g) * 0.01 for k in n]
    emb = [torch.randn(k, 4, generator=g) for k in n]
    return Pointclouds(pts, normals=nrm, colors=col, confidence=conf, radius=rad, features={"embedding": emb})


def test_ply_read_back_by_open3d(tmp_path):
    o3d = pytest.importorskip("open3d")
    pc = _cloud()
    names = save_ply(tmp_path / "map.ply", pc, i=1)
    assert names[-4:] == ["embedding_0", "embedding_1", "embedding_2", "embedding_3"]
    legacy = o3d.io.read_point_cloud(str(tmp_path / "map.ply"))
    assert np.allclose(np.asarray(legacy.points), pc.points_list[1].numpy(), atol=1e-6)
    assert np.allclose(np.asarray(legacy.normals), pc.normals_list[1].numpy(), atol=1e-6)
    expect_rgb = np.round(np.clip(pc.colors_list[1].numpy(), 0, 1) * 255) / 255
    assert np.allclose(np.asarray(legacy.colors), expect_rgb, atol=1e-6)
    t = o3d.t.io.read_point_cloud(str(tmp_path / "map.ply"))
    sl = slice(5, 12)
    assert np.allclose(t.point["confidence"].numpy()[:, 0], pc.confidence_packed[sl].numpy())
    assert np.allclose(t.point["radius"].numpy()[:, 0], pc.radius_packed[sl].numpy())
    emb = np.stack([t.point[f"embedding_{c}"].numpy()[:, 0] for c in range(4)], -1)
    assert np.allclose(emb, pc.feature_packed("embedding")[sl].numpy())
    assert not list(tmp_path.glob(".*tmp*"))  # nothing half-written left behind


def test_ply_rejects_unsafe_feature_names(tmp_path):
    pc = Pointclouds([torch.zeros(2, 3)], features={"bad name": [torch.zeros(2, 1)]})
    with pytest.raises(ValueError, match="feature 'bad name'"):
        save_ply(tmp_path / "x.ply", pc)
    assert not (tmp_path / "x.ply").exists()


def test_trajectory_round_trip(tmp_path):
    g = np.random.default_rng(4)
    R = Rotation.random(6, random_state=g).as_matrix()
    T = np.tile(np.eye(4), (6, 1, 1))
    T[:, :3, :3], T[:, :3, 3] = R, g.normal(size=(6, 3))
    ts = 1305031102.175304 + 0.033 * np.arange(6)
    save_trajectory_tum(tmp_path / "traj.txt", torch.from_numpy(T), ts)
    t2, T2 = load_trajectory_tum(tmp_path / "traj.txt")
    assert np.abs(t2 - ts).max() < 1e-6  # written with 6 decimals, as TUM does
    assert np.abs(T2 - T).max() < 1e-8
    lines = (tmp_path / "traj.txt").read_text().splitlines()
    assert [s.startswith("#") for s in lines[:4]] == [True, True, True, False]  # three header lines, as TUM's files
    line = lines[3].split()
    assert len(line) == 8 and float(line[7]) >= 0  # qw last, canonical sign
    with pytest.raises(ValueError, match="T_world_cam: expected"):
        save_trajectory_tum(tmp_path / "bad.txt", torch.eye(4)[None], [0.0, 1.0])
