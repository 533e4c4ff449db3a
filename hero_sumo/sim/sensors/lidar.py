"""A 2-D lidar in Bullet's world: the rays cast against the collision boxes of Bullet's bodies where
Bullet has them (exact slab tests in numpy), or by Bullet's own ``rayTestBatch``, the reference."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

_MAX_BATCH = 16384  # pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE


def _slabs(o: np.ndarray, d: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where rays ``o + t d`` (casts, 3) enter and leave boxes of half extents ``h`` about the
    origin of their frame; they meet the box where leave >= entry."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-h - o) / d, (h - o) / d
    # a slab the ray runs along gives +-inf, or nan on its face: fmax and fmin pass over a nan
    return np.fmax.reduce(np.fmin(t1, t2), axis=-1), np.fmin.reduce(np.fmax(t1, t2), axis=-1)


def _half_angle(dist: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Half the angle a circle of ``radius`` at ``dist`` subtends (pi from inside it), a hair wide."""
    return np.where(dist <= radius, np.pi, np.arcsin(np.clip(radius / np.maximum(dist, 1e-12), 0.0, 1.0)) + 1e-9)


CASTS = ("bullet", "boxes", "hybrid")

# LidarBoxes.kind: what a box stands for
BOUND = 0  # a bound of some part the boxes do not describe: the rays that come near it are Bullet's
HULL = 1  # the section of a convex hull at the rays' height (a wheel), its collision margin included
BOX = 2  # a collision box as Bullet has it


class LidarBoxes(NamedTuple):
    """What :meth:`Lidar.scan_boxes` casts against, in Bullet's frame (``BulletWorld.lidar_boxes``)."""

    centre: np.ndarray  # (M, 3)
    rotation: np.ndarray  # (M, 3, 3) local -> world
    half: np.ndarray  # (M, 3) half extents
    body: np.ndarray  # (M,) the Bullet body each box belongs to
    kind: np.ndarray  # (M,) BOUND, HULL or BOX


@dataclass(frozen=True)
class LidarConfig:
    rays: int = 360  # ray k points at yaw + 2*pi*k/rays (k = 0 straight ahead, counter-clockwise)
    range: float = 1.5  # metres; readings are distance / range, 1.0 = nothing within range
    height: float = 0.05  # metres above the ground: the height of the robots' and proxies' bodies
    start_radius: float = 0.13  # rays start outside the robot's own body (half diagonal 0.125 m)
    threads: int = 0  # rayTestBatch threads: 0 = all cores; rollout workers use 1
    cast: str = "bullet"  # "bullet": rayTestBatch; "boxes": against the bodies' boxes in numpy; "hybrid": see Lidar.scan_boxes


class Lidar:
    """A 2-D lidar: rays in the horizontal plane at ``height``, from ``start_radius`` out to
    ``range`` around each robot.

    :meth:`scan` casts them with Bullet's ``rayTestBatch`` in one batch for all robots. Given
    circles that enclose every body a ray can hit (``obstacles``), only the rays that pass through
    one of them are cast: the others read 1.0 either way, so the scan equals casting every ray
    (tests/sim/test_sensors.py), and Bullet's narrow phase, microseconds per ray that reaches a
    body, runs only where it can hit.

    :meth:`scan_boxes` casts them against the bodies' boxes in numpy (the robots' chassis and
    SUMO's cars' proxies are boxes, posed as Bullet has them; the wheels' sections at the rays'
    height are boxes too), a slab test per ray and box in range, without a narrow phase per ray;
    with ``hybrid`` it leaves to Bullet the rays where Bullet's own test reads otherwise.
    """

    DENSE_PAIRS = 64  # up to this many (robot, body) pairs the mask is computed for all of them at once
    EDGE_PAD = 0.003  # metres: how near a box's edges (and a BOUND) scan_boxes leaves a ray to Bullet
    MIN_INCIDENCE = 0.3  # hybrid: and below what sine of its angle with the face it meets

    def __init__(self, client, config: LidarConfig = LidarConfig()):
        if config.cast not in CASTS:
            raise ValueError(f"LidarConfig.cast must be one of {', '.join(map(repr, CASTS))}, got {config.cast!r}")
        self.client = client
        self.config = config
        self._angles = 2 * np.pi * np.arange(config.rays) / config.rays

    def scan(self, poses: list[tuple[float, float, float]], obstacles: np.ndarray | None = None) -> np.ndarray:
        """Normalised distances (distance / range, 1.0 = nothing in range), shape (len(poses), rays).

        ``obstacles``: (M, 3) circles (x, y, radius) in Bullet's frame; a circle centred on a pose
        is that robot's own (its rays start outside it). None: cast every ray."""
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        out = np.ones((len(p), self.config.rays))
        if not len(p):
            return out.astype(np.float32)
        ang = p[:, 2:3] + self._angles[None, :]  # (n, rays) directions
        cast = np.ones(ang.shape, bool) if obstacles is None else self._reachable(p, ang, np.asarray(obstacles, float))
        rows, cols = np.nonzero(cast)
        out[rows, cols] = self._bullet(p, rows, cols)
        return out.astype(np.float32)

    def _bullet(self, p: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Bullet's reading of ray ``cols[i]`` of the robot at ``p[rows[i]]``, each normalised."""
        cfg = self.config
        if not len(rows):
            return np.ones(0)
        a = p[rows, 2] + self._angles[cols]
        d = np.stack([np.cos(a), np.sin(a)], -1)
        base = p[rows, :2]
        z = np.full((len(a), 1), cfg.height)
        src = np.concatenate([base + cfg.start_radius * d, z], -1)
        dst = np.concatenate([base + cfg.range * d, z], -1)
        frac = np.empty(len(a))
        for i in range(0, len(a), _MAX_BATCH):
            res = self.client.rayTestBatch(src[i : i + _MAX_BATCH], dst[i : i + _MAX_BATCH], numThreads=cfg.threads)
            frac[i : i + len(res)] = [r[2] if r[0] >= 0 else 1.0 for r in res]
        return (cfg.start_radius + frac * (cfg.range - cfg.start_radius)) / cfg.range

    def scan_boxes(self, poses: list[tuple[float, float, float]], boxes: LidarBoxes, own: list[int] | None = None,
                   hybrid: bool = False) -> np.ndarray:
        """:meth:`scan`'s readings, cast against ``boxes`` in numpy by slab tests; ``own[k]``: the
        body of the robot at ``poses[k]``, whose boxes its rays leave alone. The rays that pass
        within ``EDGE_PAD`` of a ``BOUND`` are cast by Bullet (:meth:`scan`'s test, on those rays).

        Bullet's own ray test meets a box or a hull anywhere within its 1 mm collision margin, and
        near a box's edges and at grazing angles farther off (benchmarks/README.md), so the exact
        boxes read what ``rayTestBatch`` reads within a millimetre on most rays, not all
        (tests/sim/test_lidar_boxes.py). ``hybrid``: a ray reads the slab test only where it
        meets a ``BOX`` on a face, farther than ``EDGE_PAD`` from its edges and at a sine of at
        least ``MIN_INCIDENCE``; Bullet casts every other ray that comes within ``EDGE_PAD`` of a
        box nearer than that, and the scan is ``rayTestBatch``'s within its margin."""
        cfg = self.config
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        out = np.ones((len(p), cfg.rays))
        centres, rots, halves, bodies, kinds = boxes
        if not len(p) or not len(centres):
            return out.astype(np.float32)
        pad = self.EDGE_PAD
        flat = centres[None, :, :2] - p[:, None, :2]  # (n, M)
        dist = np.hypot(flat[..., 0], flat[..., 1])
        reach = np.linalg.norm(halves + pad, axis=1)[None]  # a sphere around each box and its pad
        near = dist - reach <= cfg.range
        if own is not None:
            near &= np.asarray(bodies)[None, :] != np.asarray(own)[:, None]
        robot, box = np.nonzero(near)
        if not len(robot):
            return out.astype(np.float32)
        # the rays of each (robot, box) pair that point into the box's sphere: [first, first + count)
        half = _half_angle(dist[robot, box], reach[0, box])
        bearing = np.arctan2(flat[robot, box, 1], flat[robot, box, 0]) - p[robot, 2]
        step = 2 * np.pi / cfg.rays
        first = np.ceil((bearing - half) / step).astype(np.intp)
        count = np.minimum(np.floor((bearing + half) / step).astype(np.intp) - first + 1, cfg.rays)
        pair = np.repeat(np.arange(len(robot)), count)
        ray = (np.arange(len(pair)) - np.repeat(np.cumsum(count) - count, count) + first[pair]) % cfg.rays
        rr = robot[pair]
        ang = p[rr, 2] + self._angles[ray]
        b = box[pair]
        kind = kinds[b]
        r = rots[b]  # (casts, 3, 3)
        origin = np.concatenate([p[rr, :2], np.full((len(pair), 1), cfg.height)], 1) - centres[b]
        o = np.einsum("pj,pjk->pk", origin, r)  # the ray's origin in the box's frame
        dl = np.cos(ang)[:, None] * r[:, 0, :] + np.sin(ang)[:, None] * r[:, 1, :]  # and its direction
        h = halves[b]
        entry, leave = _slabs(o, dl, h)
        # as rayTestBatch: a ray that starts inside a box (a body pressed against the robot) does not see it
        hit = (kind != BOUND) & (leave >= entry) & (entry >= cfg.start_radius) & (entry <= cfg.range)
        sure = hit & (kind == BOX) & self._clear(o, dl, h, entry) if hybrid else hit
        np.minimum.at(out, (rr, ray), np.where(sure, entry, cfg.range) / cfg.range)
        doubt = ~sure if hybrid else kind == BOUND
        if doubt.any():
            padded_entry, padded_leave = _slabs(o, dl, h + pad)
            # the ray's segment meets the box grown by the pad nearer than what it surely meets
            doubt &= ((padded_leave >= padded_entry) & (padded_leave >= cfg.start_radius)
                      & (padded_entry < np.minimum(out[rr, ray] * cfg.range + pad, cfg.range)))
            if doubt.any():
                rows, cols = np.divmod(np.unique(rr[doubt] * cfg.rays + ray[doubt]), cfg.rays)
                out[rows, cols] = self._bullet(p, rows, cols)
        return out.astype(np.float32)

    def _clear(self, o: np.ndarray, dl: np.ndarray, h: np.ndarray, entry: np.ndarray) -> np.ndarray:
        """Whether rays that meet boxes at ``entry`` do so on one face, away from its edges and not
        grazing it: farther than the pad from the other faces' planes where they meet it, at a
        sine of at least ``MIN_INCIDENCE`` with it, and passing farther than the pad from the
        box's four vertical edges (in its plan) on their way there."""
        pad = self.EDGE_PAD
        point = o + np.where(np.isfinite(entry), entry, 0.0)[:, None] * dl  # in the box's frame
        off = np.abs(point) - h  # 0 on the face it meets, below -pad on the others away from the edges
        clear = (off >= -pad).sum(1) <= 1
        clear &= np.abs(dl[np.arange(len(dl)), np.argmax(off, axis=1)]) >= self.MIN_INCIDENCE
        ox, oy, dx, dy = o[:, 0], o[:, 1], dl[:, 0], dl[:, 1]
        norm2 = np.maximum(dx * dx + dy * dy, 1e-24)
        for sx in (-1.0, 1.0):
            for sy in (-1.0, 1.0):
                ex, ey = sx * h[:, 0] - ox, sy * h[:, 1] - oy
                along = (ex * dx + ey * dy) / norm2  # where the ray comes nearest to the edge
                clear &= (np.abs(dx * ey - dy * ex) >= pad * np.sqrt(norm2)) | (along > entry + pad)
        return clear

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
