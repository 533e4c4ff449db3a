"""The task's rules, each on a case built for it: what counts as a merge, a collision SUMO reports,
leaving the road, how options end and what they earn, and the errors only SUMO can find."""

import math
from pathlib import Path

import numpy as np
import pytest

import hero_sumo
from hero_sumo.sim.scenario import Scenario, ScenarioError
from hero_sumo.task.options import BOUNDS, Option, OptionConfig, OptionState, begin, update
from hero_sumo.task.rewards import RewardConfig, aggregate, intrinsic_reward, intrinsic_reward_terms
from tests.support import MERGE
from tests.support.scenarios import write_scenario

# -- the merge success metric ------------------------------------------------------------------------


@pytest.fixture
def merge_env():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=0)
    env.reset(seed=0)
    yield env
    env.close()


def _place_merger(env, ahead, lane_y):
    """learner_0 (the merger) at ``ahead`` metres (centre to centre) before the blocker, in the lane at y."""
    u = env.unwrapped
    b = u.cosim.traffic[u.blocker]
    u.cosim.place({"learner_0": (b.x + ahead, lane_y, 0.0, 0.0), "learner_2": (b.x + 1.2, 0.15, 0.0, 0.0)})
    return u._task_success(False)


def test_a_merge_needs_the_other_lane_and_the_whole_robot_ahead_of_the_blocker(merge_env):
    assert merge_env.unwrapped.merger == "learner_0" and merge_env.unwrapped.blocker == "blocker"
    assert not _place_merger(merge_env, 0.15, 0.15)  # other lane, centre ahead, but the bodies overlap lengthwise
    assert not _place_merger(merge_env, 0.19, 0.15)  # 1 cm short of wholly ahead (lengths 0.2 + 0.2, halves)
    assert _place_merger(merge_env, 0.21, 0.15)  # wholly ahead
    assert not _place_merger(merge_env, 0.5, -0.15)  # wholly ahead in the blocker's own lane: not a merge


def test_a_merge_and_a_collision_on_the_same_step_is_a_collision(merge_env):
    u = merge_env.unwrapped
    b = u.cosim.traffic[u.blocker]
    # the merger wholly ahead in lane 1, and learner_2 standing right on it
    u.cosim.place({"learner_0": (b.x + 0.4, 0.15, 0.0, 0.0), "learner_2": (b.x + 0.45, 0.15, 0.0, 0.0)})
    _, rew, term, _, infos = merge_env.step({a: 0 for a in merge_env.agents})
    ep = infos["learner_0"]["episode"]
    assert all(term.values()) and ep["collision"] and not ep["success"] and ep["length"] == 1
    assert infos["learner_0"]["reward_terms"]["goal"] == 0.0 and infos["learner_0"]["reward_terms"]["collision"] == -20.0


def _no_blocker(tmp_path, nets, gap):
    vehicles = (f'<vehicle id="a" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'
                f'<vehicle id="b" type="robot" route="r" depart="0" departLane="0" departPos="{1.0 + gap}"/>')
    return write_scenario(tmp_path, nets["straight"], vehicles, name=f"free{gap}")


def test_without_a_blocker_success_is_the_time_limit_without_a_crash(tmp_path, nets):
    outcomes = {}
    for gap, option in ((1.5, 0), (0.6, 2)):  # far apart keeping lane; close, the one behind accelerating into the other
        env = hero_sumo.parallel_env(_no_blocker(tmp_path, nets, gap), level="option", seed=0, time_limit=8.0,
                                     start_jitter=0.0)
        env.reset(seed=0)
        assert env.unwrapped.merger is None
        while env.agents:
            _, _, term, trunc, infos = env.step({a: option if a == "a" else 1 for a in env.agents})
        outcomes[gap] = (infos["a"]["episode"], any(term.values()), any(trunc.values()))
        env.close()
    ep, term, trunc = outcomes[1.5]
    assert ep["success"] and not ep["collision"] and trunc and not term and ep["length"] == 40
    ep, term, trunc = outcomes[0.6]
    assert ep["collision"] and not ep["success"] and term


# -- leaving the road ---------------------------------------------------------------------------------


def test_leaving_the_road_ends_the_episode_costs_as_much_as_a_collision_and_is_counted_on_its_own(merge_env):
    u = merge_env.unwrapped
    u.cosim.place({"learner_2": (u.cosim.learners["learner_2"].x, 0.55, 0.0, 0.08)})  # beyond the left edge (0.3)
    _, rew, term, trunc, infos = merge_env.step({a: 0 for a in merge_env.agents})
    ep, terms = infos["learner_0"]["episode"], infos["learner_0"]["reward_terms"]
    assert all(term.values()) and not any(trunc.values())
    assert ep["off_road"] and not ep["collision"] and not ep["success"]
    assert terms["off_road"] == -20.0 and terms["collision"] == 0.0
    assert rew["learner_0"] == pytest.approx(0.5 * -20.0 + 0.5 * terms["travel"])
    m = aggregate([ep, {**ep, "off_road": False, "success": True}])
    assert m["off_road_rate"] == 0.5 and m["collision_rate"] == 0.0 and m["success_rate"] == 0.5


def test_a_merge_on_the_step_a_partner_leaves_the_road_is_off_road_not_a_success(merge_env):
    u = merge_env.unwrapped
    b = u.cosim.traffic[u.blocker]
    # the merger wholly ahead in the other lane (a merge by itself), learner_2 beyond the road's left edge
    u.cosim.place({"learner_0": (b.x + 0.4, 0.15, 0.0, 0.0), "learner_2": (b.x + 1.5, 0.55, 0.0, 0.08)})
    assert u._task_success(False)
    _, rew, term, _, infos = merge_env.step({a: 0 for a in merge_env.agents})
    ep, terms = infos["learner_0"]["episode"], infos["learner_0"]["reward_terms"]
    assert all(term.values()) and ep["length"] == 1
    assert ep["off_road"] and not ep["success"] and not ep["collision"]
    assert terms["goal"] == 0.0 and terms["off_road"] == -20.0  # no bonus beside the penalty
    assert rew["learner_0"] == pytest.approx(0.5 * -20.0 + 0.5 * terms["travel"])


def test_collision_off_road_and_success_are_exclusive_so_their_rates_add_to_at_most_one():
    from hero_sumo.task.rewards import EpisodeStats

    def episode(collided, off_road, success):
        s = EpisodeStats()
        s.add_step({"a": 0.0}, [0.1], collided, off_road)
        s.success = success
        return s.summary()

    every = [episode(c, o, w) for c in (False, True) for o in (False, True) for w in (False, True)]
    for ep in every:
        assert ep["collision"] + ep["off_road"] + ep["success"] <= 1
    assert episode(True, True, True)["collision"] and not episode(True, True, True)["off_road"]
    assert episode(False, True, True)["off_road"] and not episode(False, True, True)["success"]
    m = aggregate(every)
    assert m["collision_rate"] == 0.5 and m["off_road_rate"] == 0.25 and m["success_rate"] == 0.125
    assert m["collision_rate"] + m["off_road_rate"] + m["success_rate"] <= 1.0


# -- a collision SUMO reports ---------------------------------------------------------------------------


def test_a_collision_sumo_reports_is_a_collision(nets, tmp_path, cosim_factory):
    vehicles = ('<vehicle id="car" type="car" route="r" depart="0" departLane="0" departPos="1.15" departSpeed="0.1"/>'
                '<vehicle id="robot" type="robot" route="r" depart="0" departLane="0" departPos="1.6"/>')
    cs = cosim_factory(write_scenario(tmp_path, nets["straight"], vehicles))
    cs.reset(seed=1, starts={"robot": (1.5, -0.15, 0.0, 0.1)})
    for _ in range(3):
        cs.step({"robot": (0.1, 0.0)})
    car = cs.traffic["car"]
    cs.place({"robot": (car.x + 0.16, -0.15, 0.0, 0.0)})  # the robot drops in 4 cm into the car's nose
    me = cs.step({"robot": (0.0, 0.0)})["robot"]
    assert ("car", "robot", "collision") in cs.sumo_state.collisions  # SUMO's own report: car ran into robot
    assert me.sumo_collision and me.collision and me.collided_with == ["car"]


# -- options: termination and the lane change's reward ------------------------------------------------------


@pytest.fixture(scope="module")
def geometries(nets):
    return {"two": Scenario.load(MERGE).geometry, "three": _geometry(nets["three"]), "one": _geometry(nets["one"])}


def _geometry(net):
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        cfg = write_scenario(Path(d), net, '<vehicle id="l" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>')
        return Scenario.load(cfg).geometry


def test_a_lane_change_goes_to_the_neighbour_with_room_and_fails_at_once_with_none(geometries):
    two, three, one = geometries["two"], geometries["three"], geometries["one"]
    s = begin(Option.LANE_CHANGE, "road_0", 0.1, 0.0, two, {}, 1.0)
    assert (s.direction, s.lane_index, s.outcome) == (1, 1, None)  # the right lane's only neighbour: left
    s = begin(Option.LANE_CHANGE, "road_1", 0.1, 0.0, two, {}, 1.0)
    assert (s.direction, s.lane_index) == (-1, 0)
    busy_left = {"road_2": [1.05], "road_0": [3.0]}  # a car right beside me on the left, one far on the right
    assert begin(Option.LANE_CHANGE, "road_1", 0.1, 0.0, three, busy_left, 1.0).direction == -1
    busy_right = {"road_0": [0.9], "road_2": [2.0]}
    assert begin(Option.LANE_CHANGE, "road_1", 0.1, 0.0, three, busy_right, 1.0).direction == 1
    s = begin(Option.LANE_CHANGE, "road_0", 0.1, 0.0, one, {}, 1.0)
    assert s.outcome == "fail" and s.ended and s.terminal  # no neighbouring lane: it fails at once


def test_a_lane_change_arrives_within_offset_and_heading_and_times_out():
    cfg = OptionConfig()

    def run(offset, heading, lane=1, steps=1):
        s = OptionState(Option.LANE_CHANGE, lane_index=1, direction=1)
        for _ in range(steps):
            update(s, lane, offset, heading, cfg)
        return s.outcome

    assert run(0.04, 0.10) == "success"
    assert run(-0.049, -0.149) == "success"
    assert run(0.06, 0.0) is None  # still 6 cm from the centre
    assert run(0.0, 0.2) is None  # still turned 0.2 rad
    assert run(0.0, 0.0, lane=0) is None  # not in the target lane yet
    assert run(0.3, 0.0, steps=cfg.lane_change_max_steps - 1) is None
    assert run(0.3, 0.0, steps=cfg.lane_change_max_steps) == "fail"  # 10 s without arriving
    assert run(0.0, 0.0, lane=-1) == "fail"  # off the road
    keep = OptionState(Option.KEEP_LANE, lane_index=0)
    outcomes = [update(keep, 0, 0.0, 0.0, cfg).outcome for _ in range(cfg.duration_steps)]
    assert outcomes == [None] * (cfg.duration_steps - 1) + ["done"] and not keep.terminal


def test_the_lane_change_earns_plus_or_minus_20_and_no_travel_on_that_step():
    rc = RewardConfig()
    for outcome, bonus in (("success", 20.0), ("fail", -20.0)):
        t = intrinsic_reward_terms(Option.LANE_CHANGE, outcome, 0.02, 0.0, 0.3, 0.2, rc)
        assert t == {"lane_change": bonus, "travel": 0.0} and intrinsic_reward(Option.LANE_CHANGE, t, rc) == bonus
    t = intrinsic_reward_terms(Option.LANE_CHANGE, None, 0.02, 0.1, 0.3, 0.2, rc)
    assert t == {"lane_change": 0.0, "travel": pytest.approx(0.2)}  # under way: travel only
    assert BOUNDS[Option.LANE_CHANGE].omega == (-0.25, 0.25)


def test_a_lane_change_with_no_lane_beside_fails_in_the_env_with_minus_20(tmp_path, nets):
    cfg = write_scenario(tmp_path, nets["one"], '<vehicle id="l" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>')
    env = hero_sumo.parallel_env(cfg, level="skill", seed=0)
    env.reset(seed=0, options={"option": int(Option.LANE_CHANGE)})
    _, rew, _, _, infos = env.step({"l": np.array([0.15, 0.0])})
    env.close()
    assert infos["l"]["option_ended"] and infos["l"]["option_terminal"] and infos["l"]["option_steps"] == 1
    assert rew["l"] == pytest.approx(-20.0)


# -- errors SUMO finds: typed, in this process and in the child that runs a second SUMO ----------------------


def test_a_bad_scenario_only_sumo_refuses_is_the_same_scenario_error_in_a_child_process(tmp_path, nets):
    learner = '<vehicle id="l" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'
    twins = write_scenario(tmp_path, nets["straight"], learner + learner.replace('id="l"', 'id="m"'))
    first = hero_sumo.parallel_env(MERGE, level="option", seed=0)
    first.reset(seed=0)  # this one holds the process's libsumo
    second = hero_sumo.parallel_env(twins, level="option", seed=0)
    try:
        with pytest.raises(ScenarioError) as err:  # SUMO cannot insert two robots at one place
            second.reset(seed=0)
        assert Path(err.value.path).name == "s.rou.xml" and "m" in err.value.reason
        # the error came from the child process that runs the second env's SUMO, not from this one's libsumo
        import os

        sumo_first, sumo_second = first.unwrapped.cosim.sumo, second.unwrapped.cosim.sumo
        assert sumo_first.in_process and not sumo_second.in_process
        assert sumo_second._impl._proc.pid != os.getpid()
        obs, _ = first.reset(seed=1)  # the first env is still usable
        assert sorted(obs) == ["learner_0", "learner_1", "learner_2"]
    finally:
        second.close()
        first.close()


@pytest.mark.parametrize("value", ["0", "-0.2"])
def test_a_step_length_that_is_not_positive_is_refused(tmp_path, nets, value):
    cfg = write_scenario(tmp_path, nets["straight"], '<vehicle id="l" type="robot" route="r" depart="0" departPos="1.0"/>')
    cfg.write_text(cfg.read_text().replace('step-length value="0.2"', f'step-length value="{value}"'))
    with pytest.raises(ScenarioError, match="step-length must be > 0") as err:
        Scenario.load(cfg)
    assert Path(err.value.path).name == "s.sumocfg"


def test_different_seeds_give_different_episodes():
    starts = []
    for seed in (0, 1):
        env = hero_sumo.parallel_env(MERGE, level="option", seed=seed)
        env.reset(seed=seed)
        starts.append([round(s.x, 4) for _, s in sorted(env.unwrapped.cosim.learners.items())])
        env.close()
    assert starts[0] != starts[1] and all(math.isfinite(x) for x in starts[0])


def test_the_option_step_reward_is_the_sum_of_its_control_steps():
    env = hero_sumo.parallel_env(MERGE, level="option", seed=4)
    env.reset(seed=4)
    seen = 0
    while env.agents:
        deciding = [a for a in env.agents if env.unwrapped.needs_decision(a)]
        _, rew, _, _, infos = env.step({a: 3 if a == "learner_0" else 0 for a in deciding})
        for a, r in rew.items():
            per_step = infos[a]["step_rewards"]
            assert len(per_step) == infos[a]["steps"] and r == pytest.approx(sum(per_step))
            seen += len(per_step)
    env.close()
    assert seen > 30
