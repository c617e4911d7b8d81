"""Timing of ∇PointFusion with ground-truth poses on the analytic room (for reports and bench/; not a test).

    .venv/bin/python -m method.fusion.timing --sizes 120x160 240x320 480x640 --frames 32 --threads 1
    .venv/bin/python -m method.fusion.timing --sizes 120x160 --frames 8 --association hard soft

Prints and optionally writes (``--csv``) one row per (size, frame): wall and CPU seconds of
``fuse_frame`` and the map size, so that callers can take medians and the counts after 8 / 32 frames.
The scene is :func:`method.io.synthetic.room_frames` (orbit 5° per frame: ~8 % of each frame is newly
revealed surface, which the map must grow by).
"""

from __future__ import annotations

import argparse
import time

import torch

from method.fusion.pointfusion import FusionConfig, fuse_frame
from method.io.synthetic import room_frames
from method.structures.pointclouds import Pointclouds

__all__ = ["time_fusion"]


def time_fusion(H: int, W: int, L: int = 32, *, step_deg: float = 5.0, config: FusionConfig | None = None,
                device="cpu", dtype=torch.float32, backward: bool = False) -> list[dict]:
    """Fuse L frames of the analytic room; one dict per frame (wall_s, cpu_s, points, size).

    With ``backward``, depth requires grad and the last row also reports the backward pass of
    ``points.sum()`` through all L frames (``backward_wall_s``).
    """
    frames = room_frames(H, W, L, step_deg=step_deg, dtype=dtype, device=device)
    if backward:
        from method.structures.rgbdimages import RGBDImages

        frames = RGBDImages(frames.rgb, frames.depth.clone().requires_grad_(), frames.intrinsics, frames.poses)
    sync = torch.cuda.synchronize if frames.device.type == "cuda" else (lambda: None)
    pcs = Pointclouds.empty(1, device=frames.device, dtype=dtype)
    rows = []
    for i in range(L):
        live = frames[:, i:i + 1]
        sync()
        t0, c0 = time.perf_counter(), time.process_time()
        pcs = fuse_frame(pcs, live, live.poses[:, 0], config or FusionConfig())
        sync()
        rows.append(dict(size=f"{H}x{W}", frame=i, wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
                         points=int(pcs.num_points_per_pointcloud()[0]), threads=torch.get_num_threads()))
    if backward:
        t0 = time.perf_counter()
        pcs.points_packed.sum().backward()
        sync()
        rows[-1]["backward_wall_s"] = time.perf_counter() - t0
    return rows


def main(argv=None):
    p = argparse.ArgumentParser(description="Seconds per frame of ∇PointFusion (gt poses) on the analytic room")
    p.add_argument("--sizes", nargs="+", default=["120x160", "240x320", "480x640"])
    p.add_argument("--frames", type=int, default=32)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--device", default="cpu")
    p.add_argument("--backward", action="store_true")
    p.add_argument("--association", nargs="+", choices=("hard", "soft"), default=["hard"],
                   help="FusionConfig.association of each run (one summary row per size and association)")
    p.add_argument("--csv", help="write every row to this CSV")
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    import pandas as pd

    rows = []
    for s in args.sizes:
        H, W = (int(v) for v in s.split("x"))
        for a in args.association:
            rows += [r | {"association": a} for r in time_fusion(H, W, args.frames, device=args.device,
                                                                 backward=args.backward,
                                                                 config=FusionConfig(association=a))]
    df = pd.DataFrame(rows)
    warm = df[df.frame >= 1]  # frame 0 has no association step
    keys = ["size", "association"]
    summary = warm.groupby(keys, sort=False).agg(wall_s_median=("wall_s", "median"), cpu_s_median=("cpu_s", "median"),
                                                 wall_s_min=("wall_s", "min"))
    counts = df[df.frame.isin([7, args.frames - 1])].pivot(index=keys, columns="frame", values="points")
    counts.columns = [f"points_after_{c + 1}" for c in counts.columns]
    print(summary.join(counts).to_string())
    if args.csv:
        df.to_csv(args.csv, index=False)


if __name__ == "__main__":
    main()
