"""The one place that converts between SUMO's and PyBullet's frames.

SUMO: front-bumper position in network coordinates, angle in degrees clockwise from north.
Bullet: body-centre position relative to ``origin`` (kept near the net so float32 physics stays
precise on nets far from (0, 0)), yaw in radians counter-clockwise from +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def sumo_angle_to_yaw(angle_deg: float) -> float:
    """SUMO angle (deg, clockwise from north) -> yaw (rad, CCW from +x), wrapped to (-pi, pi]."""
    return wrap_angle(math.radians(90.0 - angle_deg))


def yaw_to_sumo_angle(yaw: float) -> float:
    return (90.0 - math.degrees(yaw)) % 360.0


def wrap_angle(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


@dataclass(frozen=True)
class Frame:
    origin_x: float = 0.0
    origin_y: float = 0.0

    def sumo_to_bullet(self, front_x: float, front_y: float, angle_deg: float, length: float) -> tuple[float, float, float]:
        """SUMO front bumper + angle -> Bullet centre (x, y) and yaw."""
        return self.sumo_to_bullet_many([(front_x, front_y, angle_deg, length)])[0]

    def sumo_to_bullet_many(self, rows) -> list[tuple[float, float, float]]:
        """:meth:`sumo_to_bullet` of many (front_x, front_y, angle_deg, length) rows, in one loop
        (yaw as :func:`sumo_angle_to_yaw` has it, bit for bit)."""
        ox, oy = self.origin_x, self.origin_y
        cos, sin, atan2, radians = math.cos, math.sin, math.atan2, math.radians
        out = []
        for fx, fy, angle, length in rows:
            a = radians(90.0 - angle)
            yaw = atan2(sin(a), cos(a))
            out.append((fx - 0.5 * length * cos(yaw) - ox, fy - 0.5 * length * sin(yaw) - oy, yaw))
        return out

    def bullet_to_sumo(self, cx: float, cy: float, yaw: float, length: float) -> tuple[float, float, float]:
        """Bullet centre + yaw -> SUMO front bumper (x, y) and angle."""
        fx = cx + 0.5 * length * math.cos(yaw) + self.origin_x
        fy = cy + 0.5 * length * math.sin(yaw) + self.origin_y
        return fx, fy, yaw_to_sumo_angle(yaw)

    def to_net(self, x: float, y: float) -> tuple[float, float]:
        """Bullet position -> network coordinates (same point, no bumper shift)."""
        return x + self.origin_x, y + self.origin_y

    def to_bullet(self, x: float, y: float) -> tuple[float, float]:
        return x - self.origin_x, y - self.origin_y
