"""SUMO's traffic reacts to the robots; Bullet is the ground truth for collisions."""

import math

import numpy as np
import pytest

import hero_sumo
from tests.support import ROOT
from tests.support.scenarios import write_scenario


def test_sumo_follower_slows_behind_a_slow_learner(nets, tmp_path, cosim_factory):
    vehicles = (
        '<vehicle id="car" type="car" route="r" depart="0" departLane="0" departPos="0.6" departSpeed="0.1"/>'
        '<vehicle id="learner" type="robot" route="r" depart="0" departLane="0" departPos="1.6"/>'
    )
    cs = cosim_factory(write_scenario(tmp_path, nets["straight"], vehicles))
    cs.reset(seed=1, starts={"learner": (1.5, -0.15, 0.0, 0.04)})
    for _ in range(100):  # 20 s
        me = cs.step({"learner": (0.04, 0.0)})["learner"]
        car = cs.traffic["car"]
        assert car.x < me.x  # never drives through the robot
    assert car.speed == pytest.approx(0.04, abs=0.01)
    assert me.x - car.x - 0.2 > 0.0  # it keeps a gap


def test_sumo_follower_keeps_its_speed_when_the_learner_is_in_the_other_lane(nets, tmp_path, cosim_factory):
    vehicles = (
        '<vehicle id="car" type="car" route="r" depart="0" departLane="0" departPos="0.6" departSpeed="0.1"/>'
        '<vehicle id="learner" type="robot" route="r" depart="0" departLane="1" departPos="1.6"/>'
    )
    cs = cosim_factory(write_scenario(tmp_path, nets["straight"], vehicles))
    cs.reset(seed=1, starts={"learner": (1.5, 0.15, 0.0, 0.04)})
    for _ in range(100):
        cs.step({"learner": (0.04, 0.0)})
    assert cs.traffic["car"].speed == pytest.approx(0.1, abs=0.005)


def _blocker_scenario(nets, tmp_path):
    vehicles = (
        '<vehicle id="blocker" type="plodder" route="r" depart="0" departLane="0" departPos="2.2" departSpeed="0.03"/>'
        '<vehicle id="learner" type="robot" route="r" depart="0" departLane="0" departPos="1.2"/>'
    )
    return write_scenario(tmp_path, nets["straight"], vehicles)


def test_blocker_stays_slow_and_a_rear_end_crash_is_reported(nets, tmp_path, cosim_factory):
    cs = cosim_factory(_blocker_scenario(nets, tmp_path))
    cs.reset(seed=1, starts={"learner": (1.1, -0.15, 0.0, 0.15)})
    hit_step = None
    for k in range(60):
        me = cs.step({"learner": (0.15, 0.0)})["learner"]
        assert cs.traffic["blocker"].speed <= 0.03 + 1e-9
        gap = cs.traffic["blocker"].x - me.x - 0.2
        if me.collision:
            hit_step = k
            break
        assert gap > -0.005  # no collision is reported before they touch
    assert hit_step is not None
    assert me.collided_with == ["blocker"]
    assert gap < 0.01


def test_side_overlap_that_sumo_misses_is_a_collision(nets, tmp_path, cosim_factory):
    """Nose in lane 1, tail backing into the blocker in lane 0: SUMO sees lanes, Bullet sees bodies."""
    cs = cosim_factory(_blocker_scenario(nets, tmp_path))
    yaw = math.radians(30)
    cs.reset(seed=1, starts={"learner": (2.15, 0.05, yaw, 0.0)})
    bx = cs.traffic["blocker"].x
    assert bx == pytest.approx(2.1, abs=0.01)
    for _ in range(10):
        me = cs.step({"learner": (-0.05, 0.0)})["learner"]
        if me.collision:
            break
    assert me.collision and me.collided_with == ["blocker"]
    assert cs.sumo_state.learners["learner"][3] == "road_1"  # SUMO puts it in the other lane ...
    assert not me.sumo_collision  # ... and does not see the crash


def test_two_learners_touching_is_a_collision_for_both(nets, tmp_path, cosim_factory):
    vehicles = (
        '<vehicle id="a" type="robot" route="r" depart="0" departLane="0" departPos="1.0"/>'
        '<vehicle id="b" type="robot" route="r" depart="0" departLane="0" departPos="1.6"/>'
    )
    cs = cosim_factory(write_scenario(tmp_path, nets["straight"], vehicles))
    cs.reset(seed=0, starts={"a": (1.0, -0.15, 0.0, 0.15), "b": (1.3, -0.15, 0.0, 0.0)})
    for _ in range(20):
        state = cs.step({"a": (0.15, 0.0), "b": (0.0, 0.0)})
        if state["a"].collision:
            break
    assert state["a"].collided_with == ["b"] and state["b"].collided_with == ["a"]


def test_robots_dealt_other_start_slots_do_not_collide_with_what_they_passed():
    """Shuffled starts move robots past each other and past SUMO's cars between their route file's
    and their dealt positions; SUMO reports those order flips as collisions a metre apart. They are
    not collisions: every first step of 12 shuffled merge_traffic starts (3 of them such flips) is
    collision-free, and a real SUMO report still counts (test_a_collision_sumo_reports_is_a_collision)."""
    env = hero_sumo.parallel_env(ROOT / "scenarios" / "merge_traffic.sumocfg", level="skill", seed=0, camera_size=32,
                                 shuffle_starts=True, skill_sensors=())
    flipped = 0
    for seed in range(100000, 100012):
        env.reset(seed=seed, options={"option": 0})
        u = env.unwrapped
        flipped += any(k != v for k, v in u.start_slots.items())
        for _ in range(2):
            _, _, term, _, infos = env.step({a: np.array([0.0, 0.0]) for a in env.agents})
            assert not any(i["collision"] for i in infos.values()), (seed, {a: i["collided_with"] for a, i in infos.items()})
    env.close()
    assert flipped >= 6
