"""Inverse kinematics of a differential drive, with the robot's limits."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class DiffDriveLimits:
    """What the robot can do; commands beyond are clipped (v, ω first, then the wheels)."""

    v_min: float = -0.05  # m/s, a little reverse
    v_max: float = 0.25  # m/s
    omega_max: float = 1.5  # rad/s
    wheel_speed_max: float = 10.0  # rad/s at the wheel (0.30 m/s with r = 0.03 m)
    wheel_torque_max: float = 0.02  # N·m per wheel: about 1 m/s^2, below the tipping point


@dataclass(frozen=True)
class RobotSpec:
    """Size and mass of one robot. Length and width come from the learner's SUMO vType."""

    length: float = 0.20
    width: float = 0.15
    body_height: float = 0.05
    wheel_radius: float = 0.03
    wheel_width: float = 0.02
    chassis_mass: float = 0.5
    wheel_mass: float = 0.05
    caster_mass: float = 0.2  # puts the centre of mass ahead of the axle, on the caster
    limits: DiffDriveLimits = DiffDriveLimits()

    @property
    def track(self) -> float:
        """Distance between the wheel contact points."""
        return self.width - self.wheel_width

    @property
    def centre_height(self) -> float:
        """Height of the chassis centre above the ground when standing on its wheels."""
        return self.wheel_radius + 0.02

    @property
    def height(self) -> float:
        return self.centre_height + self.body_height / 2


def clip_command(v: float, omega: float, limits: DiffDriveLimits) -> tuple[float, float]:
    v = min(max(float(v), limits.v_min), limits.v_max)
    omega = min(max(float(omega), -limits.omega_max), limits.omega_max)
    return v, omega


def wheel_speeds(v: float, omega: float, spec: RobotSpec) -> tuple[float, float]:
    """(v, ω) -> (left, right) wheel angular speeds in rad/s, clipped to the robot's limits.

    When a wheel would exceed its top speed both wheels are scaled by the same factor, so the
    path's curvature (ω / v) is kept and only the pace drops.
    """
    v, omega = clip_command(v, omega, spec.limits)
    half = spec.track / 2
    left = (v - omega * half) / spec.wheel_radius
    right = (v + omega * half) / spec.wheel_radius
    peak = max(abs(left), abs(right))
    if peak > spec.limits.wheel_speed_max:
        scale = spec.limits.wheel_speed_max / peak
        left, right = left * scale, right * scale
    return left, right
