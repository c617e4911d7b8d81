"""One measurement of the geometry track, in a fresh process: ``python -m bench.protocol.measure SPEC.json``.

It runs under the repo's venv (our method, Open3D) or under the throwaway gradslam venv (gradslam 0.1.0),
with the same code for timing and memory so that the numbers compare:

* seconds: wall time of the whole sequence call (``time.perf_counter``), divided by the frame count;
  odometry seconds are timed around each odometry call where the method exposes one.
* memory: **peak RSS growth** (:mod:`bench.protocol.memory`) around the same call, inputs loaded and
  libraries imported.

SPEC holds: input (npz with depth (L,H,W) m, K (3,3), poses (L,4,4) T_world_cam, and optionally rgb (L,H,W,3)
linear colour, which our methods fuse and ours_icp_color tracks with; without it, grey), method, frames, mode
("forward" = no autograd graph; "backward" = depth requires grad, loss = sum of map points, backward),
options, output (json path; the map points and poses go to the same name with .npz).
Methods: ours_fusion (PointFusion's defaults), ours_fusion_plain, ours_fusion_merge, ours_fusion_compact,
ours_fusion_soft (options["preset"]: the PointFusion preset, default "default"; options["fusion"]: PointFusion
keywords over it, e.g. the merge radius, the new-point voxel or association="soft"),
ours_icp, ours_icp_prev_pose (ours_icp with ``motion_model="none"``: a failed frame keeps the previous pose instead
of a retry from the constant-velocity prediction), ours_icp_color (ours_icp with the colour term,
options["odometry"]["color_weight"]), ours_icp_color_prev_pose (both), ours_gradicp, open3d_icp (options
"voxels", "level_iterations", "distance_factor": multi-scale point-to-plane ICP on voxel-downsampled clouds,
normals from a 2-voxel radius, correspondence distance distance_factor × voxel),
open3d_tsdf, gradslam_fusion, gradslam_icp.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from bench.protocol.memory import peak_bytes, rss_bytes


def _ours(depth, K, poses, method, mode, options, rgb=None):
    import torch

    from method.fusion.pointfusion import PointFusion
    from method.odometry import make_odometry
    from method.structures.rgbdimages import RGBDImages

    torch.set_num_threads(int(options.get("threads", torch.get_num_threads())))
    L, H, W = depth.shape
    d = torch.from_numpy(depth)[None, ..., None].contiguous()  # (1, L, H, W, 1)
    intr = torch.eye(4)[None, None].clone()
    intr[..., :3, :3] = torch.from_numpy(K)
    P = torch.from_numpy(poses)[None]
    # the row's name says its odometry (its options say the rest): ours_fusion* = ground-truth poses
    odom = next((o for prefix, o in (("ours_fusion", "gt"), ("ours_icp", "icp"), ("ours_gradicp", "gradicp"))
                 if method.startswith(prefix)), None)
    if odom is None:
        raise ValueError(f"method: expected ours_fusion*, ours_icp* or ours_gradicp*, got {method!r}")
    preset = options.get("preset", "default")
    if odom == "gt":
        slam = PointFusion(odom="gt", preset=preset, **options.get("fusion", {}))
    else:
        slam = PointFusion(odom=odom, odom_target=options.get("odom_target", "model"),
                           odom_options=options.get("odometry", {}), preset=preset,
                           motion_model=options.get("motion_model", "constant_velocity"), **options.get("fusion", {}))
    odo_seconds = []
    if odom != "gt":
        inner = make_odometry(odom, **options.get("odometry", {}))

        def timed(*a):
            t = time.perf_counter()
            r = inner(*a)
            odo_seconds.append(time.perf_counter() - t)
            return r

        slam._odom = timed
        P = P[:, :1].expand(1, L, 4, 4).contiguous()  # only frame 0's pose anchors the trajectory
    rgb = torch.full((1, L, H, W, 3), 0.5) if rgb is None else torch.from_numpy(rgb)[None].contiguous()

    def run():
        if mode == "backward":
            d.requires_grad_(True)
        frames = RGBDImages(rgb, d, intr, P)
        with torch.set_grad_enabled(mode == "backward"):
            pcs, est = slam(frames)
            if mode == "backward":
                (pcs.points_padded.sum() + pcs.normals_padded.sum()).backward()
        n = int(pcs.num_points_per_pointcloud()[0])
        return pcs.points_padded[0, :n].detach().numpy(), est[0].detach().numpy()

    return run, odo_seconds


def _gradslam(depth, K, poses, method, mode, options):
    import torch
    from gradslam.slam.pointfusion import PointFusion
    from gradslam.structures.rgbdimages import RGBDImages

    torch.set_num_threads(int(options.get("threads", torch.get_num_threads())))
    L, H, W = depth.shape
    d = torch.from_numpy(depth)[None, ..., None].contiguous()
    intr = torch.eye(4)[None, None].clone()
    intr[..., :3, :3] = torch.from_numpy(K)
    P = torch.from_numpy(poses)[None].contiguous()
    odom = "gt" if method == "gradslam_fusion" else "icp"
    kw = dict(odom=odom, device="cpu")
    kw.update(options.get("gradslam", {}))
    slam = PointFusion(**kw)
    rgb = torch.full((1, L, H, W, 3), 0.5)

    def run():
        if mode == "backward":
            d.requires_grad_(True)
        frames = RGBDImages(rgb, d, intr, P)
        with torch.set_grad_enabled(mode == "backward"):
            pcs, est = slam(frames)
            if mode == "backward":
                (pcs.points_padded.sum() + pcs.normals_padded.sum()).backward()
        pts = pcs.points_list[0].detach().numpy()
        return pts, est[0].detach().numpy()

    return run, []


def _open3d(depth, K, poses, method, mode, options):
    import open3d as o3d

    L, H, W = depth.shape
    odo_seconds = []
    if method == "open3d_tsdf":
        import open3d.core as o3c

        voxel = float(options.get("voxel", 0.01))
        intr = o3c.Tensor(K.astype(np.float64))
        imgs = [o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth[i]))) for i in range(L)]
        extr = [o3c.Tensor(np.linalg.inv(poses[i].astype(np.float64))) for i in range(L)]  # world → camera

        def run():
            vbg = o3d.t.geometry.VoxelBlockGrid(attr_names=("tsdf", "weight"), attr_dtypes=(o3c.float32, o3c.float32),
                                                attr_channels=((1), (1)), voxel_size=voxel, block_resolution=8,
                                                block_count=int(options.get("block_count", 50000)),
                                                device=o3c.Device("CPU:0"))
            for i in range(L):
                blocks = vbg.compute_unique_block_coordinates(imgs[i], intr, extr[i], 1.0, 20.0)
                vbg.integrate(blocks, imgs[i], intr, extr[i], 1.0, 20.0)
            # Open3D's default weight threshold (3 observations), lowered for sequences of ≤ 3 frames
            pc = vbg.extract_point_cloud(weight_threshold=min(3.0, L - 1.0))
            return pc.point.positions.numpy(), poses

        return run, odo_seconds
    # point-to-plane ICP, frame-to-frame, chained from frame 0's pose (normals estimated outside the timing)
    uu, vv = np.meshgrid(np.arange(W), np.arange(H))
    clouds = []
    ds = int(options.get("downsample", 1))
    for i in range(L):
        z = depth[i]
        ok = z > 0
        pts = np.stack([(uu - K[0, 2]) / K[0, 0] * z, (vv - K[1, 2]) / K[1, 1] * z, z], -1)[ok].astype(np.float64)
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        if ds > 1:
            pc = pc.uniform_down_sample(ds * ds)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=30))
        pc.orient_normals_towards_camera_location(np.zeros(3))
        clouds.append(pc)
    max_it = int(options.get("iterations", 30))
    max_dist = float(options.get("max_distance", 0.1))
    voxels = options.get("voxels")  # multi-scale: one ICP per voxel size, coarse to fine
    if voxels:
        levels = []
        for c in clouds:
            lv = []
            for v in voxels:
                cd = c.voxel_down_sample(float(v))
                cd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.0 * float(v), max_nn=30))
                cd.orient_normals_towards_camera_location(np.zeros(3))
                lv.append(cd)
            levels.append(lv)

    def register(i):
        reg = o3d.pipelines.registration
        if not voxels:
            return reg.registration_icp(clouds[i], clouds[i - 1], max_dist, np.eye(4),
                                        reg.TransformationEstimationPointToPlane(),
                                        reg.ICPConvergenceCriteria(max_iteration=max_it)).transformation
        T = np.eye(4)
        for j, v in enumerate(voxels):
            T = reg.registration_icp(levels[i][j], levels[i - 1][j], float(options["distance_factor"]) * float(v), T,
                                     reg.TransformationEstimationPointToPlane(),
                                     reg.ICPConvergenceCriteria(max_iteration=int(options["level_iterations"][j]))
                                     ).transformation
        return T

    def run():
        est = [poses[0].astype(np.float64)]
        for i in range(1, L):
            t = time.perf_counter()
            # source: live frame (camera), target: previous frame (its camera); init: identity (constant velocity 0)
            T = register(i)
            odo_seconds.append(time.perf_counter() - t)
            est.append(est[-1] @ T)
        return np.zeros((0, 3)), np.stack(est)

    return run, odo_seconds


def main(spec_path: str) -> None:
    spec = json.loads(open(spec_path).read())
    data = np.load(spec["input"])
    L = int(spec["frames"])
    depth, K = data["depth"][:L].astype(np.float32), data["K"].astype(np.float32)
    poses = data["poses"][:L].astype(np.float32)
    method, mode, options = spec["method"], spec["mode"], spec.get("options", {})
    if method.startswith("ours"):
        rgb = data["rgb"][:L].astype(np.float32) if "rgb" in data else None
        run, odo = _ours(depth, K, poses, method, mode, options, rgb)
    elif method.startswith("gradslam"):
        run, odo = _gradslam(depth, K, poses, method, mode, options)
    else:
        run, odo = _open3d(depth, K, poses, method, mode, options)
    rss0 = rss_bytes()
    t0 = time.perf_counter()
    points, est = run()
    wall = time.perf_counter() - t0
    peak = peak_bytes()
    out = spec["output"]
    np.savez(out[:-5] + ".npz", points=np.asarray(points, np.float32), poses=np.asarray(est, np.float64))
    result = dict(method=method, mode=mode, frames=L, height=int(depth.shape[1]), width=int(depth.shape[2]),
                  seconds=wall, s_per_frame=wall / L, odometry_s_per_frame=(float(np.mean(odo)) if odo else None),
                  rss_before_mb=rss0 / 2**20, peak_rss_mb=peak / 2**20, peak_growth_mb=max(0, peak - rss0) / 2**20,
                  map_points=int(len(points)), python=sys.executable)
    # Written atomically by hand, not through dataformat.atomic / bench.io: this script also runs under the
    # gradslam venv, which has numpy and torch but neither OpenEXR (imported by the dataformat package) nor pandas.
    tmp = out + ".tmp"
    with open(tmp, "w") as f:
        json.dump(result, f)
    os.replace(tmp, out)


if __name__ == "__main__":
    main(sys.argv[1])
