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
