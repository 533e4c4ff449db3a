"""The robot's Bullet body: URDF from a RobotSpec, wheel motors, pose and velocity."""

from __future__ import annotations

import math
import os
from pathlib import Path

from hero_sumo._bullet import pybullet
from hero_sumo.rundir import atomic_text
from hero_sumo.vehicle_dynamics.kinematics import RobotSpec, wheel_speeds

_TEMPLATE = Path(__file__).with_name("robot.urdf.in")
WHEEL_FRICTION = 1.0  # the wheels' lateral friction (rubber on the mat)


def robot_urdf(spec: RobotSpec, color: tuple[float, float, float] = (0.0, 0.6, 1.0)) -> str:
    """URDF text of the robot described by ``spec``."""
    m, L, W, H = spec.chassis_mass, spec.length, spec.width, spec.body_height
    wi = spec.wheel_mass * spec.wheel_radius**2 / 2
    caster_r = 0.015
    return _TEMPLATE.read_text().format(
        chassis_mass=m,
        ixx=m / 12 * (W**2 + H**2), iyy=m / 12 * (L**2 + H**2), izz=m / 12 * (L**2 + W**2),
        length=L, body_width=W, body_height=H,
        r=color[0], g=color[1], b=color[2],
        nose_x=L / 2 - 0.012, nose_z=H / 2 + 0.004, nose_w=W * 0.8,
        wheel_mass=spec.wheel_mass, wi=wi, wheel_radius=spec.wheel_radius, wheel_width=spec.wheel_width,
        caster_mass=spec.caster_mass, caster_radius=caster_r,
        half_track=spec.track / 2, wheel_z=spec.wheel_radius - spec.centre_height,
        caster_x=L / 2 - caster_r - 0.01, caster_z=caster_r - spec.centre_height,
    )  # fmt: skip


class DiffDriveRobot:
    """One robot in a Bullet world (``client`` is a pybullet BulletClient)."""

    def __init__(self, client, spec: RobotSpec, urdf_dir: str, name: str, color=(0.0, 0.6, 1.0)):
        self.client = client
        self._cid = client._client  # pose, velocity and motors call pybullet directly: they run every step
        self.spec = spec
        self.name = name
        path = os.path.join(urdf_dir, f"robot_{abs(hash((spec, tuple(color)))) % 10**8}.urdf")
        if not os.path.exists(path):
            atomic_text(path, robot_urdf(spec, color))
        self.body = client.loadURDF(path, [0, 0, spec.centre_height])
        joints = {client.getJointInfo(self.body, j)[1].decode(): j for j in range(client.getNumJoints(self.body))}
        self.left, self.right, caster = joints["left_wheel_joint"], joints["right_wheel_joint"], joints["caster_joint"]
        for j in (self.left, self.right):
            client.changeDynamics(self.body, j, lateralFriction=WHEEL_FRICTION, rollingFriction=0.0, spinningFriction=0.0)
        client.changeDynamics(self.body, caster, lateralFriction=0.0, rollingFriction=0.0, spinningFriction=0.0)
        client.changeDynamics(self.body, -1, lateralFriction=0.5, linearDamping=0.0, angularDamping=0.0)
        self.nominal_mass = client.getDynamicsInfo(self.body, -1)[0]
        self.command = (0.0, 0.0)
        self.wheel_gain = (1.0, 1.0)  # factors on the commanded wheel speeds (domain randomisation: radius, noise)

    def set_dynamics(self, mass_scale: float = 1.0, wheel_friction: float = WHEEL_FRICTION) -> None:
        """The chassis mass (x ``mass_scale`` of the URDF's) and the wheels' lateral friction."""
        self.client.changeDynamics(self.body, -1, mass=self.nominal_mass * mass_scale)
        for j in (self.left, self.right):
            self.client.changeDynamics(self.body, j, lateralFriction=wheel_friction)

    def dynamics(self) -> tuple[float, float]:
        """(chassis mass kg, left wheel's lateral friction) as Bullet has them now."""
        c = self.client
        return c.getDynamicsInfo(self.body, -1)[0], c.getDynamicsInfo(self.body, self.left)[1]

    def place(self, x: float, y: float, yaw: float, speed: float = 0.0) -> None:
        """Put the robot on the ground at (x, y, yaw), rolling straight ahead at ``speed``."""
        c = self.client
        c.resetBasePositionAndOrientation(self.body, [x, y, self.spec.centre_height], c.getQuaternionFromEuler([0, 0, yaw]))
        c.resetBaseVelocity(self.body, [speed * math.cos(yaw), speed * math.sin(yaw), 0], [0, 0, 0])
        w = speed / self.spec.wheel_radius
        for j in (self.left, self.right):
            c.resetJointState(self.body, j, 0.0, w)
        self.set_command(speed, 0.0)

    def set_command(self, v: float, omega: float) -> None:
        """Drive the wheel motors toward the wheel speeds of (v, ω)."""
        left, right = wheel_speeds(v, omega, self.spec)
        left, right = left * self.wheel_gain[0], right * self.wheel_gain[1]
        torque = self.spec.limits.wheel_torque_max
        pybullet.setJointMotorControlArray(
            self.body, [self.left, self.right], pybullet.VELOCITY_CONTROL,
            targetVelocities=[left, right], forces=[torque, torque], physicsClientId=self._cid,
        )  # fmt: skip
        self.command = (float(v), float(omega))

    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the chassis centre."""
        (x, y, _), q = pybullet.getBasePositionAndOrientation(self.body, physicsClientId=self._cid)
        yaw = math.atan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
        return x, y, yaw

    def velocity(self, yaw: float) -> tuple[float, float]:
        """(forward speed, yaw rate)."""
        lin, ang = pybullet.getBaseVelocity(self.body, physicsClientId=self._cid)
        return lin[0] * math.cos(yaw) + lin[1] * math.sin(yaw), ang[2]
