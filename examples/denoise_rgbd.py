"""RGB-D denoising through ∇PointFusion (thesis §3.6.3, fig. 22).

A short sequence is fused once from clean frames (the reference map). The last frame is then perturbed
with uniform noise on every depth and colour pixel and re-fused; the Chamfer distance between the
noisy map and the reference (xyz plus weighted colour) is back-propagated through ∇PointFusion to the
noisy frame's depth and colour, which Adam updates. The first L − 1 frames are fused once (their map is
constant), so each iteration fuses only the last frame.

    .venv/bin/python examples/denoise_rgbd.py --out results/examples            # analytic room
    .venv/bin/python examples/denoise_rgbd.py --data data/default --out results/examples

Writes ``denoise_rgbd.png`` (noisy / optimised / clean depth and colour) and prints the depth and colour
RMSE against the clean frame before and after.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import torch

from method import PointFusion, RGBDImages


@torch.no_grad()
def _nearest(q: torch.Tensor, p: torch.Tensor, chunk: int = 4096) -> torch.Tensor:
    """Index (N,) of the nearest row of p (M, 3) for each row of q (N, 3): |q|² + |p|² − 2 q·p, chunked."""
    pp = (p * p).sum(-1)
    return torch.cat([(pp - 2 * q[s:s + chunk] @ p.T).argmin(-1) for s in range(0, len(q), chunk)])


def chamfer(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Symmetric mean squared Chamfer distance of (N, D) and (M, D) points (neighbours exact in xyz, loss on all D)."""
    ia, ib = _nearest(a[:, :3], b[:, :3]), _nearest(b[:, :3], a[:, :3])
    return ((a - b[ia]) ** 2).sum(-1).mean() + ((b - a[ib]) ** 2).sum(-1).mean()


def load_frames(args) -> RGBDImages:
    if args.data:
        from method.io.dataset import list_scenes, load_scene

        scene = list_scenes(args.data)[0]
        return load_scene(args.data, scene, frames=list(range(args.frames))).rgbd
    from method.io.synthetic import room_frames

    return room_frames(args.height, args.width, args.frames, step_deg=3.0)


def map_features(pcs, colour_weight: float) -> torch.Tensor:
    return torch.cat([pcs.points_packed, colour_weight * pcs.colors_packed], -1)  # (P, 6)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", help="dataset folder data/<name>/ (default: the analytic room)")
    p.add_argument("--out", required=True, help="output folder for the figure")
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--height", type=int, default=48)
    p.add_argument("--width", type=int, default=64)
    p.add_argument("--iterations", type=int, default=150)
    p.add_argument("--lr", type=float, default=0.003, help="Adam step (metres / colour units)")
    p.add_argument("--depth-noise", type=float, default=0.05, help="uniform depth noise half-range, metres")
    p.add_argument("--rgb-noise", type=float, default=0.2, help="uniform colour noise half-range")
    p.add_argument("--colour-weight", type=float, default=0.1, help="weight of colour in the Chamfer features")
    p.add_argument("--max-depth-jump", type=float, default=0.25,
                   help="relative depth jump that masks a normal; loose, so that noisy pixels keep gradients")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    torch.set_num_threads(1)  # small tensors: threads cost more than they give on shared cores
    g = torch.Generator().manual_seed(args.seed)
    frames = load_frames(args)
    B, L, H, W = frames.shape
    slam = PointFusion(max_depth_jump=args.max_depth_jump)
    clean_map, _ = slam(frames)
    target = map_features(clean_map, args.colour_weight).detach()
    head, _ = slam(frames[:, :L - 1])  # the constant part of the map
    head = head.detach()
    last = frames[:, L - 1:]
    valid = last.depth > 0
    noise_d = (torch.rand(last.depth.shape, generator=g) * 2 - 1) * args.depth_noise
    noise_c = (torch.rand(last.rgb.shape, generator=g) * 2 - 1) * args.rgb_noise
    depth0 = torch.where(valid, last.depth + noise_d, last.depth).clamp_min(0)
    rgb0 = last.rgb + noise_c
    depth = depth0.clone().requires_grad_()
    rgb = rgb0.clone().requires_grad_()
    opt = torch.optim.Adam([depth, rgb], lr=args.lr)
    t0 = time.perf_counter()
    losses = []
    for _ in range(args.iterations):
        opt.zero_grad()
        live = RGBDImages(rgb, depth.clamp_min(1e-3) * valid, last.intrinsics, last.poses)
        pcs, _ = slam.step(head, live)
        loss = chamfer(map_features(pcs, args.colour_weight), target)
        loss.backward()
        opt.step()
        losses.append(loss.item())
    wall = time.perf_counter() - t0
    rmse = lambda x, y: ((x - y)[valid.expand_as(x)] ** 2).mean().sqrt().item()  # noqa: E731
    print(f"frames {B}x{L}x{H}x{W}, {args.iterations} iterations in {wall:.1f} s; Chamfer {losses[0]:.3e} -> "
          f"{losses[-1]:.3e}")
    print(f"depth RMSE vs clean: {rmse(depth0, last.depth):.4f} -> {rmse(depth.detach(), last.depth):.4f} m; "
          f"colour RMSE: {rmse(rgb0, last.rgb):.4f} -> {rmse(rgb.detach(), last.rgb):.4f}")
    med = lambda x: (x - last.depth)[valid].abs().median().item()  # noqa: E731
    print(f"median |depth error|: {med(depth0):.4f} -> {med(depth.detach()):.4f} m (image borders and depth edges, "
          f"which have no normal and so no map point, keep their noise)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 4, figsize=(14, 6))
    dmax = float(last.depth.max())
    for j, (title, d, c) in enumerate([("noisy", depth0, rgb0), ("optimised", depth.detach(), rgb.detach()),
                                       ("clean", last.depth, last.rgb)]):
        ax[0, j].imshow(d[0, 0, ..., 0], vmin=0, vmax=dmax)
        ax[0, j].set_title(f"depth: {title}")
        ax[1, j].imshow(c[0, 0].clamp(0, 1))
        ax[1, j].set_title(f"colour: {title}")
    ax[0, 3].plot(losses)
    ax[0, 3].set_yscale("log")
    ax[0, 3].set_title("Chamfer loss")
    ax[1, 3].imshow((depth.detach() - last.depth)[0, 0, ..., 0].abs(), vmin=0, vmax=args.depth_noise)
    ax[1, 3].set_title("|depth − clean| after")
    for a in ax.flat[:3]:
        a.axis("off")
    fig.tight_layout()
    fig.savefig(out / "denoise_rgbd.png", dpi=80)
    print(f"wrote {out / 'denoise_rgbd.png'}")


if __name__ == "__main__":
    main()
