"""The envs under the MARL tools researchers use: SuperSuit's wrappers and vector envs, TorchRL's
PettingZoo wrapper (both from the [marl] extra)."""

import warnings

import numpy as np
import pytest

import hero_sumo
from hero_sumo.envs.wrappers import FlattenObservations, NumericInfos
from tests.support import MERGE


def _env(level="option", **kw):
    return hero_sumo.parallel_env(MERGE, level=level, seed=0, time_limit=4.0, camera_size=32, **kw)


def test_flat_observations_keep_every_value_in_a_known_layout():
    env = _env()
    flat = FlattenObservations(env)
    obs, _ = flat.reset(seed=0)
    raw, _ = _env().reset(seed=0)
    assert [k for k, _, _ in flat.keys] == ["lane", "lidar", "speed"]
    for k, a, b in flat.keys:
        np.testing.assert_array_equal(obs["learner_1"][a:b], raw["learner_1"][k])
    assert flat.observation_space("learner_1").contains(obs["learner_1"])
    flat.close()


def test_supersuit_frame_stack_agent_indicator_and_its_vector_env():
    ss = pytest.importorskip("supersuit")
    env = ss.agent_indicator_v0(ss.frame_stack_v1(FlattenObservations(_env()), 3))
    obs, _ = env.reset(seed=0)
    assert obs["learner_0"].shape == (3 * 363 + 3,) and env.observation_space("learner_0").contains(obs["learner_0"])
    env.close()
    # the parameter-sharing recipe: every learner one slot of a gymnasium vector env, reset when the episode ends
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(FlattenObservations(_env())), 1, num_cpus=0,
                                base_class="gymnasium")
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, 363)
    ends, rewards = 0, []
    for _ in range(25):  # keep lane everywhere: a 4 s episode is 4 decisions long
        obs, rew, term, trunc, _ = vec.step(np.zeros(3, dtype=np.int64))
        ends += int(trunc.all())
        rewards.append(rew)
    assert ends >= 4 and obs.shape == (3, 363) and np.isfinite(rewards).all()
    vec.close()


def test_supersuit_clips_the_skill_levels_continuous_actions():
    ss = pytest.importorskip("supersuit")
    env = ss.clip_actions_v0(FlattenObservations(_env("skill")))
    env.reset(seed=0)
    _, rew, *_ = env.step({a: np.array([5.0, 5.0]) for a in env.agents})  # far outside the action space
    assert all(np.isfinite(list(rew.values())))
    assert env.unwrapped.cosim.world.robots["learner_0"].command[0] <= 0.2 + 1e-9
    env.close()


def test_torchrl_pettingzoo_wrapper_rolls_out_the_option_level():
    pytest.importorskip("torchrl")
    from torchrl.envs import PettingZooWrapper

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # TorchRL notes the PettingZoo version it was tested with
        env = PettingZooWrapper(env=NumericInfos(_env()), use_mask=True, categorical_actions=True)
    assert env.group_map == {"learner": ["learner_0", "learner_1", "learner_2"]}
    roll = env.rollout(30, break_when_any_done=False)  # random options, reset at each episode's end
    assert roll.batch_size == (30,)
    assert roll["learner", "observation", "lidar"].shape == (30, 3, 360)
    rew = roll["next", "learner", "reward"]
    assert rew.shape == (30, 3, 1) and bool(rew.isfinite().all())
    assert int(roll["next", "done"].sum()) >= 1  # episodes ended and restarted
    env.close()
