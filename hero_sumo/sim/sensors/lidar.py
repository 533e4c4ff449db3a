"""A 2-D lidar in Bullet's world: the rays cast against the collision boxes of Bullet's bodies where
Bullet has them (exact slab tests in numpy), or by Bullet's own ``rayTestBatch``, the reference."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MAX_BATCH = 16384  # pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE


def _half_angle(dist: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Half the angle a circle of ``radius`` at ``dist`` subtends (pi from inside it), a hair wide."""
    return np.where(dist <= radius, np.pi, np.arcsin(np.clip(radius / np.maximum(dist, 1e-12), 0.0, 1.0)) + 1e-9)


@dataclass(frozen=True)
class LidarConfig:
    rays: int = 360  # ray k points at yaw + 2*pi*k/rays (k = 0 straight ahead, counter-clockwise)
    range: float = 1.5  # metres; readings are distance / range, 1.0 = nothing within range
    height: float = 0.05  # metres above the ground: the height of the robots' and proxies' bodies
    start_radius: float = 0.13  # rays start outside the robot's own body (half diagonal 0.125 m)
    threads: int = 0  # rayTestBatch threads: 0 = all cores; rollout workers use 1
    cast: str = "bullet"  # "bullet": rayTestBatch; "boxes": against the bodies' collision boxes in numpy


class Lidar:
    """A 2-D lidar: rays in the horizontal plane at ``height``, from ``start_radius`` out to
    ``range`` around each robot.

    :meth:`scan` casts them with Bullet's ``rayTestBatch`` in one batch for all robots. Given
    circles that enclose every body a ray can hit (``obstacles``), only the rays that pass through
    one of them are cast: the others read 1.0 either way, so the scan equals casting every ray
    (tests/sim/test_sensors.py), and Bullet's narrow phase, microseconds per ray that reaches a
    body, runs only where it can hit.

    :meth:`scan_boxes` casts them against the collision boxes of the bodies in numpy (the robots'
    chassis and SUMO's cars' proxies are boxes, posed as Bullet has them), a slab test per ray and
    box in range, without a narrow phase per ray: 0.93 of the rays that hit read what
    ``rayTestBatch`` reads within a millimetre on driven scenes, 0.99 within 5 mm (Bullet's own test
    is off near box edges, and its wheels' hull margin stands 3 mm out; tests/sim/test_lidar_boxes.py).
    """

    DENSE_PAIRS = 64  # up to this many (robot, body) pairs the mask is computed for all of them at once

    def __init__(self, client, config: LidarConfig = LidarConfig()):
        if config.cast not in ("boxes", "bullet"):
            raise ValueError(f"LidarConfig.cast must be 'boxes' or 'bullet', got {config.cast!r}")
        self.client = client
        self.config = config
        self._angles = 2 * np.pi * np.arange(config.rays) / config.rays

    def scan(self, poses: list[tuple[float, float, float]], obstacles: np.ndarray | None = None) -> np.ndarray:
        """Normalised distances (distance / range, 1.0 = nothing in range), shape (len(poses), rays).

        ``obstacles``: (M, 3) circles (x, y, radius) in Bullet's frame; a circle centred on a pose
        is that robot's own (its rays start outside it). None: cast every ray."""
        cfg = self.config
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        ang = p[:, 2:3] + self._angles[None, :]  # (n, rays) directions
        out = np.ones(ang.shape)
        if not len(p):
            return out.astype(np.float32)
        cast = np.ones(ang.shape, bool) if obstacles is None else self._reachable(p, ang, np.asarray(obstacles, float))
        rows, cols = np.nonzero(cast)
        if len(rows):
            a = ang[rows, cols]
            d = np.stack([np.cos(a), np.sin(a)], -1)
            base = p[rows, :2]
            z = np.full((len(a), 1), cfg.height)
            src = np.concatenate([base + cfg.start_radius * d, z], -1)
            dst = np.concatenate([base + cfg.range * d, z], -1)
            frac = np.empty(len(a))
            for i in range(0, len(a), _MAX_BATCH):
                res = self.client.rayTestBatch(src[i : i + _MAX_BATCH], dst[i : i + _MAX_BATCH], numThreads=cfg.threads)
                frac[i : i + len(res)] = [r[2] if r[0] >= 0 else 1.0 for r in res]
            out[rows, cols] = (cfg.start_radius + frac * (cfg.range - cfg.start_radius)) / cfg.range
        return out.astype(np.float32)

    def scan_boxes(self, poses: list[tuple[float, float, float]], boxes, own: list[int] | None = None) -> np.ndarray:
        """:meth:`scan`'s readings, cast against ``boxes`` = (centres (M, 3), rotations (M, 3, 3)
        local -> world, half extents (M, 3), bodies (M,)) in Bullet's frame; ``own[k]``: the body
        of the robot at ``poses[k]``, whose boxes its rays leave alone."""
        cfg = self.config
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        out = np.ones((len(p), cfg.rays))
        centres, rots, halves, bodies = boxes
        if not len(p) or not len(centres):
            return out.astype(np.float32)
        flat = centres[None, :, :2] - p[:, None, :2]  # (n, M)
        dist = np.hypot(flat[..., 0], flat[..., 1])
        reach = np.linalg.norm(halves, axis=1)[None]  # a sphere around each box
        near = dist - reach <= cfg.range
        if own is not None:
            near &= np.asarray(bodies)[None, :] != np.asarray(own)[:, None]
        robot, box = np.nonzero(near)
        if not len(robot):
            return out.astype(np.float32)
        # the rays of each (robot, box) pair that point into the box's sphere: [first, first + count)
        d, rr = dist[robot, box], reach[0, box]
        half = _half_angle(d, rr)
        bearing = np.arctan2(flat[robot, box, 1], flat[robot, box, 0]) - p[robot, 2]
        step = 2 * np.pi / cfg.rays
        first = np.ceil((bearing - half) / step).astype(np.intp)
        count = np.minimum(np.floor((bearing + half) / step).astype(np.intp) - first + 1, cfg.rays)
        pair = np.repeat(np.arange(len(robot)), count)
        ray = (np.arange(len(pair)) - np.repeat(np.cumsum(count) - count, count) + first[pair]) % cfg.rays
        ang = p[robot[pair], 2] + self._angles[ray]
        b = box[pair]
        r = rots[b]  # (casts, 3, 3)
        origin = np.concatenate([p[robot[pair], :2], np.full((len(pair), 1), cfg.height)], 1) - centres[b]
        o = np.einsum("pj,pjk->pk", origin, r)  # the ray's origin in the box's frame
        dl = np.cos(ang)[:, None] * r[:, 0, :] + np.sin(ang)[:, None] * r[:, 1, :]  # and its direction
        h = halves[b]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (-h - o) / dl, (h - o) / dl
        entry = np.fmax.reduce(np.fmin(t1, t2), axis=-1)  # a slab the ray runs along: +-inf, or nan on its face
        leave = np.fmin.reduce(np.fmax(t1, t2), axis=-1)
        # as rayTestBatch: a ray that starts inside a box (a body pressed against the robot) does not see it
        hit = (leave >= entry) & (entry >= cfg.start_radius) & (entry <= cfg.range)
        np.minimum.at(out, (robot[pair], ray), np.where(hit, entry, cfg.range) / cfg.range)
        return out.astype(np.float32)

    def _reachable(self, p: np.ndarray, ang: np.ndarray, circles: np.ndarray) -> np.ndarray:
        """(n, rays): the rays whose direction passes through some other body's circle in range."""
        cfg = self.config
        circles = circles.reshape(-1, 3)
        if not len(circles):
            return np.zeros(ang.shape, bool)
        dx = circles[None, :, 0] - p[:, None, 0]  # (n, M)
        dy = circles[None, :, 1] - p[:, None, 1]
        r = np.broadcast_to(circles[None, :, 2], dx.shape)
        dist = np.hypot(dx, dy)
        in_range = (dist - r <= cfg.range) & (dist >= 1e-9)  # not a robot's own circle
        if dx.size <= self.DENSE_PAIRS:  # few bodies: every pair at once is cheaper than selecting
            half = _half_angle(dist, r)
            half = np.where(in_range, half, -1.0)
            off = np.abs((ang[:, None, :] - np.arctan2(dy, dx)[..., None] + np.pi) % (2 * np.pi) - np.pi)  # (n, M, rays)
            return (off <= half[..., None]).any(axis=1)
        robot, body = np.nonzero(in_range)  # the pairs in range
        out = np.zeros(ang.shape, bool)
        if not len(robot):
            return out
        d, rr = dist[robot, body], r[robot, body]
        half = _half_angle(d, rr)
        bearing = np.arctan2(dy[robot, body], dx[robot, body])
        off = np.abs((ang[robot] - bearing[:, None] + np.pi) % (2 * np.pi) - np.pi)  # (pairs, rays)
        # only the pairs in range: the work grows with what is near each robot, not with the road's
        # traffic; the pairs come ordered by robot, so each robot's rows are one run to OR together
        rows, starts = np.unique(robot, return_index=True)
        out[rows] = np.logical_or.reduceat(off <= half[:, None], starts, axis=0)
        return out
