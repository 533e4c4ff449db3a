"""The lidar cast against the bodies' collision boxes in numpy (``LidarConfig(cast="boxes")``)
reads what Bullet's rayTestBatch reads on the same bodies: the faces of SUMO's cars' proxies and
of the robots' chassis alike; near a box's vertical edge Bullet's own ray test (GJK) is off the
exact box by up to a few millimetres, and Bullet's wheels, convex hulls with a 3 mm collision
margin flush with the chassis' sides, read a millimetre or two nearer in Bullet."""

from __future__ import annotations

import numpy as np
import pytest

from hero_sumo.sim.bullet import BulletWorld
from hero_sumo.sim.scenario import Scenario
from hero_sumo.sim.sensors import Lidar, LidarConfig
from hero_sumo.vehicle_dynamics import RobotSpec
from tests.support import MERGE


def _compare(cs_or_world, lidar: Lidar, poses, own):
    world = getattr(cs_or_world, "world", cs_or_world)
    bullet = lidar.scan(poses) * lidar.config.range
    boxes = lidar.scan_boxes(poses, world.lidar_boxes(lidar.config.height), own) * lidar.config.range
    return bullet, boxes


def test_box_lidar_reads_proxies_as_bullet_does():
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        rng = np.random.default_rng(0)
        cells = [(x, y) for x in np.arange(-2.0, 2.01, 0.5) for y in np.arange(-2.0, 2.01, 0.5)]
        for k, (x, y) in enumerate(cells):  # cars of every size and heading, apart; some too low for the rays
            if k % 3 == 0:
                continue
            height = 0.03 if k % 7 == 0 else 0.08
            world.spawn_proxy(f"v{k}", rng.uniform(0.1, 0.3), rng.uniform(0.08, 0.2), height, (1, 0, 0))
            world.move_proxy(f"v{k}", x + rng.uniform(-0.05, 0.05), y + rng.uniform(-0.05, 0.05), rng.uniform(-np.pi, np.pi))
        lidar = Lidar(world.client)
        poses = [(x + 0.25, y + 0.25, rng.uniform(-np.pi, np.pi)) for x, y in cells[::3]]  # between the cars
        bullet, boxes = _compare(world, lidar, poses, None)
        hit = bullet < lidar.config.range
        d = np.abs(bullet - boxes)[hit]
        assert hit.sum() > 3000
        # measured 0.962 and 0.989: Bullet's ray test (GJK) is off the boxes' edges by up to a few mm
        assert (d <= 1e-4).mean() >= 0.95
        assert (d <= 1e-3).mean() >= 0.98
    finally:
        world.close()


def test_box_lidar_reads_driven_scenes_as_bullet_does_but_for_the_wheels_margin():
    import hero_sumo

    env = hero_sumo.parallel_env(MERGE, level="skill", seed=1, skill_sensors=("lidar",), time_limit=10**6)
    diffs = []
    for episode in range(2):
        env.reset(seed=episode)
        cs, rng = env.unwrapped.cosim, np.random.default_rng(episode)
        while env.agents and len(diffs) < 40 * (episode + 1):
            env.step({a: np.array([rng.uniform(0.05, 0.3), rng.uniform(-1, 1)], np.float32) for a in env.agents})
            ids = list(cs.ids)
            bullet, boxes = _compare(cs, cs.lidar, [cs._bullet_poses[v] for v in ids], [cs.world.robots[v].body for v in ids])
            diffs.append((bullet - boxes)[bullet < cs.lidar.config.range])
    env.close()
    d = np.concatenate(diffs)
    assert len(d) > 5000  # rays that hit something
    assert (np.abs(d) <= 1e-3).mean() >= 0.9  # measured 0.93: within a millimetre
    assert (np.abs(d) <= 5e-3).mean() >= 0.98  # measured 0.99: the wheels' margin, the edges


def test_box_lidar_falls_back_to_bullet_where_a_part_reaches_out_of_the_boxes():
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        world.add_robot("long", RobotSpec())
        assert world.lidar_boxes(0.05) is not None
        world.add_robot("stub", RobotSpec(length=0.04))  # its wheels stick out before and behind the chassis
        assert world.lidar_boxes(0.05) is None
        assert world.lidar_boxes(0.2) is not None  # nothing reaches that high
    finally:
        world.close()


def test_lidar_cast_is_checked():
    import hero_sumo

    with pytest.raises(ValueError, match="cast"):
        Lidar(None, LidarConfig(cast="gpu"))
    with pytest.raises(ValueError, match="lidar_cast"):
        hero_sumo.parallel_env(MERGE, level="skill", lidar_cast="gpu")
