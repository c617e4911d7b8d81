"""method.fusion.voxelgroup: new points merged per world voxel (naive reference, analytic plane, gradcheck)."""

import math

import pytest
import torch

from method import PointFusion, RGBDImages
from method.fusion.pointfusion import NORMAL_FLOOR, FusionConfig
from method.fusion.voxelgroup import group_by_voxel
from method.io import synthetic as S

F64 = torch.float64


def _points(A, seed=0, spread=0.05):
    g = torch.Generator().manual_seed(seed)
    n = torch.randn(A, 3, generator=g, dtype=F64)
    attrs = {
        "points": torch.rand(A, 3, generator=g, dtype=F64) * spread,
        "normals": n / n.norm(dim=-1, keepdim=True),
        "colors": torch.rand(A, 3, generator=g, dtype=F64),
        "radius": torch.rand(A, generator=g, dtype=F64) * 0.01,
        "confidence": 0.1 + torch.rand(A, generator=g, dtype=F64),
        "first_seen": torch.full((A,), 3.0, dtype=F64),
    }
    feats = {"emb": torch.randn(A, 4, generator=g, dtype=F64), "mat": torch.rand(A, 2, generator=g, dtype=F64)}
    cloud = (torch.rand(A, generator=g) < 0.5).long()
    return attrs, feats, cloud


def _planes(d):
    """(A, C) rows → the (C, A) columns group_by_voxel reads (and back: the transpose is its own inverse)."""
    return {k: v.T.contiguous() if v.dim() == 2 else v for k, v in d.items()}


def _naive(attrs, feats, cloud, v, rules):
    """Python-loop reference: one dict entry per (cloud, cube face of the normal, voxel)."""
    groups = {}
    for i in range(len(cloud)):
        n = [float(x) for x in attrs["normals"][i]]
        axis = max(range(3), key=lambda j: abs(n[j]))
        face = 2 * axis + (n[axis] < 0)
        key = (int(cloud[i]), face, *(math.floor(float(x) / v) for x in attrs["points"][i]))
        groups.setdefault(key, []).append(i)
    out = []
    for key in sorted(groups):
        idx = torch.tensor(groups[key])
        w = attrs["confidence"][idx]

        def m(x, w=w, idx=idx):
            return (w[:, None] * x[idx]).sum(0) / w.sum()

        n = m(attrs["normals"])
        r = (w * attrs["radius"][idx]).sum() / w.sum()
        emb = feats["emb"][idx].amax(0) if rules.get("emb") == "max" else m(feats["emb"])
        out.append(dict(cloud=key[0], points=m(attrs["points"]), normals=n / n.norm(), colors=m(attrs["colors"]),
                        radius=max(float(r), v / math.sqrt(2)), confidence=w.sum(), emb=emb, mat=m(feats["mat"])))
    return out


@pytest.mark.parametrize("rules", [{}, {"emb": "max"}])
def test_matches_the_naive_reference(rules):
    attrs, feats, cloud = _points(300)
    v = 0.012
    got, gf, gc = (_planes(x) if isinstance(x, dict) else x
                   for x in group_by_voxel(_planes(attrs), _planes(feats), cloud, v, rules, NORMAL_FLOOR))
    ref = _naive(attrs, feats, cloud, v, rules)
    assert len(ref) < 300 and got["points"].shape == (len(ref), 3)  # some points share voxels
    for k, r in enumerate(ref):
        assert int(gc[k]) == r["cloud"]
        for name in ("points", "normals", "colors"):
            torch.testing.assert_close(got[name][k], r[name], rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(got["radius"][k], torch.tensor(r["radius"], dtype=F64))
        torch.testing.assert_close(got["confidence"][k], r["confidence"])
        torch.testing.assert_close(gf["emb"][k], r["emb"])
        torch.testing.assert_close(gf["mat"][k], r["mat"])
    assert torch.all(got["first_seen"] == 3.0)


def test_normal_bin_is_the_cube_face():
    from method.fusion.voxelgroup import normal_bin

    n = torch.tensor([[1.0, 0, 0], [-1, 0, 0], [0, 0.6, 0.8], [0, 0.8, -0.6], [0.1, -0.9, 0.3]], dtype=F64).T
    assert normal_bin(n).tolist() == [0, 1, 4, 2, 3]  # 2·axis + (component < 0)


def test_a_crease_keeps_one_group_per_face():
    # four points in one 1 cm voxel on the floor (n = +z) and on a wall (n = +x): two groups, each on its face
    attrs, feats, _ = _points(4, spread=1e-3)
    attrs["normals"] = torch.tensor([[0, 0, 1.0], [0, 0, 1.0], [1.0, 0, 0], [1.0, 0, 0]], dtype=F64)
    attrs["points"] = torch.tensor([[1e-3, 2e-3, 0], [3e-3, 2e-3, 0], [0, 2e-3, 4e-3], [0, 5e-3, 6e-3]], dtype=F64)
    got, _, _ = group_by_voxel(_planes(attrs), _planes(feats), torch.zeros(4, dtype=torch.long), 0.01, {}, NORMAL_FLOOR)
    assert got["points"].shape == (3, 2)
    P = got["points"].T
    floor, wall = (P[:, 2] == 0).nonzero()[:, 0], (P[:, 0] == 0).nonzero()[:, 0]
    assert len(floor) == 1 and len(wall) == 1  # each mean stays exactly on its face (one voxel, no mixing)


def test_clouds_never_merge():
    attrs, feats, _ = _points(50, spread=1e-3)  # all in one voxel
    attrs["normals"] = torch.tensor([0.0, 0.0, 1.0], dtype=F64).expand(50, 3)  # and on one face
    cloud = torch.arange(50) % 2
    got, _, gc = group_by_voxel(_planes(attrs), _planes(feats), cloud, 0.01, {}, NORMAL_FLOOR)
    assert gc.tolist() == [0, 1] and got["points"].shape == (3, 2)


def test_gradcheck_float64():
    attrs, feats, cloud = _points(40, spread=0.03)
    v = 0.01
    # keep every point 1e-4 m away from the voxel faces so that finite differences do not regroup
    frac = attrs["points"] / v - torch.floor(attrs["points"] / v)
    attrs["points"] = (torch.floor(attrs["points"] / v) + 0.05 + 0.9 * frac) * v
    names = ("points", "normals", "colors", "confidence")

    def f(*xs):
        a = _planes(dict(attrs) | dict(zip(names, xs)))
        out, of, _ = group_by_voxel(a, _planes(feats), cloud, v, {}, NORMAL_FLOOR)
        return out["points"], out["normals"], out["colors"], out["confidence"]

    xs = tuple(attrs[k].clone().requires_grad_(True) for k in names)
    assert torch.autograd.gradcheck(f, xs, eps=1e-7, atol=1e-6)


def test_empty_and_bad_voxel():
    attrs, feats, cloud = _points(0)
    out, _, c = group_by_voxel(_planes(attrs), _planes(feats), cloud, 0.01, {}, NORMAL_FLOOR)
    assert out["points"].shape == (3, 0) and c.shape == (0,)
    with pytest.raises(ValueError, match="voxel_m"):
        group_by_voxel(attrs, feats, cloud, 0.0, {}, NORMAL_FLOOR)
    with pytest.raises(ValueError, match="new_point_voxel_m"):
        FusionConfig(new_point_voxel_m=-1.0)


def _plane_frame(H=60, W=80, f=200.0, z=1.0):
    """A fronto-parallel plane at depth z: pixel footprint z/f = 5 mm."""
    K = torch.eye(4, dtype=F64)
    K[0, 0] = K[1, 1] = f
    K[0, 2], K[1, 2] = (W - 1) / 2, (H - 1) / 2
    depth = torch.full((1, 1, H, W, 1), z, dtype=F64)
    rgb = torch.full((1, 1, H, W, 3), 0.5, dtype=F64)
    return RGBDImages(rgb, depth, K[None, None], torch.eye(4, dtype=F64)[None, None])


def test_plane_holds_one_point_per_voxel_face():
    frame = _plane_frame()
    plain = PointFusion(preset="plain")(frame)[0]
    v = 0.02  # 4 × 4 pixels a voxel face
    pcs = PointFusion(preset="plain", new_point_voxel_m=v)(frame)[0]
    p = plane = plain.points_padded[0]
    occupied = torch.unique(torch.floor(plane / v).long(), dim=0).shape[0]
    assert pcs.num_points_per_pointcloud().item() == occupied < plain.num_points_per_pointcloud().item() / 10
    # every valid pixel's vertex lies within v/√2 (in the plane) of a new point, and the new points stay on the plane
    q = pcs.points_padded[0]
    d = torch.cdist(p[:, :2], q[:, :2]).amin(1)
    assert d.max() <= v / math.sqrt(2) + 1e-9
    torch.testing.assert_close(q[:, 2], torch.ones_like(q[:, 2]))
    assert torch.all(pcs.radius_packed >= v / math.sqrt(2) - 1e-12)


def test_a_tiny_voxel_changes_nothing():
    poses = torch.stack([S.look_at((0.1 * i, 0.0, 0.0), (0.5, 0.3, 1.5)) for i in range(3)]).to(F64)
    K = torch.eye(3, dtype=F64)
    K[0, 0] = K[1, 1] = 30.0
    K[0, 2], K[1, 2] = 15.5, 11.5
    depth = S.render(S.box_interior((-1.0, -1.0, -1.0), (1.0, 1.0, 2.0)), poses, K, 24, 32)[0]
    K4 = torch.eye(4, dtype=F64)
    K4[:3, :3] = K
    frames = RGBDImages(torch.rand(1, 3, 24, 32, 3, dtype=F64, generator=torch.Generator().manual_seed(1)),
                        depth[None], K4[None, None], poses[None])
    a = PointFusion(preset="plain")(frames)[0]
    b = PointFusion(preset="plain", new_point_voxel_m=1e-6)(frames)[0]
    n = a.num_points_per_pointcloud().item()
    assert b.num_points_per_pointcloud().item() == n
    # grouping sorts the new points by voxel: compare as sets of rows
    ka = torch.cat([a.points_padded[0, :n], a.colors_padded[0, :n]], -1)
    kb = torch.cat([b.points_padded[0, :n], b.colors_padded[0, :n]], -1)
    sort = lambda x: x[torch.argsort(x[:, 0] * 1e6 + x[:, 1] * 1e3 + x[:, 2])]  # noqa: E731
    torch.testing.assert_close(sort(ka), sort(kb))


def test_gradients_reach_depth_through_the_groups():
    frame = _plane_frame(H=20, W=24)
    d = frame.depth.clone().requires_grad_(True)
    f = RGBDImages(frame.rgb, d, frame.intrinsics, frame.poses)
    pcs = PointFusion(new_point_voxel_m=0.02)(f)[0]
    pcs.points_padded[0, :, 2].sum().backward()
    # each group's z is the confidence-weighted mean of its pixels' z (= depth here): the group's z-gradients
    # sum to 1 per group
    n = pcs.num_points_per_pointcloud().item()
    torch.testing.assert_close(d.grad.sum(), torch.tensor(float(n), dtype=F64))
    assert torch.isfinite(d.grad).all() and (d.grad >= 0).all()


def test_a_voxel_per_point_groups_each_cloud_by_its_own_edge():
    # (A,) voxel edges, one per cloud: the same groups as grouping each cloud alone with its float edge
    attrs, feats, cloud = _points(400, seed=4)
    edges = torch.tensor([0.01, 0.025], dtype=F64)
    out, _, c = group_by_voxel(_planes(attrs), _planes(feats), cloud, edges[cloud], {}, NORMAL_FLOOR)
    for k in (0, 1):
        keep = cloud == k
        sub = {n: v[keep] for n, v in attrs.items()}
        one, _, _ = group_by_voxel(_planes(sub), _planes({n: v[keep] for n, v in feats.items()}), cloud[keep],
                                   float(edges[k]), {}, NORMAL_FLOOR)
        for n in ("points", "radius", "confidence"):
            torch.testing.assert_close(out[n][..., c == k], one[n], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="voxel_m"):
        group_by_voxel(_planes(attrs), _planes(feats), cloud, edges, {}, NORMAL_FLOOR)  # (2,) for 400 points


def test_merge_radius_held_between_its_footprint_bounds():
    # ρ = max(0.82 fp, min(1 cm, 1.37 fp)), fp = 2 m / f: the defaults at the analytic room's three resolutions
    from method.fusion.pointfusion import merge_radius

    cfg = FusionConfig()
    for f in (114.26, 228.52, 457.05):  # 120×160, 240×320, 480×640 (70° field of view)
        fp = 2.0 / f
        want = max(0.82 * fp, min(0.01, 1.37 * fp))
        got = merge_radius({"focal": torch.tensor([f], dtype=F64), "depth": torch.ones(5, dtype=F64)}, cfg)
        assert got.shape == (1,) and float(got[0]) == pytest.approx(want, rel=1e-12)
    assert [round(max(0.82 * 2 / f, min(0.01, 1.37 * 2 / f)) * 1e3, 1) for f in (114.26, 228.52, 457.05)] == \
        [14.4, 10.0, 6.0]
    # without the upper bound the radius sought is a floor; without merge_radius_px no rule 3'
    flat = FusionConfig(merge_radius_max_px=None)
    assert float(merge_radius({"focal": torch.tensor([457.05]), "depth": torch.ones(1)}, flat)[0]) == \
        pytest.approx(0.01)
    assert merge_radius({"focal": torch.tensor([457.05]), "depth": torch.ones(1)}, FusionConfig.preset("plain")) is None
    with pytest.raises(ValueError, match='"merge" needs merge_radius_px and merge_reference_depth_m'):
        FusionConfig(merge_radius_px=None)
    with pytest.raises(ValueError, match='"merge" needs merge_radius_px and merge_reference_depth_m'):
        FusionConfig(merge_reference_depth_m=None)  # per-pixel radii: a cloud's voxels would not share an edge
    with pytest.raises(ValueError, match="new_point_voxel_m"):
        FusionConfig(new_point_voxel_m="voxel")
    with pytest.raises(ValueError, match="merge_radius_max_px"):
        FusionConfig(merge_radius_max_px=0.0)
