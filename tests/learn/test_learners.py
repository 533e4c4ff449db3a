"""The maths of the learners, checked on known numbers."""

import copy
import math

import numpy as np
import pytest
import torch

from hero_sumo.learn.algos.hero import (
    Hero,
    HeroConfig,
    _joint_options,
    expected_next_value_all,
    joint_weights,
)
from hero_sumo.learn.buffers import SMDPAccumulator
from hero_sumo.learn.features import onehots
from hero_sumo.learn.skills import SACConfig, SkillAgent, from_command, to_command
from hero_sumo.learn.skills.sac import tanh_gaussian_log_prob
from hero_sumo.task.options import Option


def expected_next_value(q_target, pi_next: torch.Tensor, opp_probs: torch.Tensor, obs_next: torch.Tensor) -> torch.Tensor:
    """The reference the batched target is checked against: V(s') = Σ_a π(a|s') Σ_{o_-i} Π_j p_j(o_j) Q'(s', a, o_-i), exact over the joint options.

    q_target(obs, others_onehot) -> (B, N_OPTIONS), or a critic with ``forward_combos``;
    pi_next (B, A); opp_probs (B, M, A)."""
    b, m, a = opp_probs.shape
    if m == 0:
        return (pi_next * q_target(obs_next, obs_next.new_zeros(b, 0))).sum(-1)
    _, others = _joint_options(m, a)  # (C, M*A)
    c = len(others)
    weights = joint_weights(opp_probs)  # (B, C)
    if hasattr(q_target, "forward_combos"):
        q = q_target.forward_combos(obs_next, others)  # (B, C, A)
    else:
        q = q_target(obs_next.repeat_interleave(c, 0), others.repeat(b, 1)).reshape(b, c, a)
    q_expect = (weights[..., None] * q).sum(1)  # (B, A)
    return (pi_next * q_expect).sum(-1)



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


def test_sampled_log_prob_is_the_density_of_the_sampled_actions():
    torch.manual_seed(0)
    agent = SkillAgent(SACConfig())
    feat, extras = torch.randn(64, agent.cfg.features), torch.randn(64, 10)
    a, log_pi, mean_a = agent.actor.sample(feat, extras)
    mean, log_std = agent.actor(feat, extras)
    # the density of a = tanh(u) at the returned actions, recomputed from them: N(atanh a) / |d tanh/du|
    u = torch.atanh(a.clamp(-1 + 1e-6, 1 - 1e-6))
    expected = (torch.distributions.Normal(mean, log_std.exp()).log_prob(u) - torch.log(1 - a**2)).sum(-1)
    assert torch.allclose(log_pi, expected, atol=2e-3)
    assert torch.allclose(mean_a, torch.tanh(mean))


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


def _batch(n, b, obs_dim, m, **values):
    """A (n, B, ...) batch of HERO transitions, zeros except ``values``."""
    od = m * 4
    t = {"obs": torch.zeros(n, b, obs_dim), "option": torch.zeros(n, b, dtype=torch.long), "others": torch.zeros(n, b, od),
         "ret": torch.zeros(n, b), "next_obs": torch.zeros(n, b, obs_dim), "next_others": torch.zeros(n, b, od),
         "k": torch.ones(n, b), "done": torch.zeros(n, b)}
    t.update({k: torch.as_tensor(v) for k, v in values.items()})
    return t


def test_critic_target_bootstraps_with_gamma_to_the_k_and_stops_at_termination():
    cfg = HeroConfig(gamma=0.5, lr=0.0, critic_lr=0.0, actor_lr=0.0)
    hero = Hero(["a"], obs_dim=3, cfg=cfg, seed=0)
    for p in hero.critic_target.parameters():
        torch.nn.init.zeros_(p)
    hero.critic_target.net[-1].bias.data[:] = 8.0  # Q'(s', ·) = 8 everywhere -> V(s') = 8
    captured = {}
    real = hero.critic.forward

    def spy(obs, others):
        q = real(obs, others)
        captured.setdefault("q", q)
        return q

    hero.critic.forward = spy
    batch = _batch(1, 3, 3, 0, ret=[[1.0, 1.0, 1.0]], k=[[1.0, 3.0, 3.0]], done=[[0.0, 0.0, 1.0]], option=[[0, 1, 2]])
    out = hero.learn(batch, None)
    q = captured["q"][0].gather(-1, torch.tensor([[0], [1], [2]])).squeeze(-1).detach()
    y = torch.tensor([1 + 0.5 * 8, 1 + 0.125 * 8, 1.0])
    assert out["critic_loss"] == pytest.approx(((q - y) ** 2).mean().item(), rel=1e-6)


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
        for agent in "abc":  # updates start once every agent holds transitions
            hero.store_opponents(agent, o, scripted(o))
            hero.store(agent, {"obs": o, "option": 0, "others": np.zeros(8, np.float32), "ret": 0.0,
                               "next_obs": o, "k": 1, "done": 0.0, "next_joint": np.full(3, -1),
                               "last_joint": np.full(3, -1)})
    for _ in range(300):
        stats = hero.update()
    test = rng.normal(size=(500, 12)).astype(np.float32)
    probs = hero.opp_probs(torch.as_tensor(np.stack([test] * 3))).detach().numpy()[0]
    acc = (probs.argmax(-1) == np.stack([scripted(o) for o in test])).mean()
    assert acc >= 0.9 and stats["opp_acc"] >= 0.9


def test_actor_sees_the_opponent_models_predictions_and_no_true_options():
    torch.manual_seed(0)
    hero = Hero(["a", "b", "c"], obs_dim=4, cfg=HeroConfig(), seed=0)
    obs = torch.randn(3, 5, 4)
    seen = {}
    real = hero.actor.forward

    def spy(x):
        seen["x"] = x.clone()
        return real(x)

    hero.actor.forward = spy
    hero.policy(obs)
    assert seen["x"].shape == (3, 5, 4 + 2 * 4)  # its own observation and the predictions: no slot for true options
    assert torch.equal(seen["x"][..., :4], obs)
    assert torch.allclose(seen["x"][..., 4:], hero.opp_probs(obs).flatten(2))
    with torch.no_grad():  # change the opponent model: the actor's input follows it
        hero.opp[-1].bias.add_(torch.randn_like(hero.opp[-1].bias) * 3)
    hero.policy(obs)
    assert torch.allclose(seen["x"][..., 4:], hero.opp_probs(obs).flatten(2))
    ablation = Hero(["a", "b", "c"], obs_dim=4, cfg=HeroConfig(opponent_model=False), seed=0)
    ablation.actor.forward = spy
    ablation.policy(obs)
    assert torch.equal(seen["x"][..., 4:], torch.zeros(3, 5, 8))  # hero-noom: no predictions at all


def test_the_paper_target_is_one_critic_call_per_sample_on_the_models_probabilities(monkeypatch):
    """target="probabilities": V(s') = Σ_o' π(o'|s') Q'(s', o', π̂(s')), the critic called once on
    (n, B) rows whatever the number of robots; "expectation" enumerates the 4^(N-1) joint options."""
    torch.manual_seed(0)
    for n in (3, 5):
        hero = Hero([f"x{i}" for i in range(n)], obs_dim=6, cfg=HeroConfig(), seed=0)
        t = {"next_obs": torch.randn(n, 9, 6)}
        rows = []
        real = hero.critic_target.forward
        monkeypatch.setattr(hero.critic_target, "forward", lambda o, x, rows=rows, real=real: rows.append(o.shape[:2]) or real(o, x))
        monkeypatch.setattr(hero.critic_target, "expected", lambda *a: pytest.fail("enumerated the joint options"))
        v = hero.next_value(t)
        p = hero.opp_probs(t["next_obs"])
        want = (hero.policy(t["next_obs"], p) * real(t["next_obs"], p.flatten(2))).sum(-1)
        assert rows == [(n, 9)] and torch.allclose(v, want)
        monkeypatch.undo()
        hero.cfg.target = "expectation"
        assert torch.allclose(hero.next_value(t), expected_next_value_all(hero.critic_target, hero.policy(t["next_obs"], p),
                                                                          p, t["next_obs"]), atol=1e-5)
    with pytest.raises(ValueError, match="target must be"):
        HeroConfig(target="sample")


def test_the_critics_shortcuts_equal_evaluating_every_joint_option():
    """forward_combos (the first layer split) and expected (the last layer after the mixture)
    give what the plain critic gives on every joint option of the others."""
    torch.manual_seed(0)
    hero = Hero(["a", "b", "c"], obs_dim=6, cfg=HeroConfig(), seed=0)
    critic = hero.critic
    obs = torch.randn(3, 7, 6)
    combos = torch.tensor([[i, j] for i in range(4) for j in range(4)])
    others = torch.nn.functional.one_hot(combos, 4).float().reshape(16, 8)
    plain = torch.stack([critic(obs, others[c].expand(3, 7, 8)) for c in range(16)], 2)  # (n, B, C, A)
    assert torch.allclose(critic.forward_combos(obs, others), plain, atol=1e-5)
    weights = torch.softmax(torch.randn(3, 7, 16), -1)
    assert torch.allclose(critic.expected(obs, others, weights), (weights[..., None] * plain).sum(2), atol=1e-5)
    # and the batched expectation is the generic one, agent by agent
    pi, opp = torch.softmax(torch.randn(3, 7, 4), -1), torch.softmax(torch.randn(3, 7, 2, 4), -1)
    v = expected_next_value_all(critic, pi, opp, obs)
    for i in range(3):
        def q_i(o, oth, i=i):
            return critic(o[None].expand(3, -1, -1), oth[None].expand(3, -1, -1))[i]

        assert torch.allclose(v[i], expected_next_value(q_i, pi[i], opp[i], obs[i]), atol=1e-5)


class _OneAgentHero:
    """HERO's update for one agent with plain nn.Linear networks, as the paper writes it: the
    reference the batched learner must reproduce."""

    def __init__(self, hero: Hero, i: int):
        from hero_sumo.learn.networks import member_state, mlp

        cfg, m = hero.cfg, hero.m
        self.cfg, self.m = cfg, m
        d = hero.critic.obs_dim
        h, od = cfg.hidden, m * 4
        self.opp = mlp([d, h, h, od])
        self.actor = mlp([d + od, h, h, 4])
        self.critic = mlp([d + od, h, h, 4])
        self.critic_t = mlp([d + od, h, h, 4])
        self.opp.load_state_dict(member_state(hero.opp, i))
        self.actor.load_state_dict(member_state(hero.actor, i))
        self.critic.load_state_dict(member_state(hero.critic.net, i))
        self.critic_t.load_state_dict(member_state(hero.critic_target.net, i))
        self.opt = {"opp": torch.optim.Adam(self.opp.parameters(), lr=cfg.lr),
                    "critic": torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr),
                    "actor": torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)}

    def probs(self, obs):
        return torch.softmax(self.opp(obs).reshape(len(obs), self.m, 4), -1)

    def policy(self, obs):
        return torch.softmax(self.actor(torch.cat([obs, self.probs(obs).detach().flatten(1)], -1)), -1)

    def step(self, name, net, loss):
        self.opt[name].zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), self.cfg.grad_clip)
        self.opt[name].step()

    def update(self, t, o):
        import itertools

        cfg = self.cfg
        logp = torch.log_softmax(self.opp(o["obs"]).reshape(-1, self.m, 4), -1)
        nll = -logp.gather(-1, o["others_idx"][..., None]).squeeze(-1).mean()
        self.step("opp", self.opp, nll - cfg.opp_entropy * (-(logp.exp() * logp).sum(-1).mean()))
        with torch.no_grad():
            pi_next, p = self.policy(t["next_obs"]), self.probs(t["next_obs"])
            if cfg.target == "probabilities":  # the paper's: the model's probabilities are Q's input for o_-i
                v = (pi_next * self.critic_t(torch.cat([t["next_obs"], p.flatten(1)], -1))).sum(-1)
            else:
                v = torch.zeros(len(pi_next))
                for combo in itertools.product(range(4), repeat=self.m):  # the expectation, joint option by joint option
                    w = torch.stack([p[:, j, c] for j, c in enumerate(combo)], 1).prod(1)
                    oth = torch.nn.functional.one_hot(torch.tensor(combo), 4).float().flatten().expand(len(w), -1)
                    v += w * (pi_next * self.critic_t(torch.cat([t["next_obs"], oth], -1))).sum(-1)
            y = t["ret"] + cfg.gamma ** t["k"] * (1 - t["done"]) * v
        q_all = self.critic(torch.cat([t["obs"], t["others"]], -1))
        critic_loss = ((q_all.gather(-1, t["option"][:, None]).squeeze(-1) - y) ** 2).mean()
        self.step("critic", self.critic, critic_loss)
        pi = self.policy(t["obs"])
        entropy = -(pi * torch.log(pi + 1e-8)).sum(-1).mean()
        actor_loss = -(pi * q_all.detach()).sum(-1).mean() - cfg.entropy_coef * entropy
        self.step("actor", self.actor, actor_loss)
        return {"opp_loss": nll.item(), "critic_loss": critic_loss.item(), "actor_loss": actor_loss.item()}


@pytest.mark.parametrize("target", ["probabilities", "expectation"])
def test_batched_update_gives_the_losses_and_weights_of_separate_agents(target):
    from hero_sumo.learn.networks import member_state

    torch.manual_seed(0)
    n, b, d = 3, 64, 7
    hero = Hero([f"x{i}" for i in range(n)], obs_dim=d, cfg=HeroConfig(grad_clip=0.05, target=target), seed=0)  # clipping active
    rng = np.random.default_rng(1)
    t = _batch(n, b, d, n - 1, obs=rng.normal(size=(n, b, d)).astype(np.float32),
               next_obs=rng.normal(size=(n, b, d)).astype(np.float32), ret=rng.normal(size=(n, b)).astype(np.float32),
               k=rng.integers(1, 5, (n, b)).astype(np.float32), done=(rng.random((n, b)) < 0.2).astype(np.float32),
               option=rng.integers(0, 4, (n, b)),
               others=np.eye(4, dtype=np.float32)[rng.integers(0, 4, (n, b, n - 1))].reshape(n, b, -1))
    o = {"obs": torch.as_tensor(rng.normal(size=(n, b, d)).astype(np.float32)),
         "others_idx": torch.as_tensor(rng.integers(0, 4, (n, b, n - 1)))}
    refs = [_OneAgentHero(hero, i) for i in range(n)]
    for _ in range(3):  # a few updates, so that Adam's moments and the clipping matter
        got = hero.learn(t, o)
        want = [r.update({k: v[i] for k, v in t.items()}, {k: v[i] for k, v in o.items()}) for i, r in enumerate(refs)]
        for key in ("opp_loss", "critic_loss", "actor_loss"):
            assert got[key] == pytest.approx(np.mean([w[key] for w in want]), rel=1e-4, abs=1e-5)
    for i, r in enumerate(refs):
        for net, ref in ((hero.opp, r.opp), (hero.actor, r.actor), (hero.critic.net, r.critic)):
            for k, v in member_state(net, i).items():
                assert torch.allclose(v, ref.state_dict()[k], atol=1e-5), (i, k)


def test_member_adam_is_a_separate_adam_per_member_started_when_it_first_learns():
    """Member 1 is inactive for the first two steps: it must then follow a torch Adam started at step 3;
    a state saved and loaded mid-way continues exactly."""
    from hero_sumo.learn.networks import BatchedLinear, MemberAdam

    torch.manual_seed(0)
    layer = BatchedLinear(2, 5, 3)
    refs = [torch.nn.Linear(5, 3) for _ in range(2)]
    for i, r in enumerate(refs):
        r.weight.data, r.bias.data = layer.weight.data[i].T.clone(), layer.bias.data[i, 0].clone()
    opt = MemberAdam(layer.parameters(), lr=0.01)
    ref_opts = [torch.optim.Adam(r.parameters(), lr=0.01) for r in refs]
    x = torch.randn(2, 16, 5)
    for step in range(6):
        active = torch.tensor([True, step >= 2])
        opt.zero_grad(set_to_none=True)
        (layer(x) ** 2).sum().backward()
        opt.step(active)
        for i, (r, ro) in enumerate(zip(refs, ref_opts, strict=True)):
            if active[i]:
                ro.zero_grad(set_to_none=True)
                (r(x[i]) ** 2).sum().backward()
                ro.step()
        if step == 3:  # a checkpoint round trip: the moments continue from what was saved
            state = copy.deepcopy(opt.state_dict())
            opt = MemberAdam(layer.parameters(), lr=0.01)
            opt.load_state_dict(state)
    for i, r in enumerate(refs):
        assert torch.allclose(layer.weight.data[i].T, r.weight.data, atol=1e-6)
        assert torch.allclose(layer.bias.data[i, 0], r.bias.data, atol=1e-6)
    assert opt.state[layer.weight]["step"].tolist() == [6.0, 4.0]


def test_coma_baseline_is_the_expectation_over_the_policy():
    from hero_sumo.learn.algos.coma import counterfactual_baseline

    q_all = torch.tensor([[1.0, 2.0, 3.0, 4.0], [10.0, 0.0, 0.0, -10.0]])
    pi = torch.tensor([[0.1, 0.2, 0.3, 0.4], [0.5, 0.0, 0.0, 0.5]])
    assert counterfactual_baseline(q_all, pi).tolist() == pytest.approx([3.0, 0.0])


def test_straight_through_gumbel_gives_one_hots_forward_and_gradients_back():
    from hero_sumo.learn.algos.maddpg import gumbel_softmax_st

    torch.manual_seed(0)
    logits = torch.zeros(64, 4, requires_grad=True)
    sample = gumbel_softmax_st(logits)
    assert torch.all(sample.sum(-1) == 1) and set(sample.unique().tolist()) == {0.0, 1.0}
    (sample * torch.arange(4.0)).sum().backward()
    # straight through: the gradient is a softmax's, s_j (v_j - s.v) for the soft sample s: every row sums
    # to zero, pushes up the most valued option and down the least (a hard argmax would pass nothing back)
    g = logits.grad
    assert torch.allclose(g.sum(-1), torch.zeros(64), atol=1e-6)
    assert torch.all(g[:, 3] > 0) and torch.all(g[:, 0] < 0)


def test_maac_attention_shapes_and_shared_gradient_scaling():
    from hero_sumo.learn.algos.maac import AttentionCritic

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
    from hero_sumo.learn.algos.maac import MAAC, MAACConfig

    cfg = MAACConfig(batch_size=4, learning_starts=1, gamma=0.5, reward_scale=10.0, critic_lr=0.0, pi_lr=0.0)
    m = MAAC(["a", "b"], obs_dim=3, cfg=cfg, seed=0)
    for p in m.critic_t.parameters():
        torch.nn.init.zeros_(p)
    m.critic_t.q[-1].bias.data[:] = 6.0  # Q' = 6 for every option of every agent
    for p in m.policies_t.parameters():
        torch.nn.init.zeros_(p)  # uniform target policies: log π' = log 1/4
    for agent, done in (("a", 0.0), ("b", 1.0)):
        for _ in range(4):
            m.buffer.add(agent, all_obs=np.zeros(6, np.float32), joint=np.array([0, 1]), option=0, ret=2.0,
                         all_next_obs=np.zeros(6, np.float32), k=2.0, done=done, next_joint=np.zeros(2, np.int64),
                         next_running=np.zeros(2, np.float32))
    y = m.target(m.buffer.sample(4, m.rng))
    expected = 2.0 + 0.25 * (6.0 - np.log(0.25) / 10.0)
    assert y[0].tolist() == pytest.approx([expected] * 4, rel=1e-5)
    assert y[1].tolist() == pytest.approx([2.0] * 4)  # termination: the reward alone, unscaled
    # the update's critic loss is the squared error against that target (all transitions alike here)
    b = m.buffer.sample(4, m.rng)
    obs, acts = b["all_obs"].reshape(2, 4, 2, 3), m.onehot(b["joint"])
    with torch.no_grad():
        q = m.critic.own(obs, acts).gather(-1, b["option"][..., None]).squeeze(-1)
    want = ((q - m.target(b)) ** 2).mean(1).mean().item()
    assert m.update()["critic_loss"] == pytest.approx(want, rel=1e-5) and want > 1.0


def test_greedy_skills_in_numpy_are_the_torch_policy():
    from hero_sumo.learn.skills import EXTRAS, GreedySkillsNumpy

    torch.manual_seed(0)
    agent = SkillAgent(SACConfig())
    rng = np.random.default_rng(0)
    imgs = rng.integers(0, 256, (5, 1, 32, 32)).astype(np.uint8)
    extras = rng.normal(size=(5, EXTRAS)).astype(np.float32)
    np.testing.assert_allclose(GreedySkillsNumpy(agent)(imgs, extras), agent.act(imgs, extras, deterministic=True),
                               atol=1e-5)


# -- the SMDP discount, the baselines' schedules and targets (the comparison's fairness) -----------


def test_smdp_return_and_k_count_elapsed_control_steps_in_option_durations():
    acc = SMDPAccumulator(gamma=0.9, steps_per_option=5)
    acc.begin(np.zeros(3, np.float32), 3, np.zeros(8, np.float32))
    acc.add([1.0] * 5)  # the first decision of the joint process: 5 control steps
    acc.add([2.0, 2.0])  # a partner decided after 2 more
    tr = acc.close(np.ones(3, np.float32), terminated=False)
    assert tr["ret"] == pytest.approx(sum(0.9 ** (j / 5) for j in range(5)) + 2.0 * (0.9**1.0 + 0.9**1.2))
    assert tr["k"] == pytest.approx(7 / 5)  # the bootstrap discounts by 1.4 option durations, γ^1.4


class _Recorder:
    """A learner that plays fixed options and keeps what the rollout hands it."""

    def __init__(self, plan, unit):
        self.plan, self.discount_unit, self.stored, self.last_logp = plan, unit, [], {}
        self.cfg = HeroConfig(gamma=0.9)

    def featurize(self, obs):
        return np.concatenate([obs["speed"], obs["lane"]]).astype(np.float32)

    def act(self, flat, deciding, explore):
        return {a: self.plan[a] for a in deciding}

    def store(self, agent, tr):
        self.stored.append((agent, tr))

    def store_opponents(self, *args):
        pass

    def update(self):
        return {}

    def end_episode(self):
        pass


@pytest.mark.parametrize("unit", ["option_duration", "decision"])
def test_rollout_discounts_by_elapsed_control_steps_whoever_decides(unit):
    """learner_0 changes lane (a long option) while its partners decide every 5 steps: in option
    durations its k is its lane change's steps / 5; per decision it is the joint process's count."""
    import hero_sumo
    from hero_sumo.learn.run.rollout import run_episode

    env = hero_sumo.parallel_env("scenarios/merge.sumocfg", level="option", seed=0, time_limit=6.0)
    rec = _Recorder({"learner_0": 3, "learner_1": 0, "learner_2": 0}, unit)
    episode, _ = run_episode(env, rec, seed=0, explore=False, train=True)
    env.close()
    steps = episode["length"] * 1.0
    for agent in ("learner_0", "learner_1", "learner_2"):
        ks = [tr["k"] for a, tr in rec.stored if a == agent]
        if unit == "option_duration":
            assert sum(ks) * 5 == pytest.approx(steps)  # every control step counted once, in fifths
        else:
            assert all(k == int(k) and k >= 1 for k in ks)  # whole decisions of the joint process
    lane_change = [tr for a, tr in rec.stored if a == "learner_0" and tr["option"] == 3][0]
    partner = [tr for a, tr in rec.stored if a == "learner_1"]
    if unit == "option_duration":
        assert lane_change["k"] > 1.0 and all(tr["k"] == pytest.approx(1.0) for tr in partner[:-1])
    else:  # the lane change spans several of the partners' 5-step decisions
        assert lane_change["k"] >= 2 and all(tr["k"] == 1 for tr in partner[:-1])


def test_the_ablations_target_sees_the_others_options_as_last_seen_even_when_they_decide_at_s_prime():
    """learner_1 and learner_2 decide together every 5 steps: at the end of learner_1's option,
    learner_2 decides too, so no option of its runs on (next_joint -1, what centralised targets
    use), but it was last seen on option 0 (last_joint), which is what HERO's ablation target uses."""
    import hero_sumo
    from hero_sumo.learn.run.rollout import run_episode

    env = hero_sumo.parallel_env("scenarios/merge.sumocfg", level="option", seed=0, time_limit=6.0)
    rec = _Recorder({"learner_0": 3, "learner_1": 0, "learner_2": 1}, "option_duration")
    run_episode(env, rec, seed=0, explore=False, train=True)
    env.close()
    partner = [tr for a, tr in rec.stored if a == "learner_1"]
    assert len(partner) >= 3
    for tr in partner:
        assert tr["last_joint"].tolist() == [3, 0, 1]  # every option as last seen, the ended ones too
        assert tr["next_joint"][2] == -1  # learner_2 decides at the same s' as learner_1
    hero = Hero(["learner_0", "learner_1", "learner_2"], obs_dim=4, cfg=HeroConfig(), seed=0)
    tr = partner[0]
    hero.store("learner_1", {**tr, "obs": np.zeros(4, np.float32), "next_obs": np.zeros(4, np.float32)})
    stored = hero.buffer.data["next_others"][hero.buffer.index["learner_1"], 0]
    assert stored.tolist() == onehots([3, 1], 2).tolist()  # learner_0's running lane change, learner_2's ended option
    running = Hero(["learner_0", "learner_1", "learner_2"], obs_dim=4, cfg=HeroConfig(others_at_next="running"), seed=0)
    running.store("learner_1", {**tr, "obs": np.zeros(4, np.float32), "next_obs": np.zeros(4, np.float32)})
    stored = running.buffer.data["next_others"][running.buffer.index["learner_1"], 0]
    assert stored.tolist() == onehots([3, -1], 2).tolist()  # the variant: learner_2 decides at s', no option
    with pytest.raises(ValueError, match="others_at_next"):
        Hero(["a", "b"], obs_dim=4, cfg=HeroConfig(others_at_next="stale"), seed=0)


def test_idqn_epsilon_reaches_its_floor_within_the_run_and_is_logged():
    from hero_sumo.learn.algos.idqn import IDQN, IDQNConfig

    q = IDQN(["a", "b"], obs_dim=3, cfg=IDQNConfig(eps_decay_fraction=0.5, learning_starts=1, batch_size=2), seed=0)
    q.budget_episodes = 600
    assert q.epsilon == pytest.approx(1.0)
    for _ in range(150):
        q.end_episode()
    assert q.epsilon == pytest.approx(1.0 - 0.95 * 0.5)
    for _ in range(150):
        q.end_episode()
    assert q.epsilon == pytest.approx(0.05)  # the floor at half the budget, and kept after
    for _ in range(300):
        q.end_episode()
    assert q.epsilon == pytest.approx(0.05)
    for a in ("a", "b"):
        for _ in range(2):
            q.buffer.add(a, obs=np.zeros(3, np.float32), option=0, ret=0.0, next_obs=np.zeros(3, np.float32), k=1.0, done=0.0)
    assert q.update()["epsilon"] == pytest.approx(0.05)  # in every update's row of metrics.csv


def _centralised_batch(n, b, d, next_joint, next_running):
    """A batch as AgentReplay returns it (a deciding agent's next_joint slot is stored as 0)."""
    rng = np.random.default_rng(0)
    return {"all_obs": torch.as_tensor(rng.normal(size=(n, b, n * d)).astype(np.float32)),
            "all_next_obs": torch.as_tensor(rng.normal(size=(n, b, n * d)).astype(np.float32)),
            "joint": torch.zeros(n, b, n, dtype=torch.long), "option": torch.zeros(n, b, dtype=torch.long),
            "ret": torch.zeros(n, b), "k": torch.ones(n, b), "done": torch.zeros(n, b),
            "next_joint": torch.as_tensor(next_joint).expand(n, b, n).clone(),
            "next_running": torch.as_tensor(next_running, dtype=torch.float32).expand(n, b, n).clone()}


def test_maddpg_target_keeps_the_options_that_still_run():
    from hero_sumo.learn.algos.maddpg import MADDPG, MADDPGConfig

    n, b, d = 3, 16, 4
    m = MADDPG(["a", "b", "c"], obs_dim=d, cfg=MADDPGConfig(batch_size=b, learning_starts=1), seed=0)
    batch = _centralised_batch(n, b, d, next_joint=[0, 3, 0], next_running=[0.0, 1.0, 0.0])  # b still runs option 3
    m.buffer.sample = lambda *args, **kw: batch
    m.buffer.size[:] = b  # every agent holds enough to learn
    seen = []
    real = m.critics_t.forward
    m.critics_t.forward = lambda x: (seen.append(x.detach().clone()), real(x))[1]
    m.update()
    acts = seen[0][..., n * d:].reshape(n, b, n, 4)
    assert torch.equal(acts[:, :, 1].argmax(-1), torch.full((n, b), 3))  # the running option, in every agent's target
    assert (acts.sum(-1) == 1).all()  # and one-hot options for the deciding ones


def test_maac_target_keeps_the_options_that_still_run():
    from hero_sumo.learn.algos.maac import MAAC, MAACConfig

    n, b, d = 3, 16, 4
    m = MAAC(["a", "b", "c"], obs_dim=d, cfg=MAACConfig(batch_size=b, learning_starts=1), seed=0)
    batch = _centralised_batch(n, b, d, next_joint=[0, 0, 2], next_running=[0.0, 0.0, 1.0])  # c still runs option 2
    seen = []
    real = m.critic_t.own
    m.critic_t.own = lambda obs, acts: (seen.append(acts.clone()), real(obs, acts))[1]
    for _ in range(5):  # the deciding agents sample anew each time; the running one never changes
        m.target(batch)
    for acts in seen:
        assert torch.equal(acts[:, :, 2].argmax(-1), torch.full((n, b), 2))
    assert len({tuple(acts[:, :, 0].argmax(-1).flatten().tolist()) for acts in seen}) > 1


def _fit_critic_on_the_others_view(critic_obs: str, updates: int = 300) -> float:
    """Two robots; the return of robot 0's option is the sign that only robot 1's view carries
    (robot 0's own view is noise). The last critic loss of robot 0 after ``updates`` updates."""
    gen = torch.Generator().manual_seed(0)
    hero = Hero(["a", "b"], obs_dim=2, cfg=HeroConfig(critic_obs=critic_obs, critic_lr=1e-2, actor_lr=0.0, lr=0.0), seed=0)
    loss = float("nan")
    for _ in range(updates):
        own = torch.randn(2, 64, 2, generator=gen)
        sign = torch.randint(0, 2, (64,), generator=gen).float() * 2 - 1
        views = own.clone()
        views[1, :, 0] = sign  # robot 1 sees the sign; robot 0 does not
        joint = torch.cat([views[0], views[1]], -1)  # every robot's view, in agent order, for both rows
        t = _batch(2, 64, 2, 1, obs=views, next_obs=views, ret=sign.expand(2, 64), done=torch.ones(2, 64),
                   all_obs=joint.expand(2, 64, 4), all_next_obs=joint.expand(2, 64, 4))
        loss = hero.learn(t, None, active=torch.tensor([True, False]))["critic_loss"]
    return loss


def test_the_central_critic_variant_sees_every_robots_view_and_the_actor_only_its_own():
    """hero-central (critic_obs="all"): Q_i(s_1..s_N, o_i, o_-i), the actor and the opponent model
    on s_h^i. A return that only another robot's view predicts is learned by it, not by the
    paper's critic on s_h^i alone (whose best is the return's variance, 1)."""
    central, own = _fit_critic_on_the_others_view("all"), _fit_critic_on_the_others_view("own")
    assert central < 0.1 and own > 0.7
    hero = Hero(["a", "b", "c"], obs_dim=5, cfg=HeroConfig(critic_obs="all"), seed=0)
    assert hero.critic.net[0].weight.shape[1] == 3 * 5 + 2 * 4  # every view + the others' options
    assert hero.actor[0].weight.shape[1] == 5 + 2 * 4 and "all_obs" in hero.buffer.data
    from hero_sumo.learn.registry import ALGOS

    assert ALGOS["hero-central"].fixed == {"critic_obs": "all"}
    with pytest.raises(ValueError, match="critic_obs must be"):
        HeroConfig(critic_obs="joint")


def test_the_shared_variant_is_one_hero_learner_on_every_robots_transitions():
    """hero-shared: one actor, critic and opponent model for every robot. An update on the robots'
    (n, B) batches is the paper's one-agent update on their B·n transitions pooled (without the id
    input), the robots that do not learn yet leaving no trace; with the id, robot i's network is the
    shared one on [s, e_i], which member_state gives as a plain MLP (the export's form)."""
    from hero_sumo.learn.networks import SharedMLP, member_state, mlp

    n, b, d = 3, 32, 6
    rng = np.random.default_rng(2)
    hero = Hero([f"x{i}" for i in range(n)], obs_dim=d, cfg=HeroConfig(share="robots", agent_id=False, grad_clip=0.05), seed=0)
    assert all(p.shape[0] == 1 for p in hero.actor.parameters())  # one member: one network
    t = _batch(n, b, d, n - 1, obs=rng.normal(size=(n, b, d)).astype(np.float32),
               next_obs=rng.normal(size=(n, b, d)).astype(np.float32), ret=rng.normal(size=(n, b)).astype(np.float32),
               done=(rng.random((n, b)) < 0.2).astype(np.float32), option=rng.integers(0, 4, (n, b)),
               others=np.eye(4, dtype=np.float32)[rng.integers(0, 4, (n, b, n - 1))].reshape(n, b, -1))
    o = {"obs": torch.as_tensor(rng.normal(size=(n, b, d)).astype(np.float32)),
         "others_idx": torch.as_tensor(rng.integers(0, 4, (n, b, n - 1)))}
    active = torch.tensor([True, False, True])  # robot 1 holds too few transitions: its rows must not count
    ref = _OneAgentHero(hero, 0)
    pooled = ({k: v[active].flatten(0, 1) for k, v in t.items()}, {k: v[active].flatten(0, 1) for k, v in o.items()})
    for _ in range(3):
        got = hero.learn(t, o, active=active)
        want = ref.update(*pooled)
        for key in ("opp_loss", "critic_loss", "actor_loss"):
            assert got[key] == pytest.approx(want[key], rel=1e-4, abs=1e-5)
    for net, r in ((hero.opp, ref.opp), (hero.actor, ref.actor), (hero.critic.net, ref.critic)):
        for k, v in member_state(net, 2).items():
            assert torch.allclose(v, r.state_dict()[k], atol=1e-4), k  # Adam at lr 0.01: summation order shows at 1e-5

    shared = SharedMLP(n, [d, 8, 4], agent_id=True)
    x = torch.randn(n, 5, d)
    for i in range(n):
        plain = mlp([d, 8, 4])
        plain.load_state_dict(member_state(shared, i))
        ids = torch.nn.functional.one_hot(torch.tensor(i), n).float().expand(5, n)
        assert torch.allclose(shared(x)[i], shared.net(torch.cat([x[i], ids], -1)[None])[0], atol=1e-6)
        assert torch.allclose(shared(x)[i], plain(x[i]), atol=1e-6)
    assert not torch.allclose(shared(x[:1].expand(n, -1, -1))[0], shared(x[:1].expand(n, -1, -1))[1])  # the id matters
    from hero_sumo.learn.registry import ALGOS

    assert ALGOS["hero-shared"].fixed == {"share": "robots"}
    with pytest.raises(ValueError, match="per-robot critics"):
        HeroConfig(share="robots", target="expectation")


def test_the_role_variant_trains_one_network_per_role_on_every_robots_rows_of_that_role():
    """hero-roles: member 0 the merger's networks, member 1 the partners'. A row goes through its
    role's network (the role one-hot is s_h's last two entries), its gradient reaches only that
    member, and an update in which no active robot holds a row of a role leaves that role's
    networks as they were; it needs the env's observe_role."""
    from hero_sumo.learn.networks import RoleMLP, batched_mlp
    from hero_sumo.learn.registry import ALGOS

    n, b, d = 3, 16, 6
    net = RoleMLP(n, [d, 8, 4], role_at=d - 2)
    x = torch.randn(n, b, d)
    x[..., -2:] = torch.nn.functional.one_hot(torch.randint(0, 2, (n, b)), 2).float()
    members = batched_mlp(2, [d, 8, 4])
    members.load_state_dict(net.net.state_dict())
    y = members(x.reshape(1, -1, d).expand(2, -1, -1)).reshape(2, n, b, 4)
    merger = x[..., -2] > 0
    assert torch.allclose(net(x), torch.where(merger[..., None], y[0], y[1]), atol=1e-6)

    rng = np.random.default_rng(3)
    hero = Hero([f"x{i}" for i in range(n)], obs_dim=d, cfg=HeroConfig(share="roles"), seed=0)
    obs = rng.normal(size=(n, b, d)).astype(np.float32)
    obs[..., -2:] = [0.0, 1.0]  # partners only: the merger's networks must not move
    t = _batch(n, b, d, n - 1, obs=obs, next_obs=obs, ret=rng.normal(size=(n, b)).astype(np.float32),
               option=rng.integers(0, 4, (n, b)))
    o = {"obs": torch.as_tensor(obs), "others_idx": torch.as_tensor(rng.integers(0, 4, (n, b, n - 1)))}
    before = {k: copy.deepcopy(m.state_dict()) for k, m in (("actor", hero.actor), ("critic", hero.critic), ("opp", hero.opp))}
    for _ in range(2):
        hero.learn(t, o)
    for k, m in (("actor", hero.actor), ("critic", hero.critic), ("opp", hero.opp)):
        for name, v in m.state_dict().items():
            assert torch.equal(v[0], before[k][name][0]), (k, name)  # the merger's member: untouched
            assert not torch.equal(v[1], before[k][name][1]), (k, name)  # the partners': trained
    assert ALGOS["hero-roles"].fixed == {"share": "roles"}
    with pytest.raises(ValueError, match="critic_obs='own'"):
        HeroConfig(share="roles", critic_obs="all")
    from hero_sumo.learn.run.config import TrainConfig

    with pytest.raises(ValueError, match="observe_role=true"):
        TrainConfig(scenario="merge", algo="hero-roles")
    assert TrainConfig(scenario="merge", algo="hero-roles", env={"observe_role": True}).algo == "hero-roles"


@pytest.mark.parametrize("share", [False, True], ids=["an-actor-per-robot", "shared"])
def test_mappo_stores_the_policys_own_log_probability_so_the_ratio_starts_at_one(share):
    """Under the exploration floor the option is drawn from (1 - ε) π + ε / 4, but the PPO ratio
    divides by π itself: before the update's first step it is 1 for every stored option, the ones
    the floor drew included (otherwise they are clipped from the first step)."""
    from hero_sumo.learn.algos.mappo import MAPPO, MAPPOConfig

    learner = MAPPO(["a", "b"], 6, MAPPOConfig(share_actor=share, lidar_sectors=0), seed=0)
    learner.option_floor = 0.9  # nearly every option drawn uniformly
    obs = {"a": np.ones(6, np.float32), "b": np.zeros(6, np.float32)}
    for _ in range(20):
        out = learner.act(obs, ["a", "b"], explore=True)
        for k, a in enumerate(["a", "b"]):
            with torch.no_grad():
                logits = learner._logits(torch.as_tensor(obs[a])[None], torch.tensor([k]))
            assert learner.last_logp[a] == pytest.approx(float(torch.log_softmax(logits, -1)[0, out[a]]), abs=1e-6)


def test_an_actor_per_robot_learns_from_its_own_robots_rows_alone():
    from hero_sumo.learn.networks import AgentMLPs

    nets = AgentMLPs(3, [4, 8, 2])
    x, idx = torch.randn(10, 4), torch.tensor([0, 2, 0, 2, 0, 2, 0, 2, 0, 2])
    nets(x, idx).sum().backward()
    assert nets.nets[1][0].weight.grad is None  # robot 1 had no rows: its network is untouched
    assert nets.nets[0][0].weight.grad.abs().sum() > 0 and nets.nets[2][0].weight.grad.abs().sum() > 0
    for i in (0, 2):
        assert torch.allclose(nets(x, idx)[idx == i], nets.nets[i](x[idx == i]))
