"""MADDPG (Lowe et al. 2017) on discrete options: decentralised actors, one centralised critic per
agent Q_i(s_1..s_N, o_1..o_N), the straight-through Gumbel-softmax for the actors' options:

  critic: y = R + γ^k (1 - d) Q'_i(x', ô'_1..ô'_N),  ô'_j = onehot(gumbel_softmax(μ'_j(s'_j)))  (target actors)
  actor:  L = -Q_i(x, o_1.., ST-Gumbel(μ_i(s_i)), ..o_N) + 1e-3 · mean(logits²)   (others' options from the buffer)
  gradients clipped at 0.5, Polyak targets (as in the reference implementation).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F

from ..options import N_OPTIONS
from .common import LearnerBase
from .networks import mlp, polyak_update


@dataclass
class MADDPGConfig:
    buffer_size: int = 100_000  # paper (reference: 1e6)
    batch_size: int = 1024  # paper and reference
    lr: float = 0.01  # paper and reference
    gamma: float = 0.95  # paper and reference
    hidden: int = 32  # paper (reference: 64)
    tau: float = 0.01  # paper and reference
    grad_clip: float = 0.5  # reference
    logit_reg: float = 1e-3  # reference
    gumbel_temperature: float = 1.0
    learning_starts: int = 256
    lidar_sectors: int = 36


def gumbel_softmax_st(logits: torch.Tensor, temperature: float = 1.0) -> torch.Tensor:
    """Straight-through Gumbel-softmax: a one-hot sample forward, the soft sample's gradient back."""
    return F.gumbel_softmax(logits, tau=temperature, hard=True)


class MADDPG(LearnerBase):
    name = "maddpg"
    config_class = MADDPGConfig

    def __init__(self, agents, obs_dim, cfg: MADDPGConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.actors = [mlp([obs_dim, h, h, N_OPTIONS]) for _ in agents]
        self.critics = [mlp([n * obs_dim + n * N_OPTIONS, h, h, 1]) for _ in agents]
        self.actors_t = [copy.deepcopy(m).requires_grad_(False) for m in self.actors]
        self.critics_t = [copy.deepcopy(m).requires_grad_(False) for m in self.critics]
        self.actor_opts = [torch.optim.Adam(m.parameters(), lr=cfg.lr) for m in self.actors]
        self.critic_opts = [torch.optim.Adam(m.parameters(), lr=cfg.lr) for m in self.critics]
        for i in range(n):
            self.modules.update({f"actor{i}": self.actors[i], f"critic{i}": self.critics[i], f"actor_t{i}": self.actors_t[i],
                                 f"critic_t{i}": self.critics_t[i], f"actor_opt{i}": self.actor_opts[i],
                                 f"critic_opt{i}": self.critic_opts[i]})
        self.buffers = {a: self.central_buffer(cfg.buffer_size) for a in agents}

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        out = {}
        for a in deciding:
            logits = self.actors[self.agents.index(a)](torch.as_tensor(obs[a])[None])
            out[a] = int((gumbel_softmax_st(logits, self.cfg.gumbel_temperature) if explore else logits).argmax())
        return out

    def update(self) -> dict[str, float]:
        self.steps += 1
        c, n, d = self.cfg, self.n, self.obs_dim
        stats: dict[str, list[float]] = {}
        for i, a in enumerate(self.agents):
            if len(self.buffers[a]) < c.learning_starts:
                continue
            b = {k: torch.as_tensor(v) for k, v in self.buffers[a].sample(c.batch_size, self.rng).items()}
            obs = b["all_obs"].reshape(-1, n, d)
            nxt = b["all_next_obs"].reshape(-1, n, d)
            acts = self.onehot(b["joint"])  # (B, n, A)
            with torch.no_grad():
                target_acts = torch.stack([gumbel_softmax_st(self.actors_t[j](nxt[:, j]), c.gumbel_temperature)
                                           for j in range(n)], 1)
                q_next = self.critics_t[i](torch.cat([b["all_next_obs"], target_acts.flatten(1)], -1)).squeeze(-1)
                y = b["ret"] + c.gamma ** b["k"] * (1.0 - b["done"]) * q_next
            q = self.critics[i](torch.cat([b["all_obs"], acts.flatten(1)], -1)).squeeze(-1)
            critic_loss = F.mse_loss(q, y)
            self.critic_opts[i].zero_grad(set_to_none=True)
            critic_loss.backward()
            torch.nn.utils.clip_grad_norm_(self.critics[i].parameters(), c.grad_clip)
            self.critic_opts[i].step()
            logits = self.actors[i](obs[:, i])
            own = gumbel_softmax_st(logits, c.gumbel_temperature)
            joint = torch.cat([acts[:, :i], own[:, None], acts[:, i + 1:]], 1)
            actor_loss = -self.critics[i](torch.cat([b["all_obs"], joint.flatten(1)], -1)).mean()
            actor_loss = actor_loss + c.logit_reg * (logits**2).mean()
            self.actor_opts[i].zero_grad(set_to_none=True)
            actor_loss.backward()
            torch.nn.utils.clip_grad_norm_(self.actors[i].parameters(), c.grad_clip)
            self.actor_opts[i].step()
            stats.setdefault("critic_loss", []).append(critic_loss.item())
            stats.setdefault("actor_loss", []).append(actor_loss.item())
        for i in range(n):
            polyak_update(self.actors[i], self.actors_t[i], c.tau)
            polyak_update(self.critics[i], self.critics_t[i], c.tau)
        return {k: float(np.mean(v)) for k, v in stats.items()}
