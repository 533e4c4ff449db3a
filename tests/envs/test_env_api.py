"""The environments keep PettingZoo's contract and the package's own: the spaces, the infos every agent
reports, termination apart from truncation, one seed one trajectory."""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import hero_sumo
from tests.support import MERGE, ROOT

INFO_KEYS = {"x", "y", "yaw", "speed", "lane_index", "edge_id", "collision", "option", "needs_decision"}
EPISODE_KEYS = {"reward", "collision", "success", "mean_speed", "length"}


@pytest.mark.parametrize("level", ["option", "skill"])
def test_parallel_api(level):
    env = hero_sumo.parallel_env(MERGE, level=level, seed=0, time_limit=8.0)
    parallel_api_test(env, num_cycles=60)
    env.close()
    env.close()  # closing twice is fine


def test_aec_api():
    env = hero_sumo.env(MERGE, level="option", seed=0, time_limit=8.0)
    api_test(env, num_cycles=60)
    env.close()


def test_parallel_seed_test_with_two_envs_in_one_process():
    """libsumo allows one simulation per process: the second env's SUMO runs in a child process."""
    parallel_seed_test(lambda: hero_sumo.parallel_env(MERGE, level="option", time_limit=6.0), num_cycles=20)


def test_spaces_and_infos_follow_the_contract():
    """The option-level observation is the paper's s_h: lidar, speed and lane, nothing else."""
    env = hero_sumo.parallel_env(MERGE, level="option", seed=1, time_limit=6.0)
    obs, infos = env.reset(seed=1)
    assert env.agents == ["learner_0", "learner_1", "learner_2"]
    assert env.observation_space("learner_0") is env.observation_space("learner_0")
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert set(obs[a]) == {"lidar", "speed", "lane"}
        assert obs[a]["lidar"].shape == (360,) and obs[a]["lane"].shape == (2,) and obs[a]["speed"].shape == (1,)
        assert INFO_KEYS <= set(infos[a]) and infos[a]["needs_decision"]
    assert obs["learner_0"]["lane"].tolist() == [1.0, 0.0] and obs["learner_1"]["lane"].tolist() == [0.0, 1.0]
    assert env.action_space("learner_0").n == 4
    while env.agents:
        obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
    ep = infos["learner_0"]["episode"]
    assert EPISODE_KEYS <= set(ep) and ep["length"] == 30 and 0.07 < ep["mean_speed"] < 0.1
    env.close()


def test_the_others_options_are_an_opt_in_variant():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=1, time_limit=6.0, observe_others=True)
    obs, _ = env.reset(seed=1)
    assert all(obs[a]["others"].shape == (8,) and env.observation_space(a).contains(obs[a]) for a in obs)
    assert all(obs[a]["others"].sum() == 0 for a in obs)  # nobody has chosen yet
    obs, *_ = env.step({"learner_0": 1, "learner_1": 0, "learner_2": 0})
    # learner_0 sees its two partners keeping lane; learner_1 sees learner_0's left change first
    assert obs["learner_0"]["others"].reshape(2, 4).argmax(1).tolist() == [0, 0]
    assert obs["learner_1"]["others"].reshape(2, 4)[0].tolist() == [0.0, 1.0, 0.0, 0.0]
    env.close()


def test_motion_is_an_opt_in_variant_holding_the_reading_of_the_previous_decision():
    from hero_sumo.learn.features import flatten_obs, obs_dim_of

    env = hero_sumo.parallel_env(MERGE, level="option", seed=1, time_limit=6.0, observe_motion=True)
    obs, infos = env.reset(seed=1)
    assert all(env.observation_space(a).contains(obs[a]) for a in obs)
    assert all(np.array_equal(obs[a]["lidar"], obs[a]["lidar_prev"]) for a in obs)  # the first decision: no motion
    first = {a: obs[a]["lidar"].copy() for a in obs}
    obs, _, _, _, infos = env.step({a: 2 for a in env.agents})  # everyone accelerates
    for a in obs:
        if infos[a]["needs_decision"]:
            assert np.array_equal(obs[a]["lidar_prev"], first[a]) and not np.array_equal(obs[a]["lidar"], first[a])
    x = flatten_obs(obs["learner_0"], 36)
    assert len(x) == obs_dim_of(env.observation_space("learner_0"), 36) == 36 * 2 + 1 + 2
    merger = env.unwrapped.merger  # it drives at the blocker: the sectors ahead close in
    assert flatten_obs(obs[merger], 36)[-36:][[0, 1, 35]].min() < 0
    env.close()


def test_the_role_is_an_opt_in_variant_naming_the_merger_behind_the_blocker():
    """observe_role: (1, 0) for the merger, (0, 1) for a partner, the task's own assignment, in
    every observation of the episode; with shuffled starts it follows the robot dealt the slot."""
    from hero_sumo.learn.features import flatten_obs, obs_dim_of

    mergers = set()
    for seed in (1, 2, 3):
        env = hero_sumo.parallel_env(MERGE, level="option", seed=seed, time_limit=3.0, observe_role=True, shuffle_starts=True)
        obs, _ = env.reset(seed=seed)
        merger = env.unwrapped.merger
        mergers.add(merger)
        while True:
            assert all(env.observation_space(a).contains(obs[a]) for a in obs)
            assert {a: obs[a]["role"].tolist() for a in obs} == {a: [1.0, 0.0] if a == merger else [0.0, 1.0] for a in obs}
            if not env.agents:
                break
            obs, *_ = env.step({a: 0 for a in env.agents if env.unwrapped.needs_decision(a)})
        x = flatten_obs(obs[merger], 36)
        assert len(x) == obs_dim_of(env.observation_space(merger), 36) == 36 + 1 + 2 + 2 and x[-2:].tolist() == [1.0, 0.0]
        env.close()
    assert len(mergers) > 1  # shuffled: another robot is the merger in another episode


def test_time_limit_truncates_and_does_not_terminate():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=2, time_limit=3.0)
    env.reset(seed=2)
    steps = 0
    while env.agents:
        _, _, term, trunc, infos = env.step({a: 0 for a in env.agents})
        steps += infos["learner_0"]["steps"]
    assert steps == 15 and all(trunc.values()) and not any(term.values())
    env.close()


def test_collision_terminates_and_does_not_truncate():
    """Accelerating straight into the blocker ends the episode as terminated at the crash."""
    env = hero_sumo.parallel_env(MERGE, level="option", seed=3)
    env.reset(seed=3)
    while env.agents:
        _, rew, term, trunc, infos = env.step({a: 2 for a in env.agents})
    assert all(term.values()) and not any(trunc.values())
    assert infos["learner_0"]["collided_with"] == ["blocker"]
    assert infos["learner_0"]["episode"]["collision"] and not infos["learner_0"]["episode"]["success"]
    assert rew["learner_0"] < -5  # the collision penalty is in r_h
    env.close()


def test_options_terminate_asynchronously():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=4)
    env.reset(seed=4)
    _, _, _, _, infos = env.step({"learner_0": 3, "learner_1": 0, "learner_2": 0})
    # keep lane ends after 1 s; the lane change is still running
    assert infos["learner_0"]["steps"] == 5
    assert infos["learner_1"]["needs_decision"] and not infos["learner_0"]["needs_decision"]
    assert infos["learner_0"]["option"] == 3
    _, _, _, _, infos = env.step({"learner_1": 1, "learner_2": 1})  # learner_0 needs no action
    assert infos["learner_0"]["option"] == 3
    with pytest.raises(hero_sumo.envs.InvalidAction, match="'learner_1', 'learner_2' must choose an option"):
        env.step({})
    env.close()


def test_skill_level_rewards_are_the_intrinsic_rewards():
    env = hero_sumo.parallel_env(MERGE, level="skill", seed=5)
    obs, _ = env.reset(seed=5, options={"option": 0})
    assert obs["learner_0"]["image"].shape == (64, 64, 3) and obs["learner_0"]["option"].tolist() == [1, 0, 0, 0]
    _, rew, _, _, infos = env.step({a: np.array([0.08, 0.0]) for a in env.agents})
    t = infos["learner_0"]["reward_terms"]
    assert set(t) == {"deviate", "travel"} and -0.2 < t["deviate"] <= 0 and 0.12 < t["travel"] < 0.2
    assert rew["learner_0"] == pytest.approx(0.5 * t["deviate"] + 0.5 * t["travel"])
    env.close()


def test_render_gives_a_birds_eye_frame():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=0, render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[1] == 960
    assert frame.std() > 10
    env.close()


_DIGEST = """
import hashlib, numpy as np, hero_sumo
env = hero_sumo.parallel_env({scenario!r}, level="option", seed=11, time_limit=8.0)
rng = np.random.default_rng(0)
h = hashlib.sha256()
for ep in range(2):
    obs, infos = env.reset(seed=11 + ep) if ep == 0 else env.reset()
    while env.agents:
        for a in sorted(obs):
            h.update(a.encode())
            for k in sorted(obs[a]): h.update(np.ascontiguousarray(obs[a][k]).tobytes())
            h.update(repr(sorted((k, v) for k, v in infos[a].items() if k != "episode")).encode())
        obs, r, term, trunc, infos = env.step({{a: int(rng.integers(4)) for a in env.agents}})
print(h.hexdigest())
"""


def test_one_seed_gives_one_trajectory_across_processes():
    code = _DIGEST.format(scenario=str(MERGE))
    digests = []
    for hashseed in ("1", "2"):
        out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONHASHSEED": hashseed})
        digests.append(out.stdout.strip().splitlines()[-1])
    assert digests[0] == digests[1] and len(digests[0]) == 64
    assert hashlib.sha256(b"").hexdigest() not in digests


def test_option_level_renders_lidar_only_for_deciding_agents_and_no_camera():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=6)
    env.reset(seed=6)
    cs = env.unwrapped.cosim
    scanned, imaged = [], []
    real_scan, real_images = cs.scan, cs.images
    cs.scan = lambda ids: (scanned.append(list(ids)), real_scan(ids))[1]
    cs.images = lambda ids: (imaged.append(list(ids)), real_images(ids))[1]
    _, _, _, _, infos = env.step({"learner_0": 3, "learner_1": 0, "learner_2": 0})
    assert scanned == [["learner_1", "learner_2"]]  # learner_0's lane change still runs: no scan for it
    assert imaged == []  # the scripted skills read no camera
    env.close()


def test_pettingzoo_render_test_passes_headless_with_one_warning_for_human_mode(monkeypatch):
    """``render_mode="human"`` is accepted as PettingZoo's own envs accept it: with no display, one
    warning per env and nothing shown; ``rgb_array`` gives the bird's-eye frames."""
    import warnings

    from pettingzoo.test import render_test

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    made = []

    def env_fn(render_mode=None):
        made.append(hero_sumo.env(MERGE, level="option", seed=0, render_mode=render_mode, time_limit=3.0, render_width=320))
        return made[-1]

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            render_test(env_fn)
    finally:
        for e in made:
            e.close()
    shown = [w for w in caught if "render_mode='human'" in str(w.message)]
    assert len(shown) == 1 and issubclass(shown[0].category, RuntimeWarning)
    # render_test made one env to read the modes, then one per mode (it checked the rgb_array frames)
    assert [e.unwrapped.render_mode for e in made] == ["human", "rgb_array", "human"]


def test_the_episode_counts_each_roles_options_and_the_mergers_lane_change_outcomes():
    from hero_sumo.task.controllers import RulePolicy

    env = hero_sumo.parallel_env(MERGE, level="option", seed=0)
    env.reset(seed=0)
    policy, decisions = RulePolicy(), {"merger": [0, 0, 0, 0], "partner": [0, 0, 0, 0]}
    while env.agents:
        actions = policy(env)
        for a, o in actions.items():
            decisions[env.unwrapped.role(a)][int(o)] += 1
        _, _, _, _, infos = env.step(actions)
    env.close()
    ep = infos["learner_0"]["episode"]
    names = ("keep_lane", "slow_down", "accelerate", "lane_change")
    for role in ("merger", "partner"):
        assert [ep[f"{role}_{n}"] for n in names] == decisions[role]  # every decision counted, by role
    assert ep["success"] and ep["merger_lane_change"] >= 1 and ep["merger_lc_success"] == 1  # the merge is its lane change
    assert ep["merger_lc_fail"] + ep["merger_lc_success"] <= ep["merger_lane_change"]


def test_each_task_names_its_version_and_a_scenario_without_a_task_file_is_version_0(tmp_path):
    """Environment ids as highway-env has them: the metadata name is ``<task>-v<version>`` from the
    task file beside the .sumocfg; a broken task file is refused naming it."""
    import shutil

    import hero_sumo
    from hero_sumo.sim.scenario import Scenario, ScenarioError
    from tests.support import ROOT

    assert {n: Scenario.load(n).task_id for n in ("merge", "merge_traffic", "s_bend", "three_lane", "bend_heldout")} == {
        "merge": "merge-v1", "merge_traffic": "merge_traffic-v1", "s_bend": "s_bend-v1", "three_lane": "three_lane-v1",
        "bend_heldout": "bend_heldout-v1"}
    env = hero_sumo.parallel_env("merge", level="option")
    try:
        assert env.metadata["name"] == "merge-v1"
    finally:
        env.close()
    mine = tmp_path / "mine.sumocfg"
    shutil.copy(ROOT / "scenarios" / "merge.rou.xml", tmp_path / "merge.rou.xml")
    mine.write_text((ROOT / "scenarios" / "merge.sumocfg").read_text().replace(
        "../networks/two_lane.net.xml", str(ROOT / "networks" / "two_lane.net.xml")))
    assert Scenario.load(mine).task_id == "mine-v0"
    for text, says in (("version = -1\n", "version must be >= 0"), ('version = "2"\n', "version must be a whole number"),
                       ("verison = 2\n", "unknown key(s) verison (did you mean version?)"), ("version = \n", "not a valid task file")):
        (tmp_path / "mine.task.toml").write_text(text)
        with pytest.raises(ScenarioError, match="mine.task.toml") as err:
            Scenario.load(mine)
        assert says in str(err.value)


@pytest.mark.parametrize("bad, says", [
    ({"learner_0": 2.9}, "an option is a whole number 0-3, got 2.9"),
    ({"learner_0": "3"}, "an option is a whole number 0-3, got '3'"),
    ({"learner_0": True}, "an option is a whole number 0-3, got True"),
    ({"learner_0": 4}, "option 4 is out of range 0-3"),
    ({"learner_0": -1}, "option -1 is out of range 0-3"),
    ({"learner_9": 0}, "no agent(s) 'learner_9' in this env"),
])
def test_a_bad_joint_option_is_refused_whole_and_the_env_stays_usable(bad, says):
    env = hero_sumo.parallel_env(MERGE, level="option", seed=4)
    try:
        env.reset(seed=4)
        before = {a: env.option_states[a] for a in env.agents}
        with pytest.raises(hero_sumo.envs.InvalidAction) as err:
            env.step({"learner_0": 0, "learner_1": 1, "learner_2": 2, **bad})  # learner_1's would be valid
        assert says in str(err.value)
        assert {a: env.option_states[a] for a in env.agents} == before  # none of it was applied
        _, _, _, _, infos = env.step({"learner_0": np.int64(3), "learner_1": np.array(0), "learner_2": 0})
        assert infos["learner_0"]["option"] == 3  # numpy integers are options; the env went on
    finally:
        env.close()


@pytest.mark.parametrize("bad, says", [
    ({"learner_0": [float("nan"), 0.0]}, "a command must be finite, got (nan, 0.0)"),
    ({"learner_0": [0.1, float("inf")]}, "a command must be finite"),
    ({"learner_0": [0.1]}, "a command is two numbers (v m/s, ω rad/s)"),
    ({"learner_0": "fast"}, "a command is two numbers"),
    ({"learner_0": None}, "missing"),
])
def test_a_bad_joint_command_is_refused_whole_and_the_env_stays_usable(bad, says):
    env = hero_sumo.parallel_env(MERGE, level="skill", seed=5, skill_sensors=("lidar",))
    try:
        env.reset(seed=5, options={"option": 0})
        good = {a: np.array([0.08, 0.0]) for a in env.agents}
        poses = {a: (v.x, v.y) for a, v in env.cosim.learners.items()}
        actions = {**good, **bad}
        if says == "missing":
            del actions["learner_0"]
            says = "agent(s) 'learner_0' need a command (v, ω) this step"
        with pytest.raises(hero_sumo.envs.InvalidAction) as err:
            env.step(actions)
        assert says in str(err.value)
        assert {a: (v.x, v.y) for a, v in env.cosim.learners.items()} == poses  # nobody moved
        env.step(good)
        assert env.cosim.learners["learner_0"].x > poses["learner_0"][0]
    finally:
        env.close()
