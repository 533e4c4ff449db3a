"""The task is solvable, the metrics mean what they say, and any SUMO scenario works."""

import json
import subprocess
import sys

import numpy as np
import pytest

import hero_sumo
from hero_sumo.envs.policies import RandomPolicy, keep_lane_policy, run_episodes
from hero_sumo.task.controllers import RulePolicy
from tests.support import MERGE, ROOT
from tests.support.scenarios import ROBOT_VTYPES, build_net, write_scenario

EVAL_SEEDS = range(1000, 1050)


def test_rule_policy_solves_the_merge_over_50_seeded_episodes():
    env = hero_sumo.parallel_env(MERGE, level="option")
    metrics, episodes = run_episodes(env, RulePolicy(), EVAL_SEEDS)
    env.close()
    print(metrics)
    assert metrics["episodes"] == 50
    assert metrics["success_rate"] >= 0.9
    assert metrics["collision_rate"] <= 0.05
    assert 0.05 < metrics["mean_speed"] < 0.14
    assert all(e["length"] < 200 for e in episodes if e["success"])  # success ends the episode early


def test_the_rule_policy_plans_a_lane_change_for_its_fastest_speed_ahead_and_its_slowest_behind():
    """The gap to a robot in the target lane must outlast the lane change (6.5 s): one ahead is closed
    on at the fastest speed the change may drive, one behind closes on its slowest."""
    from types import SimpleNamespace as NS

    from hero_sumo.task.controllers import RuleConfig

    me = NS(s=0.0)
    ahead, behind = NS(s=0.45, speed=0.10), NS(s=-0.45, speed=0.14)
    single, band = RulePolicy(RuleConfig(lane_change_speed_max=None)), RulePolicy()  # before 0.3.3; the default band
    # at 0.12 m/s alone: 0.27 + 0.02 x 6.5 = 0.40 m is needed either side, 0.45 is clear
    assert single._clear(me, ahead, False) and single._clear(me, behind, False)
    # planned for up to 0.14 m/s the robot ahead needs 0.27 + 0.04 x 6.5 = 0.53 m; the one behind still 0.40
    assert not band._clear(me, ahead, False) and band._clear(me, behind, False)
    assert band._clear(me, ahead, True)  # the last resort asks for the body gap alone
    assert RulePolicy(RuleConfig(lane_change_speed_max=0.12))._clear(me, ahead, False)  # max = speed: the old rule
    assert RuleConfig().lane_change_speed_max == 0.14
    with pytest.raises(ValueError, match="lane_change_speed_max"):
        RuleConfig(lane_change_speed_max=0.1)  # a band whose top is below its bottom


def test_a_policy_that_never_changes_lane_never_succeeds():
    env = hero_sumo.parallel_env(MERGE, level="option")
    metrics, episodes = run_episodes(env, keep_lane_policy, range(10))
    env.close()
    assert metrics["success_rate"] == 0.0
    # it either runs into the blocker or is stopped by the time limit
    assert all(e["collision"] or e["length"] == 200 for e in episodes)


def test_curved_two_lane_road(nets, tmp_path):
    vehicles = (
        '<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="0" departPos="2.0" departSpeed="0.03"/>'
        '<vehicle id="a" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'
        '<vehicle id="b" type="robot" route="r" depart="0" departLane="1" departPos="0.5"/>'
    )
    cfg = write_scenario(tmp_path, nets["curved"], vehicles)
    env = hero_sumo.parallel_env(cfg, level="option", seed=0)
    metrics, episodes = run_episodes(env, RulePolicy(), range(5))
    env.close()
    assert metrics["success_rate"] >= 0.8 and metrics["off_road_rate"] == 0.0


def test_three_lane_road_with_a_sumo_traffic_flow(tmp_path):
    net = build_net(tmp_path, "three", '<edge id="road" from="a" to="b" numLanes="3" width="0.3" speed="0.2" spreadType="center"/>',
                    '<node id="a" x="0" y="0"/><node id="b" x="4" y="0"/>')
    vtypes = ROBOT_VTYPES + '<vType id="fast" length="0.2" width="0.15" minGap="0.05" maxSpeed="0.2" accel="0.2" decel="0.4" sigma="0"/>'
    vehicles = (
        '<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="1" departPos="1.6" departSpeed="0.03"/>'
        '<vehicle id="mid" type="robot" route="r" depart="0" departLane="1" departPos="0.8"/>'
        '<vehicle id="left" type="robot" route="r" depart="0" departLane="2" departPos="0.5"/>'
        '<flow id="traffic" type="fast" route="r" begin="0" end="30" period="4" departLane="0" departSpeed="max"/>'
    )
    cfg = write_scenario(tmp_path, net, vehicles, vtypes=vtypes)
    for level in ("option", "skill"):
        env = hero_sumo.parallel_env(cfg, level=level, seed=1, time_limit=20.0)
        obs, infos = env.reset(seed=1)
        assert obs["mid"]["lane"].shape == (3,) and obs["mid"]["lane"].tolist() == [0.0, 1.0, 0.0]
        seen, max_proxies = set(), 0
        rng = np.random.default_rng(0)
        while env.agents:
            if level == "option":
                act = RulePolicy()(env)
            else:
                act = {a: np.array([0.08, rng.uniform(-0.05, 0.05)], np.float32) for a in env.agents}
            obs, _, _, _, infos = env.step(act)
            for a in obs:
                assert env.observation_space(a).contains(obs[a])
            seen |= {v for v in env.cosim.traffic if v.startswith("traffic")}
            max_proxies = max(max_proxies, len(env.cosim.world.proxies))
            assert set(env.cosim.world.proxies) == set(env.cosim.traffic)  # spawned on depart, removed on arrive
        assert len(seen) >= 3 and max_proxies >= 2
        env.close()


def test_episode_video_is_written(tmp_path):
    from hero_sumo.envs.render import record_episode, write_video

    env = hero_sumo.parallel_env(MERGE, level="option", seed=0, render_mode="rgb_array", time_limit=3.0)
    frames, episode = record_episode(env, RandomPolicy(0), seed=0)
    env.close()
    assert len(frames) == episode["length"] + 1
    out = write_video(frames, tmp_path / "episode.gif", fps=10)
    assert out.stat().st_size > 10_000
    import imageio.v2 as imageio

    assert len(imageio.mimread(out)) == len(frames)


def test_rule_policy_benchmark_takes_env_options_and_refuses_a_bad_one_in_one_line(tmp_path):
    script = [sys.executable, "benchmarks/rule_policy.py", str(MERGE)]
    bad = subprocess.run([*script, "--env", "shufle_starts=true"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and "shufle_starts" in bad.stderr and "shuffle_starts" in bad.stderr
    out = tmp_path / "rule.json"
    bad_rule = subprocess.run([*script, "--rule", "lane_change_max=0.14"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert bad_rule.returncode == 2 and bad_rule.stderr.count("\n") == 1 and "lane_change_max" in bad_rule.stderr
    good = subprocess.run([*script, "--episodes", "2", "--env", "shuffle_starts=true", "--rule", "lane_change_speed_max=0.14",
                           "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    rec = json.loads(out.read_text())
    assert rec["env"] == {"shuffle_starts": True} and rec["episodes"] == 2 and rec["skills"] == "scripted"
    assert rec["rule"] == {"lane_change_speed_max": 0.14}
    assert 0.0 <= rec["success_rate"] <= 1.0 and rec["success_rate"] + rec["collision_rate"] <= 1.0
