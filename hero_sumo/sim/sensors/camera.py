"""A first-person RGB camera rendered by PyBullet's TinyRenderer (shadows off), in Bullet's frame."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hero_sumo._bullet import pybullet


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
