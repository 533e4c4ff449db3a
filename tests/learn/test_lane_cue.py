"""The lane a skill reads (SACConfig.lane_cue): the robot's lane, or the lane its option follows,
which during a lane change is the target lane from the first step, on the skill-level env, in
stage 1's transitions, in the frozen skills of stage 2 and in an exported controller."""

from __future__ import annotations

import numpy as np
import pytest

from hero_sumo.learn.skills import MAX_LANES, SACConfig, skill_extras
from hero_sumo.task.options import Option

THREE_LANE = "scenarios/three_lane.sumocfg"


def _lane_of(extras) -> int:
    lanes = extras[1 : 1 + MAX_LANES]
    return int(np.argmax(lanes)) if lanes.any() else -1


def test_a_lane_change_shows_its_target_lane_from_its_first_step_and_the_robot_its_own_until_it_crosses():
    import hero_sumo

    env = hero_sumo.parallel_env(THREE_LANE, level="skill", seed=0, camera_size=32, skill_options=(int(Option.LANE_CHANGE),))
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    changes = 0
    for a in env.agents:
        state = u.option_states[a]
        if state.outcome is None:  # a lane change with a neighbouring lane to go to
            here = u.cosim.learners[a].lane_index
            assert state.lane_index == here + state.direction
            assert _lane_of(skill_extras(obs[a], lane_cue="target")) == state.lane_index
            assert _lane_of(skill_extras(obs[a])) == here  # the default cue: the lane it is on
            changes += 1
    assert changes >= 3
    env.close()


def test_stage_ones_next_state_reads_the_running_options_target_even_where_a_new_option_began():
    obs = {"speed": np.array([0.1], np.float32), "lane": np.eye(3, dtype=np.float32)[2],
           "target_lane": np.eye(3, dtype=np.float32)[0], "option": np.eye(4, dtype=np.float32)[0],
           "direction": np.array([0.0], np.float32)}
    assert _lane_of(skill_extras(obs, lane_cue="target")) == 0
    assert _lane_of(skill_extras(obs, int(Option.LANE_CHANGE), 1.0, "target", target=1)) == 1
    assert _lane_of(skill_extras(obs, int(Option.LANE_CHANGE), 1.0, "current", target=1)) == 2


def test_lane_cue_is_checked_and_old_skills_read_the_robots_lane():
    assert SACConfig().lane_cue == "current"
    with pytest.raises(ValueError, match="lane_cue"):
        SACConfig(lane_cue="side")
