"""A 2-D lidar rendered by PyBullet: one ``rayTestBatch`` for all robots, in Bullet's frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_MAX_BATCH = 16384  # pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE


@dataclass(frozen=True)
class LidarConfig:
    rays: int = 360  # ray k points at yaw + 2*pi*k/rays (k = 0 straight ahead, counter-clockwise)
    range: float = 1.5  # metres; readings are distance / range, 1.0 = nothing within range
    height: float = 0.05  # metres above the ground: the height of the robots' and proxies' bodies
    start_radius: float = 0.13  # rays start outside the robot's own body (half diagonal 0.125 m)
    threads: int = 0  # rayTestBatch threads: 0 = all cores; rollout workers use 1


class Lidar:
    """A 2-D lidar: rays in the horizontal plane at ``height``, from ``start_radius`` out to
    ``range`` around each robot, cast by Bullet's ``rayTestBatch`` in one batch for all robots.

    Given circles that enclose every body a ray can hit (``obstacles``), only the rays that pass
    through one of them are cast: the others read 1.0 either way, so the scan equals casting every
    ray (tests/sim/test_sensors.py), and Bullet's narrow phase, microseconds per ray that reaches a
    body, runs only where it can hit.
    """

    DENSE_PAIRS = 64  # up to this many (robot, body) pairs the mask is computed for all of them at once

    def __init__(self, client, config: LidarConfig = LidarConfig()):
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
            half = np.where(dist <= r, np.pi, np.arcsin(np.clip(r / np.maximum(dist, 1e-12), 0.0, 1.0)) + 1e-9)
            half = np.where(in_range, half, -1.0)
            off = np.abs((ang[:, None, :] - np.arctan2(dy, dx)[..., None] + np.pi) % (2 * np.pi) - np.pi)  # (n, M, rays)
            return (off <= half[..., None]).any(axis=1)
        robot, body = np.nonzero(in_range)  # the pairs in range
        out = np.zeros(ang.shape, bool)
        if not len(robot):
            return out
        d, rr = dist[robot, body], r[robot, body]
        half = np.where(d <= rr, np.pi, np.arcsin(np.clip(rr / np.maximum(d, 1e-12), 0.0, 1.0)) + 1e-9)
        bearing = np.arctan2(dy[robot, body], dx[robot, body])
        off = np.abs((ang[robot] - bearing[:, None] + np.pi) % (2 * np.pi) - np.pi)  # (pairs, rays)
        # only the pairs in range: the work grows with what is near each robot, not with the road's
        # traffic; the pairs come ordered by robot, so each robot's rows are one run to OR together
        rows, starts = np.unique(robot, return_index=True)
        out[rows] = np.logical_or.reduceat(off <= half[:, None], starts, axis=0)
        return out
