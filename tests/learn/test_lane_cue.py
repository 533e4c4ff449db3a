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


def _obs(lane: int, target: int, option: int = int(Option.LANE_CHANGE), direction: float = 1.0) -> dict:
    return {"speed": np.array([0.1], np.float32), "lane": np.eye(3, dtype=np.float32)[lane],
            "target_lane": np.eye(3, dtype=np.float32)[target], "option": np.eye(4, dtype=np.float32)[option],
            "direction": np.array([direction], np.float32)}


def test_the_both_cue_tells_a_change_that_has_crossed_from_one_that_begins_in_that_lane():
    """On three lanes, "lane 1, change left" is the end of a change 0 -> 1 (crossed) or the start of
    one 1 -> 2; "current" reads both alike, "both" marks the lane still to reach at 0.5."""
    lanes = lambda e: e[1 : 1 + MAX_LANES].tolist()  # noqa: E731
    crossed, begins = _obs(lane=1, target=1), _obs(lane=1, target=2)
    assert lanes(skill_extras(crossed)) == lanes(skill_extras(begins)) == [0, 1, 0, 0]
    assert lanes(skill_extras(crossed, lane_cue="both")) == [0, 1, 0, 0]
    assert lanes(skill_extras(begins, lane_cue="both")) == [0, 1, 0.5, 0]
    assert lanes(skill_extras(_obs(lane=0, target=1), lane_cue="both")) == [1, 0.5, 0, 0]
    # stage 1's s': the running option's target, whatever option the observation shows
    assert lanes(skill_extras(_obs(0, 0, option=0, direction=0.0), int(Option.LANE_CHANGE), 1.0, "both", target=1)) == [1, 0.5, 0, 0]


@pytest.mark.parametrize("cue", ["current", "target", "both"])
def test_the_exported_controller_builds_the_extras_the_skills_were_trained_on(cue):
    """Controller.skill_action's extras equal skill_extras for the same robot, option and target."""
    from hero_sumo.deploy.controller import Controller, Reading
    from hero_sumo.learn.skills import EXTRAS

    seen = []

    class Skills:
        def run(self, _, feeds):
            seen.append(feeds["extras"][0])
            return [np.zeros((1, 2), np.float32)]

    ctl = object.__new__(Controller)  # no ONNX files: only the extras are under test
    ctl.spec, ctl.n_lanes, ctl.skills = {"inputs": {"extras": {"shape": [EXTRAS], "lane_cue": cue}}}, 3, Skills()
    image = np.zeros((32, 32, 3), np.uint8)
    for lane, target in [(0, 1), (1, 1), (1, 2), (2, 1)]:
        r = Reading(lidar=np.ones(8), speed=0.1, lane_index=lane, lane_offset=0.0, heading_error=0.0, image=image)
        ctl.skill_action(r, int(Option.LANE_CHANGE), 1, target)
        want = skill_extras(_obs(lane, target), lane_cue=cue)
        assert seen[-1].tolist() == pytest.approx(want.tolist())
