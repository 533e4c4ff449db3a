"""The scenario suite: SUMO traffic that reacts, varied roles, departures SUMO accepts, roads with
sidewalks, and the scenario check for authors."""

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import hero_sumo
from hero_sumo.sim.scenario import Scenario, ScenarioError, ScenarioWarning, shipped_scenarios
from tests.support import MERGE, ROOT
from tests.support.scenarios import ROBOT_VTYPES, build_net, write_scenario

SUITE = ["merge", "merge_traffic", "three_lane", "s_bend", "bend_heldout"]


def test_the_suite_is_shipped_and_loads(tmp_path):
    assert set(SUITE) <= set(shipped_scenarios())
    counts = {name: len(Scenario.load(name).learner_ids) for name in SUITE}
    assert counts == {"merge": 3, "merge_traffic": 3, "three_lane": 5, "s_bend": 3, "bend_heldout": 3}


KEEPER = ('<vType id="keeper" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2" '
          'emergencyDecel="0.4" sigma="0" lcSpeedGain="0" lcKeepRight="0" lcStrategic="-1"/>')


@pytest.mark.parametrize("driver", ["keeper", "car"])
def test_a_sumo_car_reacts_to_a_robot_that_merges_in_front_of_it(nets, tmp_path, cosim_factory, driver):
    """The robot cuts into lane 1 ahead of a faster car. A driver that keeps its lane brakes to the
    robot's speed (SUMO's car-following); one free to change lanes moves to the lane the robot left."""
    vehicles = (f'<vehicle id="car" type="{driver}" route="r" depart="0" departLane="1" departPos="0.8" departSpeed="0.1"/>'
                '<vehicle id="robot" type="robot" route="r" depart="0" departLane="0" departPos="1.6"/>')
    cs = cosim_factory(write_scenario(tmp_path, nets["straight"], vehicles, vtypes=ROBOT_VTYPES + KEEPER))
    cs.reset(seed=1, starts={"robot": (1.5, -0.15, 0.0, 0.05)})
    speeds, lanes, me = [], [], cs.learners["robot"]
    for k in range(100):  # steer into lane 1 (y = 0.15) at 0.08 m/s, then hold 0.05 m/s there
        omega = float(np.clip(3.0 * (0.15 - me.y) - 2.0 * me.yaw, -0.25, 0.25))
        me = cs.step({"robot": (0.08 if k < 20 else 0.05, omega)})["robot"]
        car = cs.traffic["car"]
        speeds.append(car.speed)
        lanes.append(1 if car.y > 0 else 0)
        assert not me.collision and car.x < me.x + 1.0
    assert me.lane_index == 1  # the robot merged
    assert max(speeds[:5]) == pytest.approx(0.1, abs=0.01)  # the car drove at its own speed
    if driver == "keeper":
        assert lanes == [1] * 100 and speeds[-1] == pytest.approx(0.05, abs=0.01)  # it follows the robot now
        assert car.x < me.x - 0.2  # behind it, with a gap
    else:
        assert lanes[0] == 1 and lanes[-1] == 0 and speeds[-1] == pytest.approx(0.1, abs=0.01)  # it went round


def test_merge_traffic_has_cars_in_the_target_lane_that_differ_with_the_seed():
    xs = []
    for seed in (0, 1):
        env = hero_sumo.parallel_env("merge_traffic", level="option", seed=seed)
        env.reset(seed=seed)
        cars = {v: s for v, s in env.unwrapped.cosim.traffic.items() if v.startswith("car")}
        assert set(cars) == {"car_a", "car_b"} and all(s.y > 0 for s in cars.values())  # lane 1
        xs.append(sorted(round(s.x, 3) for s in cars.values()))
        env.close()
    assert xs[0] != xs[1]  # random_free, from SUMO's seed


def _roles(seed):
    env = hero_sumo.parallel_env(MERGE, level="option", seed=seed, shuffle_starts=True)
    env.reset(seed=seed)
    u = env.unwrapped
    out = (dict(u.start_slots), u.merger)
    env.close()
    return out


def test_shuffle_starts_draws_the_roles_per_seed():
    draws = {seed: _roles(seed) for seed in range(8)}
    assert _roles(3) == draws[3]  # one seed, one deal
    mergers = {merger for _, merger in draws.values()}
    assert len(mergers) >= 2  # the merger is not always learner_0
    for slots, merger in draws.values():
        assert sorted(slots.values()) == ["learner_0", "learner_1", "learner_2"]  # a permutation of the slots
        assert slots[merger] == "learner_0"  # whoever got learner_0's slot starts behind the blocker
    env = hero_sumo.parallel_env(MERGE, level="option", seed=0)
    env.reset(seed=0)
    assert env.unwrapped.start_slots == {a: a for a in env.possible_agents} and env.unwrapped.merger == "learner_0"
    env.close()


def test_a_learner_departing_within_its_length_of_the_lane_start_loads_with_a_warning_and_runs(nets, tmp_path):
    vehicles = '<vehicle id="l" type="robot" route="r" depart="0" departLane="0" departPos="0.05"/>'
    cfg = write_scenario(tmp_path, nets["straight"], vehicles)
    with pytest.warns(ScenarioWarning, match="less than its length"):
        Scenario.load(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ScenarioWarning)
        env = hero_sumo.parallel_env(cfg, level="option", seed=0, time_limit=3.0)
        env.reset(seed=0)
        x0 = env.unwrapped.cosim.learners["l"].x
        while env.agents:
            _, _, term, _, infos = env.step({a: 0 for a in env.agents})
        env.close()
    assert not any(term.values()) and infos["l"]["x"] > x0 + 0.1  # it drove on, on the road


def _sidewalk_net(tmp_path, lanes=2):
    return build_net(tmp_path, f"walk{lanes}",
                     f'<edge id="road" from="a" to="b" numLanes="{lanes}" width="0.3" speed="0.2" sidewalkWidth="0.3"/>',
                     '<node id="a" x="0" y="0"/><node id="b" x="10" y="0"/>')


def test_a_road_with_a_sidewalk_has_only_its_road_lanes_for_the_robots(tmp_path):
    """netedit and OSM nets put a sidewalk at SUMO's lane index 0: the robots' lanes are the others."""
    net = _sidewalk_net(tmp_path)
    vehicles = ('<vehicle id="a" type="robot" route="r" depart="0" departLane="1" departPos="1.0"/>'
                '<vehicle id="b" type="robot" route="r" depart="0" departLane="2" departPos="1.0"/>')
    sc = Scenario.load(write_scenario(tmp_path, net, vehicles))
    road = sc.geometry.edges["road"]
    assert [ln.sumo_index for ln in road] == [1, 2] and [ln.index for ln in road] == [0, 1]
    env = hero_sumo.parallel_env(sc, level="option", seed=0, time_limit=2.0)
    obs, _ = env.reset(seed=0)
    assert obs["a"]["lane"].tolist() == [1.0, 0.0] and obs["b"]["lane"].tolist() == [0.0, 1.0]
    env.close()
    with pytest.raises(ScenarioError, match="departLane 0 is not a drivable lane"):
        Scenario.load(write_scenario(tmp_path, net, vehicles.replace('departLane="1"', 'departLane="0"'), name="t"))


def test_a_net_with_no_lane_vehicles_may_use_is_refused(tmp_path):
    net = build_net(tmp_path, "footway",
                    '<edge id="road" from="a" to="b" numLanes="1" width="2" speed="1" allow="pedestrian"/>',
                    '<node id="a" x="0" y="0"/><node id="b" x="10" y="0"/>')
    cfg = write_scenario(tmp_path, net, '<vehicle id="l" type="robot" route="r" depart="0" departPos="1.0"/>')
    with pytest.raises(ScenarioError, match="no lane vehicles may use") as err:
        Scenario.load(cfg)
    assert Path(err.value.path).name == net.name


def _check(*args):
    return subprocess.run([sys.executable, "-m", "hero_sumo.scenario", "check", *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("name", sorted(shipped_scenarios()))
def test_scenario_check_reports_every_shipped_scenario(name):
    out = _check(name)
    assert out.returncode == 0, out.stderr
    assert "learners" in out.stdout and "forced on SUMO's command line" in out.stdout and not out.stderr.strip()
    if name.startswith("skills"):
        assert "no learner starts behind a blocker" in out.stdout and "merger" not in out.stdout
    else:
        assert "merger" in out.stdout and "(blocker)" in out.stdout
    if name in ("merge_traffic", "three_lane"):
        assert "flow behind" in out.stdout


def test_scenario_check_writes_a_preview(tmp_path):
    import cv2

    out = _check("merge_traffic", "--preview", str(tmp_path / "p.png"))
    assert out.returncode == 0, out.stderr
    img = cv2.imread(str(tmp_path / "p.png"))
    assert img is not None and img.shape[1] == 960 and img.std() > 10


def test_scenario_check_on_bad_scenarios_is_one_line_and_exit_2(tmp_path, nets):
    out = _check(str(tmp_path / "missing.sumocfg"))
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "not found" in out.stderr
    cfg = write_scenario(tmp_path, nets["straight"], '<vehicle id="l" type="robot" route="r" depart="0" departLane="5"/>',
                         vtypes=ROBOT_VTYPES)
    out = _check(str(cfg))
    assert out.returncode == 2 and out.stderr.count("\n") == 1 and "departLane 5" in out.stderr and "s.rou.xml" in out.stderr


def test_train_runs_merge_traffic_with_no_other_argument_than_the_scenario(tiny_skills):
    """The shipped default preset's command line parses and builds its env (the run itself is long)."""
    from hero_sumo.learn.run.rollout import option_env
    from hero_sumo.learn.skills import load_skills
    from hero_sumo.train import build_parser, config_from_args

    cfg = config_from_args(build_parser().parse_args(["scenarios/merge_traffic.sumocfg"]))
    assert cfg.scenario.endswith("merge_traffic.sumocfg") and Path(cfg.skills_scenario).name == "skills_traffic.sumocfg"
    env = option_env(None, load_skills(tiny_skills), cfg, seed=0)
    obs, infos = env.reset(seed=0)
    assert sorted(obs) == ["learner_0", "learner_1", "learner_2"] and np.isfinite(obs["learner_0"]["lidar"]).all()
    env.close()


def test_stage_one_trains_on_the_road_of_the_task():
    """Skills learned on two straight lanes cannot drive a third lane or a bend (the rule policy on
    them: 0/10 on three_lane against 7/10 on the scripted skills), so stage 1 takes the task's own
    skills scenario (its task file's, else skills_<task>.sumocfg beside it), or the shared one only
    when it is on the same network."""
    from hero_sumo.learn.run.config import TrainConfig, make_config, skills_scenario_for

    def stage_one(name, **kw):
        return Path(skills_scenario_for(make_config(str(ROOT / "scenarios" / f"{name}.sumocfg"), **kw))).name

    def without_task_file(name):
        return Path(skills_scenario_for(TrainConfig(scenario=str(ROOT / "scenarios" / f"{name}.sumocfg")))).name

    assert (stage_one("merge"), stage_one("merge_traffic")) == ("skills.sumocfg", "skills_traffic.sumocfg")
    assert (stage_one("three_lane"), stage_one("s_bend")) == ("skills_three_lane_peers.sumocfg", "skills_s_bend_traffic.sumocfg")
    assert without_task_file("merge_traffic") == "skills.sumocfg"
    assert without_task_file("three_lane") == "skills_three_lane.sumocfg"
    assert without_task_file("s_bend") == "skills_s_bend.sumocfg"
    assert stage_one("bend_heldout") == "bend_heldout.sumocfg"  # another road and no skills scenario of its own
    assert stage_one("three_lane", skills_scenario="x.sumocfg") == "x.sumocfg"
    for name, lanes in (("skills_three_lane", {0, 1, 2}), ("skills_s_bend", {0, 1})):  # a robot in every lane
        sc = Scenario.load(ROOT / "scenarios" / f"{name}.sumocfg")
        assert {spec.depart_lane for spec in sc.learners} == lanes and not sc.blocker_ids


@pytest.mark.parametrize("name", ["skills_traffic", "skills_three_lane_traffic"])
def test_stage_one_with_cars_in_view_keeps_a_car_close_ahead_without_collisions(name):
    """Stage 1 with cars in view (two lanes, three lanes): under the scripted skills (stage 1's
    teacher, every option drawn as stage 1 draws them) each episode brings a SUMO car within 1.2 m
    ahead of some robot, in its lane, and no episode ends in a collision."""
    from hero_sumo.learn.skills import SACConfig, skill_env

    env = skill_env(name, SACConfig(), seed=0, camera_size=32)
    try:
        for seed in range(3):
            env.reset(seed=seed)
            u, nearest, collided, steps = env.unwrapped, 9.0, False, 0
            while env.agents:
                expert = u.expert_actions()
                _, _, _, _, infos = env.step({a: np.array(expert[a], np.float32) for a in env.agents})
                steps += 1
                for a, info in infos.items():
                    collided |= info["collision"]
                    me = u.cosim.learners[a]
                    ahead = [v.x - me.x for v in u.cosim.traffic.values() if v.lane_id == me.lane_id and v.x > me.x]
                    nearest = min([nearest, *ahead])
            assert not collided and steps == 100, (seed, steps)
            assert nearest < 1.2, (seed, nearest)
    finally:
        env.close()


def test_stage_one_with_robots_beside_puts_a_robot_like_car_close_ahead_in_each_neighbouring_lane():
    """skills_three_lane_close: at the start every robot has, in each lane beside it, a SUMO car of
    a robot's size and colour within 1.5 m ahead (what three_lane's merger meets in its target lane)."""
    from hero_sumo.learn.skills import SACConfig, skill_env

    env = skill_env("skills_three_lane_close", SACConfig(), seed=0, camera_size=32)
    try:
        env.reset(seed=0)
        cs = env.unwrapped.cosim
        for a in env.agents:
            me = cs.learners[a]
            beside = {int(v.lane_id.rsplit("_", 1)[1]) for v in cs.traffic.values()
                      if v.type_id == "peer" and v.color == pytest.approx((0.0, 0.6, 1.0)) and abs(v.length - 0.2) < 1e-6
                      and 0 < v.x - me.x < 1.5}
            assert beside == {i for i in (me.lane_index - 1, me.lane_index + 1) if 0 <= i < 3}, (a, beside)
    finally:
        env.close()


def test_stage_one_with_peers_puts_robot_like_cars_ahead_and_behind_at_the_options_speeds():
    """skills_three_lane_peers: in each lane beside every robot a robot-like SUMO car within 1 m ahead
    and one within 1 m behind; their speeds span the options' (slow 0.04 to fast 0.14 m/s)."""
    from hero_sumo.learn.skills import SACConfig, skill_env

    env = skill_env("skills_three_lane_peers", SACConfig(), seed=0, camera_size=32)
    try:
        env.reset(seed=0)
        cs = env.unwrapped.cosim
        peers = {v: s for v, s in cs.traffic.items() if v.startswith("peer")}
        assert len(peers) == 8 and all(s.color == pytest.approx((0.0, 0.6, 1.0)) for s in peers.values())
        for a in env.agents:
            me = cs.learners[a]
            for side in (-1, 1):
                if not 0 <= me.lane_index + side < 3:
                    continue
                gaps = [s.x - me.x for s in peers.values() if int(s.lane_id.rsplit("_", 1)[1]) == me.lane_index + side]
                assert any(0 < g < 1.0 for g in gaps) and any(-1.0 < g < 0 for g in gaps), (a, side, gaps)
        for _ in range(10):
            env.step({a: env.action_space(a).sample() * 0 for a in env.agents})
        speeds = sorted(round(s.speed, 2) for v, s in cs.traffic.items() if v.startswith("peer"))
        assert speeds[0] <= 0.05 and speeds[-1] >= 0.13, speeds
    finally:
        env.close()
