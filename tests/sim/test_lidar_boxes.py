"""The lidar cast against the bodies' boxes in numpy (``LidarConfig(cast="boxes")`` and
``"hybrid"``) against Bullet's rayTestBatch on the same bodies. Bullet's own ray test meets a box or
a hull anywhere within its 1 mm collision margin, and near a box's vertical edges or at a grazing
angle it is off the exact box by up to a few millimetres (or misses a corner the box has): the exact
boxes read what Bullet reads within 1 mm on 0.986-0.989 of the rays that hit; the hybrid, which
leaves those rays to Bullet, on 0.999 of them and never more than Bullet's margin off."""

from __future__ import annotations

import numpy as np
import pytest

from hero_sumo.sim.bullet import BulletWorld
from hero_sumo.sim.scenario import Scenario
from hero_sumo.sim.sensors import Lidar, LidarConfig
from hero_sumo.vehicle_dynamics import RobotSpec
from tests.support import MERGE


class _Counted(Lidar):
    """A lidar that counts the rays it leaves to Bullet."""

    cast_by_bullet = 0

    def _bullet(self, p, rows, cols):
        self.cast_by_bullet += len(rows)
        return super()._bullet(p, rows, cols)


def _compare(world: BulletWorld, lidar: Lidar, poses, own, hybrid: bool):
    bullet = lidar.scan(poses, world.obstacle_circles()) * lidar.config.range
    lidar.cast_by_bullet = 0  # what scan_boxes leaves to Bullet (a _Counted lidar)
    boxes = lidar.scan_boxes(poses, world.lidar_boxes(lidar.config.height), own, hybrid=hybrid) * lidar.config.range
    return bullet, boxes


def _proxy_grid(world: BulletWorld, rng) -> list:
    """Cars of every size and heading, apart, some too low for the rays; poses between them."""
    cells = [(x, y) for x in np.arange(-2.0, 2.01, 0.5) for y in np.arange(-2.0, 2.01, 0.5)]
    for k, (x, y) in enumerate(cells):
        if k % 3 == 0:
            continue
        height = 0.03 if k % 7 == 0 else 0.08
        world.spawn_proxy(f"v{k}", rng.uniform(0.1, 0.3), rng.uniform(0.08, 0.2), height, (1, 0, 0))
        world.move_proxy(f"v{k}", x + rng.uniform(-0.05, 0.05), y + rng.uniform(-0.05, 0.05), rng.uniform(-np.pi, np.pi))
    return [(x + 0.25, y + 0.25, rng.uniform(-np.pi, np.pi)) for x, y in cells[::3]]


def test_box_lidar_reads_proxies_as_bullet_does_within_its_margin():
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        rng = np.random.default_rng(0)
        poses = _proxy_grid(world, rng)
        lidar = _Counted(world.client)
        bullet, boxes = _compare(world, lidar, poses, None, hybrid=False)
        assert lidar.cast_by_bullet == 0  # nothing but boxes
        hit = bullet < lidar.config.range
        assert hit.sum() > 3000
        d = np.abs(bullet - boxes)[hit]
        assert (d <= 1e-3).mean() >= 0.98  # measured 0.989: Bullet's margin, its edges
        bullet, hybrid = _compare(world, lidar, poses, None, hybrid=True)
        d = np.abs(bullet - hybrid)[hit]
        assert (d <= 1e-3).mean() >= 0.998  # measured 0.9989
        assert d.max() <= 1.2e-3  # measured 1.07 mm: where Bullet meets a face within its margin
        assert 0 < lidar.cast_by_bullet < 0.2 * hit.sum()  # measured 532 of 4,361
    finally:
        world.close()


def test_box_lidar_reads_driven_scenes_as_bullet_does_within_its_margin():
    import hero_sumo

    env = hero_sumo.parallel_env(MERGE, level="skill", seed=1, skill_sensors=("lidar",), time_limit=10**6)
    diffs: dict[bool, list] = {False: [], True: []}
    for episode in range(2):
        env.reset(seed=episode)
        cs, rng = env.unwrapped.cosim, np.random.default_rng(episode)
        steps = 0
        while env.agents and steps < 40:
            env.step({a: np.array([rng.uniform(0.05, 0.3), rng.uniform(-1, 1)], np.float32) for a in env.agents})
            steps += 1
            ids = list(cs.ids)
            for hybrid in (False, True):
                bullet, boxes = _compare(cs.world, cs.lidar, [cs._bullet_poses[v] for v in ids],
                                         [cs.world.robots[v].body for v in ids], hybrid)
                diffs[hybrid].append(np.abs(bullet - boxes)[bullet < cs.lidar.config.range])
    env.close()
    boxes, hybrid = np.concatenate(diffs[False]), np.concatenate(diffs[True])
    assert len(boxes) > 5000  # rays that hit something
    assert (boxes <= 1e-3).mean() >= 0.98  # measured 0.986 (3 episodes)
    assert (hybrid <= 1e-3).mean() >= 0.999  # measured 0.9993
    assert hybrid.max() <= 1.2e-3  # measured 1.09 mm


def test_the_wheels_face_is_where_bullet_meets_it():
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        spec = RobotSpec()
        world.add_robot("a", spec).place(0.0, 0.0, 0.0)
        lidar = Lidar(world.client)
        # rays straight at the robot's left side from 0.5 m: over the wheel (|x| < its chord), then the chassis
        xs = np.array([-0.06, -0.015, 0.0, 0.015, 0.06])
        poses = [(x, 0.5, -np.pi / 2) for x in xs]
        bullet = lidar.scan(poses)[:, 0] * lidar.config.range
        boxes = lidar.scan_boxes(poses, world.lidar_boxes(lidar.config.height), None)[:, 0] * lidar.config.range
        side = 0.5 - spec.width / 2
        np.testing.assert_allclose(bullet, side - np.array([0, 1, 1, 1, 0]) * BulletWorld.HULL_MARGIN, atol=1e-4)
        np.testing.assert_allclose(boxes, bullet, atol=1e-4)
    finally:
        world.close()


def test_parts_that_are_not_boxes_are_left_to_bullet():
    """A lidar at 2 cm sees the robots' wheels and casters only (the chassis starts at 2.5 cm), and
    robots shorter than their wheels show them before and behind: the rays near a caster (a bound)
    are Bullet's, those at a wheel its section's."""
    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        rng = np.random.default_rng(3)
        for k in range(12):
            spec = RobotSpec(length=0.04) if k % 2 else RobotSpec()
            world.add_robot(f"r{k}", spec).place((k % 4) * 0.45, (k // 4) * 0.4, rng.uniform(-np.pi, np.pi))
        bodies = [r.body for r in world.robots.values()]
        for height in (0.02, 0.05):
            lidar = _Counted(world.client, LidarConfig(height=height))
            poses = [(x + 0.22, y + 0.2, rng.uniform(-np.pi, np.pi)) for x in (0.0, 0.45, 0.9) for y in (0.0, 0.4)]
            bullet, hybrid = _compare(world, lidar, poses, None, hybrid=True)
            hit = bullet < lidar.config.range
            assert hit.sum() > 200
            d = np.abs(bullet - hybrid)[hit]
            assert (d <= 1e-3).mean() >= 0.995 and d.max() <= 1.2e-3  # measured 1.0 at both heights
            _, boxes = _compare(world, lidar, poses, None, hybrid=False)
            assert (lidar.cast_by_bullet > 0) == (height == 0.02)  # the casters reach 3 cm
            assert (np.abs(bullet - boxes)[hit] <= 5e-3).mean() >= 0.97  # measured 0.987, 0.993
        assert world.lidar_boxes(0.05).kind.tolist().count(0) == 0
        assert sorted(set(world.lidar_boxes(0.05).body.tolist())) == sorted(bodies)
    finally:
        world.close()


def test_lidar_cast_is_checked():
    import hero_sumo

    with pytest.raises(ValueError, match="cast"):
        Lidar(None, LidarConfig(cast="gpu"))
    with pytest.raises(ValueError, match="lidar_cast"):
        hero_sumo.parallel_env(MERGE, level="skill", lidar_cast="gpu")
