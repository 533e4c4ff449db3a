import math

import numpy as np
import pytest

from hero_sumo.sim.bullet import BulletWorld
from hero_sumo.sim.scenario import Scenario
from hero_sumo.vehicle_dynamics import RobotSpec, wheel_speeds
from tests.support import MERGE


def test_inverse_kinematics_gives_wheel_speeds_of_unicycle_model():
    spec = RobotSpec()
    left, right = wheel_speeds(0.1, 0.5, spec)
    r, half = spec.wheel_radius, spec.track / 2
    assert left == pytest.approx((0.1 - 0.5 * half) / r)
    assert right == pytest.approx((0.1 + 0.5 * half) / r)


def test_clipping_to_wheel_limit_keeps_the_curvature():
    spec = RobotSpec()
    left, right = wheel_speeds(0.25, 1.5, spec)  # the outer wheel would exceed its top speed
    assert max(abs(left), abs(right)) == pytest.approx(spec.limits.wheel_speed_max)
    r, half = spec.wheel_radius, spec.track / 2
    v, omega = r * (left + right) / 2, r * (right - left) / (2 * half)
    assert omega / v == pytest.approx(1.5 / 0.25)


def test_commands_beyond_limits_are_clipped():
    spec = RobotSpec()
    assert wheel_speeds(5.0, 0.0, spec) == wheel_speeds(spec.limits.v_max, 0.0, spec)
    assert wheel_speeds(0.0, -9.0, spec) == wheel_speeds(0.0, -spec.limits.omega_max, spec)


@pytest.mark.parametrize("v, omega", [(0.1, 0.0), (0.15, 0.2), (0.08, -0.25), (0.2, 0.1), (0.05, 0.5)])
def test_command_held_for_5s_gives_expected_speed_and_yaw_rate(v, omega):
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        robot = world.add_robot("r", RobotSpec())
        robot.place(0.0, 0.0, 0.4, speed=v)
        robot.set_command(v, omega)
        world.step(0.4)  # let the motors settle
        poses = [robot.pose()]
        for _ in range(25):  # 5 s in control steps of 0.2 s
            world.step(0.2)
            poses.append(robot.pose())
        p = np.array(poses)
        speed = np.sum(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1)) / 5.0
        yaw_rate = np.sum(np.diff(np.unwrap(p[:, 2]))) / 5.0
        assert speed == pytest.approx(v, rel=0.05)
        if omega == 0.0:
            assert abs(yaw_rate) < 0.005
        else:
            assert yaw_rate == pytest.approx(omega, rel=0.05)
        # it stays upright on its wheels
        z = world.client.getBasePositionAndOrientation(robot.body)[0][2]
        assert z == pytest.approx(robot.spec.centre_height, abs=0.003)
        assert math.isfinite(speed)
    finally:
        world.close()
