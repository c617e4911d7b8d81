"""The thesis's overfit protocol (§4.5.2) as gates of the flat network's wiring: one swatch, the training path of
method.train.flat (capture-like inputs, 1–3 views, FlatTask's start at the mean maps), Adam for a fixed number of
steps, scored on 5 fixed inputs. Small sizes (32² swatch, a (8, 16) U-Net) so the pair runs in seconds on a CPU."""

from __future__ import annotations

import pytest
import torch

from method.material.capture import capture
from method.metrics.maps import map_ssim
from method.nets import FlatNetConfig
from method.train.flat import FlatTask, FlatTaskConfig, flat_loss, synthetic_swatches

STEPS = 300


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread: these small convolutions gain nothing from two, and on a shared 2-core machine OpenMP's
    spin-waiting made them over 10x slower (bench.tracks.materials.MaterialsProfile.threads)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _overfit(keys: tuple[str, ...], normal_weight: float = 1.0, input_transform: str = "linear") -> dict[str, float]:
    """SSIM per map after STEPS steps of the map L1 (the default convention; the normal's term × ``normal_weight``)
    on the maps ``keys`` of one swatch, the inputs fed as ``input_transform`` (FlatNetConfig; "linear": as the
    materials track feeds them)."""
    torch.manual_seed(0)
    sw = synthetic_swatches(1, 32, torch.Generator().manual_seed(0))  # normal tilts up to 17°: relief to learn
    cfg = FlatTaskConfig(loss="l1", batch=1, crop=None, min_views=1, max_views=3,
                         net=FlatNetConfig(widths=(8, 16), global_width=8, features=8, head_width=8,
                                           input_transform=input_transform),
                         normal_weight=normal_weight)
    task = FlatTask(cfg, sw)
    net = task.build_model()
    opt = torch.optim.Adam(net.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(1)
    cpu = torch.device("cpu")
    for _ in range(STEPS):
        target = task.sample(g, cpu)
        views = int(torch.randint(cfg.min_views, cfg.max_views + 1, (1,), generator=g))
        pred = net(capture(target, views, g, cfg.capture))
        loss = flat_loss("l1", pred, {k: target[k] for k in keys}, n_renders=cfg.n_renders, generator=g,
                         convention=cfg.convention, normal_weight=cfg.normal_weight)
        opt.zero_grad()
        loss.backward()
        opt.step()
    net.eval()
    with torch.no_grad():
        got = map_ssim(net(capture(sw, 5, torch.Generator().manual_seed(99), cfg.capture)), sw)
    return {k: float(v) for k, v in got.items()}


def test_normal_only_overfit_learns_the_normals():
    # the flat normal scores 0.56 on this swatch; the normal term alone reaches 0.89 in 300 steps (measured,
    # linearised inputs; 0.82 gamma-encoded): the data, the inputs and the normal head are wired so that normals
    # can be learned
    assert _overfit(("normal",))["normal"] > 0.75


def test_single_swatch_overfit_learns_every_map():
    # The gate of the materials track's configuration (linearised inputs, the normal's L1 term × 10: what its
    # profiles train with, bench.tracks.materials.MaterialsProfile.normal_weight). Measured: normal 0.83, the other
    # maps ≥ 0.99 (× 30: 0.90 and ≥ 0.98; gamma-encoded inputs × 10: 0.74); the flat normal scores 0.56.
    got = _overfit(("normal", "diffuse", "roughness", "specular"), normal_weight=10.0)
    assert min(got[k] for k in ("diffuse", "roughness", "specular")) > 0.95
    assert got["normal"] > 0.75


def test_unweighted_terms_stall_the_normals():
    # What the weight fixes (the finding, kept as a check that it still holds, not a gate of the method):
    # with the four L1 terms as published the other maps reach ≥ 0.99 while the normal stays near the flat
    # normal's 0.56 (measured 0.54 linearised, 0.57 gamma-encoded); × 10: 0.83. A weight that no longer matters
    # (this test failing) means the balance should be measured again.
    one = _overfit(("normal", "diffuse", "roughness", "specular"), normal_weight=1.0)
    assert min(one[k] for k in ("diffuse", "roughness", "specular")) > 0.95
    assert one["normal"] < 0.65


@pytest.mark.parametrize("name, coef", [("l1", 1.0), ("integrated", 1.0), ("mixed", 0.1)])
def test_normal_weight_adds_the_stated_term(name, coef):
    g = torch.Generator().manual_seed(3)
    target = synthetic_swatches(2, 12, g)
    pred = {k: v.clamp(0.05, 0.95) if k != "normal" else v for k, v in synthetic_swatches(2, 12, g).items()}
    base = flat_loss(name, pred, target, n_renders=3, generator=torch.Generator().manual_seed(0))
    got = flat_loss(name, pred, target, n_renders=3, generator=torch.Generator().manual_seed(0), normal_weight=4.0)
    want = base + 3.0 * coef * (pred["normal"] - target["normal"]).abs().mean()  # (w − 1) · c · mean |N̂ − N|
    assert got.item() == pytest.approx(want.item(), rel=1e-6)


def test_normal_weight_is_refused_where_there_is_no_normal_term():
    with pytest.raises(ValueError, match="no map L1 term on the normal"):
        FlatTaskConfig(loss="rendering", normal_weight=2.0)
