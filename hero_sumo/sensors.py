"""Robot sensors rendered by PyBullet: a 2-D lidar (one ``rayTestBatch`` for all robots) and a
first-person RGB camera (TinyRenderer, shadows off). Both read poses in Bullet's frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

_MAX_BATCH = 16384  # pybullet's MAX_RAY_INTERSECTION_BATCH_SIZE


@dataclass(frozen=True)
class LidarConfig:
    rays: int = 360  # ray k points at yaw + 2*pi*k/rays (k = 0 straight ahead, counter-clockwise)
    range: float = 1.5  # metres; readings are distance / range, 1.0 = nothing within range
    height: float = 0.05  # metres above the ground: the height of the robots' and proxies' bodies
    start_radius: float = 0.13  # rays start outside the robot's own body (half diagonal 0.125 m)
    threads: int = 0  # rayTestBatch threads: 0 = all cores; rollout workers use 1


class Lidar:
    def __init__(self, client, config: LidarConfig = LidarConfig()):
        self.client = client
        self.config = config
        a = 2 * np.pi * np.arange(config.rays) / config.rays
        self._angles = a

    def scan(self, poses: list[tuple[float, float, float]]) -> np.ndarray:
        """Normalised distances, shape (len(poses), rays), for every pose in one batch."""
        cfg = self.config
        if not poses:
            return np.zeros((0, cfg.rays), np.float32)
        p = np.asarray(poses, dtype=float)
        ang = p[:, 2:3] + self._angles[None, :]
        d = np.stack([np.cos(ang), np.sin(ang)], axis=-1)  # (n, rays, 2)
        base = p[:, None, :2]
        z = np.full(d.shape[:2] + (1,), cfg.height)
        src = np.concatenate([base + cfg.start_radius * d, z], axis=-1).reshape(-1, 3)
        dst = np.concatenate([base + cfg.range * d, z], axis=-1).reshape(-1, 3)
        frac = np.empty(len(src))
        for i in range(0, len(src), _MAX_BATCH):
            res = self.client.rayTestBatch(src[i : i + _MAX_BATCH], dst[i : i + _MAX_BATCH], numThreads=cfg.threads)
            frac[i : i + len(res)] = [r[2] if r[0] >= 0 else 1.0 for r in res]
        dist = cfg.start_radius + frac * (cfg.range - cfg.start_radius)
        return (dist / cfg.range).reshape(len(p), cfg.rays).astype(np.float32)


@dataclass(frozen=True)
class CameraConfig:
    width: int = 64
    height: int = 64
    fov: float = 80.0  # vertical field of view, degrees
    mount_x: float = 0.10  # metres ahead of the robot's centre (its front face)
    mount_z: float = 0.10  # metres above the ground
    pitch: float = 25.0  # degrees down from the horizon
    near: float = 0.01
    far: float = 4.0


class Camera:
    def __init__(self, client, config: CameraConfig = CameraConfig()):
        self.client = client
        self.config = config
        c = config
        self._proj = client.computeProjectionMatrixFOV(c.fov, c.width / c.height, c.near, c.far)
        self._cp, self._sp = math.cos(math.radians(c.pitch)), math.sin(math.radians(c.pitch))

    def render(self, pose: tuple[float, float, float]) -> np.ndarray:
        """RGB image (height, width, 3) uint8 seen from a robot at ``pose``."""
        c = self.config
        x, y, yaw = pose
        cy, sy = math.cos(yaw), math.sin(yaw)
        eye = [x + c.mount_x * cy, y + c.mount_x * sy, c.mount_z]
        target = [eye[0] + cy * self._cp, eye[1] + sy * self._cp, eye[2] - self._sp]
        up = [cy * self._sp, sy * self._sp, self._cp]
        view = self.client.computeViewMatrix(eye, target, up)
        _, _, rgba, _, _ = self.client.getCameraImage(
            c.width, c.height, view, self._proj,
            renderer=pybullet.ER_TINY_RENDERER, shadow=0, flags=pybullet.ER_NO_SEGMENTATION_MASK,
        )  # fmt: skip
        return np.asarray(rgba, dtype=np.uint8).reshape(c.height, c.width, 4)[..., :3].copy()
