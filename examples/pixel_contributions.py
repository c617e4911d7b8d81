"""Pixel contributions of one map point (thesis §3.6.2, fig. 23): back-propagate from a fused point to pixels.

A short sequence is fused with ∇PointFusion; one map point is selected (the one nearest to ``--point X Y Z``,
by default to the surface seen by the last frame's centre pixel), and the gradient of its position (each
coordinate in turn, combined as a Jacobian norm) and colour with respect to every input depth and colour
pixel is computed. The pixels that fused into the point light up in every frame that observed it, weighted
by their confidence α.

    .venv/bin/python examples/pixel_contributions.py --out results/examples            # analytic room
    .venv/bin/python examples/pixel_contributions.py --data data/default --out results/examples

Writes ``pixel_contributions.png``: per frame the colour image with the contributing pixels, and the
magnitude of ∂point/∂depth.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from method import PointFusion, RGBDImages


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", help="dataset folder data/<name>/ (default: the analytic room)")
    p.add_argument("--out", required=True, help="output folder for the figure")
    p.add_argument("--frames", type=int, default=4)
    p.add_argument("--height", type=int, default=60)
    p.add_argument("--width", type=int, default=80)
    p.add_argument("--point", type=float, nargs=3, metavar=("X", "Y", "Z"), help="world point to select near")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    if args.data:
        from method.io.dataset import list_scenes, load_scene

        frames = load_scene(args.data, list_scenes(args.data)[0], frames=list(range(args.frames))).rgbd
    else:
        from method.io.synthetic import room_frames

        frames = room_frames(args.height, args.width, args.frames, step_deg=2.0)
    depth = frames.depth.clone().requires_grad_()
    rgb = frames.rgb.clone().requires_grad_()
    pcs, _ = PointFusion()(RGBDImages(rgb, depth, frames.intrinsics, frames.poses))
    if args.point is not None:
        target = torch.tensor(args.point, dtype=frames.dtype)
    else:  # the surface seen at the centre pixel of the last frame
        H, W = frames.shape[2:]
        V, _, _ = frames.vertex_normal_maps()
        T = frames.poses[0, -1]
        target = T[:3, :3] @ V[0, -1, H // 2, W // 2] + T[:3, 3]
    i = (pcs.points_packed.detach() - target).norm(dim=-1).argmin().item()
    point = pcs.points_packed[i]
    grads = []
    for k in range(3):  # one backward per coordinate: rows of the Jacobian ∂point/∂depth
        (g,) = torch.autograd.grad(point[k], depth, retain_graph=True)
        grads.append(g)
    jac = torch.stack(grads).norm(dim=0)[0, ..., 0]  # (L, H, W) ‖∂p/∂depth(pixel)‖
    (g_rgb,) = torch.autograd.grad(pcs.colors_packed[i].sum(), rgb)
    contrib = g_rgb[0].abs().sum(-1)  # (L, H, W): the colour weights α/Σα of the fused pixels
    L = frames.shape[1]
    print(f"map point {i} at {point.detach().tolist()}, confidence {pcs.confidence_packed[i].item():.3f}: "
          f"{int((contrib > 0).sum())} pixels in {int((contrib.flatten(1) > 0).any(1).sum())}/{L} frames contribute; "
          f"colour weights sum to {contrib.sum().item():.4f} (3 channels: expect 3)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, L, figsize=(3.5 * L, 6), squeeze=False)
    for l in range(L):
        ax[0, l].imshow(frames.rgb[0, l].clamp(0, 1))
        ys, xs = torch.nonzero(contrib[l] > 0, as_tuple=True)
        ax[0, l].scatter(xs, ys, s=30, facecolors="none", edgecolors="yellow")
        ax[0, l].set_title(f"frame {l}: contributing pixels")
        im = ax[1, l].imshow(jac[l], cmap="magma")
        ax[1, l].set_title("‖∂point/∂depth‖")
        fig.colorbar(im, ax=ax[1, l], fraction=0.046)
    for a in ax.flat:
        a.axis("off")
    fig.tight_layout()
    fig.savefig(out / "pixel_contributions.png", dpi=80)
    print(f"wrote {out / 'pixel_contributions.png'}")


if __name__ == "__main__":
    main()
