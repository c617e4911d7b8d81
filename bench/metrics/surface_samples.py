"""Ground-truth surface samples of a depth sequence, and a map's quality against them (the geometry track's).

A sequence is the geometry track's dict of arrays: ``depth`` (L, H, W) z-depth (m, 0 = hole), ``K`` (3, 3)
(OpenCV, integer pixel centres), ``poses`` (L, 4, 4) T_world_cam, and for the analytic box room ``gt_scale``
(the factor its samples are re-rendered at). :func:`surface_samples` back-projects the ground-truth depth at the
ground-truth poses, one point per ``GT_VOXEL_M`` voxel; :func:`score_map` scores a map against them
(:func:`bench.metrics.mapquality.accuracy_completeness` at ``MAP_THRESHOLD_M``) and, for the analytic room, by
its exact distance to the surface.
"""

from __future__ import annotations

import numpy as np

__all__ = ["GT_VOXEL_M", "MAP_THRESHOLD_M", "analytic_scene", "points_cam", "score_map", "surface_samples",
           "surface_samples_prefixes"]

MAP_THRESHOLD_M = 0.01
"""Distance (m) within which a map point counts as precise and a sample as recalled."""
GT_VOXEL_M = 0.005
"""Edge (m) of the voxels the samples are thinned to (one sample per voxel)."""


def analytic_scene(seq: dict[str, np.ndarray]):
    """The primitives a sequence was ray-cast from (sequences that carry "gt_scale": the box room of
    :func:`method.io.synthetic.box_room`), or None for rendered rooms. Their maps get ``surface_error_mean_m``,
    the mean exact distance of the map's points to the scene's surface (``method.io.synthetic.surface_distance``)."""
    if "gt_scale" not in seq:
        return None
    from method.io import synthetic as S

    return S.box_room()


def points_cam(depth: np.ndarray, K: np.ndarray, keep: np.ndarray | None = None) -> np.ndarray:
    """The pixels with depth of a z-depth map (H, W) (m) back-projected through K (3, 3) (OpenCV, float64), as
    camera-frame points (N, 3) float64 in row-major pixel order; ``keep`` (H, W) bool restricts the pixels.

    Example:
        >>> K = np.array([[2.0, 0.0, 0.5], [0.0, 2.0, 0.5], [0.0, 0.0, 1.0]])
        >>> points_cam(np.array([[1.0, 0.0], [1.0, 4.0]]), K)  # pixel (0, 0) at z 1, (1, 1) at z 4
        array([[-0.25, -0.25,  1.  ],
               [-0.25,  0.25,  1.  ],
               [ 1.  ,  1.  ,  4.  ]])
    """
    import torch

    from method.geometry.projection import unproject_depth

    pts = unproject_depth(torch.from_numpy(depth)[None, ..., None], torch.from_numpy(K)[None])[0].numpy()  # (H, W, 3)
    return pts[(depth > 0) if keep is None else (depth > 0) & keep]


def surface_samples(seq: dict[str, np.ndarray], L: int, voxel_m: float = GT_VOXEL_M) -> np.ndarray:
    """Surface samples (M, 3) (m, world) seen by frames [0, L): ground-truth depth back-projected at ground-truth
    poses, one point per ``voxel_m`` voxel. For the analytic room (:func:`analytic_scene`) the depth is
    re-rendered exactly at ``gt_scale`` × the resolution, so that the samples are denser than the maps scored."""
    return surface_samples_prefixes(seq, [L], voxel_m)[L]


def surface_samples_prefixes(seq: dict[str, np.ndarray], lengths, voxel_m: float = GT_VOXEL_M
                             ) -> dict[int, np.ndarray]:
    """{L: :func:`surface_samples` (seq, L)} for every L of ``lengths``, each frame rendered and thinned once (the
    samples of 8 frames are the first 8 frames' of 32)."""
    lengths = sorted({int(L) for L in lengths})
    K = seq["K"].astype(np.float64)
    depth = seq["depth"][:lengths[-1]]
    scale = int(seq.get("gt_scale", 1))
    if scale > 1:
        import torch

        from method.io import synthetic as S

        Ks = K.copy()
        Ks[:2, :2] *= scale
        Ks[:2, 2] = (K[:2, 2] + 0.5) * scale - 0.5  # pixel centres at integers (DESIGN.md)
        K = Ks
        H, W = depth.shape[1] * scale, depth.shape[2] * scale
        Kt = torch.from_numpy(K)[None]
        scene = analytic_scene(seq)
        depth = np.concatenate([S.render(scene, torch.from_numpy(seq["poses"][i:i + 1].astype(np.float64)),
                                         Kt, H, W)[0][..., 0].numpy() for i in range(len(depth))])
    pts, out = [], {}
    for i in range(len(depth)):
        p = points_cam(depth[i].astype(np.float64), K)
        T = seq["poses"][i].astype(np.float64)
        p = p @ T[:3, :3].T + T[:3, 3]
        _, first = np.unique(np.floor(p / voxel_m).astype(np.int64), axis=0, return_index=True)
        pts.append(p[first])
        if i + 1 in lengths:
            q = np.concatenate(pts)
            _, first = np.unique(np.floor(q / voxel_m).astype(np.int64), axis=0, return_index=True)
            out[i + 1] = q[first]
    return out


def score_map(points: np.ndarray, gt: np.ndarray, seq: dict[str, np.ndarray],
              threshold_m: float = MAP_THRESHOLD_M) -> dict[str, float]:
    """The map-quality columns of a row: accuracy, completeness, precision and recall of points (N, 3) (m, world)
    against the samples gt (M, 3) at ``threshold_m``, and on an analytic sequence ``surface_error_mean_m``, the
    mean exact surface error (:func:`analytic_scene`)."""
    from bench.metrics.mapquality import accuracy_completeness

    p = points.astype(np.float64)
    q = accuracy_completeness(p, gt, threshold_m)
    out = {"accuracy_mean_m": q.accuracy_mean_m, "completeness_mean_m": q.completeness_mean_m,
           "precision": q.precision, "recall": q.recall}
    scene = analytic_scene(seq)
    if scene is not None:
        import torch

        from method.io.synthetic import surface_distance

        out["surface_error_mean_m"] = float(surface_distance(scene, torch.from_numpy(p)).mean())
    return out
