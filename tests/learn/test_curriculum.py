"""Stage 2's curriculum, the exploration floor and the warm start that keeps the imitated actors
while the critics learn them: what each episode plays, what is stored, what is chosen."""

import numpy as np
import pytest
import torch

from hero_sumo.learn.algos.hero import Hero, HeroConfig
from hero_sumo.learn.algos.idqn import IDQN, IDQNConfig
from hero_sumo.learn.run.config import config_from_json, config_to_json, make_config
from hero_sumo.learn.run.curriculum import EpisodePlan, check_floor, episode_plan, parse_curriculum
from hero_sumo.task.options import N_OPTIONS
from tests.support import MERGE


def test_plan_of_an_episode_follows_the_floor_schedule_and_the_merger_first_stage():
    cfg = make_config(str(MERGE), episodes=100, curriculum="merger-first:0.3", explore_floor=[0.4, 0.1, 0.5])
    floors = [episode_plan(cfg, e).floor for e in (1, 26, 51, 52, 100)]
    assert floors == pytest.approx([0.4, 0.25, 0.1, 0.1, 0.1])
    assert [episode_plan(cfg, e).scripted_share for e in (1, 30, 31, 100)] == [1.0, 1.0, 0.0, 0.0]
    plain = make_config(str(MERGE), episodes=100, curriculum="none", explore_floor=[0, 0, 1])
    assert (episode_plan(plain, 1).floor, episode_plan(plain, 1).scripted_share) == (0.0, 0.0)
    default = make_config(str(MERGE), episodes=100)  # the merge ablation's choice
    assert [(episode_plan(default, e).floor, episode_plan(default, e).scripted_share) for e in (1, 26)] == [
        (0.2, 1.0), (0.125, 0.0)]
    assert not episode_plan(default, 1).store_scripted


def test_a_gradual_handover_scripts_each_partner_with_a_falling_probability_drawn_from_the_seed():
    cfg = make_config(str(MERGE), episodes=100, curriculum="merger-first:0.2:0.5", learn_from_scripted=True)
    shares = [episode_plan(cfg, e).scripted_share for e in (1, 20, 21, 45, 70, 71, 100)]
    assert shares == pytest.approx([1.0, 1.0, 0.98, 0.5, 0.0, 0.0, 0.0])
    assert episode_plan(cfg, 45).store_scripted
    partners = [f"p{i}" for i in range(4)]
    assert episode_plan(cfg, 1).scripted(partners) == set(partners) and episode_plan(cfg, 80).scripted(partners) == set()
    # the draws: a function of the run's seed and the episode alone, near the share over many episodes
    assert episode_plan(cfg, 45).scripted(partners) == episode_plan(cfg, 45).scripted(partners)
    half = EpisodePlan(scripted_share=0.5)
    counts = [len(EpisodePlan(scripted_share=0.5, draw_seed=s).scripted(partners)) for s in range(400)]
    assert np.mean(counts) == pytest.approx(2.0, abs=0.2) and half.scripted(partners) == half.scripted(partners)
    other = make_config(str(MERGE), episodes=100, curriculum="merger-first:0.2:0.5", seed=1)
    assert any(episode_plan(cfg, e).scripted(partners) != episode_plan(other, e).scripted(partners) for e in range(30, 60))


def test_learning_from_scripted_partners_is_refused_for_an_on_policy_learner():
    with pytest.raises(ValueError, match="learn_from_scripted needs an off-policy learner: coma"):
        make_config(str(MERGE), algo="coma", learn_from_scripted=True)


@pytest.mark.parametrize("spec", ["merger_first", "none:0.5", "merger-first:x", "merger-first:1.5",
                                  "merger-first:0.5:0.6", "merger-first:0.2:-0.1", "merger-first:0.2:0.3:0.1"])
def test_a_bad_curriculum_is_refused_naming_what_is_accepted(spec):
    with pytest.raises(ValueError, match="curriculum"):
        make_config(str(MERGE), curriculum=spec)
    assert parse_curriculum("merger-first") == ("merger-first", 0.25, 0.0)
    assert parse_curriculum("merger-first:0.3:0.4") == ("merger-first", 0.3, 0.4)


@pytest.mark.parametrize("floor", [[0.2], [1.0, 0.0, 0.5], [0.2, 0.1, 0.0], ["a", 0, 1]])
def test_a_bad_floor_is_refused(floor):
    with pytest.raises(ValueError, match="explore_floor"):
        check_floor(floor)


def test_a_run_of_before_the_curriculum_reads_back_as_none_whatever_the_defaults():
    d = config_to_json(make_config(str(MERGE), curriculum="merger-first", explore_floor=[0.2, 0.05, 0.5]))
    assert config_from_json(d).curriculum == "merger-first"
    for k in ("curriculum", "explore_floor"):
        del d[k]
    old = config_from_json(d)
    assert old.curriculum == "none" and old.explore_floor == [0.0, 0.0, 0.5]


def test_the_floor_mixes_the_policy_with_uniform_and_reports_the_behaviour_log_probability():
    learner = Hero(["a", "b"], 4, HeroConfig(), seed=0)
    one_hot = {"a": np.array([0.0, 1.0, 0.0, 0.0], np.float32)}
    learner.option_floor = 0.4
    draws = [learner.sample_options(one_hot, explore=True)["a"] for _ in range(4000)]
    freq = np.bincount(draws, minlength=N_OPTIONS) / len(draws)
    assert freq == pytest.approx([0.1, 0.7, 0.1, 0.1], abs=0.03)  # (1 - ε) π + ε / 4
    learner.sample_options(one_hot, explore=True)
    o = learner.sample_options(one_hot, explore=True)["a"]
    assert learner.last_logp["a"] == pytest.approx(np.log(0.7 if o == 1 else 0.1))
    assert learner.sample_options(one_hot, explore=False) == {"a": 1}  # greedy: no floor
    learner.option_floor = 0.0
    assert {learner.sample_options(one_hot, explore=True)["a"] for _ in range(200)} == {1}


def test_an_argmax_learner_gets_the_floor_where_it_is_above_its_own_epsilon():
    q = IDQN(["a"], 4, IDQNConfig(eps_start=0.0, eps_end=0.0), seed=0)
    obs = {"a": np.zeros(4, np.float32)}
    assert len({q.act(obs, ["a"], explore=True)["a"] for _ in range(100)}) == 1
    q.option_floor = 0.8
    assert len({q.act(obs, ["a"], explore=True)["a"] for _ in range(200)}) == N_OPTIONS


class _Probe:
    """A learner that acts uniformly and records what the rollout stores."""

    def __init__(self, agents):
        self.cfg = HeroConfig()
        self.agents = agents
        self.rng = np.random.default_rng(0)
        self.option_floor, self.discount_unit, self.last_logp = 0.0, "option_duration", {}
        self.acted, self.stored, self.opponents = set(), [], []

    def featurize(self, o):
        return np.concatenate([o["lidar"][:4], o["speed"], o["lane"]])

    def act(self, obs, deciding, explore):
        self.acted.update(deciding)
        return {a: int(self.rng.integers(N_OPTIONS)) for a in deciding}

    def store(self, agent, tr):
        self.stored.append(agent)

    def store_opponents(self, agent, obs, others):
        self.opponents.append(agent)

    def end_episode(self):
        pass

    def update(self):
        return {}


def test_scripted_partners_follow_the_rule_policy_and_only_the_merger_is_stored():
    from hero_sumo.envs import parallel_env
    from hero_sumo.learn.run.rollout import run_episode

    env = parallel_env(MERGE, level="option", camera_size=32, time_limit=6.0)
    try:
        probe = _Probe(list(env.possible_agents))
        episode, _ = run_episode(env, probe, 3, explore=True, train=True, plan=EpisodePlan(0.25, scripted_share=1.0))
        merger = env.unwrapped.merger
        assert probe.acted == {merger} and set(probe.stored) == {merger} and set(probe.opponents) == {merger}
        assert probe.option_floor == 0.25 and episode["scripted"] == len(env.possible_agents) - 1
        # learning from them: the rule still acts for the partners, and their transitions are stored
        probe = _Probe(list(env.possible_agents))
        run_episode(env, probe, 3, explore=True, train=True, plan=EpisodePlan(0.25, 1.0, store_scripted=True))
        assert probe.acted == {merger} and set(probe.stored) == set(probe.opponents) == set(env.possible_agents)
        probe = _Probe(list(env.possible_agents))
        run_episode(env, probe, 3, explore=True, train=True, plan=EpisodePlan())
        assert probe.acted == set(env.possible_agents) == set(probe.stored)
    finally:
        env.close()


def test_fitting_the_critic_moves_the_critic_and_leaves_the_imitated_actor():
    torch.manual_seed(0)
    agents, d = ["a", "b"], 6
    learner = Hero(agents, d, HeroConfig(batch_size=32, learning_starts=8), seed=0)
    rng = np.random.default_rng(0)
    for a in agents:
        for _ in range(64):
            learner.buffer.add(a, obs=rng.random(d), option=int(rng.integers(4)), others=np.eye(4)[rng.integers(4)],
                               ret=rng.random(), next_obs=rng.random(d), next_others=np.eye(4)[rng.integers(4)], k=1.0,
                               done=0.0)
            learner.opp_buffer.add(a, obs=rng.random(d), others_idx=np.array([rng.integers(4)]))
    actor = {k: v.clone() for k, v in learner.actor.state_dict().items()}
    critic = {k: v.clone() for k, v in learner.critic.state_dict().items()}
    loss = learner.fit_critic(20)
    assert np.isfinite(loss) and not learner.critic_only
    assert all(torch.equal(actor[k], v) for k, v in learner.actor.state_dict().items())
    assert not all(torch.equal(critic[k], v) for k, v in learner.critic.state_dict().items())
    assert learner.learn(learner.buffer.sample(32, learner.rng), None).keys() >= {"actor_loss", "critic_loss"}
    empty = Hero(agents, d, HeroConfig(batch_size=32), seed=0)
    assert empty.fit_critic(5) == 0.0  # a warm start whose episodes stored nothing: no update, a finite loss


def test_the_teacher_term_fades_over_its_share_of_the_run():
    learner = Hero(["a", "b"], 4, HeroConfig(bc_weight=2.0, bc_fade=0.5), seed=0)
    learner.budget_episodes = 100
    weights = []
    for e in (0, 25, 50, 80):
        learner.episodes = e
        weights.append(learner.bc_weight())
    assert weights == pytest.approx([2.0, 1.0, 0.0, 0.0])


def test_checkpoint_selection_counts_leaving_the_road_as_a_failure_as_a_collision():
    from hero_sumo.learn.run.trainer import _score

    # merge_traffic, a HERO run's validations: episode 300 against episode 600
    early = {"success_rate": 0.45, "collision_rate": 0.50, "off_road_rate": 0.05, "mean_episode_reward": 4.9}
    late = {"success_rate": 0.05, "collision_rate": 0.05, "off_road_rate": 0.90, "mean_episode_reward": -1.2}
    assert _score(early) > _score(late)
    assert _score({**late, "off_road_rate": 0.0}) == pytest.approx(0.0 - 1.2e-3)


def _teacher_margin(conservative: float, demos: bool = True, updates: int = 200) -> float:
    """A replay where the teacher took option 0 everywhere (return 0.5, the episode ends): the mean
    margin Q(s, 0) - max_{o != 0} Q(s, o) after ``updates`` critic-fitting updates."""
    torch.manual_seed(0)
    agents, d = ["a", "b"], 6
    learner = Hero(agents, d, HeroConfig(batch_size=32, learning_starts=8, conservative=conservative), seed=0)
    rng = np.random.default_rng(0)
    for a in agents:
        for _ in range(64):
            obs = rng.random(d)
            learner.buffer.add(a, obs=obs, option=0, others=np.eye(4)[rng.integers(4)], ret=0.5,
                               next_obs=rng.random(d), next_others=np.eye(4)[rng.integers(4)], k=1.0, done=1.0)
            if demos:
                learner.store_demo(a, obs, 0)
    learner.fit_critic(updates)
    b = learner.buffer.sample(64, learner.rng)
    with torch.no_grad():
        q = learner.critic(learner.critic_input(b), b["others"])
    return (q[..., 0] - q[..., 1:].max(-1).values).mean().item()


def test_the_conservative_term_keeps_the_options_the_teacher_did_not_take_below_its_own():
    plain, conservative = _teacher_margin(0.0), _teacher_margin(1.0)
    assert conservative > 0.5 and conservative > plain + 0.3
    # without demonstrations (no warm start) the term does nothing
    assert _teacher_margin(1.0, demos=False) == pytest.approx(_teacher_margin(0.0, demos=False))
    learner = Hero(["a", "b"], 4, HeroConfig(conservative=2.0, bc_fade=0.5), seed=0)
    learner.budget_episodes, learner.episodes = 100, 25
    assert learner.conservative_weight() == pytest.approx(1.0)  # it falls with the teacher term
    with pytest.raises(ValueError, match="conservative must be"):
        HeroConfig(conservative=-1.0)
