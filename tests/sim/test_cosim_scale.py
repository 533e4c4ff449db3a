"""The co-simulation at scale: SUMO's cars far from every robot keep their Bullet pose (their
proxies are not moved each step), and the step is the same as moving every proxy."""

import numpy as np

import hero_sumo
from hero_sumo.sim.generate import straight_road


def _episode(cfg, reach_all: bool, steps: int = 25):
    env = hero_sumo.parallel_env(cfg, level="skill", seed=4, camera_size=32, skill_sensors=("camera", "lidar"))
    env.reset(seed=4)
    cs = env.unwrapped.cosim
    if reach_all:
        cs.proxy_reach = None
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    space = env.action_space(env.possible_agents[0])
    frames, moved = [obs], []
    real_move = cs.world.move_proxy
    calls = {"n": 0}

    def counted(*a):
        calls["n"] += 1
        return real_move(*a)

    cs.world.move_proxy = counted
    for _ in range(steps):
        if not env.agents:
            break
        calls["n"] = 0
        obs, *_ = env.step({a: rng.uniform(space.low, space.high).astype(np.float32) for a in env.agents})
        frames.append(obs)
        moved.append(calls["n"])
    poses = {a: (cs.learners[a].x, cs.learners[a].y, cs.learners[a].yaw) for a in cs.learners}
    traffic = {v: (s.x, s.y) for v, s in cs.traffic.items()}
    env.close()
    return frames, poses, traffic, moved


def test_far_proxies_left_in_place_change_nothing_the_robots_sense_or_do(tmp_path):
    cfg = straight_road(tmp_path, robots=4, vehicles=120)
    near, poses_near, traffic_near, moved_near = _episode(cfg, reach_all=False)
    every, poses_all, traffic_all, moved_all = _episode(cfg, reach_all=True)
    assert len(near) == len(every) > 10
    for a, b in zip(near, every, strict=True):
        assert a.keys() == b.keys()
        for agent in a:
            np.testing.assert_array_equal(a[agent]["image"], b[agent]["image"])
            np.testing.assert_array_equal(a[agent]["lidar"], b[agent]["lidar"])
    assert poses_near == poses_all and traffic_near == traffic_all  # SUMO's state is the true one either way
    # every proxy is moved twice a step (the prediction and the sync) when all are; far fewer here
    assert min(moved_all) >= 2 * 100 and max(moved_near) < 0.5 * min(moved_all)
    assert sum(int((f[a]["lidar"] < 1.0).sum()) for f in near for a in f) > 100  # the robots saw cars and each other


def _robot_pressed_against_a_proxy(monkeypatch, multibody: bool) -> np.ndarray:
    from hero_sumo.sim.bullet import BulletWorld
    from hero_sumo.sim.scenario import Scenario
    from hero_sumo.vehicle_dynamics import RobotSpec
    from tests.support import MERGE

    world = BulletWorld(Scenario.load(MERGE).geometry)
    made = []
    real = world.client.createMultiBody

    def create(*a, useMaximalCoordinates=False, **k):  # the proxies as they were: fixed-base multibodies
        made.append(useMaximalCoordinates)
        return real(*a, **k, useMaximalCoordinates=useMaximalCoordinates and not multibody)

    monkeypatch.setattr(world.client, "createMultiBody", create, raising=False)
    try:
        robot = world.add_robot("r", RobotSpec())
        robot.place(0.0, 0.0, 0.1, 0.0)
        robot.set_command(0.3, 0.2)
        world.spawn_proxy("car", 0.25, 0.12, 0.08, (1, 0, 0))
        assert made == [True]  # the proxy asked to be a static rigid body
        world.move_proxy("car", 0.5, 0.05, 0.3)
        poses = []
        for _ in range(15):
            world.step(0.2)
            poses.append(robot.pose())
        assert world.contacts() == {"r": ["car"]}
        return np.array(poses)
    finally:
        world.close()


def test_proxies_as_static_rigid_bodies_push_back_as_fixed_multibodies_did(monkeypatch):
    # a static rigid body costs Bullet's multibody world only its bounding box, a fixed-base multibody its
    # whole dynamics every substep; the robot pressed against either follows the same path, bit for bit
    rigid = _robot_pressed_against_a_proxy(monkeypatch, multibody=False)
    with monkeypatch.context() as m:
        multi = _robot_pressed_against_a_proxy(m, multibody=True)
    np.testing.assert_array_equal(rigid, multi)
    assert rigid[-1, 0] < 0.35  # the car stopped it (3 s at 0.3 m/s would be 0.9 m)


def _pairs_one_by_one(world, dt: float, slack: float = 0.05) -> list[tuple[str, int, int]]:
    """Which (robot, other body) pairs can touch within dt, one pair at a time, as it was first written."""
    import math

    from hero_sumo.sim.bullet import MAX_SPEED

    circles, bodies = world._circles()
    out = []
    for i, (name, robot) in enumerate(world.robots.items()):
        x, y, r = circles[i]
        for (ox, oy, orad), other in zip(circles, bodies, strict=True):
            if other != robot.body and math.hypot(ox - x, oy - y) <= r + orad + (2 * MAX_SPEED * dt + slack):
                out.append((name, robot.body, other))
    return out


def test_what_is_kept_between_steps_is_what_reading_everything_again_gives(tmp_path, monkeypatch):
    """The frames a snapshot keeps for parked proxies, the pairs that can touch and the parts out
    of the cameras' sight: each equals what computing it afresh gives."""
    from hero_sumo.sim.sensors import RasterCamera

    cfg = straight_road(tmp_path, robots=3, vehicles=120)
    env = hero_sumo.parallel_env(cfg, level="skill", seed=2, camera_size=32, skill_sensors=("camera",))
    try:
        shares, steps = [], 0
        for reset in (lambda: env.reset(seed=2), env.reset):  # a fresh load, then SUMO's saved state
            reset()
            cs = env.unwrapped.cosim
            world = cs.world
            every_part = RasterCamera(world.ground_view, cs.raster.config)
            monkeypatch.setattr(every_part, "_in_sight", lambda parts, p: (parts, (parts.layout, None)))
            for _ in range(8):
                if not env.agents:
                    break
                env.step({a: np.array([0.15, 0.3], np.float32) for a in env.agents})
                steps += 1
                kept = world.visual_snapshot()
                world._unread = set(world._visuals)  # every body read from Bullet again
                fresh = world.visual_snapshot()
                for field in ("body", "kind", "rotation", "position", "dims", "rgba"):
                    np.testing.assert_array_equal(getattr(kept, field), getattr(fresh, field))
                assert len(cs.sumo_state.traffic) >= 100
                for dt, slack in ((0.2, 0.05), (0.0, world.contact_margin)):
                    assert world._pairs_that_can_meet(dt, slack) == _pairs_one_by_one(world, dt, slack)
                poses = np.array([cs._camera_pose(a) for a in cs.ids])
                own = [world.robots[a].body for a in cs.ids]
                shares.append(len(cs.raster._in_sight(kept, cs.raster._bases(poses))[0]) / len(kept))
                np.testing.assert_array_equal(cs.raster.render_many(poses, kept, own), every_part.render_many(poses, kept, own))
        assert steps >= 10 and max(shares) < 0.7  # most of the road's cars were out of every camera's sight
    finally:
        env.close()


def test_the_camera_leaves_out_only_parts_it_could_not_draw(monkeypatch):
    """Boxes all around a camera, up to twice its far plane and out to the sides of its view, tall
    enough to show there: each drawn alone, with the parts out of sight left out and with none left
    out, gives the same image, and the boxes the camera shows reach past half the far plane."""
    from hero_sumo.sim.bullet import BulletWorld
    from hero_sumo.sim.scenario import Scenario
    from hero_sumo.sim.sensors import CameraConfig, RasterCamera, SceneParts, raster
    from tests.support import MERGE

    world = BulletWorld(Scenario.load(MERGE).geometry)
    try:
        config = CameraConfig()
        culling, every_part = RasterCamera(world.ground_view, config), RasterCamera(world.ground_view, config)
        monkeypatch.setattr(every_part, "_in_sight", lambda parts, p: (parts, (parts.layout, None)))
        monkeypatch.setattr(raster, "CULL_FROM_PARTS", 1)  # cull the scene of one box too
        pose = np.array([[0.0, 0.0, 0.4]])
        empty = every_part.render_many(pose, None)
        shown, left_out = [], 0
        for k, (r, a) in enumerate((r, a) for r in np.arange(0.5, 2.05 * config.far, 0.35) for a in np.arange(-np.pi, np.pi, np.pi / 14)):
            centre = (r * np.cos(0.4 + a), r * np.sin(0.4 + a), 0.3)
            yaw = a * 1.7
            rot = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1.0]])
            box = SceneParts(k, np.array([100]), np.array([0]), rot[None], np.array([centre]), np.array([[0.6, 0.3, 0.6]]),
                             np.array([[0.9, 0.2, 0.1, 1.0]]))
            image = every_part.render_many(pose, box)
            np.testing.assert_array_equal(culling.render_many(pose, box), image)
            left_out += not len(culling._in_sight(box, culling._bases(pose))[0])
            if (image != empty).any():
                shown.append(r)
        assert max(shown) > 0.75 * config.far and left_out > 100
    finally:
        world.close()
