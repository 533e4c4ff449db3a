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
  actor:  L = E[log π(o|s) · (α log π(o|s) - (Q(s, o, o_-i) - Σ_a π(a|s) Q(s, a, o_-i))).detach()]
              + 1e-3 mean(logits²),   o ~ π_i and o_-i ~ the others' current policies
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from ..options import N_OPTIONS
from .common import LearnerBase
from .hero import choose_option
from .networks import mlp, polyak_update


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


class AttentionCritic(nn.Module):
    def __init__(self, n: int, obs_dim: int, hidden: int, heads: int):
        super().__init__()
        assert hidden % heads == 0, "hidden must be a multiple of heads"
        self.n, self.heads, self.d = n, heads, hidden // heads
        self.state_enc = nn.ModuleList([nn.Sequential(nn.Linear(obs_dim, hidden), nn.LeakyReLU()) for _ in range(n)])
        self.sa_enc = nn.ModuleList([nn.Sequential(nn.Linear(obs_dim + N_OPTIONS, hidden), nn.LeakyReLU()) for _ in range(n)])
        self.key = nn.ModuleList([nn.Linear(hidden, self.d, bias=False) for _ in range(heads)])
        self.query = nn.ModuleList([nn.Linear(hidden, self.d, bias=False) for _ in range(heads)])
        self.value = nn.ModuleList([nn.Sequential(nn.Linear(hidden, self.d), nn.LeakyReLU()) for _ in range(heads)])
        self.q = nn.ModuleList([mlp([2 * hidden, hidden, N_OPTIONS], activation=nn.LeakyReLU) for _ in range(n)])
        self.last_attention: torch.Tensor | None = None

    def shared_parameters(self):
        return [p for m in (self.key, self.query, self.value) for p in m.parameters()]

    def scale_shared_grads(self) -> None:
        """The attention heads get one loss per agent: scale their gradients by 1/N (MAAC)."""
        for p in self.shared_parameters():
            if p.grad is not None:
                p.grad.mul_(1.0 / self.n)

    def forward(self, obs: torch.Tensor, acts: torch.Tensor) -> torch.Tensor:
        """obs (B, N, D), acts one-hot (B, N, A) -> Q (B, N, A) for every agent's own options."""
        s_enc = [self.state_enc[i](obs[:, i]) for i in range(self.n)]
        sa_enc = torch.stack([self.sa_enc[i](torch.cat([obs[:, i], acts[:, i]], -1)) for i in range(self.n)], 1)
        outs, attn_all = [], []
        for i in range(self.n):
            others = [j for j in range(self.n) if j != i]
            e_o = sa_enc[:, others]  # (B, N-1, H)
            heads, attns = [], []
            for h in range(self.heads):
                q = self.query[h](s_enc[i])  # (B, d)
                k = self.key[h](e_o)  # (B, N-1, d)
                v = self.value[h](e_o)
                w = F.softmax((k @ q[..., None]).squeeze(-1) / math.sqrt(self.d), -1)  # (B, N-1)
                heads.append((w[..., None] * v).sum(1))
                attns.append(w)
            attn_all.append(torch.stack(attns, 1))  # (B, heads, N-1)
            outs.append(self.q[i](torch.cat([s_enc[i], *heads], -1)))
        self.last_attention = torch.stack(attn_all, 1)  # (B, N, heads, N-1)
        return torch.stack(outs, 1)


class MAAC(LearnerBase):
    name = "maac"
    config_class = MAACConfig

    def __init__(self, agents, obs_dim, cfg: MAACConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.critic = AttentionCritic(n, obs_dim, h, cfg.heads)
        self.critic_t = copy.deepcopy(self.critic).requires_grad_(False)
        self.policies = nn.ModuleList([mlp([obs_dim, h, h, N_OPTIONS]) for _ in agents])
        self.policies_t = copy.deepcopy(self.policies).requires_grad_(False)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr)
        self.pi_opt = torch.optim.Adam(self.policies.parameters(), lr=cfg.pi_lr)
        self.modules = {"critic": self.critic, "critic_t": self.critic_t, "policies": self.policies,
                        "policies_t": self.policies_t, "critic_opt": self.critic_opt, "pi_opt": self.pi_opt}
        self.buffers = {a: self.central_buffer(cfg.buffer_size) for a in agents}

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        out = {}
        for a in deciding:
            p = F.softmax(self.policies[self.agents.index(a)](torch.as_tensor(obs[a])[None]), -1)[0].numpy()
            out[a] = choose_option(self.rng, p, explore)
        return out

    def update(self) -> dict[str, float]:
        self.steps += 1
        c, n, d = self.cfg, self.n, self.obs_dim
        alpha = 1.0 / c.reward_scale
        stats: dict[str, list[float]] = {}
        for i, a in enumerate(self.agents):
            if len(self.buffers[a]) < c.learning_starts:
                continue
            b = {k: torch.as_tensor(v) for k, v in self.buffers[a].sample(c.batch_size, self.rng).items()}
            obs, nxt = b["all_obs"].reshape(-1, n, d), b["all_next_obs"].reshape(-1, n, d)
            acts = self.onehot(b["joint"])
            with torch.no_grad():
                logits_t = torch.stack([self.policies_t[j](nxt[:, j]) for j in range(n)], 1)
                next_o = torch.distributions.Categorical(logits=logits_t).sample()  # (B, n)
                q_next = self.critic_t(nxt, self.onehot(next_o))[:, i].gather(-1, next_o[:, i:i + 1]).squeeze(-1)
                logp_next = F.log_softmax(logits_t[:, i], -1).gather(-1, next_o[:, i:i + 1]).squeeze(-1)
                y = b["ret"] + c.gamma ** b["k"] * (1 - b["done"]) * (q_next - alpha * logp_next)
            q_all = self.critic(obs, acts)[:, i]
            q = q_all.gather(-1, b["option"].long()[:, None]).squeeze(-1)
            critic_loss = F.mse_loss(q, y)
            self.critic_opt.zero_grad(set_to_none=True)
            critic_loss.backward()
            self.critic.scale_shared_grads()
            torch.nn.utils.clip_grad_norm_(self.critic.parameters(), c.grad_clip * n)
            self.critic_opt.step()
            # soft actor with the attention critic's baseline; every agent's option drawn from its
            # current policy, as in the reference
            logits = self.policies[i](obs[:, i])
            pi = F.softmax(logits, -1)
            with torch.no_grad():
                cur = torch.stack([logits.detach() if j == i else self.policies[j](obs[:, j]) for j in range(n)], 1)
                sampled = torch.distributions.Categorical(logits=cur).sample()  # (B, n)
            o = torch.distributions.Categorical(probs=pi.detach()).sample()
            sampled[:, i] = o
            joint = self.onehot(sampled)
            with torch.no_grad():
                q_i = self.critic(obs, joint)[:, i]
                baseline = (pi * q_i).sum(-1)
                q_o = q_i.gather(-1, o[:, None]).squeeze(-1)
            logp = torch.log(pi.gather(-1, o[:, None]).squeeze(-1) + 1e-8)
            pol_loss = (logp * (alpha * logp - (q_o - baseline)).detach()).mean() + 1e-3 * (logits**2).mean()
            self.pi_opt.zero_grad(set_to_none=True)
            pol_loss.backward()
            torch.nn.utils.clip_grad_norm_(self.policies[i].parameters(), 0.5)
            self.pi_opt.step()
            stats.setdefault("critic_loss", []).append(critic_loss.item())
            stats.setdefault("actor_loss", []).append(pol_loss.item())
        polyak_update(self.critic, self.critic_t, c.tau)
        polyak_update(self.policies, self.policies_t, c.tau)
        return {k: float(np.mean(v)) for k, v in stats.items()}
