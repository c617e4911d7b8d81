"""method.Pointclouds: packed / padded / list views against a naive loop, features, Open3D, errors."""

import pytest
import torch

from method import Pointclouds


def _clouds(sizes=(3, 0, 5), C=4, generator=None):
    g = generator or torch.Generator().manual_seed(1)
    pts = [torch.rand(n, 3, generator=g, dtype=torch.float64) for n in sizes]
    nrm = [torch.nn.functional.normalize(torch.randn(n, 3, generator=g, dtype=torch.float64), dim=-1) for n in sizes]
    conf = [torch.rand(n, generator=g, dtype=torch.float64) for n in sizes]
    emb = [torch.rand(n, C, generator=g, dtype=torch.float64) for n in sizes]
    mat = [torch.rand(n, 1, generator=g, dtype=torch.float64) for n in sizes]
    return pts, nrm, conf, emb, mat


def test_views_match_naive_loop():
    pts, nrm, conf, emb, mat = _clouds()
    pc = Pointclouds(pts, normals=nrm, confidence=conf, features={"emb": emb, "roughness": mat})
    assert pc.num_points_per_pointcloud().tolist() == [3, 0, 5]
    P, Pn, E, F = pc.points_padded, pc.normals_padded, pc.feature("emb"), pc.features_padded
    assert P.shape == (3, 5, 3) and F.shape == (3, 5, 5) and pc.confidence_padded.shape == (3, 5)
    for b in range(3):  # naive reference: row by row
        for i in range(5):
            if i < len(pts[b]):
                assert torch.equal(P[b, i], pts[b][i]) and torch.equal(Pn[b, i], nrm[b][i])
                assert torch.equal(E[b, i], emb[b][i]) and torch.equal(F[b, i], torch.cat([emb[b][i], mat[b][i]]))
                assert pc.padded_mask[b, i]
            else:
                assert (P[b, i] == 0).all() and (F[b, i] == 0).all() and not pc.padded_mask[b, i]
    assert torch.equal(pc.points_packed, torch.cat(pts)) and pc.packed_to_cloud_idx().tolist() == [0] * 3 + [2] * 5
    assert [len(x) for x in pc.points_list] == [3, 0, 5] and pc.feature_slices["roughness"] == slice(4, 5)
    assert pc.colors_padded is None and pc.radius_packed is None


def test_from_padded_with_lengths_round_trip():
    pts, *_ = _clouds()
    pc = Pointclouds(pts)
    pc2 = Pointclouds(pc.points_padded, lengths=pc.num_points_per_pointcloud())
    assert torch.equal(pc2.points_packed, pc.points_packed)


def test_gradient_through_padded():
    x = torch.rand(4, 3, dtype=torch.float64, requires_grad=True)
    pc = Pointclouds([x[:1], x[1:]])
    (pc.points_padded * torch.arange(9.0, dtype=torch.float64).reshape(1, 3, 3)).sum().backward()
    assert torch.equal(x.grad[0], torch.tensor([0.0, 1.0, 2.0], dtype=torch.float64))


def test_to_open3d():
    pts, nrm, *_ = _clouds()
    col = [torch.rand(len(p), 3, dtype=torch.float64) for p in pts]
    o3 = Pointclouds(pts, normals=nrm, colors=col).to_open3d(2)
    import numpy as np

    assert np.allclose(np.asarray(o3.points), pts[2].numpy()) and np.allclose(np.asarray(o3.normals), nrm[2].numpy())
    assert np.allclose(np.asarray(o3.colors), col[2].numpy())


def test_bad_input_names_argument():
    pts, nrm, conf, emb, _ = _clouds()
    with pytest.raises(ValueError, match=r"normals: expected 8 points"):
        Pointclouds(pts, normals=[n[:1] for n in nrm])
    with pytest.raises(ValueError, match=r"points\[1\]: expected shape"):
        Pointclouds([pts[0], torch.zeros(2, 2, dtype=torch.float64)])
    with pytest.raises(ValueError, match=r"features\['emb'\]: expected .*float32"):
        Pointclouds([p.float() for p in pts], features={"emb": emb})
    with pytest.raises(ValueError, match="points: expected finite"):
        Pointclouds([torch.full((2, 3), float("nan"))])
    with pytest.raises(KeyError, match="feature 'x'"):
        Pointclouds(pts).feature("x")
