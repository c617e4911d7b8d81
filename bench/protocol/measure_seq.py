"""One long-sequence measurement, frame by frame, in a fresh process: ``python -m bench.protocol.measure_seq SPEC``.

The per-frame companion of :mod:`bench.protocol.measure` (same process protocol and memory reading, so that it
runs under the repo's venv for ours and Open3D, and under the throwaway gradslam venv for gradslam 0.1.0: numpy
and torch only, no pandas). Every frame is timed on its own (``time.perf_counter`` around everything that frame
costs the method: for ours and gradslam the SLAM step with its vertex/normal maps, for Open3D's ICP the voxel
downsampling and normal estimation of the live frame plus the registration, for Open3D's TSDF the integration),
and at the checkpoint frames the map size and the RSS are read (outside the timing; Open3D's TSDF extracts its
point cloud there, which is not timed either).

SPEC (JSON): input (npz: depth (L,H,W) m, K (3,3), poses (L,4,4) T_world_cam; frame 0's pose anchors tracked
trajectories), method (ours_fusion | ours_icp | ours_gradicp | gradslam_fusion | open3d_icp_multiscale |
open3d_tsdf), frames, mode ("forward": no autograd graph; "backward": depth requires grad, and every
``options["window"]`` frames the loss (sum of the map's points and normals) is backpropagated through those last
frames, after which the map and poses are detached: truncated backpropagation, ∇LM for ours_gradicp), options
(threads, window, checkpoints: frame indices, device: where ours runs, "cpu" or "cuda[:i]" — the whole sequence
is moved there first and every timing is synchronised — and the method's own: odometry, voxels, voxel …), output
(json; the final map points and the poses go to the same name with .npz).

Output JSON: frame_s (L,) seconds per frame (in backward mode a window's backward pass is added to its last
frame), odometry_s (L,) the part of each frame spent localising it (ours_icp, ours_gradicp: the live vertex and normal
maps, the part of the map the start pose sees, ICP and its retry; not the fusion; else null),
checkpoints [{frame, map_points, rss_mb}], backward_s (total), rss_before_mb, peak_rss_mb (VmHWM),
peak_growth_mb, device, and on CUDA the GPU's name (gpu) and its peak allocated memory (gpu_peak_mb).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from bench.protocol.memory import peak_bytes, rss_bytes


def _torch_inputs(depth, K, poses, rgb=None):
    import torch

    L, H, W = depth.shape
    d = torch.from_numpy(depth)[None, ..., None].contiguous()  # (1, L, H, W, 1)
    intr = torch.eye(4)[None, None].clone()
    intr[..., :3, :3] = torch.from_numpy(K)
    P = torch.from_numpy(poses)[None].contiguous()  # (1, L, 4, 4)
    rgb = torch.full((1, L, H, W, 3), 0.5) if rgb is None else torch.from_numpy(rgb)[None].contiguous()
    return d, intr, P, rgb


def _ours(depth, K, poses, method, mode, options, rgb, record):
    import torch

    from method.fusion.pointfusion import PointFusion, predict_constant_velocity
    from method.structures.rgbdimages import RGBDImages

    L = depth.shape[0]
    device = torch.device(options.get("device", "cpu"))
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    d, intr, P, rgb = (x.to(device) for x in _torch_inputs(depth, K, poses, rgb))  # the whole sequence on it
    odom = {"ours_fusion": "gt", "ours_icp": "icp", "ours_gradicp": "gradicp"}[method]
    slam = PointFusion(odom=odom, odom_options=options.get("odometry", {}), preset=options.get("preset", "default"),
                       **options.get("fusion", {}))
    odo_s = [0.0]  # this frame's seconds in localisation (live maps, the map's visible part, ICP), not fusion
    if odom != "gt":
        inner = slam._localise

        def timed(*a, **k):
            t = time.perf_counter()
            r = inner(*a, **k)
            odo_s[0] += time.perf_counter() - t
            return r

        slam._localise = timed
    window = int(options.get("window", 10))
    backward = mode == "backward"
    pcs, prev, est = None, None, []
    for i in range(L):
        odo_s[0] = 0.0
        sync()
        t0 = time.perf_counter()
        with torch.set_grad_enabled(backward):
            di = d[:, i:i + 1].clone().requires_grad_(backward)  # a leaf per frame: the window's inputs
            pose = P[:, i:i + 1] if (odom == "gt" or i == 0) else None
            live = RGBDImages(rgb[:, i:i + 1], di, intr, pose)
            retry = predict_constant_velocity(est[-2], est[-1]) if (odom != "gt" and len(est) >= 2) else None
            pcs, T = slam.step(pcs, live, prev, T_world_cam_retry=retry)
            est.append(T)
            prev = live.with_poses(T[:, None])
            extra = 0.0
            if backward and ((i + 1) % window == 0 or i == L - 1):
                sync()
                tb = time.perf_counter()
                (pcs.points_packed.sum() + pcs.normals_packed.sum()).backward()
                sync()
                extra = time.perf_counter() - tb
                pcs = pcs.detach()
                est = [e.detach() for e in est]
                prev = RGBDImages(rgb[:, i:i + 1], di.detach(), intr, est[-1][:, None])  # no freed graph cached
        sync()
        record(i, time.perf_counter() - t0, extra, lambda m=pcs: int(m.num_points_per_pointcloud()[0]),
               odometry=odo_s[0] if odom != "gt" else None)
    n = int(pcs.num_points_per_pointcloud()[0])
    return pcs.points_padded[0, :n].detach().cpu().numpy(), torch.stack(est, 1)[0].detach().cpu().numpy()


def _gradslam(depth, K, poses, method, mode, options, rgb, record):
    import torch
    from gradslam.slam.pointfusion import PointFusion
    from gradslam.structures.pointclouds import Pointclouds
    from gradslam.structures.rgbdimages import RGBDImages

    L = depth.shape[0]
    d, intr, P, rgb = _torch_inputs(depth, K, poses, None)
    slam = PointFusion(odom="gt", device="cpu")
    window = int(options.get("window", 10))
    backward = mode == "backward"
    pcs = Pointclouds(device="cpu")
    for i in range(L):
        t0 = time.perf_counter()
        with torch.set_grad_enabled(backward):
            di = d[:, i:i + 1].clone().requires_grad_(backward)
            live = RGBDImages(rgb[:, i:i + 1], di, intr, P[:, i:i + 1])
            pcs, _ = slam.step(pcs, live, None, inplace=False)
            extra = 0.0
            if backward and ((i + 1) % window == 0 or i == L - 1):
                tb = time.perf_counter()
                (pcs.points_padded.sum() + pcs.normals_padded.sum()).backward()
                extra = time.perf_counter() - tb
                pcs = pcs.detach()
        record(i, time.perf_counter() - t0, extra, lambda m=pcs: int(m.points_list[0].shape[0]))
    return pcs.points_list[0].detach().numpy(), poses.astype(np.float64)


def _open3d(depth, K, poses, method, mode, options, rgb, record):
    import open3d as o3d

    L, H, W = depth.shape
    if method == "open3d_tsdf":
        import open3d.core as o3c

        intr = o3c.Tensor(K.astype(np.float64))
        vbg = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
                                            attr_channels=((1), (1)), voxel_size=float(options.get("voxel", 0.01)),
                                            block_resolution=8, block_count=int(options.get("block_count", 50000)),
                                            device=o3c.Device("CPU:0"))
        def extract(i: int) -> np.ndarray:
            """The surface after frame i: Open3D's default weight threshold (3 observations), lowered to i early."""
            try:
                return vbg.extract_point_cloud(weight_threshold=min(3.0, float(i))).point.positions.numpy()
            except RuntimeError:  # no voxel above the threshold yet (Open3D raises on the empty cloud)
                return np.zeros((0, 3), np.float32)

        for i in range(L):
            t0 = time.perf_counter()
            img = o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth[i])))
            extr = o3c.Tensor(np.linalg.inv(poses[i].astype(np.float64)))  # world → camera
            blocks = vbg.compute_unique_block_coordinates(img, intr, extr, 1.0, 20.0)
            vbg.integrate(blocks, img, intr, extr, 1.0, 20.0)
            record(i, time.perf_counter() - t0, 0.0, lambda i=i: int(extract(i).shape[0]))
        return extract(L - 1), poses.astype(np.float64)
    # multi-scale point-to-plane ICP, frame to frame from the identity, chained from frame 0's pose
    reg = o3d.pipelines.registration
    voxels, iters, factor = options["voxels"], options["level_iterations"], float(options["distance_factor"])
    uu, vv = np.meshgrid(np.arange(W), np.arange(H))

    def levels(i):
        z = depth[i]
        pts = np.stack([(uu - K[0, 2]) / K[0, 0] * z, (vv - K[1, 2]) / K[1, 1] * z, z], -1)[z > 0].astype(np.float64)
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        out = []
        for v in voxels:
            c = pc.voxel_down_sample(float(v))
            c.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.0 * float(v), max_nn=30))
            c.orient_normals_towards_camera_location(np.zeros(3))
            out.append(c)
        return out

    est = [poses[0].astype(np.float64)]
    t0 = time.perf_counter()
    prev = levels(0)
    record(0, time.perf_counter() - t0, 0.0, lambda: 0)
    for i in range(1, L):
        t0 = time.perf_counter()
        cur = levels(i)
        T = np.eye(4)
        for j, v in enumerate(voxels):
            T = reg.registration_icp(cur[j], prev[j], factor * float(v), T, reg.TransformationEstimationPointToPlane(),
                                     reg.ICPConvergenceCriteria(max_iteration=int(iters[j]))).transformation
        est.append(est[-1] @ T)
        prev = cur
        record(i, time.perf_counter() - t0, 0.0, lambda: 0)
    return np.zeros((0, 3)), np.stack(est)


def main(spec_path: str) -> None:
    spec = json.loads(open(spec_path).read())
    data = np.load(spec["input"])
    L = int(spec["frames"])
    depth, K = data["depth"][:L].astype(np.float32), data["K"].astype(np.float32)
    poses = data["poses"][:L].astype(np.float32)
    rgb = data["rgb"][:L].astype(np.float32) if "rgb" in data else None
    method, mode, options = spec["method"], spec["mode"], spec.get("options", {})
    if method.startswith(("ours", "gradslam")):
        import torch

        torch.set_num_threads(int(options.get("threads", 1)))
    checkpoints = set(int(c) for c in options.get("checkpoints", [L - 1]))
    frame_s, odometry_s, marks, backward_s = [], [], [], [0.0]

    def record(i, seconds, extra, map_points, odometry=None):
        frame_s.append(seconds + extra)
        if odometry is not None:
            odometry_s.append(odometry)
        backward_s[0] += extra
        if i in checkpoints:
            marks.append({"frame": i, "map_points": map_points(), "rss_mb": rss_bytes() / 2**20})

    run = _ours if method.startswith("ours") else _gradslam if method.startswith("gradslam") else _open3d
    # the libraries load before the RSS baseline (the memory columns count the run, not the imports)
    import importlib

    libs = {"ours": ("method.fusion.pointfusion", "method.odometry"), "gradslam": ("gradslam.slam.pointfusion",)}
    for lib in libs.get(method.split("_")[0], ("open3d",)):
        importlib.import_module(lib)
    rss0 = rss_bytes()
    cuda = str(options.get("device", "cpu")).startswith("cuda")
    if cuda:
        import torch

        if not torch.cuda.is_available():
            raise RuntimeError(f"options.device: {options['device']} requested, but torch sees no CUDA device")
        torch.cuda.reset_peak_memory_stats()
    points, est = run(depth, K, poses, method, mode, options, rgb, record)
    peak = peak_bytes()
    gpu_peak = torch.cuda.max_memory_allocated() / 2**20 if cuda else None
    gpu_name = torch.cuda.get_device_name() if cuda else None
    out = spec["output"]
    np.savez(out[:-5] + ".npz", points=np.asarray(points, np.float32), poses=np.asarray(est, np.float64))
    result = dict(method=method, mode=mode, frames=L, height=int(depth.shape[1]), width=int(depth.shape[2]),
                  frame_s=frame_s, odometry_s=odometry_s or None, checkpoints=marks, backward_s=backward_s[0],
                  rss_before_mb=rss0 / 2**20,
                  peak_rss_mb=peak / 2**20, peak_growth_mb=max(0, peak - rss0) / 2**20, map_points=int(len(points)),
                  device=str(options.get("device", "cpu")), gpu=gpu_name, gpu_peak_mb=gpu_peak,
                  python=sys.executable)
    tmp = out + ".tmp"  # atomic by hand: this also runs under the gradslam venv (no dataformat, no pandas)
    with open(tmp, "w") as f:
        json.dump(result, f)
    os.replace(tmp, out)


if __name__ == "__main__":
    main(sys.argv[1])
