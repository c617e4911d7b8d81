"""Make the README's figure: one room frame's passes and the map ∇PointFusion fuses from the scene's frames.

    python docs/make_figures.py data/tiny --out docs/images/passes.png

Reads the frame EXR with :func:`dataformat.read_exr` (channel names of docs/dataset.md) and the
poses/intrinsics from cameras.json, fuses every frame of the scene with ``method.PointFusion(odom="gt")``
(the ``diffuse`` pass fused as a feature), and draws: rgb (sRGB preview of the linear beauty), depth (z
along the optical axis, metres), normal ((n + 1)/2, camera frame), diffuse, specular (F0, scaled to its
maximum), roughness, instance, and the fused map, coloured by fused rgb and by fused diffuse (seen from a
virtual camera behind the first frame). Only what the scene holds is drawn: a pass it leaves out gets a
panel saying so.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # run as a script from any folder
    sys.path.insert(0, str(REPO))

PANELS = ("rgb", "depth", "normal", "diffuse", "specular", "roughness", "instance")


def srgb(x: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 sRGB encoding of linear values clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def frame_passes(path: Path) -> dict[str, np.ndarray]:
    """{pass: (H, W, C)} for every pass in the EXR (DESIGN.md channel names)."""
    from dataformat import PASS_CHANNELS, read_exr

    ch = read_exr(path)
    return {p: np.stack([ch[c] for c in cs], -1) for p, cs in PASS_CHANNELS.items() if all(c in ch for c in cs)}


def fuse_scene(root: Path, scene_id: str, frames: list[int]):
    """Fused points (N, 3), colours (N, 3) and diffuse (N, 3) of ``frames`` with ground-truth poses."""
    import torch

    from dataformat import layout, read_cameras
    from method import PointFusion, RGBDImages

    cams = read_cameras(root / layout.cameras_file(scene_id))
    per = [frame_passes(root / layout.frame_file(scene_id, f)) for f in frames]
    stack = lambda p: torch.from_numpy(np.stack([d[p] for d in per]))[None].float()  # noqa: E731  (1, L, H, W, C)
    K4 = torch.eye(4)
    K4[:3, :3] = torch.from_numpy(cams.K)
    poses = torch.tensor(cams.T_world_cam[frames], dtype=torch.float32)[None]  # (1, L, 4, 4)
    rgbd = RGBDImages(stack("rgb"), stack("depth"), K4[None, None], poses, {"diffuse": stack("diffuse")})
    with torch.no_grad():
        pcs, _ = PointFusion(odom="gt")(rgbd)
    n = int(pcs.num_points_per_pointcloud()[0])
    return (pcs.points_padded[0, :n].numpy(), pcs.colors_padded[0, :n].numpy(),
            pcs.feature("diffuse")[0, :n].numpy(), poses[0, :, :3, 3].numpy())


def virtual_view(points_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, back_m: float = 1.0):
    """Pixel coordinates (N, 2) and z (N,) of world points in a camera ``back_m`` behind ``T_world_cam``.

    The virtual camera has the first frame's orientation and K, moved back along its optical axis and
    up (−y, OpenCV) by half that, so the fused map shows more than one frame saw. Points behind it get z < 0.
    """
    T = T_world_cam @ np.array([[1, 0, 0, 0], [0, 1, 0, -0.5 * back_m], [0, 0, 1, -back_m], [0, 0, 0, 1.0]])
    R, t = T[:3, :3], T[:3, 3]
    p_cam = (points_world - t) @ R  # R^T (p - t), (N, 3)
    z = p_cam[:, 2]
    zs = np.where(z > 1e-6, z, np.inf)
    uv = np.stack([K[0, 0] * p_cam[:, 0] / zs + K[0, 2], K[1, 1] * p_cam[:, 1] / zs + K[1, 2]], -1)
    return uv, z


def make_figure(root: Path, out: Path, scene_id: str | None = None, frame: int = 0) -> dict:
    """Draw the figure into ``out`` (PNG, written atomically); returns what it drew (for the docs' comments)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bench.io import save_figure
    from dataformat import layout, read_cameras, read_manifest

    recs = read_manifest(root / layout.MANIFEST, strict=True)
    rooms = sorted({r.scene_id for r in recs if r.family == "room"})
    if not rooms:
        raise SystemExit(f"{root}: no room scenes in manifest.jsonl")
    scene_id = scene_id or rooms[0]
    frames = sorted({r.frame for r in recs if r.scene_id == scene_id})
    passes = frame_passes(root / layout.frame_file(scene_id, frame))
    pts, cols, diff, _ = fuse_scene(root, scene_id, frames)

    fig, axes = plt.subplots(3, 3, figsize=(10.5, 8.4))
    for ax, name in zip(axes.flat, PANELS):
        ax.set_axis_off()
        if name not in passes:
            ax.text(0.5, 0.5, f"{name}: left out", ha="center", va="center")
            continue
        x = passes[name]
        if name == "rgb":
            ax.imshow(srgb(x))
        elif name == "depth":
            im = ax.imshow(x[..., 0], cmap="viridis")
            fig.colorbar(im, ax=ax, fraction=0.035, label="m")
        elif name == "normal":
            ax.imshow(np.clip((x + 1) / 2, 0, 1))
        elif name == "specular":
            ax.imshow(np.clip(x / max(float(x.max()), 1e-6), 0, 1))
            name = f"specular (÷{x.max():.2f})"
        elif name == "roughness":
            im = ax.imshow(x[..., 0], cmap="gray", vmin=0, vmax=1)
        elif name == "instance":
            ax.imshow(x[..., 0], cmap="tab20", interpolation="nearest")
        else:
            ax.imshow(np.clip(x, 0, 1))
        ax.set_title(name)
    cams = read_cameras(root / layout.cameras_file(scene_id))
    K, T0 = cams.K, cams.T_world_cam[frames[0]]
    H, W = passes["depth"].shape[:2]
    for ax, c, title in ((axes.flat[7], srgb(cols), "fused map: rgb"),
                         (axes.flat[8], np.clip(diff, 0, 1), "fused map: diffuse")):
        uv, z = virtual_view(pts, K, T0)
        order = np.argsort(-z)  # painter's algorithm: far points first
        ax.scatter(uv[order, 0], uv[order, 1], c=c[order], s=6.0, marker="s", linewidths=0)
        ax.set_xlim(-0.5, W - 0.5)
        ax.set_ylim(H - 0.5, -0.5)
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(f"{root.name}/{scene_id}, frame {frame}: passes; {len(pts)} fused points from "
                 f"{len(frames)} frames (seen from 1 m behind frame {frames[0]})")
    fig.tight_layout()
    save_figure(fig, out, dpi=64)  # docs/images stay under tests/test_docs.py MAX_IMAGE_BYTES
    return {"dataset": str(root), "scene_id": scene_id, "frame": frame, "frames_fused": len(frames),
            "points": int(len(pts)), "passes": sorted(passes), "bytes": out.stat().st_size}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dataset", type=Path, help="dataset folder, e.g. data/tiny or data/default")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "images" / "passes.png")
    ap.add_argument("--scene", default=None, help="room scene id (default: the first room)")
    ap.add_argument("--frame", type=int, default=0)
    args = ap.parse_args(argv)
    print(json.dumps(make_figure(args.dataset, args.out, args.scene, args.frame)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
