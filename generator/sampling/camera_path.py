"""The camera path of a room: a smooth, collision-free OpenCV pose per frame.

Positions on an elliptical arc (after 100 failed tries, every other try sweeps back and forth along an arc of
<= 1.5 m with a (1 - cos) easing, for small rooms) at eye height (1.2-1.6 m, +-5 cm bob) around a point between
the room centre and the content's centroid (axis ratio <= 2), 3-7 cm per frame, second differences <= 2 cm;
the camera looks at a target moving with a smoothstep between the centres of up to ``2 + frames // 30``
objects. Accepted only if every pose is >= 0.3 m inside the walls, >= 0.25 m outside every object's AABB,
within 55 deg of horizontal, turns <= 8 deg per frame, and the optical axis hits an object's AABB in >= 60 %
of frames (otherwise resampled, then the target motion is reduced).
"""

from __future__ import annotations

import math

import numpy as np

from generator.materials import _r
from generator.sampling.geometry import object_aabb, pose_matrix
from generator.sampling.placement import RoomBuilder
from generator.spec import CameraSpec, SpecError

__all__ = ["look_rotation", "sample_camera"]

CAMERA_WALL_MARGIN = 0.3
CAMERA_OBJECT_MARGIN = 0.25
MAX_TURN_DEG = 8.0
MAX_PITCH_DEG = 55.0
MIN_AXIS_HIT_FRACTION = 0.6
MAX_ACCEL = 0.02
"""Largest second difference |c[i+1] - 2 c[i] + c[i-1]| of camera positions (m): the path is smooth."""


def look_rotation(forward: np.ndarray) -> np.ndarray:
    """OpenCV camera-to-world rotation: columns x right, y down, z forward (world z up, no roll)."""
    f = forward / np.linalg.norm(forward)
    right = np.cross(f, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(f, right)
    return np.stack([right, down, f], axis=1)


def _ray_hits_box(o, d, lo, hi) -> bool:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0, t1 = (lo - o) * inv, (hi - o) * inv
    tmin = np.nanmax(np.minimum(t0, t1))
    tmax = np.nanmin(np.maximum(t0, t1))
    return bool(tmax >= max(tmin, 0.0))


def _camera_ok(positions, forwards, boxes, size) -> bool:
    sx, sy, sz = size
    if (
        len(positions) >= 3
        and np.linalg.norm(positions[2:] - 2 * positions[1:-1] + positions[:-2], axis=1).max() > MAX_ACCEL
    ):
        return False
    m = CAMERA_WALL_MARGIN
    if np.any(np.abs(positions[:, 0]) > sx / 2 - m) or np.any(np.abs(positions[:, 1]) > sy / 2 - m):
        return False
    if np.any(positions[:, 2] < m) or np.any(positions[:, 2] > sz - m):
        return False
    for lo, hi in boxes:
        inside = np.all((positions > lo - CAMERA_OBJECT_MARGIN) & (positions < hi + CAMERA_OBJECT_MARGIN), axis=1)
        if inside.any():
            return False
    f = forwards / np.linalg.norm(forwards, axis=1, keepdims=True)
    if np.any(np.degrees(np.arcsin(np.abs(f[:, 2]))) > MAX_PITCH_DEG):
        return False
    if len(f) > 1:
        R = np.stack([look_rotation(v) for v in f])
        cos = np.clip((np.einsum("nij,nij->n", R[1:], R[:-1]) - 1) / 2, -1, 1)  # trace(R_a^T R_b)
        if np.degrees(np.arccos(cos)).max() > MAX_TURN_DEG:
            return False
    hits = [any(_ray_hits_box(p, v, lo, hi) for lo, hi in boxes) for p, v in zip(positions, f)]
    return np.mean(hits) >= MIN_AXIS_HIT_FRACTION


def sample_camera(rng: np.random.Generator, b: RoomBuilder, frames: int, index: int) -> CameraSpec:
    """``frames`` poses around the content of ``b``; raises SpecError naming the room if none is found."""
    sx, sy = b.size[0], b.size[1]
    content = b.content()
    targets_all = [object_aabb(o) for o in content if o.category != "panel"]
    boxes = [object_aabb(o) for o in content]
    centres = np.array([(lo + hi) / 2 for lo, hi in targets_all])
    lens = _r(rng.uniform(18.0, 24.0))
    n_anchor = min(len(centres), 2 + frames // 30)
    mean_xy = centres[:, :2].mean(axis=0)
    for attempt in range(400):
        shrink = [1.0, 0.5, 0.25, 0.0][min(attempt // 100, 3)]
        w = rng.uniform(0.2, 0.6)  # pull the path towards the content
        centre = (1 - w) * np.array([rng.uniform(-0.15, 0.15) * sx, rng.uniform(-0.15, 0.15) * sy]) + w * mean_xy
        ax = rng.uniform(0.1, 0.3) * sx
        ay = float(np.clip(rng.uniform(0.1, 0.3) * sy, 0.5 * ax, 2.0 * ax))
        eye = rng.uniform(1.2, 1.6)
        step = rng.uniform(0.03, 0.07) / max((ax + ay) / 2, 0.05)
        theta0 = rng.uniform(0, 2 * math.pi)
        direction = 1 if rng.uniform() < 0.5 else -1
        if attempt >= 100 and attempt % 2:
            # sweep: back and forth along an arc of <= 1.5 m, eased (1 - cos), anywhere in the room; for small
            # rooms where a loop around the content would pass over it
            centre = np.array([rng.uniform(-0.3, 0.3) * sx, rng.uniform(-0.3, 0.3) * sy])
            period = max(frames, 40)
            arc = min(1.5 / max(ax, ay), step * period / math.pi)  # max speed = arc * pi / period = step
            theta = theta0 + direction * arc * (1 - np.cos(2 * math.pi * np.arange(frames) / period)) / 2
        else:
            theta = theta0 + direction * step * np.arange(frames)
        pos = np.stack(
            [
                centre[0] + ax * np.cos(theta),
                centre[1] + ay * np.sin(theta),
                eye + 0.05 * np.sin(2 * math.pi * np.arange(frames) / max(frames, 40)),
            ],
            axis=1,
        )
        order = rng.permutation(len(centres))[:n_anchor]
        anchors = centres[order]
        s = np.linspace(0.0, 1.0, frames) * (len(anchors) - 1) * shrink
        k = np.minimum(np.floor(s).astype(int), len(anchors) - 2) if len(anchors) > 1 else np.zeros(frames, int)
        if len(anchors) > 1:
            u = s - k
            u = u * u * (3 - 2 * u)  # smoothstep
            target = anchors[k] + u[:, None] * (anchors[k + 1] - anchors[k])
        else:
            target = np.repeat(anchors[:1], frames, axis=0)
        forwards = target - pos
        if np.any(np.linalg.norm(forwards[:, :2], axis=1) < 0.8):
            continue
        if _camera_ok(pos, forwards, boxes, b.size):
            poses = tuple(pose_matrix(look_rotation(f), p) for f, p in zip(forwards, pos))
            return CameraSpec(lens_mm=lens, sensor_width_mm=36.0, T_world_cam=poses)
    raise SpecError(f"room_{index:04d}: no collision-free camera path found")
