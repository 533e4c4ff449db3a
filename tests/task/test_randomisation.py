"""Domain randomisation: each knob changes what it should, nothing when it is off, and one seed
gives one trajectory."""

import numpy as np
import pytest

import hero_sumo
from hero_sumo.task.randomisation import Randomisation
from tests.support import MERGE


def _skill_run(steps=10, seed=3, sensors=("camera", "lidar"), command=(0.1, 0.0), **dr):
    """Observations, learner states and robot dynamics of a few skill-level steps."""
    env = hero_sumo.parallel_env(MERGE, level="skill", seed=seed, camera_size=32, skill_sensors=sensors,
                                 clip_commands=False, **dr)
    obs, _ = env.reset(seed=seed, options={"option": 0})
    frames, states = [obs], []
    for _ in range(steps):
        obs, *_ = env.step({a: np.array(command) for a in env.agents})
        frames.append(obs)
        states.append({a: (s.x, s.y, s.yaw, s.speed) for a, s in env.unwrapped.cosim.learners.items()})
    world = env.unwrapped.cosim.world
    dyn = {a: world.robots[a].dynamics() for a in env.possible_agents}
    env.close()
    return frames, states, dyn


@pytest.fixture(scope="module")
def plain():
    return _skill_run()


def _same(a, b):
    return all(np.array_equal(x[ag][k], y[ag][k]) for x, y in zip(a, b, strict=True) for ag in x for k in x[ag])


def test_the_knobs_are_off_by_default_and_validated():
    assert not Randomisation().enabled
    for bad in ({"lidar_dropout": 1.0}, {"actuation_latency": 1.5}, {"mass_scale": (1.2, 0.8)}, {"camera_noise": -1.0}):
        with pytest.raises(ValueError):
            Randomisation(**bad)
    with pytest.raises(ValueError, match="lidar_dropout"):
        hero_sumo.parallel_env(MERGE, level="option", lidar_dropout=2.0).reset(seed=0)


def test_camera_noise_and_brightness(plain):
    frames, states, _ = _skill_run(camera_noise=8.0, camera_brightness=0.3)
    base = plain[0]
    diff = frames[0]["learner_0"]["image"].astype(float) - base[0]["learner_0"]["image"].astype(float)
    assert 3.0 < diff.std() < 40.0  # noise and a gain on every pixel
    assert states == plain[1]  # sensors only: the robots drive the same
    np.testing.assert_array_equal(frames[0]["learner_0"]["lidar"], base[0]["learner_0"]["lidar"])
    means = [f["learner_1"]["image"].mean() / b["learner_1"]["image"].mean() for f, b in zip(frames, base, strict=True)]
    assert np.ptp(means) < 0.05 and abs(means[0] - 1.0) > 0.01  # one gain per episode and robot
    again, _, _ = _skill_run(camera_noise=8.0, camera_brightness=0.3)
    assert _same(frames, again)


def test_camera_pose_offset_moves_the_view_and_not_the_robot(plain):
    frames, states, _ = _skill_run(camera_pose_offset=0.1)
    assert states == plain[1]
    assert (frames[0]["learner_0"]["image"] != plain[0][0]["learner_0"]["image"]).any(-1).mean() > 0.05


def test_lidar_noise_and_dropout(plain):
    frames, states, _ = _skill_run(lidar_noise=0.01, lidar_dropout=0.2)
    assert states == plain[1]
    got, ref = frames[0]["learner_0"]["lidar"], plain[0][0]["learner_0"]["lidar"]
    dropped = (got == 1.0) & (ref < 1.0)
    hit = (ref < 1.0) & (got < 1.0)
    assert hit.sum() > 20 and 0.1 < dropped.sum() / (ref < 1.0).sum() < 0.3
    assert 0.003 < np.std((got[hit] - ref[hit]) * 1.5) < 0.02  # metres
    np.testing.assert_array_equal(frames[0]["learner_0"]["image"], plain[0][0]["learner_0"]["image"])


def test_actuation_latency_applies_each_command_late():
    _, fast, _ = _skill_run(steps=6, command=(0.0, 0.0), sensors=())
    _, late, _ = _skill_run(steps=6, command=(0.0, 0.0), sensors=(), actuation_latency=2)
    # commanded to stop from 0.08 m/s: without latency it slows at once, with 2 steps it rolls on for them
    assert fast[0]["learner_0"][3] < 0.05
    assert late[0]["learner_0"][3] == pytest.approx(0.08, abs=0.01) and late[1]["learner_0"][3] == pytest.approx(0.08, abs=0.01)
    assert late[4]["learner_0"][3] < 0.03


def test_wheel_speed_noise_and_radius_change_the_motion_reproducibly(plain):
    _, noisy, _ = _skill_run(wheel_speed_noise=0.1, sensors=())
    assert noisy != plain[1]
    _, again, _ = _skill_run(wheel_speed_noise=0.1, sensors=())
    assert noisy == again
    _, big, _ = _skill_run(steps=25, sensors=(), wheel_radius_scale=(1.2, 1.2))
    _, nominal, _ = _skill_run(steps=25, sensors=())
    assert big[-1]["learner_2"][3] == pytest.approx(1.2 * nominal[-1]["learner_2"][3], rel=0.05)  # 20% larger wheels, 20% faster


def test_mass_and_friction_are_drawn_per_episode_within_their_ranges(plain):
    _, _, dyn = _skill_run(steps=1, sensors=(), mass_scale=(0.5, 1.5), wheel_friction=(0.6, 0.9))
    nominal = plain[2]
    for a, (mass, friction) in dyn.items():
        assert 0.5 * nominal[a][0] <= mass <= 1.5 * nominal[a][0] and 0.6 <= friction <= 0.9
    assert len({round(m, 6) for m, _ in dyn.values()}) == 3  # each robot its own draw
    _, _, again = _skill_run(steps=1, sensors=(), mass_scale=(0.5, 1.5), wheel_friction=(0.6, 0.9))
    assert again == dyn
    _, _, off = _skill_run(steps=1, sensors=())
    assert off == nominal  # and back to nominal when off, in a fresh env


def test_randomisation_leaves_the_episode_starts_alone(plain):
    frames, states, _ = _skill_run(steps=1, camera_noise=5.0, lidar_noise=0.01, wheel_speed_noise=0.05)
    env = hero_sumo.parallel_env(MERGE, level="option", seed=3)
    env.reset(seed=3)
    start = {a: (s.x, s.y) for a, s in env.unwrapped.cosim.learners.items()}
    env.close()
    env = hero_sumo.parallel_env(MERGE, level="option", seed=3, camera_noise=5.0, lidar_noise=0.01)
    env.reset(seed=3)
    assert {a: (s.x, s.y) for a, s in env.unwrapped.cosim.learners.items()} == start
    env.close()


def test_skills_env_reaches_stage_one_training_only(monkeypatch, tmp_path):
    """``train --skills-env`` randomises stage 1's training env; the skills' validation and
    evaluation stay nominal, and a wrong key or a --skills run is refused before anything runs."""
    from hero_sumo.learn.run import trainer
    from hero_sumo.learn.skills import sac
    from hero_sumo.learn.skills import train as stage_one
    from hero_sumo.train import build_parser, config_from_args

    def parse(*extra):
        return config_from_args(build_parser().parse_args([str(MERGE), *extra]))

    cfg = parse("--skills-env", "camera_noise=8", "--skills-env", "mass_scale=[0.8,1.2]", "--preset", "smoke")
    assert cfg.skills_env == {"camera_noise": 8, "mass_scale": [0.8, 1.2]}
    assert cfg.env == {"camera_size": 32}  # stage 2's env is untouched
    with pytest.raises(ValueError, match="camera_nois"):
        parse("--skills-env", "camera_nois=8")
    with pytest.raises(ValueError, match="--skills"):
        parse("--skills-env", "camera_noise=8", "--skills", __file__)

    seen = []

    class Stop(Exception):
        pass

    def fake_env(scenario, c, seed, **kw):
        seen.append(kw)
        raise Stop

    monkeypatch.setattr(stage_one, "skill_env", fake_env)
    with pytest.raises(Stop):
        stage_one.train_skills(MERGE, cfg.sac, env_kw=cfg.skills_env)
    assert seen[-1] == {"camera_noise": 8, "mass_scale": [0.8, 1.2]}
    with pytest.raises(Stop):  # the evaluation: nominal unless asked
        stage_one.evaluate_skills(MERGE, sac.SkillAgent(cfg.sac), episodes=1)
    assert seen[-1] == {"options": (0, 1, 2), "time_limit": 10.0}

    passed = {}

    def fake_train(*a, **kw):
        passed.update(kw)
        raise Stop

    monkeypatch.setattr(trainer, "train_skills", fake_train)
    with pytest.raises(Stop):
        trainer._stage_one(cfg, tmp_path, None, False, 0.0)
    assert passed["env_kw"] == cfg.skills_env
