"""MAAC (Iqbal & Sha 2019): soft actor-critic with a shared attention critic.

For agent i the critic encodes its own observation e_i = f_i(s_i) and every other agent's
observation and option e_j = g_j(s_j, o_j); each head h (shared by all agents) forms a query from
e_i and keys/values from the e_j, with scaled dot-product attention
    x_i^h = Σ_j softmax_j(W_q^h e_i · W_k^h e_j / √d) · LeakyReLU(W_v^h e_j),
and Q_i(s, ·, o_-i) = q_i([e_i, x_i^1..x_i^H]) over its own options. The shared attention
parameters' gradients are scaled by 1/N (they receive one loss per agent). Soft discrete actors,
with the entropy weight α = 1 / reward_scale (the reference's "reward scale" scales the entropy
term, not the rewards):
  critic: y = R + γ^k (1 - d) (Q'_i(s', o'_i, o'_-i) - α log π'_i(o'_i|s'_i)),  o' ~ target policies
          for the agents that decide at s' (an option still running at s' is kept)
  actor:  L = E[log π(o|s) · (α log π(o|s) - (Q(s, o, o_-i) - Σ_a π(a|s) Q(s, a, o_-i))).detach()]
              + 1e-3 mean(logits²),   o ~ π_i and o_-i ~ the others' current policies
One update is one round of the reference's: a single critic step on the sum of every agent's loss
(agent i's on its own batch of SMDP transitions, since its options end on its own clock), then
one step of every policy. All agents' parts are evaluated at once (batched networks, the heads of
the attention as one tensor).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.heads import SoftmaxHead, plain_member
from hero_sumo.learn.networks import (
    BatchedLinear,
    MemberAdam,
    adam,
    batched_mlp,
    clip_grad_norm_per_member_,
    log_softmax,
    polyak_update,
    softmax,
)
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


@dataclass
class MAACConfig:
    buffer_size: int = 100_000  # paper (reference: 1e6)
    batch_size: int = 1024  # paper and reference
    critic_lr: float = 1e-3  # reference (paper: 0.01)
    pi_lr: float = 1e-3  # reference (paper: 0.01)
    gamma: float = 0.95  # paper and reference
    tau: float = 0.01  # paper (reference: 0.001)
    hidden: int = 32  # paper (reference: 128)
    heads: int = 4  # reference
    reward_scale: float = 100.0  # reference; the entropy weight α is 1 / reward_scale
    learning_starts: int = 256
    grad_clip: float = 10.0  # per agent (reference: 10 x n_agents for the critic)
    lidar_sectors: int = 36


def sample_categorical(logits: torch.Tensor) -> torch.Tensor:
    """One draw per row of softmax(logits) over the last dimension (inverse CDF of a uniform)."""
    cdf = softmax(logits).cumsum(-1)
    u = torch.rand(cdf.shape[:-1] + (1,), dtype=cdf.dtype)
    return (cdf < u).sum(-1).clamp(max=logits.shape[-1] - 1)


class AttentionCritic(nn.Module):
    """The attention critic of every agent at once. Per-agent parts (the encoders and the Q heads)
    are batched networks with one member per agent; the attention heads are shared."""

    def __init__(self, n: int, obs_dim: int, hidden: int, heads: int):
        super().__init__()
        assert hidden % heads == 0, "hidden must be a multiple of heads"
        self.n, self.heads, self.d = n, heads, hidden // heads
        self.state_enc = batched_mlp(n, [obs_dim, hidden])
        self.sa_enc = batched_mlp(n, [obs_dim + N_OPTIONS, hidden])
        self.key = nn.Parameter(torch.empty(heads, hidden, self.d))
        self.query = nn.Parameter(torch.empty(heads, hidden, self.d))
        self.value = BatchedLinear(heads, hidden, self.d)
        bound = 1.0 / hidden**0.5
        for p in (self.key, self.query):
            nn.init.uniform_(p, -bound, bound)
        self.q = batched_mlp(n, [2 * hidden, hidden, N_OPTIONS], activation=nn.LeakyReLU)
        self._attention: torch.Tensor | None = None

    def shared_parameters(self):
        return [self.key, self.query, *self.value.parameters()]

    def scale_shared_grads(self) -> None:
        """The attention heads get one loss per agent: scale their gradients by 1/N (MAAC)."""
        for p in self.shared_parameters():
            if p.grad is not None:
                p.grad.mul_(1.0 / self.n)

    def forward(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """obs (B, N, D), acts one-hot (B, N, A) -> Q (B, N, A) for every agent's own options."""
        n = self.n
        q = self.own(obs[None].expand(n, -1, -1, -1), acts[None].expand(n, -1, -1, -1))
        return q.transpose(0, 1)

    def own(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """Q_i on agent i's own batch, for all i at once: obs (N, R, N, D) and acts (N, R, N, A), the
        i-th block holding agent i's batch of joint observations and options -> (N, R, A)."""
        n, r = obs.shape[:2]
        i = torch.arange(n)
        h, d = self.heads, self.d
        s_enc = F.leaky_relu(self.state_enc(obs[i, :, i]))  # (N, R, H): agent i encodes its own view
        # encoder j sees agent j's observation and option in every block: W [s; o] = W_s s + W_o o,
        # so no joint tensor is built; rows ordered (R, N_i)
        enc, dim = self.sa_enc[0], obs.shape[-1]
        sa_enc = torch.baddbmm(enc.bias, obs.transpose(0, 2).reshape(n, r * n, dim), enc.weight[:, :dim])
        sa_enc = F.leaky_relu(sa_enc.baddbmm_(acts.transpose(0, 2).reshape(n, r * n, -1), enc.weight[:, dim:]))  # (N_j, R N_i, H)
        hid = sa_enc.shape[-1]
        # every head's projection as one matmul; rows (…, heads, d), so the heads concatenate for free
        q = (s_enc @ self.query.transpose(0, 1).reshape(hid, h * d)).reshape(n, r, h, d)  # (N_i, R, heads, d)
        k = (sa_enc @ self.key.transpose(0, 1).reshape(hid, h * d)).reshape(n, r, n, h, d)  # (N_j, R, N_i, heads, d)
        v = F.leaky_relu(torch.addmm(self.value.bias.reshape(1, h * d), sa_enc.reshape(-1, hid),
                                     self.value.weight.transpose(0, 1).reshape(hid, h * d))).reshape(n, r, n, h, d)
        logits = (q.transpose(0, 1)[None] * k).sum(-1) / math.sqrt(d)  # (N_j, R, N_i, heads)
        logits = logits.masked_fill(torch.eye(n, dtype=torch.bool)[:, None, :, None], float("-inf"))  # no self-attention
        e = (logits - logits.amax(0, keepdim=True)).exp()
        w = e / e.sum(0, keepdim=True)  # softmax over the other agents j
        self._attention = w.detach()
        x = (w[..., None] * v).sum(0)  # (R, N_i, heads, d)
        return self.q(torch.cat([s_enc, x.transpose(0, 1).reshape(n, r, h * d)], -1))

    @property
    def last_attention(self) -> torch.Tensor | None:
        """The attention of the last forward pass: (R, N_i, heads, N - 1), over the others j in order."""
        if self._attention is None:
            return None
        n = self.n
        others = ~torch.eye(n, dtype=torch.bool)  # (i, j)
        w = self._attention.permute(1, 2, 3, 0)  # (R, N_i, heads, N_j)
        return torch.stack([w[:, i, :, others[i]] for i in range(n)], 1)


class MAAC(Learner):
    name = "maac"
    policy_keys = ("policies",)
    config_class = MAACConfig
    centralised_critic = True
    tuning = Tuning(lr=("critic_lr", "pi_lr"), key="reward_scale", default=100.0, alternative=10.0)

    def greedy_head(self, i: int):
        h = self.cfg.hidden
        return SoftmaxHead(plain_member(self.policies, i, [self.obs_dim, h, h, N_OPTIONS])), "probabilities"

    def __init__(self, agents, obs_dim, cfg: MAACConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.critic = AttentionCritic(n, obs_dim, h, cfg.heads)
        self.critic_t = copy.deepcopy(self.critic).requires_grad_(False)
        self.policies = batched_mlp(n, [obs_dim, h, h, N_OPTIONS])
        self.policies_t = copy.deepcopy(self.policies).requires_grad_(False)
        self.critic_opt = adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.pi_opt = MemberAdam(self.policies.parameters(), lr=cfg.pi_lr)
        self._modules = {"critic": self.critic, "critic_t": self.critic_t, "policies": self.policies,
                        "policies_t": self.policies_t, "critic_opt": self.critic_opt, "pi_opt": self.pi_opt}
        self.buffer = self.central_buffer(cfg.buffer_size)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        if not deciding:
            return {}
        probs = softmax(self.policies(self.stacked(obs, deciding))[:, 0]).numpy()
        return self.sample_options({a: probs[self.agents.index(a)] for a in deciding}, explore)

    def _policy_logits(self, policies, obs: torch.Tensor) -> torch.Tensor:
        """Every agent j's policy on observation j of every batch: obs (n, B, N, D) -> logits (n, B, N, A)."""
        nb, b, n, d = obs.shape
        return policies(obs.permute(2, 0, 1, 3).reshape(n, nb * b, d)).reshape(n, nb, b, -1).permute(1, 2, 0, 3)

    @torch.no_grad()
    def target(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        """y = R + γ^k (1 - d) (Q'_i(s', o') - α log π'_i(o'_i | s'_i)) on agent i's batch, (n, B)."""
        c, n, d = self.cfg, self.n, self.obs_dim
        own = torch.arange(n)
        nxt = b["all_next_obs"].reshape(n, -1, n, d)
        logits_t = self._policy_logits(self.policies_t, nxt)  # (n, B, n, A)
        next_o = sample_categorical(logits_t)  # (n, B, n)
        next_o = torch.where(b["next_running"] > 0, b["next_joint"], next_o)  # a running option is kept
        mine_next = next_o[own, :, own]  # (n, B): agent i's next option in its batch
        q_next = self.critic_t.own(nxt, self.onehot(next_o)).gather(-1, mine_next[..., None]).squeeze(-1)
        logp_next = log_softmax(logits_t[own, :, own]).gather(-1, mine_next[..., None]).squeeze(-1)
        return b["ret"] + c.gamma ** b["k"] * (1 - b["done"]) * (q_next - logp_next / c.reward_scale)

    def update(self) -> dict[str, float]:
        """One round as in the reference: one critic step on the sum of the agents' losses (agent
        i's on its own batch), then every policy's step."""
        self.steps += 1
        c, n, d = self.cfg, self.n, self.obs_dim
        active = torch.from_numpy(self.buffer.size >= c.learning_starts)  # each agent's losses count once it holds enough
        if not active.any():
            return {}
        on = active.float()
        alpha = 1.0 / c.reward_scale
        b = self.buffer.sample(c.batch_size, self.rng)  # (n, B, ...): agent i's batch in row i
        bs = b["ret"].shape[1]
        obs = b["all_obs"].reshape(n, bs, n, d)
        own = torch.arange(n)
        acts = self.onehot(b["joint"])  # (n, B, n, A)
        y = self.target(b)
        q = self.critic.own(obs, acts).gather(-1, b["option"][..., None]).squeeze(-1)
        critic_loss = ((q - y) ** 2).mean(1)  # (n,)
        self.critic_opt.zero_grad(set_to_none=True)
        (critic_loss * on).sum().backward()
        self.critic.scale_shared_grads()
        torch.nn.utils.clip_grad_norm_(self.critic.parameters(), c.grad_clip * n)
        self.critic_opt.step()
        # soft actors with the attention critic's baseline; every agent's option drawn from its
        # current policy, as in the reference
        logits = self._policy_logits(self.policies, obs)  # (n, B, n, A)
        own_logits = logits[own, :, own]  # (n, B, A)
        pi = softmax(own_logits)
        with torch.no_grad():
            sampled = sample_categorical(logits.detach())  # (n, B, n)
            q_i = self.critic.own(obs, self.onehot(sampled))
            baseline = (pi * q_i).sum(-1)
            o = sampled[own, :, own]
            q_o = q_i.gather(-1, o[..., None]).squeeze(-1)
        logp = torch.log(pi.gather(-1, o[..., None]).squeeze(-1) + 1e-8)
        pol = (logp * (alpha * logp - (q_o - baseline)).detach()).mean(1)
        pol = pol + 1e-3 * (own_logits**2).mean((1, 2))
        self.pi_opt.zero_grad(set_to_none=True)
        (pol * on).sum().backward()
        clip_grad_norm_per_member_(self.policies.parameters(), 0.5)
        self.pi_opt.step(active)
        polyak_update(self.critic, self.critic_t, c.tau)
        polyak_update(self.policies, self.policies_t, c.tau, active)
        return {"critic_loss": critic_loss[active].mean().item(), "actor_loss": pol[active].mean().item()}
