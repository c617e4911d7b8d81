"""method.RGBDImages: validation once at construction (errors name the argument), slicing, maps."""

import pytest
import torch

from method import RGBDImages
from method.geometry.vertex_normal import normal_map, vertex_map


def _args(B=2, L=3, H=6, W=8, dtype=torch.float32):
    rgb = torch.rand(B, L, H, W, 3, dtype=dtype)
    depth = 1.0 + torch.rand(B, L, H, W, 1, dtype=dtype)
    K = torch.eye(4, dtype=dtype).expand(B, 1, 4, 4).clone()
    K[..., 0, 0], K[..., 1, 1], K[..., 0, 2], K[..., 1, 2] = 30.0, 31.0, 3.5, 2.5
    poses = torch.eye(4, dtype=dtype).expand(B, L, 4, 4).clone()
    emb = torch.rand(B, L, H, W, 5, dtype=dtype)
    return dict(rgb=rgb, depth=depth, intrinsics=K, poses=poses, features={"emb": emb})


def test_shapes_slicing_and_maps():
    a = _args()
    f = RGBDImages(**a)
    assert f.shape == (2, 3, 6, 8) and f.K.shape == (2, 3, 3)
    g = f[1:, 2:3]
    assert g.shape == (1, 1, 6, 8) and torch.equal(g.depth, a["depth"][1:, 2:3])
    assert torch.equal(g.features["emb"], a["features"]["emb"][1:, 2:3]) and torch.equal(g.poses, a["poses"][1:, 2:3])
    V, N, ok = f.vertex_normal_maps()
    V1 = vertex_map(a["depth"][1, 2][None], a["intrinsics"][1:, 0, :3, :3])
    N1, ok1 = normal_map(V1, a["depth"][1, 2][None, ..., 0] > 0)
    assert torch.equal(V[1, 2], V1[0]) and torch.equal(N[1, 2], N1[0]) and torch.equal(ok[1, 2], ok1[0])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda a: a.update(rgb=a["rgb"][..., :2]), r"rgb: expected shape"),
        (lambda a: a.update(depth=a["depth"][:, :2]), r"depth: expected shape"),
        (lambda a: a.update(intrinsics=a["intrinsics"][:, 0]), r"intrinsics: expected shape"),
        (lambda a: a.update(poses=a["poses"][:, :, :3]), r"poses: expected shape"),
        (lambda a: a["features"].update(emb=a["features"]["emb"][:, :1]), r"features\['emb'\]: expected shape"),
        (lambda a: a.update(depth=a["depth"].double()), r"depth: expected dtype torch.float32"),
        (lambda a: a.update(depth=torch.empty(a["depth"].shape, device="meta")), r"depth: expected device cpu"),
        (lambda a: a["depth"].__setitem__((0, 1, 2, 3, 0), float("nan")), r"depth: expected finite"),
        (lambda a: a["depth"].__setitem__((1, 0, 0, 0, 0), -0.5), r"depth: expected ≥ 0"),
        (lambda a: a["depth"].__setitem__((1, 2), 0.0), r"depth: frame \(b=1, l=2\) has no valid"),
        (lambda a: a["intrinsics"].__setitem__((0, 0, 0, 0), 0.0), r"intrinsics: expected fx > 0"),
        (lambda a: a["intrinsics"].__setitem__((1, 0, 2, 2), 0.0), r"intrinsics: expected K ="),
        (lambda a: a["poses"].__setitem__((0, 1, 3, 0), 0.3), r"poses: expected rigid"),
        (lambda a: a.update(rgb=torch.zeros(2, 0, 6, 8, 3), depth=torch.zeros(2, 0, 6, 8, 1)),
         r"rgb: expected non-empty"),
        (lambda a: a.update(rgb=a["rgb"].to(torch.uint8)), r"rgb: expected a floating point"),
    ],
)
def test_bad_input_names_argument(mutate, match):
    a = _args()
    mutate(a)
    with pytest.raises(ValueError, match=match):
        RGBDImages(**a)


def test_bad_index():
    with pytest.raises(ValueError, match="index"):
        RGBDImages(**_args())[0, 1]


def test_keeps_autograd_graph():
    a = _args()
    a["depth"] = (1.5 + 0.01 * a["depth"]).requires_grad_()  # smooth: no discontinuities
    V, _, ok = RGBDImages(**a).vertex_normal_maps()
    assert ok.sum() == 2 * 3 * 4 * 6  # all interior pixels
    V[ok].sum().backward()
    assert a["depth"].grad[ok].abs().min() > 0
