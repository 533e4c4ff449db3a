import numpy as np
import pytest
from conftest import MERGE

from hero_sumo.bullet_world import BulletWorld
from hero_sumo.scenario import Scenario
from hero_sumo.sensors import Camera, Lidar
from hero_sumo.vehicle_dynamics import RobotSpec


@pytest.fixture
def world():
    w = BulletWorld(Scenario.load(MERGE).geometry)
    yield w
    w.close()


def test_lidar_reads_a_box_at_a_known_distance(world):
    lidar = Lidar(world.client)
    world.spawn_proxy("box", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("box", 0.80 + 0.10, 0.0, 0.0)  # near face 0.80 m ahead
    world.spawn_proxy("side", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("side", 0.0, 0.50 + 0.075, 0.0)  # near face 0.50 m to the left
    scan = lidar.scan([(0.0, 0.0, 0.0)])[0] * lidar.config.range
    assert scan[0] == pytest.approx(0.80, abs=0.01)
    assert scan[90] == pytest.approx(0.50, abs=0.01)
    assert scan[180] == pytest.approx(lidar.config.range)  # nothing behind
    assert scan[270] == pytest.approx(lidar.config.range)


def test_lidar_rays_turn_with_the_robot_and_batch_over_robots(world):
    lidar = Lidar(world.client)
    world.spawn_proxy("box", 0.20, 0.15, 0.08, (1, 0, 0))
    world.move_proxy("box", 0.0, 0.60 + 0.10, np.pi / 2)  # near face 0.60 m along +y
    scans = lidar.scan([(0.0, 0.0, np.pi / 2), (0.0, 0.0, 0.0)]) * lidar.config.range
    assert scans.shape == (2, 360)
    assert scans[0, 0] == pytest.approx(0.60, abs=0.01)  # facing it
    assert scans[1, 90] == pytest.approx(0.60, abs=0.01)  # it is on the left
    assert scans[1, 0] == pytest.approx(lidar.config.range)


def test_lidar_sees_other_robots(world):
    lidar = Lidar(world.client)
    other = world.add_robot("other", RobotSpec())
    other.place(0.5 + 0.1, 0.0, 0.0)
    assert lidar.scan([(0.0, 0.0, 0.0)])[0, 0] * lidar.config.range == pytest.approx(0.50, abs=0.01)


def _white(img):
    return np.all(img > 200, axis=-1)


def test_camera_sees_lane_markings_on_the_road_and_none_on_grass(world):
    cam = Camera(world.client)
    lane0 = world.frame.to_bullet(3.0, -0.15)
    on_road = cam.render((*lane0, 0.0))
    assert on_road.shape == (64, 64, 3) and on_road.dtype == np.uint8
    lower = on_road[32:]
    assert _white(lower).sum() >= 20  # edge line and dashed centre line
    left, right = _white(lower[:, :32]).sum(), _white(lower[:, 32:]).sum()
    assert left > 0 and right > 0  # markings on both sides of lane 0
    grass = cam.render((*world.frame.to_bullet(3.0, -3.0), 0.0))
    assert _white(grass[32:]).sum() == 0


def test_camera_image_changes_when_a_car_is_ahead(world):
    cam = Camera(world.client)
    pose = (*world.frame.to_bullet(3.0, -0.15), 0.0)
    empty = cam.render(pose).astype(int)
    world.spawn_proxy("car", 0.20, 0.15, 0.08, (1.0, 0.0, 0.0))
    world.move_proxy("car", pose[0] + 0.4, pose[1], 0.0)
    with_car = cam.render(pose).astype(int)
    changed = np.abs(with_car - empty).sum(axis=-1) > 60
    assert changed.sum() > 100
    red = (with_car[..., 0] > 150) & (with_car[..., 1] < 80)
    cols = np.nonzero(red.any(axis=0))[0]
    assert 20 < cols.mean() < 44  # the car is in the middle of the view
