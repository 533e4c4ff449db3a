"""Differential-drive robot: its geometry, (v, ω) -> wheel speeds, and its Bullet body."""

from .kinematics import DiffDriveLimits, RobotSpec, wheel_speeds
from .robot import DiffDriveRobot, robot_urdf

__all__ = ["DiffDriveLimits", "DiffDriveRobot", "RobotSpec", "robot_urdf", "wheel_speeds"]
