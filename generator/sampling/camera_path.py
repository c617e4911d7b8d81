"""Handheld camera paths: a person walking through the room with an RGB-D camera, looking at its furniture.

The path is sampled at ``path_rate_hz`` (the definition's rooms.path_rate_hz) for (frames - 1) * stride + 1
poses; the dataset stores every ``stride``-th pose (frame i at time i * stride / path_rate_hz s).

Construction (all bounds in ``LIMITS``):
    * walk: waypoints 0.7-1.4 m apart on the walkable floor (``RoomBuilder.walkable``: 0.25 m from every part a
      person would bump into), each step turning by at most 75 deg (reversing at dead ends, as a scan goes back
      and forth), smoothed with a Gaussian of 0.35 m and re-sampled at a walking speed U[0.25, 0.5] m/s that
      eases in and out over the first and last 0.8 s; the height is the eye height U[1.3, 1.6] m plus a slow
      drift (+-4 cm) and a step bob (1 cm at 1.8 Hz);
    * view: the camera looks at a sequence of targets (centres of placed objects 1-4.5 m away, one every
      1.5-3.5 s), the yaw and pitch towards them blended with a smoothstep and smoothed with a Gaussian of 0.4 s,
      plus small handheld noise (yaw/pitch +-2 deg, roll +-2 deg, smoothed over 0.5 s); pitch is clamped to
      [-40, 10] deg;
    * accepted when every pose keeps ``min_clearance`` from every part (exact signed distances of
      generator.spec.shapes) and 0.3 m from walls, floor and ceiling, speed, acceleration and angular rate stay under
      their bounds, and every stored frame sees at least ``min_objects`` furniture objects (first hits of an 8 x 6
      grid of rays against the exact part AABBs) with a median ray length >= ``min_depth`` (never an empty view,
      never a wall filling the image); the best of several accepted candidates (most objects in view) is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from generator.sampling.attempts import SamplingFailure
from generator.sampling.geometry import pose_matrix
from generator.sampling.placement import GRID, RoomBuilder
from generator.spec import CameraSpec
from generator.spec.shapes import sdf, world_aabb
from generator.svbrdf.materials import _r

__all__ = [
    "LIMITS",
    "PathLimits",
    "look_rotation",
    "path_checks",
    "sample_camera",
    "sample_path",
    "view_stats",
    "view_stats_batch",
]


@dataclass(frozen=True)
class PathLimits:
    max_speed: float = 0.8
    """m/s."""
    max_accel: float = 2.0
    """m/s^2."""
    max_angular_rate_deg: float = 60.0
    """deg/s (of the camera rotation)."""
    pitch_deg: tuple[float, float] = (-45.0, 15.0)
    """Range of the optical axis's angle above the horizon."""
    max_roll_deg: float = 5.0
    height: tuple[float, float] = (1.1, 1.8)
    min_clearance: float = 0.25
    """Smallest distance (m) from the camera centre to any furniture part."""
    wall_margin: float = 0.3
    min_objects: int = 3
    """Furniture objects a stored frame must see (ray grid)."""
    min_depth: float = 0.8
    """Smallest median ray length (m) of a stored frame."""


LIMITS = PathLimits()
TURN_ACCEL = 0.4
"""Largest lateral acceleration (m/s^2) of the walk in turns."""
WALK_ACCEL = 0.5
"""Largest change of walking speed (m/s^2)."""
TURN_RATE_DEG = 35.0
"""Largest rate (deg/s) at which the view follows its target in yaw and in pitch (before smoothing and noise)."""
LENS_MM = (18.0, 22.0)
"""Focal length range (mm) on a 36 mm sensor: 79-90 deg horizontal field of view, a depth camera's."""
SENSOR_MM = 36.0
_CANDIDATES = 6
_ATTEMPTS = 60
_VIEW_CHUNK = 4
"""Stored frames whose views are tested at once (numpy's per-call overhead against wasted work)."""


def look_rotation(forward: np.ndarray, roll=0.0) -> np.ndarray:
    """OpenCV camera-to-world rotations (..., 3, 3) for forward directions (..., 3): columns x right, y down,
    z = forward (world z up, forward not vertical), then rolled by ``roll`` rad (...) about the optical axis."""
    f = forward / np.linalg.norm(forward, axis=-1, keepdims=True)
    right = np.stack([f[..., 1], -f[..., 0], np.zeros_like(f[..., 0])], axis=-1)  # f x (0, 0, 1)
    right /= np.linalg.norm(right, axis=-1, keepdims=True)
    down = np.cross(f, right)
    c, s = np.cos(roll)[..., None], np.sin(roll)[..., None]
    return np.stack([c * right + s * down, -s * right + c * down, f], axis=-1)


def _smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian smoothing along axis 0 (sigma in samples), edges reflected."""
    return ndimage.gaussian_filter1d(x, sigma, axis=0, mode="nearest") if sigma > 0 else x


def _noise(rng, n: int, sigma_samples: float, amplitude: float) -> np.ndarray:
    """Smooth noise (n,) of the given amplitude (its maximum magnitude), correlated over sigma_samples."""
    x = _smooth(rng.normal(size=n + 1)[:n], sigma_samples)
    return amplitude * x / max(np.abs(x).max(), 1e-12)


def _walk(rng, b: RoomBuilder, grid: np.ndarray, length: float) -> np.ndarray | None:
    """A polyline (K, 2) of waypoints on walkable cells, at least ``length`` long."""
    labels, n = ndimage.label(grid)
    if n == 0:
        return None
    sizes = ndimage.sum(grid, labels, range(1, n + 1))
    cells = np.argwhere(labels == 1 + int(np.argmax(sizes)))
    sx, sy = b.size[:2]

    def xy(c):
        return np.array([-sx / 2 + GRID * (c[0] + 0.5), -sy / 2 + GRID * (c[1] + 0.5)])

    region = labels[tuple(cells[0])]

    def ok(p, q):  # every grid cell along the segment p -> q is in the region
        m = p + np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(q - p) / (GRID / 2))))[:, None] * (q - p)
        i, j = np.floor((m[:, 0] + sx / 2) / GRID).astype(int), np.floor((m[:, 1] + sy / 2) / GRID).astype(int)
        inside = (i >= 0) & (j >= 0) & (i < grid.shape[0]) & (j < grid.shape[1])
        return bool(inside.all() and np.all(labels[i, j] == region))

    pts = [xy(cells[int(rng.integers(len(cells)))])]
    heading = rng.uniform(0, 2 * math.pi)
    total = 0.0
    for _ in range(200):
        if total >= length:
            break
        for _ in range(30):
            h = heading + rng.uniform(-1.3, 1.3)
            q = pts[-1] + rng.uniform(0.7, 1.4) * np.array([math.cos(h), math.sin(h)])
            if ok(pts[-1], q):
                break
        else:
            h = heading + math.pi  # dead end: turn back
            q = pts[-1] + 0.7 * np.array([math.cos(h), math.sin(h)])
            if not ok(pts[-1], q):
                return None
        total += float(np.linalg.norm(q - pts[-1]))
        heading = h
        pts.append(q)
    return np.array(pts) if total >= length else None


def _resample(poly: np.ndarray, n: int, rate: float, speed: float) -> np.ndarray | None:
    """n points (n, 2) along the smoothed polyline, walked as a person does: at ``speed`` m/s on the straight,
    slower in turns (lateral acceleration <= ``TURN_ACCEL``), speeding up and slowing down by <= ``WALK_ACCEL``
    (and from and to rest when the path lasts >= 4 s); None if the polyline is too short for n samples."""
    dense = []
    for p, q in zip(poly[:-1], poly[1:]):
        k = max(2, int(np.linalg.norm(q - p) / 0.02))
        dense.append(p + np.linspace(0, 1, k, endpoint=False)[:, None] * (q - p))
    dense = _smooth(np.concatenate(dense + [poly[-1:]]), 0.35 / 0.02)
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)  # (D-1,)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    heading = np.unwrap(np.arctan2(*np.diff(dense, axis=0).T[::-1]))
    kappa = np.abs(np.gradient(heading, s[:-1])) if len(heading) > 1 else np.zeros(1)
    v = np.minimum(speed, np.sqrt(TURN_ACCEL / np.maximum(np.concatenate([kappa, kappa[-1:]]), 1e-9)))
    rest = (n - 1) / rate >= 4.0
    if rest:
        v[0] = v[-1] = 0.0
    for order in (range(1, len(v)), range(len(v) - 2, -1, -1)):  # v^2 grows by <= 2 a ds along the path
        for i in order:
            j = i - 1 if order.step == 1 else i + 1
            v[i] = min(v[i], math.sqrt(v[j] ** 2 + 2 * WALK_ACCEL * seg[min(i, j)]))
    v = np.maximum(v, 1e-3)
    t_s = np.concatenate([[0.0], np.cumsum(seg / ((v[1:] + v[:-1]) / 2))])  # time at each dense point
    t = np.arange(n) / rate
    if t_s[-1] < t[-1]:
        return None
    xy = np.stack([np.interp(t, t_s, dense[:, 0]), np.interp(t, t_s, dense[:, 1])], axis=1)
    return _smooth(xy, 0.1 * rate)  # the interpolation is piecewise linear in time: round its kinks


def _rate_limit(x: np.ndarray, step: float) -> np.ndarray:
    """x (N,) followed with at most ``step`` change per sample (a camera operator turns at a bounded rate)."""
    prev = float(x[0])
    out = [prev]
    for xi in x[1:].tolist():  # Python floats: the same float64 arithmetic as numpy scalars, without their overhead
        prev = prev + min(max(xi - prev, -step), step)
        out.append(prev)
    return np.array(out, dtype=np.float64)


def _part_arrays(b: RoomBuilder):
    parts = [p for o in b.content() for p in o.parts]
    owners = [o.instance for o in b.content() for _ in o.parts]
    boxes = [world_aabb(p.shape, p.dims, p.profile, p.T_world_part) for p in parts]
    return parts, np.array(owners), np.array([bx[0] for bx in boxes]), np.array([bx[1] for bx in boxes])


def _clearance(parts, pos: np.ndarray) -> np.ndarray:
    """(N,) smallest signed distance from the points (N, 3) to the parts."""
    d = np.full(len(pos), np.inf)
    for p in parts:
        T = np.asarray(p.T_world_part)
        q = (pos - T[:3, 3]) @ T[:3, :3]
        d = np.minimum(d, sdf(p.shape, p.dims, p.profile, q))
    return d


def _too_close(parts, lo: np.ndarray, hi: np.ndarray, pos: np.ndarray, limit: float) -> bool:
    """Whether a point of pos (N, 3) is nearer than ``limit`` to a part (signed distance, ``_clearance``).

    Only parts whose AABB (lo, hi (P, 3)) comes within limit + 5 cm of a point are measured: a solid lies inside
    its AABB, so its exact distance is at least the AABB's (the 5 cm only guard rounding)."""
    reach = limit + 0.05
    box = np.all((lo < pos.max(0) + reach) & (pos.min(0) - reach < hi), axis=1)  # (P,) near the path's AABB
    idx = np.nonzero(box)[0]
    near = np.zeros(len(idx), bool)
    for c in range(0, len(pos), 2048):  # bounded memory on long paths
        q = pos[c : c + 2048]
        gap = np.maximum(np.maximum(lo[idx, None] - q[None], q[None] - hi[idx, None]), 0.0)  # (P', C, 3)
        near |= np.sqrt(np.sum(gap * gap, axis=-1)).min(axis=1, initial=np.inf) < reach
    near_idx = idx[near]
    return bool(len(near_idx)) and bool(_clearance([parts[i] for i in near_idx], pos).min() < limit)


def _ray_dirs_cam(K: np.ndarray, W: int, H: int) -> np.ndarray:
    """(48, 3) camera-frame directions of the 8 x 6 grid of pixel rays of ``view_stats``."""
    u, v = np.meshgrid((np.arange(8) + 0.5) / 8 * W - 0.5, (np.arange(6) + 0.5) / 6 * H - 0.5)
    return np.stack([(u.ravel() - K[0, 2]) / K[0, 0], (v.ravel() - K[1, 2]) / K[1, 1], np.ones(u.size)], axis=1)


def view_stats_batch(
    T_world_cam: np.ndarray, K: np.ndarray, W: int, H: int, owners, lo, hi, size
) -> tuple[np.ndarray, np.ndarray]:
    """``view_stats`` of F poses T_world_cam (F, 4, 4) at once: (counts (F,) int, median ray lengths (F,) m).

    The same arithmetic, per pose, as ``view_stats`` (the results are identical); the batch only saves numpy's
    per-call overhead."""
    d_cam = _ray_dirs_cam(K, W, H)
    d = np.stack([d_cam @ T[:3, :3].T for T in T_world_cam])  # (F, R, 3) world directions
    o = T_world_cam[:, :3, 3]  # (F, 3)
    F, R = d.shape[:2]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d  # (F, R, 3)
        tmin, tmax = None, None
        for a in range(3):  # the slabs axis by axis; fmax / fmin ignore NaN (0 * inf), as nanmax / nanmin do
            t0 = (lo[None, None, :, a] - o[:, None, None, a]) * inv[:, :, None, a]  # (F, R, P)
            t1 = (hi[None, None, :, a] - o[:, None, None, a]) * inv[:, :, None, a]
            near, far = np.minimum(t0, t1), np.maximum(t0, t1)
            tmin = near if tmin is None else np.fmax(tmin, near)
            tmax = far if tmax is None else np.fmin(tmax, far)
        hit = (tmax >= np.maximum(tmin, 0.0)) & (tmin > 0)
        t_hit = np.where(hit, tmin, np.inf)  # (F, R, P)
        half = np.asarray(size) / 2
        room_lo, room_hi = np.array([-half[0], -half[1], 0.0]), np.array([half[0], half[1], size[2]])
        o3 = o[:, None]  # (F, 1, 3)
        t_room = np.fmin.reduce(np.where(d > 0, (room_hi - o3) / d, (room_lo - o3) / d), axis=-1)  # (F, R) exit
    if lo.shape[0]:
        first = np.argmin(t_hit, axis=-1)  # (F, R)
        t_first = np.take_along_axis(t_hit, first[..., None], axis=-1)[..., 0]
    else:
        first, t_first = np.zeros((F, R), int), np.full((F, R), np.inf)
    owners = np.asarray(owners)
    counts = np.array([len(np.unique(owners[first[f][t_first[f] < t_room[f]]])) for f in range(F)], dtype=int)
    return counts, np.median(np.minimum(t_first, t_room), axis=-1)


def view_stats(T_world_cam: np.ndarray, K: np.ndarray, W: int, H: int, owners, lo, hi, size) -> tuple[int, float]:
    """(number of distinct objects hit first, median ray length (m)) of an 8 x 6 grid of pixel rays against the
    part AABBs (lo, hi (P, 3), owner instance per part) and the room's walls, floor and ceiling."""
    counts, depths = view_stats_batch(np.asarray(T_world_cam)[None], K, W, H, owners, lo, hi, size)
    return int(counts[0]), float(depths[0])


def path_checks(positions: np.ndarray, R: np.ndarray, rate: float, limits: PathLimits = LIMITS) -> dict[str, float]:
    """Largest speed (m/s), acceleration (m/s^2), angular rate (deg/s), |roll| (deg), and the pitch range (deg)
    of a path of positions (N, 3) and OpenCV camera-to-world rotations (N, 3, 3) sampled at ``rate`` Hz."""
    vel = np.diff(positions, axis=0) * rate
    acc = np.diff(vel, axis=0) * rate
    cos = np.clip((np.einsum("nij,nij->n", R[1:], R[:-1]) - 1) / 2, -1.0, 1.0)  # trace(R_a^T R_b) = 1 + 2 cos
    f = R[:, :, 2]
    right = R[:, :, 0]
    pitch = np.degrees(np.arcsin(np.clip(f[:, 2], -1, 1)))
    roll = np.degrees(np.arcsin(np.clip(right[:, 2], -1, 1)))
    return {
        "speed": float(np.linalg.norm(vel, axis=1).max()) if len(vel) else 0.0,
        "accel": float(np.linalg.norm(acc, axis=1).max()) if len(acc) else 0.0,
        "angular_rate_deg": float(np.degrees(np.arccos(cos)).max() * rate) if len(cos) else 0.0,
        "roll_deg": float(np.abs(roll).max()),
        "pitch_min_deg": float(pitch.min()),
        "pitch_max_deg": float(pitch.max()),
    }


def _views(rng, pos: np.ndarray, rate: float, targets: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) looking at a sequence of targets (module docstring)."""
    n = len(pos)
    t = np.arange(n) / rate
    seq, times = [], [0.0]
    while times[-1] < t[-1] + 3.5:
        times.append(times[-1] + rng.uniform(1.5, 3.5))
    for tt in times:
        k = int(np.clip(tt * rate, 0, n - 1))
        dist = np.linalg.norm(targets[:, :2] - pos[k, :2], axis=1)
        good = np.nonzero((dist > 1.0) & (dist < 4.5))[0]
        pool = good if len(good) else np.arange(len(targets))
        seq.append(targets[pool[int(rng.integers(len(pool)))]])
    seq = np.array(seq)
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(seq) - 2)
    u = (t - np.array(times)[idx]) / (np.array(times)[idx + 1] - np.array(times)[idx])
    u = u * u * (3 - 2 * u)
    target = seq[idx] + u[:, None] * (seq[idx + 1] - seq[idx])
    fwd = target - pos
    yaw = np.unwrap(np.arctan2(fwd[:, 1], fwd[:, 0]))
    pitch = np.arctan2(fwd[:, 2], np.linalg.norm(fwd[:, :2], axis=1))
    yaw = _smooth(_rate_limit(yaw, math.radians(TURN_RATE_DEG) / rate), 0.4 * rate)
    yaw = yaw + _noise(rng, n, 0.5 * rate, math.radians(2.0))
    pitch = _smooth(_rate_limit(pitch, math.radians(TURN_RATE_DEG) / rate), 0.4 * rate)
    pitch = np.clip(pitch, math.radians(-40), math.radians(10))
    pitch = pitch + _noise(rng, n, 0.5 * rate, math.radians(2.0))
    roll = _noise(rng, n, 0.5 * rate, math.radians(2.0))
    f = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)], axis=1)
    return look_rotation(f, roll)


def sample_camera(rng: np.random.Generator, b: RoomBuilder, settings, index: int, **relax) -> CameraSpec:
    """The CameraSpec of a handheld path (``sample_path``, which takes ``relax``): its every stride-th pose."""
    lens, positions, R = sample_path(rng, b, settings, index, **relax)
    stride = int(settings.stride)
    poses = tuple(pose_matrix(Ri, p) for p, Ri in zip(positions[::stride], R[::stride]))
    return CameraSpec(
        lens_mm=lens,
        sensor_width_mm=SENSOR_MM,
        T_world_cam=poses,
        path_rate_hz=float(settings.path_rate_hz),
        stride=stride,
    )


def sample_path(
    rng: np.random.Generator,
    b: RoomBuilder,
    settings,
    index: int,
    *,
    walk_speed: tuple[float, float] = (0.25, 0.5),
    min_objects: int = LIMITS.min_objects,
):
    """A handheld path through the room in ``b`` for ``settings`` (frames, path_rate_hz, stride).

    ``walk_speed`` (m/s, the range of the speed on the straight) and ``min_objects`` (in view of every stored
    frame) are relaxed by ``sampling.attempts``; the defaults are the module docstring's.

    Returns:
        (lens_mm, positions (N, 3), R_world_cam (N, 3, 3) OpenCV) at path_rate_hz, N = (frames - 1) stride + 1.

    Raises:
        SamplingFailure: naming the room, when no candidate passes the checks.
    """
    frames, rate, stride = settings.frames, float(settings.path_rate_hz), int(settings.stride)
    n = (frames - 1) * stride + 1
    lens = _r(rng.uniform(*LENS_MM))
    W, H = 160, 120  # the view test's image shape (only its aspect and the field of view matter)
    K = np.array([[lens / SENSOR_MM * W, 0, W / 2 - 0.5], [0, lens / SENSOR_MM * W, H / 2 - 0.5], [0, 0, 1]])
    parts, owners, lo, hi = _part_arrays(b)
    targets = np.array([(lo[owners == o].min(0) + hi[owners == o].max(0)) / 2 for o in np.unique(owners)])
    grid = b.walkable()
    best, best_score = None, -1.0
    accepted = 0
    L = LIMITS
    need = min(min_objects, max(1, len(targets) - 1))  # rooms with few objects (tests) need fewer in view
    why: dict[str, int] = {}

    def reject(reason: str) -> None:
        why[reason] = why.get(reason, 0) + 1

    for _ in range(_ATTEMPTS):
        speed = rng.uniform(*walk_speed)
        poly = _walk(rng, b, grid, 1.3 * speed * (n - 1) / rate + 1.0)
        if poly is None:
            reject("no walk")
            continue
        xy = _resample(poly, n, rate, speed)
        if xy is None:
            reject("walk too short")
            continue
        t = np.arange(n) / rate
        z = rng.uniform(1.3, 1.6) + _noise(rng, n, 1.5 * rate, 0.04) + 0.01 * np.sin(2 * math.pi * 1.8 * t)
        pos = np.concatenate([xy, z[:, None]], axis=1)
        R = _views(rng, pos, rate, targets)
        stats = path_checks(pos, R, rate)
        if (
            stats["speed"] > L.max_speed
            or stats["accel"] > L.max_accel
            or stats["angular_rate_deg"] > L.max_angular_rate_deg
            or stats["roll_deg"] > L.max_roll_deg
            or stats["pitch_min_deg"] < L.pitch_deg[0]
            or stats["pitch_max_deg"] > L.pitch_deg[1]
        ):
            reject("motion")
            continue
        half = b.size[:2] / 2 - L.wall_margin
        if np.any(np.abs(pos[:, :2]) > half) or np.any(pos[:, 2] < L.height[0]) or np.any(pos[:, 2] > L.height[1]):
            reject("room margin")
            continue
        if len(parts) and _too_close(parts, lo, hi, pos, L.min_clearance):
            reject("clearance")
            continue
        stored = np.arange(0, n, stride)
        seen = []
        for c in range(0, len(stored), _VIEW_CHUNK):  # in chunks: most rejected paths fail in their first frames
            k = stored[c : c + _VIEW_CHUNK]
            T = np.zeros((len(k), 4, 4))
            T[:, :3, :3], T[:, :3, 3], T[:, 3, 3] = R[k], pos[k], 1.0
            count, depth = view_stats_batch(T, K, W, H, owners, lo, hi, b.size)
            if np.any((count < need) | (depth < L.min_depth)):
                reject("view")
                break
            seen.extend(count.tolist())
        else:
            score = float(np.mean(seen))
            accepted += 1
            if score > best_score:
                best, best_score = (pos, R), score
            if accepted >= _CANDIDATES:
                break
    if best is None:
        raise SamplingFailure(
            f"room_{index:04d}: no camera path passed the checks (camera_path.LIMITS; rejected: {why})"
        )
    return lens, best[0], best[1]
