"""The thesis's Scan2Material overfit experiment (§5.5, Fig. 35): one sequence, 4 frames, 100 Adam steps.

    python examples/scan2material_overfit.py --data data/default --scene room_0000     # a dataset room
    python examples/scan2material_overfit.py                                            # analytic room

Frames are subsampled by --stride (default 2) to keep the run to about a minute on 2 idle CPU cores.

Trains Scan2Material end to end (U-Net → ∇PointFusion max-fusion → PVCNN) on that one window of frames
with purely 3-D supervision (the loss on the fused points), then prints the factor by which the loss fell:
the loss of the untrained and of the trained model on the same input and the same light/view samples (a
fixed generator), so the factor is not blurred by the sampling noise of the reflection loss. Writes
config.json (before training), checkpoint.pt, losses.csv and loss_curve.png to --out.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402

from method.nets.scan2material import Scan2MaterialConfig  # noqa: E402
from method.train.loop import LoopConfig, train  # noqa: E402
from method.train.scan2material import (  # noqa: E402
    S2M_LOSSES,
    Scan2MaterialTask,
    Scan2MaterialTaskConfig,
    load_sequences,
    point_loss,
    subsample,
    synthetic_room_sequence,
)


def main(argv=None) -> float:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, help="dataset root (data/<name>); without it, the analytic room")
    ap.add_argument("--scene", default=None, help="room scene id (default: the first room)")
    ap.add_argument("--frames", type=int, default=4, help="frames of the sequence (thesis: 4)")
    ap.add_argument("--steps", type=int, default=100, help="Adam steps (thesis: 100)")
    ap.add_argument("--lr", type=float, default=3e-3)
    ap.add_argument("--stride", type=int, default=2, help="pixel subsampling of the frames (2: 32x24 analytic)")
    ap.add_argument("--loss", default="reflection", choices=S2M_LOSSES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--threads", type=int, default=1,
                    help="torch CPU threads (1: these small ops gain nothing from more, "
                         "and OpenMP spin-waits on a shared machine)")
    ap.add_argument("--out", type=Path, default=Path("results/examples/scan2material_overfit"))
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    if args.data is None:
        seq = subsample(synthetic_room_sequence(48, 64, args.frames), args.stride)
        source = "analytic room (method.io.synthetic) with a procedural material, 64x48"
    else:
        from method.io.dataset import list_scenes

        scene = args.scene or list_scenes(args.data, family="room")[0]
        seq = load_sequences(args.data, [scene], args.stride)[0]
        source = f"{args.data}/scenes/{scene}"
    frames = min(args.frames, seq.num_frames)
    seq = dataclasses.replace(seq, rgb=seq.rgb[:, :frames], depth=seq.depth[:, :frames],
                              T_world_cam=seq.T_world_cam[:frames],
                              material={k: v[:, :frames] for k, v in seq.material.items()})
    task = Scan2MaterialTask(Scan2MaterialTaskConfig(loss=args.loss, frames=frames, stride=args.stride,
                                                     net=Scan2MaterialConfig()), [seq], source=source)
    loop = LoopConfig(seed=args.seed, steps=args.steps, lr=args.lr, checkpoint_every=25, device=args.device)
    device = loop.resolved_device()
    print(f"source: {source}; {frames} frames of {tuple(seq.rgb.shape[2:4])} px; loss {args.loss}; device {device}")

    def fixed_loss(model) -> float:
        model.eval()
        with torch.no_grad():
            rgbd, material = seq.frames(0, frames, device)
            out = model(rgbd, material)
            value = point_loss(args.loss, out, n_samples=64, generator=torch.Generator().manual_seed(12345))
        model.train()
        return float(value)

    from method.train.loop import seed_everything

    seed_everything(loop.seed)
    before = fixed_loss(task.build_model().to(device))  # the same initialisation train() builds
    t0 = time.perf_counter()
    res = train(task, loop, args.out, resume=False, progress=True)
    wall = time.perf_counter() - t0
    after = fixed_loss(res.model)
    factor = before / after
    n_points = int(res.model(*seq.frames(0, frames, device)).valid.sum())

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.semilogy(res.losses["step"], res.losses["loss"], label=f"training loss ({args.loss})")
    ax.axhline(before, color="gray", ls="--", label="fixed-sample loss, untrained")
    ax.axhline(after, color="green", ls="--", label="fixed-sample loss, trained")
    ax.set_xlabel("Adam step")
    ax.set_ylabel("loss")
    ax.set_title(f"Scan2Material overfit: {frames} frames, {n_points} points")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "loss_curve.png", dpi=110)
    print(f"{res.steps} steps in {wall:.1f} s ({res.train_s:.1f} s in steps); fused points: {n_points}")
    print(f"loss (fixed samples) {before:.4f} -> {after:.4f}: fell by a factor of {factor:.2f}")
    l = res.losses["loss"]
    print(f"training loss, mean of first/last 5 steps: {l.head(5).mean():.4f} -> {l.tail(5).mean():.4f} "
          f"(factor {l.head(5).mean() / l.tail(5).mean():.2f})")
    print(f"wrote {args.out}/loss_curve.png")
    return factor


if __name__ == "__main__":
    main()
