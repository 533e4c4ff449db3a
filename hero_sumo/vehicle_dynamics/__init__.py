"""Differential-drive robot: its geometry, (v, ω) -> wheel speeds, and its Bullet body."""

from hero_sumo.vehicle_dynamics.kinematics import DiffDriveLimits, RobotSpec, wheel_speeds
from hero_sumo.vehicle_dynamics.robot import DiffDriveRobot, robot_urdf

__all__ = ["DiffDriveLimits", "DiffDriveRobot", "RobotSpec", "robot_urdf", "wheel_speeds"]
