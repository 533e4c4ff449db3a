"""MADDPG (Lowe et al. 2017) on discrete options: decentralised actors, one centralised critic per
agent Q_i(s_1..s_N, o_1..o_N), the straight-through Gumbel-softmax for the actors' options:

  critic: y = R + γ^k (1 - d) Q'_i(x', ô'_1..ô'_N),  ô'_j = onehot(gumbel_softmax(μ'_j(s'_j)))  (target actors)
          for the agents that decide at s'; an agent whose option still runs at s' keeps it
  actor:  L = -Q_i(x, o_1.., ST-Gumbel(μ_i(s_i)), ..o_N) + 1e-3 · mean(logits²)   (others' options from the buffer)
  gradients clipped at 0.5, Polyak targets (as in the reference implementation).
All agents' actors and critics are evaluated as one (stacked weights); each keeps its own
parameters, gradient clipping and Adam moments.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from hero_sumo.learn.base import Learner
from hero_sumo.learn.heads import SoftmaxHead, plain_member
from hero_sumo.learn.networks import MemberAdam, batched_mlp, clip_grad_norm_per_member_, polyak_update
from hero_sumo.learn.registry import Tuning
from hero_sumo.task.options import N_OPTIONS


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


class MADDPG(Learner):
    name = "maddpg"
    policy_keys = ("actors",)
    config_class = MADDPGConfig
    centralised_critic = True
    tuning = Tuning(lr=("lr",), key="gumbel_temperature", default=1.0, alternative=0.5)

    def greedy_head(self, i: int):
        h = self.cfg.hidden
        return SoftmaxHead(plain_member(self.actors, i, [self.obs_dim, h, h, N_OPTIONS])), "probabilities"

    def __init__(self, agents, obs_dim, cfg: MADDPGConfig, seed: int = 0):
        super().__init__(agents, obs_dim, cfg, seed)
        h, n = cfg.hidden, self.n
        self.actors = batched_mlp(n, [obs_dim, h, h, N_OPTIONS])  # every agent's actor, as one
        self.critics = batched_mlp(n, [n * obs_dim + n * N_OPTIONS, h, h, 1])  # every agent's centralised critic
        self.actors_t = copy.deepcopy(self.actors).requires_grad_(False)
        self.critics_t = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_opt = MemberAdam(self.actors.parameters(), lr=cfg.lr)
        self.critic_opt = MemberAdam(self.critics.parameters(), lr=cfg.lr)
        self._modules = {"actors": self.actors, "critics": self.critics, "actors_t": self.actors_t, "critics_t": self.critics_t,
                        "actor_opt": self.actor_opt, "critic_opt": self.critic_opt}
        self.buffer = self.central_buffer(cfg.buffer_size)

    @torch.no_grad()
    def act(self, obs, deciding, explore: bool) -> dict[str, int]:
        if not deciding:
            return {}
        logits = self.actors(self.stacked(obs, deciding))[:, 0]  # (n, A)
        choice = (gumbel_softmax_st(logits, self.cfg.gumbel_temperature) if explore else logits).argmax(-1).tolist()
        return self.floored({a: choice[self.agents.index(a)] for a in deciding}, explore)

    def _all_actors(self, actors, obs: torch.Tensor) -> torch.Tensor:
        """Every actor j on the j-th observation of every batch: obs (n_batches, B, n, d) -> logits
        (n_batches, B, n, A)."""
        nb, b, n, d = obs.shape
        x = obs.permute(2, 0, 1, 3).reshape(n, nb * b, d)  # actor j sees observation j of every batch
        return actors(x).reshape(n, nb, b, -1).permute(1, 2, 0, 3)

    def update(self) -> dict[str, float]:
        self.steps += 1
        c, n, d = self.cfg, self.n, self.obs_dim
        active = torch.from_numpy(self.buffer.size >= c.learning_starts)  # each agent starts when it holds enough
        if not active.any():
            return {}
        on = active.float()
        b = self.buffer.sample(c.batch_size, self.rng)  # (n, B, ...): agent i's batch in row i
        obs = b["all_obs"].reshape(n, -1, n, d)
        nxt = b["all_next_obs"].reshape(n, -1, n, d)
        acts = self.onehot(b["joint"])  # (n, B, n, A)
        with torch.no_grad():
            target_acts = gumbel_softmax_st(self._all_actors(self.actors_t, nxt), c.gumbel_temperature)
            # an agent whose option still runs at s' keeps it: only the deciding ones choose anew
            target_acts = torch.where(b["next_running"][..., None] > 0, self.onehot(b["next_joint"]), target_acts)
            q_next = self.critics_t(torch.cat([b["all_next_obs"], target_acts.flatten(2)], -1)).squeeze(-1)
            y = b["ret"] + c.gamma ** b["k"] * (1.0 - b["done"]) * q_next
        q = self.critics(torch.cat([b["all_obs"], acts.flatten(2)], -1)).squeeze(-1)
        critic_loss = ((q - y) ** 2).mean(1)  # (n,)
        self.critic_opt.zero_grad(set_to_none=True)
        (critic_loss * on).sum().backward()
        clip_grad_norm_per_member_(self.critics.parameters(), c.grad_clip)
        self.critic_opt.step(active)
        own_obs = obs[torch.arange(n), :, torch.arange(n)]  # (n, B, d): agent i's own view in its batch
        logits = self.actors(own_obs)
        own = gumbel_softmax_st(logits, c.gumbel_temperature)
        mine = torch.eye(n, dtype=torch.bool)[:, None, :, None]  # (n, 1, n, 1): agent i's slot in batch i
        joint = torch.where(mine, own[:, :, None, :], acts)  # the others' options from the buffer
        actor_loss = -self.critics(torch.cat([b["all_obs"], joint.flatten(2)], -1)).squeeze(-1).mean(1)
        actor_loss = actor_loss + c.logit_reg * (logits**2).mean((1, 2))
        self.actor_opt.zero_grad(set_to_none=True)
        (actor_loss * on).sum().backward()
        clip_grad_norm_per_member_(self.actors.parameters(), c.grad_clip)
        self.actor_opt.step(active)
        polyak_update(self.actors, self.actors_t, c.tau, active)
        polyak_update(self.critics, self.critics_t, c.tau, active)
        return {"critic_loss": critic_loss[active].mean().item(), "actor_loss": actor_loss[active].mean().item()}
