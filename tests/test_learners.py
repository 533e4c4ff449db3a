"""The maths of the learners, checked on known numbers."""

import math

import numpy as np
import pytest
import torch

from hero_sumo.learn.hero import Hero, HeroAgent, HeroConfig, SMDPAccumulator, expected_next_value
from hero_sumo.learn.sac import SACConfig, SkillAgent, from_command, tanh_gaussian_log_prob, to_command
from hero_sumo.options import Option


def test_tanh_gaussian_log_prob_matches_a_numerical_density():
    mean, std = 0.3, 0.7
    for a in (-0.9, -0.2, 0.0, 0.5, 0.95):
        u = math.atanh(a)
        got = tanh_gaussian_log_prob(torch.tensor([[u]]), torch.tensor([[mean]]), torch.tensor([[math.log(std)]])).item()
        # P(a - h < tanh(U) < a + h) / 2h from the normal CDF of atanh
        h = 1e-4
        cdf = torch.distributions.Normal(mean, std).cdf
        num = (cdf(torch.tensor(math.atanh(a + h))) - cdf(torch.tensor(math.atanh(a - h)))).item() / (2 * h)
        assert got == pytest.approx(math.log(num), abs=1e-3)


def test_sampled_log_prob_is_consistent_with_the_actions():
    agent = SkillAgent(SACConfig())
    feat, extras = torch.zeros(5, agent.cfg.features), torch.zeros(5, 10)
    a, log_pi, mean_a = agent.actor.sample(feat, extras)
    assert a.shape == (5, 2) and log_pi.shape == (5,)
    assert torch.all(a.abs() < 1) and torch.isfinite(log_pi).all()


def test_action_mapping_round_trips_inside_the_option_bounds():
    for option, direction, (v, w) in [(Option.SLOW_DOWN, 0, (0.05, -0.05)), (Option.LANE_CHANGE, -1, (0.15, -0.2)),
                                      (Option.LANE_CHANGE, 1, (0.12, 0.25)), (Option.ACCELERATE, 0, (0.1, 0.0))]:
        a = from_command(v, w, option, direction)
        assert to_command(a, option, direction) == pytest.approx((v, w), abs=1e-3)
    assert to_command(np.array([-1.0, -1.0]), Option.SLOW_DOWN, 0) == pytest.approx((0.04, -0.1))


def test_smdp_transition_discounts_with_gamma_to_the_k():
    acc = SMDPAccumulator(gamma=0.9)
    acc.begin(np.zeros(3, np.float32), 2, np.zeros(8, np.float32))
    for r in (1.0, 2.0, 4.0):
        acc.add(r)
    tr = acc.close(np.ones(3, np.float32), terminated=False)
    assert tr["ret"] == pytest.approx(1.0 + 0.9 * 2.0 + 0.81 * 4.0)
    assert tr["k"] == 3 and tr["done"] == 0.0 and tr["option"] == 2


def test_critic_target_bootstraps_with_gamma_to_the_k_and_stops_at_termination():
    cfg = HeroConfig(gamma=0.5, lr=0.0, critic_lr=0.0)
    agent = HeroAgent(obs_dim=3, n_others=0, cfg=cfg)
    for p in agent.critic_target.parameters():
        torch.nn.init.zeros_(p)
    agent.critic_target.net[-1].bias.data[:] = 8.0  # Q'(s', ·) = 8 everywhere -> V(s') = 8
    captured = {}

    def fake_mse(q, y):
        captured["y"] = y.clone()
        return ((q - y) ** 2).mean()

    import hero_sumo.learn.hero as hero_mod

    orig = hero_mod.F.mse_loss
    hero_mod.F.mse_loss = fake_mse
    try:
        batch = {"obs": np.zeros((3, 3), np.float32), "option": np.array([0, 1, 2]), "others": np.zeros((3, 0), np.float32),
                 "ret": np.array([1.0, 1.0, 1.0], np.float32), "next_obs": np.zeros((3, 3), np.float32),
                 "next_others": np.zeros((3, 0), np.float32), "k": np.array([1, 3, 3], np.float32),
                 "done": np.array([0.0, 0.0, 1.0], np.float32)}
        agent.update(batch, None)
    finally:
        hero_mod.F.mse_loss = orig
    assert captured["y"].tolist() == pytest.approx([1 + 0.5 * 8, 1 + 0.125 * 8, 1.0])


def test_critic_target_is_the_expectation_over_the_given_opponent_probabilities():
    # two opponents, four options each; Q'(s', a, o1, o2) = 100 a + 10 o1 + o2
    def q_target(obs, others):
        o = others.reshape(len(others), 2, 4).argmax(-1).float()
        return 100 * torch.arange(4.0)[None, :] + (10 * o[:, 0] + o[:, 1])[:, None]

    pi = torch.tensor([[0.0, 1.0, 0.0, 0.0], [0.5, 0.5, 0.0, 0.0]])
    p1 = torch.tensor([0.1, 0.2, 0.3, 0.4])
    p2 = torch.tensor([0.7, 0.0, 0.0, 0.3])
    opp = torch.stack([torch.stack([p1, p2]), torch.stack([p2, p1])])  # (B=2, M=2, A=4)
    v = expected_next_value(q_target, pi, opp, torch.zeros(2, 5))
    e = lambda p: float((p * torch.arange(4.0)).sum())  # noqa: E731
    expected_0 = 100 * 1 + 10 * e(p1) + e(p2)
    expected_1 = 100 * 0.5 + 10 * e(p2) + e(p1)
    assert v.tolist() == pytest.approx([expected_0, expected_1])
    # and it is not just Q at the most likely joint option
    assert v[0].item() != pytest.approx(100 + 10 * 3 + 0)


def test_opponent_model_fits_a_scripted_opponent():
    """Opponents follow a fixed rule of the observation; the model learns it from samples."""
    rng = np.random.default_rng(0)
    hero = Hero(["a", "b", "c"], obs_dim=12, cfg=HeroConfig(lr=0.01, learning_starts=64, batch_size=256), seed=0)

    def scripted(obs):  # b: slow down when obs[0] > 0 else keep lane; c: lane change when obs[1] > obs[2]
        return np.array([1 if obs[0] > 0 else 0, 3 if obs[1] > obs[2] else 2])

    for _ in range(3000):
        o = rng.normal(size=12).astype(np.float32)
        hero.store_opponents("a", o, scripted(o))
        hero.store("a", {"obs": o, "option": 0, "others": np.zeros(8, np.float32), "ret": 0.0,
                         "next_obs": o, "k": 1, "done": 0.0})
    for _ in range(300):
        stats = hero.update()
    test = rng.normal(size=(500, 12)).astype(np.float32)
    probs = hero.learners["a"].opp_probs(torch.as_tensor(test)).detach().numpy()
    acc = (probs.argmax(-1) == np.stack([scripted(o) for o in test])).mean()
    assert acc >= 0.9 and stats["opp_acc"] >= 0.9


def test_actor_sees_predicted_options_not_true_ones():
    hero = Hero(["a", "b"], obs_dim=4, cfg=HeroConfig(), seed=0)
    learner = hero.learners["a"]
    obs = torch.zeros(1, 4)
    seen = {}
    orig = learner.actor.forward

    def spy(x):
        seen["x"] = x.clone()
        return orig(x)

    learner.actor.forward = spy
    learner.policy(obs)
    pred = learner.opp_probs(obs).reshape(1, -1)
    assert torch.allclose(seen["x"][:, 4:], pred)
    assert pred.sum().item() == pytest.approx(1.0)  # probabilities, not a one-hot of a true option


def test_coma_baseline_is_the_expectation_over_the_policy():
    from hero_sumo.learn.coma import counterfactual_baseline

    q_all = torch.tensor([[1.0, 2.0, 3.0, 4.0], [10.0, 0.0, 0.0, -10.0]])
    pi = torch.tensor([[0.1, 0.2, 0.3, 0.4], [0.5, 0.0, 0.0, 0.5]])
    assert counterfactual_baseline(q_all, pi).tolist() == pytest.approx([3.0, 0.0])


def test_straight_through_gumbel_gives_one_hots_forward_and_gradients_back():
    from hero_sumo.learn.maddpg import gumbel_softmax_st

    torch.manual_seed(0)
    logits = torch.zeros(64, 4, requires_grad=True)
    sample = gumbel_softmax_st(logits)
    assert torch.all(sample.sum(-1) == 1) and set(sample.unique().tolist()) == {0.0, 1.0}
    (sample * torch.arange(4.0)).sum().backward()
    assert logits.grad is not None and logits.grad.abs().sum() > 0


def test_maac_attention_shapes_and_shared_gradient_scaling():
    from hero_sumo.learn.maac import AttentionCritic

    torch.manual_seed(0)
    critic = AttentionCritic(n=3, obs_dim=5, hidden=32, heads=4)
    obs, acts = torch.randn(7, 3, 5), torch.nn.functional.one_hot(torch.randint(0, 4, (7, 3)), 4).float()
    q = critic(obs, acts)
    assert q.shape == (7, 3, 4)
    w = critic.last_attention
    assert w.shape == (7, 3, 4, 2) and torch.allclose(w.sum(-1), torch.ones(7, 3, 4))
    q.sum().backward()
    before = [p.grad.clone() for p in critic.shared_parameters()]
    own = [p.grad.clone() for p in critic.q.parameters()]
    critic.scale_shared_grads()
    for b, p in zip(before, critic.shared_parameters(), strict=True):
        assert torch.allclose(p.grad, b / 3)
    for o, p in zip(own, critic.q.parameters(), strict=True):
        assert torch.equal(p.grad, o)  # per-agent parts are not scaled


def test_maac_target_keeps_rewards_unscaled_and_weighs_entropy_by_one_over_reward_scale():
    """The reference's reward_scale is the inverse entropy temperature: y = R + γ^k (Q' - log π' / scale)."""
    import hero_sumo.learn.maac as maac_mod
    from hero_sumo.learn.maac import MAAC, MAACConfig

    cfg = MAACConfig(batch_size=4, learning_starts=1, gamma=0.5, reward_scale=10.0, critic_lr=0.0, pi_lr=0.0)
    m = MAAC(["a", "b"], obs_dim=3, cfg=cfg, seed=0)
    for p in m.critic_t.parameters():
        torch.nn.init.zeros_(p)
    for q_head in m.critic_t.q:
        q_head[-1].bias.data[:] = 6.0  # Q' = 6 for every option
    for pol in m.policies_t:
        for p in pol.parameters():
            torch.nn.init.zeros_(p)  # uniform target policies: log π' = log 1/4
    for agent, done in (("a", 0.0), ("b", 1.0)):
        for _ in range(4):
            m.buffers[agent].add(all_obs=np.zeros(6, np.float32), joint=np.array([0, 1]), option=0, ret=2.0,
                                 all_next_obs=np.zeros(6, np.float32), k=2.0, done=done)
    captured = []

    def fake_mse(q, y):
        captured.append(y.clone())
        return ((q - y) ** 2).mean()

    orig = maac_mod.F.mse_loss
    maac_mod.F.mse_loss = fake_mse
    try:
        m.update()
    finally:
        maac_mod.F.mse_loss = orig
    expected = 2.0 + 0.25 * (6.0 - np.log(0.25) / 10.0)
    assert captured[0].tolist() == pytest.approx([expected] * 4, rel=1e-5)
    assert captured[1].tolist() == pytest.approx([2.0] * 4)  # termination: the reward alone, unscaled
